//! Resolving the scene file: Clump templates and placed clumps (`[[clump_templates]]`, `[[clumps]]`).
use super::*;

impl Resolver<'_> {
    /// `[[clumps]]` templates and their placements (`particles.clump`, `clump_lattice`, `clump_random`): each
    /// clump's members are appended to `spheres` (contiguous, after the free spheres) with their provenance.
    pub(super) fn clumps(
        &self,
        f: &SceneFile,
        materials: &[Material],
        planar: Option<f64>,
        spheres: &mut Vec<SphereInit>,
        prov: &mut Provenance,
    ) -> Result<Vec<Clump>, SceneError> {
        use crate::physics::clump::{Member, mass_properties};
        use nalgebra::UnitQuaternion;
        let p = &f.particles;
        if p.clump.is_empty() && p.clump_lattice.is_empty() && p.clump_random.is_empty() {
            return Ok(Vec::new());
        }
        let sim = &f.simulation;
        for (on, field, why) in [
            (
                sim.density_scaling,
                "simulation.density_scaling",
                "is not available with clumps yet",
            ),
            (
                f.fluid.is_some(),
                "fluid",
                "drag on clumps is not modelled yet",
            ),
            (
                f.periodic.is_some(),
                "periodic",
                "clumps in a periodic cell are not supported yet",
            ),
        ] {
            if on {
                return Err(self.invalid(field, "set", why));
            }
        }
        // Templates: mass properties, and the bounding radius about the centre of mass.
        struct Template {
            name: String,
            material: usize,
            radii: Vec<f64>,
            props: crate::physics::clump::MassProperties,
            members: Vec<Member>,
            reach: f64,
        }
        let mut templates: Vec<Template> = Vec::new();
        for (k, c) in f.clumps.iter().enumerate() {
            let t = format!("clumps[{k}]");
            if templates.iter().any(|x| x.name == c.name) {
                return Err(self.invalid(
                    &format!("{t}.name"),
                    format!("\"{}\"", c.name),
                    "defined twice",
                ));
            }
            let material = self.material_index(&format!("{t}.material"), &c.material, materials)?;
            if c.spheres.is_empty() {
                return Err(self.invalid(
                    &format!("{t}.spheres"),
                    "[]",
                    "a clump needs at least one sphere",
                ));
            }
            let mut members = Vec::new();
            for s in &c.spheres {
                let field = format!("{t}.spheres");
                let centre = self.finite3(&field, [s[0], s[1], s[2]])?;
                let r = self.positive(&field, s[3])?;
                if planar.is_some() && centre.z != 0.0 {
                    return Err(self.invalid(
                        &field,
                        format!("{s:?}"),
                        "dimension = 2: members lie at z = 0",
                    ));
                }
                let (mass, inertia) = body_mass(materials[material].density, r, planar);
                members.push(Member {
                    centre,
                    radius: r,
                    mass,
                    inertia,
                });
            }
            let props = mass_properties(&members, planar.is_some());
            let reach = props
                .offsets
                .iter()
                .zip(&members)
                .map(|(o, m)| o.norm() + m.radius)
                .fold(0.0, f64::max);
            templates.push(Template {
                name: c.name.clone(),
                material,
                radii: members.iter().map(|m| m.radius).collect(),
                props,
                members,
                reach,
            });
        }
        let template = |field: &str, name: &str| {
            self.index_by_name(
                field,
                name,
                templates.iter().map(|t| t.name.as_str()),
                "clump template",
            )
        };
        let mut clumps = Vec::new();
        // Place template `k` with its centre of mass at `x`, turned by `turn`.
        let mut place = |spheres: &mut Vec<SphereInit>,
                         k: usize,
                         x: Vec3,
                         turn: UnitQuaternion<f64>,
                         velocity: Vec3,
                         spin: Vec3,
                         fixed: bool| {
            let t = &templates[k];
            let orientation = turn * t.props.axes;
            let first = spheres.len();
            for (o, m) in t.props.offsets.iter().zip(&t.members) {
                let arm = orientation.transform_vector(o);
                spheres.push(SphereInit {
                    position: x + arm,
                    velocity: velocity + spin.cross(&arm),
                    spin,
                    radius: m.radius,
                    material: t.material,
                    // A fixed clump's members are fixed bodies to their contacts (infinite mass).
                    fixed,
                    mass: m.mass,
                    inertial_mass: t.props.mass,
                    inertia: m.inertia,
                });
            }
            clumps.push(Clump {
                template: t.name.clone(),
                first,
                count: t.members.len(),
                mass: t.props.mass,
                principal: t.props.principal,
                offsets: t.props.offsets.clone(),
                position: x,
                velocity,
                spin,
                orientation,
                fixed,
                local_damping: materials[t.material].local_damping,
            });
            t.radii.len()
        };
        let planar_turn = |field: &str, v: Vec3| -> Result<(), SceneError> {
            if planar.is_some() && (v.x != 0.0 || v.y != 0.0) {
                return Err(self.invalid(
                    field,
                    format!("{:?}", v.as_slice()),
                    "dimension = 2: turns are about z only",
                ));
            }
            Ok(())
        };
        for (i, c) in p.clump.iter().enumerate() {
            let t = format!("particles.clump[{i}]");
            let k = template(&format!("{t}.template"), &c.template)?;
            let rotation = self.finite3(&format!("{t}.rotation"), c.rotation)?;
            planar_turn(&format!("{t}.rotation"), rotation)?;
            let g = prov.group(t.clone(), self.at(&t), None);
            let count = place(
                spheres,
                k,
                self.finite3(&format!("{t}.position"), c.position)?,
                UnitQuaternion::from_scaled_axis(rotation),
                self.finite3(&format!("{t}.velocity"), c.velocity)?,
                self.finite3(&format!("{t}.spin"), c.spin)?,
                c.fixed,
            );
            for m in 0..count {
                prov.of.push((g, m as u32));
            }
        }
        for (i, l) in p.clump_lattice.iter().enumerate() {
            let t = format!("particles.clump_lattice[{i}]");
            let k = template(&format!("{t}.template"), &l.template)?;
            let origin = self.finite3(&format!("{t}.origin"), l.origin)?;
            let spacing = self.positive(&format!("{t}.spacing"), l.spacing)?;
            let counts = self.lattice_counts(&t, l.counts, templates[k].radii.len(), planar)?;
            let reach = templates[k].reach;
            if 2.0 * reach > spacing {
                return Err(self.invalid(
                    &format!("{t}.spacing"),
                    spacing,
                    format!("neighbouring clumps may overlap: need spacing >= the clump's bounding diameter {:e}", 2.0 * reach),
                ));
            }
            let velocity = self.finite3(&format!("{t}.velocity"), l.velocity)?;
            let mut rng = generate::Stream::new(l.seed);
            let g = prov.group(t.clone(), self.at(&t), None);
            let mut member = 0u32;
            for (mut x, _) in generate::lattice(
                origin,
                counts,
                spacing,
                0.0,
                l.seed,
                &generate::SizeDistribution::Fixed(reach),
            ) {
                if planar.is_some() {
                    x.z = 0.0;
                }
                let turn = if l.random_orientation {
                    generate::random_orientation(&mut rng, planar.is_some())
                } else {
                    UnitQuaternion::identity()
                };
                for _ in 0..place(spheres, k, x, turn, velocity, Vec3::zeros(), false) {
                    prov.of.push((g, member));
                    member += 1;
                }
            }
        }
        for (i, r) in p.clump_random.iter().enumerate() {
            let t = format!("particles.clump_random[{i}]");
            let k = template(&format!("{t}.template"), &r.template)?;
            let lo = self.finite3(&format!("{t}.box_min"), r.box_min)?;
            let hi = self.finite3(&format!("{t}.box_max"), r.box_max)?;
            let reach = templates[k].reach;
            if (0..3 - planar.is_some() as usize).any(|c| hi[c] - lo[c] <= 2.0 * reach) {
                return Err(self.invalid(
                    &format!("{t}.box_max"),
                    format!("{:?}", r.box_max),
                    format!("the box must be wider than the clump's bounding diameter {:e} on every axis", 2.0 * reach),
                ));
            }
            let members = (r.count as usize).checked_mul(templates[k].radii.len());
            if r.count < 0 || members.is_none_or(|m| m > MAX_SPHERES) {
                return Err(self.invalid(
                    &format!("{t}.count"),
                    r.count,
                    format!("must be from 0 to {MAX_SPHERES} spheres"),
                ));
            }
            if r.max_attempts <= 0 {
                return Err(self.invalid(
                    &format!("{t}.max_attempts"),
                    r.max_attempts,
                    "must be positive",
                ));
            }
            let velocity = self.finite3(&format!("{t}.velocity"), r.velocity)?;
            let sites = generate::random_fill(
                lo,
                hi,
                r.count as usize,
                &generate::SizeDistribution::Fixed(reach),
                r.seed,
                r.max_attempts as usize,
                planar.is_some(),
            )
            .map_err(|s| {
                self.invalid(
                    &format!("{t}.count"),
                    r.count,
                    format!(
                        "only {} of {} clumps fit after {} attempts (bounding spheres fill {:.3} of the box); enlarge the box or lower count",
                        s.placed, s.requested, r.max_attempts, s.packing_fraction
                    ),
                )
            })?;
            let mut rng = generate::Stream::new(r.seed ^ 0x0C1D);
            let g = prov.group(t.clone(), self.at(&t), None);
            let mut member = 0u32;
            for (x, _) in sites {
                let turn = if r.random_orientation {
                    generate::random_orientation(&mut rng, planar.is_some())
                } else {
                    UnitQuaternion::identity()
                };
                for _ in 0..place(spheres, k, x, turn, velocity, Vec3::zeros(), false) {
                    prov.of.push((g, member));
                    member += 1;
                }
            }
        }
        Ok(clumps)
    }
}
