//! Resolving the scene file: The periodic cell, the fluid and the applied loads (`[periodic]`, `[fluid]`, `[[loads]]`).
use super::*;

impl Resolver<'_> {
    /// `[periodic]`: the axes and the cell, and every sphere wrapped into it. The cell must hold three of the
    /// largest diameters (plus the skin) along each periodic axis, so that a sphere meets each neighbour once.
    pub(super) fn periodic(
        &self,
        f: &SceneFile,
        spheres: &mut [SphereInit],
        skin: f64,
    ) -> Result<Option<Periodic>, SceneError> {
        let Some(p) = &f.periodic else {
            return Ok(None);
        };
        let mut axes = [false; 3];
        for a in &p.axes {
            let k = match a.as_str() {
                "x" => 0,
                "y" => 1,
                "z" => 2,
                other => {
                    return Err(self.invalid(
                        "periodic.axes",
                        format!("\"{other}\""),
                        "axes are \"x\", \"y\" and \"z\"",
                    ));
                }
            };
            axes[k] = true;
        }
        if !axes.iter().any(|&a| a) {
            return Err(self.invalid("periodic.axes", "[]", "name at least one axis"));
        }
        let min = self.finite3("periodic.min", p.min)?;
        let max = self.finite3("periodic.max", p.max)?;
        let r_max = spheres.iter().map(|s| s.radius).fold(0.0, f64::max);
        for a in 0..3 {
            if axes[a] && max[a] - min[a] < 3.0 * (2.0 * r_max + skin) {
                return Err(self.invalid(
                    "periodic.max",
                    format!("{:?}", p.max),
                    format!(
                        "the cell must be at least 3 x (largest diameter + skin) = {:e} m long along each periodic axis",
                        3.0 * (2.0 * r_max + skin)
                    ),
                ));
            }
        }
        let strain_rate = self.finite3("periodic.strain_rate", p.strain_rate)?;
        if let Some(a) = (0..3).find(|&a| !axes[a] && strain_rate[a] != 0.0) {
            return Err(self.invalid(
                "periodic.strain_rate",
                format!("{:?}", p.strain_rate),
                format!(
                    "axis {} is not periodic: its rate must be 0",
                    ["x", "y", "z"][a]
                ),
            ));
        }
        let cell = Periodic {
            axes,
            min,
            max,
            strain_rate,
        };
        for s in spheres.iter_mut() {
            s.position = cell.wrap(s.position).0;
        }
        Ok(Some(cell))
    }

    pub(super) fn fluid(&self, f: &SceneFile) -> Result<Option<Fluid>, SceneError> {
        let Some(fl) = &f.fluid else {
            return Ok(None);
        };
        let drag = match fl.drag.as_str() {
            "none" => DragLaw::None,
            "stokes" => DragLaw::Stokes,
            "di-felice" => DragLaw::DiFelice,
            other => {
                return Err(self.invalid(
                    "fluid.drag",
                    format!("\"{other}\""),
                    "must be \"none\", \"stokes\" or \"di-felice\"",
                ));
            }
        };
        let viscosity = self.non_negative("fluid.viscosity", fl.viscosity)?;
        if drag != DragLaw::None && viscosity == 0.0 {
            return Err(self.invalid(
                "fluid.viscosity",
                viscosity,
                "drag needs a viscosity above zero",
            ));
        }
        Ok(Some(Fluid {
            density: self.non_negative("fluid.density", fl.density)?,
            viscosity,
            velocity: self.finite3("fluid.velocity", fl.velocity)?,
            drag,
            buoyancy: fl.buoyancy,
        }))
    }

    /// The loads summed per sphere, in sphere order.
    pub(super) fn loads(
        &self,
        f: &SceneFile,
        n: usize,
    ) -> Result<Vec<(usize, Vec3, Vec3)>, SceneError> {
        let mut per: std::collections::BTreeMap<usize, (Vec3, Vec3)> = Default::default();
        for (k, l) in f.loads.iter().enumerate() {
            let t = format!("loads[{k}]");
            let force = self.finite3(&format!("{t}.force"), l.force)?;
            let torque = self.finite3(&format!("{t}.torque"), l.torque)?;
            if l.spheres.is_empty() {
                return Err(self.invalid(
                    &format!("{t}.spheres"),
                    "[]",
                    "name at least one sphere",
                ));
            }
            for &i in &l.spheres {
                if i < 0 || i as usize >= n {
                    return Err(self.invalid(
                        &format!("{t}.spheres"),
                        i,
                        format!(
                            "no such sphere: the scene has {n} (indices 0 to {})",
                            n.saturating_sub(1)
                        ),
                    ));
                }
                let e = per
                    .entry(i as usize)
                    .or_insert((Vec3::zeros(), Vec3::zeros()));
                e.0 += force;
                e.1 += torque;
            }
        }
        Ok(per.into_iter().map(|(i, (f, t))| (i, f, t)).collect())
    }
}
