//! Resolving the scene file: Checks across sections: the 2D rules and the initial state (overlaps, spheres outside the walls).
use super::*;

impl Resolver<'_> {
    /// 2D: everything lies in and acts within the plane z = 0 (discs move in x and y and turn about z).
    pub(super) fn check_planar(
        &self,
        f: &SceneFile,
        gravity: Vec3,
        spheres: &[SphereInit],
        prov: &Provenance,
        walls: &[Wall],
        loads: &[(usize, Vec3, Vec3)],
    ) -> Result<(), SceneError> {
        const WHY: &str = "dimension = 2";
        if gravity.z != 0.0 {
            return Err(self.invalid(
                "simulation.gravity",
                format!("{:?}", gravity.as_slice()),
                format!("{WHY}: gravity lies in the x-y plane (z component 0)"),
            ));
        }
        for (i, b) in spheres.iter().enumerate() {
            let bad = if b.position.z != 0.0 {
                Some(("centre", b.position, "z = 0"))
            } else if b.velocity.z != 0.0 {
                Some(("velocity", b.velocity, "a z component of 0"))
            } else if b.spin.x != 0.0 || b.spin.y != 0.0 {
                Some(("spin", b.spin, "only a z component (rotation in the plane)"))
            } else {
                None
            };
            if let Some((what, v, need)) = bad {
                let (label, at) = prov.describe(i);
                return Err(SceneError::Invalid {
                    at,
                    field: label,
                    value: format!("{what} {:?}", v.as_slice()),
                    reason: format!("{WHY}: a disc needs {need}"),
                });
            }
        }
        for w in walls {
            let m = &w.motion;
            let bad = if w.normal.z != 0.0 {
                Some((
                    "normal",
                    w.normal,
                    "a z component of 0 (a line in the plane)",
                ))
            } else if m.velocity.z != 0.0 {
                Some(("velocity", m.velocity, "a z component of 0"))
            } else if m.amplitude.z != 0.0 {
                Some(("amplitude", m.amplitude, "a z component of 0"))
            } else if m.spin.x != 0.0 || m.spin.y != 0.0 {
                Some(("spin", m.spin, "only a z component"))
            } else {
                None
            };
            if let Some((what, v, need)) = bad {
                let table = w.name.split(' ').next().unwrap_or(&w.name);
                return Err(self.invalid(
                    &format!("{table}.{what}"),
                    format!("{:?}", v.as_slice()),
                    format!("{WHY}: the wall needs {need}"),
                ));
            }
        }
        for &(i, force, torque) in loads {
            if force.z != 0.0 || torque.x != 0.0 || torque.y != 0.0 {
                return Err(self.invalid(
                    "loads",
                    format!(
                        "force {:?}, torque {:?} on sphere {i}",
                        force.as_slice(),
                        torque.as_slice()
                    ),
                    format!("{WHY}: loads act in the plane (force z = 0, torque about z only)"),
                ));
            }
        }
        if f.fluid.is_some() {
            return Err(self.invalid(
                "fluid",
                "[fluid]",
                format!("{WHY}: drag and buoyancy are modelled for spheres only"),
            ));
        }
        if let Some(p) = &f.periodic
            && p.axes.iter().any(|a| a == "z")
        {
            return Err(self.invalid(
                "periodic.axes",
                "\"z\"",
                format!("{WHY}: only x and y can be periodic"),
            ));
        }
        for (k, m) in f.output.measure.iter().enumerate() {
            if let Some(c) = m.centre.filter(|c| c[2] != 0.0) {
                return Err(self.invalid(
                    &format!("output.measure[{k}].centre"),
                    format!("{c:?}"),
                    format!("{WHY}: a measurement circle is centred in the plane z = 0"),
                ));
            }
        }
        Ok(())
    }

    pub(super) fn check_initial_state(
        &self,
        spheres: &[SphereInit],
        prov: &Provenance,
        walls: &[Wall],
        max_overlap: f64,
        clumps: &[Clump],
    ) -> Result<(), SceneError> {
        let clump_of = Clump::membership(clumps, spheres.len());
        for (i, s) in spheres.iter().enumerate() {
            for w in walls {
                let d = (s.position - w.point).dot(&w.normal);
                if d < s.radius * (1.0 - max_overlap) {
                    let (label, at) = prov.describe(i);
                    return Err(SceneError::Invalid {
                        at,
                        field: label,
                        value: format!("centre {:?}, radius {}", s.position.as_slice(), s.radius),
                        reason: format!(
                            "outside or too deep into wall {} (centre {:.4e} m in front of it; at most {:.0} % overlap allowed)",
                            w.name,
                            d,
                            100.0 * max_overlap
                        ),
                    });
                }
            }
        }
        let positions: Vec<Vec3> = spheres.iter().map(|s| s.position).collect();
        let radii: Vec<f64> = spheres.iter().map(|s| s.radius).collect();
        for (i, j) in
            crate::physics::cell_grid::CellGrid::build(&positions, &radii).pairs(&positions, &radii)
        {
            // Members of one clump overlap by design.
            if !clump_of.is_empty()
                && clump_of[i as usize] != u32::MAX
                && clump_of[i as usize] == clump_of[j as usize]
            {
                continue;
            }
            let (a, b) = (&spheres[i as usize], &spheres[j as usize]);
            let overlap = a.radius + b.radius - (a.position - b.position).norm();
            let allowed = max_overlap * a.radius.min(b.radius);
            if overlap > allowed {
                let ((p_label, p_at), (q_label, q_at)) =
                    (prov.describe(i as usize), prov.describe(j as usize));
                return Err(SceneError::Invalid {
                    at: q_at,
                    field: q_label,
                    value: format!("centre {:?}, radius {}", b.position.as_slice(), b.radius),
                    reason: format!(
                        "overlaps {p_label} ({p_at}) by {overlap:.3e} m, more than simulation.max_initial_overlap = {max_overlap} of the smaller radius"
                    ),
                });
            }
        }
        Ok(())
    }
}
