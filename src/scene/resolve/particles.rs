//! Resolving the scene file: Spheres from every source: single spheres, CSV files, lattices and random fills, with their size distributions (`[particles]`).
use super::*;

impl Resolver<'_> {
    pub(super) fn sizes(
        &self,
        table: &str,
        radius: Option<f64>,
        range: Option<[f64; 2]>,
        mix: &Option<Vec<[f64; 2]>>,
    ) -> Result<SizeDistribution, SceneError> {
        let given = radius.is_some() as u8 + range.is_some() as u8 + mix.is_some() as u8;
        if given != 1 {
            return Err(self.invalid(
                &format!("{table}.radius"),
                format!("{given} size fields"),
                "give exactly one of radius, radius_range, radius_mix",
            ));
        }
        if let Some(r) = radius {
            return Ok(SizeDistribution::Fixed(
                self.positive(&format!("{table}.radius"), r)?,
            ));
        }
        if let Some([a, b]) = range {
            let field = format!("{table}.radius_range");
            if !(a.is_finite() && b.is_finite() && a > 0.0 && b >= a) {
                return Err(self.invalid(
                    &field,
                    format!("[{a}, {b}]"),
                    "must be [min, max] with 0 < min <= max",
                ));
            }
            return Ok(SizeDistribution::Uniform(a, b));
        }
        let field = format!("{table}.radius_mix");
        let m = mix.as_deref().unwrap_or(&[]);
        if m.is_empty() {
            return Err(self.invalid(&field, "[]", "needs at least one [radius, number_fraction]"));
        }
        for &[r, w] in m {
            if !(r.is_finite() && r > 0.0 && w.is_finite() && w > 0.0) {
                return Err(self.invalid(
                    &field,
                    format!("[{r}, {w}]"),
                    "radius and number fraction must be positive",
                ));
            }
        }
        Ok(SizeDistribution::Mix(
            m.iter().map(|&[r, w]| (r, w)).collect(),
        ))
    }

    /// Every sphere of the particle tables, in table order. In 2D (`planar` = the thickness t) each is a disc of
    /// mass rho pi r^2 t and moment of inertia m r^2 / 2; lattices and random fills lie in the plane z = 0.
    pub(super) fn spheres(
        &self,
        f: &SceneFile,
        materials: &[Material],
        planar: Option<f64>,
    ) -> Result<(Vec<SphereInit>, Provenance), SceneError> {
        let mut spheres = Vec::new();
        let mut prov = Provenance::default();
        let push = |spheres: &mut Vec<SphereInit>,
                    position: Vec3,
                    radius: f64,
                    material: usize,
                    velocity: Vec3,
                    spin: Vec3,
                    fixed: bool| {
            let (mass, inertia) = body_mass(materials[material].density, radius, planar);
            spheres.push(SphereInit {
                position,
                velocity,
                spin,
                radius,
                material,
                fixed,
                mass,
                inertial_mass: mass,
                inertia,
            });
        };
        for (i, s) in f.particles.sphere.iter().enumerate() {
            let t = format!("particles.sphere[{i}]");
            let position = self.finite3(&format!("{t}.position"), s.position)?;
            let radius = self.positive(&format!("{t}.radius"), s.radius)?;
            let material = self.material_index(&format!("{t}.material"), &s.material, materials)?;
            let velocity = self.finite3(&format!("{t}.velocity"), s.velocity)?;
            let spin = self.finite3(&format!("{t}.spin"), s.spin)?;
            push(
                &mut spheres,
                position,
                radius,
                material,
                velocity,
                spin,
                s.fixed,
            );
            let g = prov.group(t.clone(), self.at(&t), None);
            prov.of.push((g, 0));
        }
        for (i, c) in f.particles.csv.iter().enumerate() {
            let t = format!("particles.csv[{i}]");
            let default_material = match &c.material {
                Some(m) => Some(self.material_index(&format!("{t}.material"), m, materials)?),
                None => None,
            };
            let csv_path = self.path.parent().unwrap_or(Path::new(".")).join(&c.file);
            if !csv_path.is_file() {
                return Err(self.invalid(
                    &format!("{t}.file"),
                    format!("\"{}\"", c.file),
                    format!("no such file: {}", csv_path.display()),
                ));
            }
            let rows = particle_csv::read(&csv_path, materials, default_material)?;
            let lines = rows.iter().map(|r| r.line).collect();
            let g = prov.group(
                csv_path.display().to_string(),
                Location {
                    file: csv_path.clone(),
                    line: None,
                },
                Some(lines),
            );
            for (k, row) in rows.into_iter().enumerate() {
                push(
                    &mut spheres,
                    row.position,
                    row.radius,
                    row.material,
                    row.velocity,
                    row.spin,
                    row.fixed,
                );
                prov.of.push((g, k as u32));
            }
        }
        for (i, l) in f.particles.lattice.iter().enumerate() {
            let t = format!("particles.lattice[{i}]");
            let origin = self.finite3(&format!("{t}.origin"), l.origin)?;
            let counts = self.lattice_counts(&t, l.counts, 1, planar)?;
            let spacing = self.positive(&format!("{t}.spacing"), l.spacing)?;
            let jitter = self.non_negative(&format!("{t}.jitter"), l.jitter)?;
            let sizes = self.sizes(&t, l.radius, l.radius_range, &l.radius_mix)?;
            if 2.0 * (sizes.max_radius() + jitter) > spacing * (1.0 + self_max_overlap(f)) {
                return Err(self.invalid(
                    &format!("{t}.spacing"),
                    spacing,
                    format!(
                        "neighbours may overlap: need spacing >= 2 (max radius + jitter) = {}",
                        2.0 * (sizes.max_radius() + jitter)
                    ),
                ));
            }
            let material = self.material_index(&format!("{t}.material"), &l.material, materials)?;
            let velocity = self.finite3(&format!("{t}.velocity"), l.velocity)?;
            let spin = self.finite3(&format!("{t}.spin"), l.spin)?;
            let g = prov.group(t.clone(), self.at(&t), None);
            for (k, (mut p, r)) in
                generate::lattice(origin, counts, spacing, jitter, l.seed, &sizes)
                    .into_iter()
                    .enumerate()
            {
                if planar.is_some() {
                    p.z = 0.0;
                }
                push(&mut spheres, p, r, material, velocity, spin, l.fixed);
                prov.of.push((g, k as u32));
            }
        }
        for (i, r) in f.particles.random.iter().enumerate() {
            let t = format!("particles.random[{i}]");
            let lo = self.finite3(&format!("{t}.box_min"), r.box_min)?;
            let hi = self.finite3(&format!("{t}.box_max"), r.box_max)?;
            let sizes = self.sizes(&t, r.radius, r.radius_range, &r.radius_mix)?;
            if (0..3 - planar.is_some() as usize).any(|c| hi[c] - lo[c] <= 2.0 * sizes.max_radius())
            {
                return Err(self.invalid(
                    &format!("{t}.box_max"),
                    format!("{:?}", r.box_max),
                    format!(
                        "the box must be wider than the largest diameter {} on every axis",
                        2.0 * sizes.max_radius()
                    ),
                ));
            }
            if r.count > MAX_SPHERES as i64 {
                return Err(self.invalid(
                    &format!("{t}.count"),
                    r.count,
                    format!("more than {MAX_SPHERES} spheres"),
                ));
            }
            if r.count < 0 {
                return Err(self.invalid(
                    &format!("{t}.count"),
                    r.count,
                    "must be zero or positive",
                ));
            }
            if r.max_attempts <= 0 {
                return Err(self.invalid(
                    &format!("{t}.max_attempts"),
                    r.max_attempts,
                    "must be positive",
                ));
            }
            let material = self.material_index(&format!("{t}.material"), &r.material, materials)?;
            let velocity = self.finite3(&format!("{t}.velocity"), r.velocity)?;
            let spin = self.finite3(&format!("{t}.spin"), r.spin)?;
            let placed = generate::random_fill(lo, hi, r.count as usize, &sizes, r.seed, r.max_attempts as usize, planar.is_some())
                .map_err(|s| {
                    self.invalid(
                        &format!("{t}.count"),
                        r.count,
                        format!(
                            "only {} of {} spheres fit after {} attempts (packing fraction {:.3}); enlarge the box or lower count",
                            s.placed, s.requested, r.max_attempts, s.packing_fraction
                        ),
                    )
                })?;
            let g = prov.group(t.clone(), self.at(&t), None);
            for (k, (p, rad)) in placed.into_iter().enumerate() {
                push(&mut spheres, p, rad, material, velocity, spin, false);
                prov.of.push((g, k as u32));
            }
        }
        Ok((spheres, prov))
    }
}
