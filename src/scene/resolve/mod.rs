//! Resolving a scene file into a `Scene`: each section checked and turned into the model both engines run, every
//! refusal naming the file, the line, the field and the value. One file per section (the model types are in
//! `scene/mod.rs`).
mod bonds;
mod checks;
mod clumps;
mod environment;
mod materials;
mod output;
mod particles;
mod walls;

use super::*;

/// Where each sphere came from, for messages: one entry per table (or CSV file), and per sphere its table and
/// index in it.
#[derive(Default)]
struct Provenance {
    groups: Vec<Group>,
    of: Vec<(u32, u32)>,
}

struct Group {
    label: String,
    at: Location,
    /// Lines of CSV rows; None for tables.
    csv_lines: Option<Vec<usize>>,
}

impl Provenance {
    fn group(&mut self, label: String, at: Location, csv_lines: Option<Vec<usize>>) -> u32 {
        self.groups.push(Group {
            label,
            at,
            csv_lines,
        });
        (self.groups.len() - 1) as u32
    }

    /// A sphere's label and location.
    fn describe(&self, sphere: usize) -> (String, Location) {
        let (g, k) = self.of[sphere];
        let group = &self.groups[g as usize];
        match &group.csv_lines {
            Some(lines) => {
                let at = Location {
                    file: group.at.file.clone(),
                    line: lines.get(k as usize).copied(),
                };
                (format!("{} row {}", group.label, k), at)
            }
            None if group.label.starts_with("particles.sphere") => {
                (group.label.clone(), group.at.clone())
            }
            None => (format!("{} sphere {}", group.label, k), group.at.clone()),
        }
    }
}

pub(super) struct Resolver<'a> {
    pub(super) text: &'a str,
    pub(super) path: &'a Path,
}

impl Resolver<'_> {
    fn at(&self, field: &str) -> Location {
        Location {
            file: self.path.to_path_buf(),
            line: locate::line_of(self.text, field),
        }
    }

    fn invalid(
        &self,
        field: &str,
        value: impl std::fmt::Display,
        reason: impl Into<String>,
    ) -> SceneError {
        SceneError::Invalid {
            at: self.at(field),
            field: field.to_string(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    fn positive(&self, field: &str, v: f64) -> Result<f64, SceneError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.invalid(field, v, "must be a positive number"))
        }
    }

    fn non_negative(&self, field: &str, v: f64) -> Result<f64, SceneError> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(self.invalid(field, v, "must be zero or positive"))
        }
    }

    fn finite3(&self, field: &str, v: [f64; 3]) -> Result<Vec3, SceneError> {
        if v.iter().all(|x| x.is_finite()) {
            Ok(Vec3::from(v))
        } else {
            Err(self.invalid(field, format!("{v:?}"), "must be three finite numbers"))
        }
    }

    /// A lattice table's `counts`: three positive integers (one layer in 2D), and at most `MAX_SPHERES` spheres
    /// with `per_site` of them at each site.
    fn lattice_counts(
        &self,
        table: &str,
        counts: [i64; 3],
        per_site: usize,
        planar: Option<f64>,
    ) -> Result<[usize; 3], SceneError> {
        let field = format!("{table}.counts");
        if counts.iter().any(|&c| c <= 0) {
            return Err(self.invalid(
                &field,
                format!("{counts:?}"),
                "must be three positive integers",
            ));
        }
        if planar.is_some() && counts[2] != 1 {
            return Err(self.invalid(
                &field,
                format!("{counts:?}"),
                "a 2D lattice has one layer: counts = [nx, ny, 1]",
            ));
        }
        let total = counts
            .iter()
            .try_fold(per_site, |acc, &c| acc.checked_mul(c as usize));
        if total.is_none_or(|t| t > MAX_SPHERES) {
            return Err(self.invalid(
                &field,
                format!("{counts:?}"),
                format!("more than {MAX_SPHERES} spheres"),
            ));
        }
        Ok(counts.map(|c| c as usize))
    }

    fn material_index(
        &self,
        field: &str,
        name: &str,
        materials: &[Material],
    ) -> Result<usize, SceneError> {
        self.index_by_name(
            field,
            name,
            materials.iter().map(|m| m.name.as_str()),
            "material",
        )
    }

    /// The position of `name` among `names`, or an error naming the field and what is defined.
    fn index_by_name<'n>(
        &self,
        field: &str,
        name: &str,
        names: impl Iterator<Item = &'n str> + Clone,
        what: &str,
    ) -> Result<usize, SceneError> {
        names.clone().position(|n| n == name).ok_or_else(|| {
            let known: Vec<&str> = names.collect();
            self.invalid(
                field,
                format!("\"{name}\""),
                format!("no such {what} (defined: {})", known.join(", ")),
            )
        })
    }

    pub(super) fn resolve(&self, f: SceneFile) -> Result<Scene, SceneError> {
        let sim = &f.simulation;
        let dimension = match sim.dimension {
            3 | 2 => sim.dimension as u32,
            d => {
                return Err(self.invalid(
                    "simulation.dimension",
                    d,
                    "must be 3 (spheres) or 2 (discs)",
                ));
            }
        };
        // 2D: discs of this thickness in the plane z = 0.
        let planar = match (dimension, sim.thickness) {
            (2, t) => Some(self.positive("simulation.thickness", t.unwrap_or(1.0))?),
            (_, Some(t)) => {
                return Err(self.invalid(
                    "simulation.thickness",
                    t,
                    "belongs to dimension = 2 (the discs' thickness)",
                ));
            }
            _ => None,
        };
        let backend = Backend::parse(&sim.backend).ok_or_else(|| {
            self.invalid(
                "simulation.backend",
                format!("\"{}\"", sim.backend),
                "must be \"auto\", \"cpu\" or \"gpu\"",
            )
        })?;
        let gravity = self.finite3("simulation.gravity", sim.gravity)?;
        let materials = self.materials(&f)?;
        let (mut spheres, mut provenance) = self.spheres(&f, &materials, planar)?;
        let clumps = self.clumps(&f, &materials, planar, &mut spheres, &mut provenance)?;
        let (walls, boxes) = self.walls(&f, &materials, planar.is_some())?;
        let r_max = spheres.iter().map(|s| s.radius).fold(0.0, f64::max);
        let meshes = self.meshes(&f, &materials, planar.is_some(), r_max)?;
        // (time, material, friction); the times become steps once dt is known.
        let mut change_times = Vec::new();
        for (i, c) in f.changes.iter().enumerate() {
            let t = format!("changes[{i}]");
            change_times.push((
                self.non_negative(&format!("{t}.time"), c.time)?,
                self.material_index(&format!("{t}.material"), &c.material, &materials)?,
                self.non_negative(&format!("{t}.friction"), c.friction)?,
            ));
        }
        let fluid = self.fluid(&f)?;
        let loads = self.loads(&f, spheres.len())?;
        if planar.is_some() {
            self.check_planar(&f, gravity, &spheres, &provenance, &walls, &loads)?;
        }
        let r_max = spheres.iter().map(|s| s.radius).fold(0.0, f64::max);
        let skin = match sim.neighbour_skin {
            Some(v) => self.non_negative("simulation.neighbour_skin", v)?,
            None => DEFAULT_SKIN_FRACTION * 2.0 * r_max,
        };
        let periodic = self.periodic(&f, &mut spheres, skin)?;
        let (bonds, bond_rules) =
            self.bonds(&f, &materials, &spheres, periodic.as_ref(), planar, &clumps)?;

        // Time step.
        let dt_safety = match sim.dt_safety {
            Some(s) if s.is_finite() && s > 0.0 && s <= 1.0 => s,
            Some(s) => return Err(self.invalid("simulation.dt_safety", s, "must be in (0, 1]")),
            None => DEFAULT_DT_SAFETY,
        };
        let explicit_dt = match &sim.dt {
            DtSpec::Seconds(s) => Some(self.positive("simulation.dt", *s)?),
            DtSpec::Word(w) if w == "auto" => None,
            DtSpec::Word(w) => {
                return Err(self.invalid(
                    "simulation.dt",
                    format!("\"{w}\""),
                    "must be \"auto\" or a time step in seconds",
                ));
            }
        };
        // Buoyancy: the weight of the displaced fluid, as a reduced gravitational mass (a sphere lighter than
        // the fluid gets a negative one and rises).
        if let Some(fl) = fluid.filter(|fl| fl.buoyancy) {
            for b in &mut spheres {
                b.mass -= fl.density * 4.0 / 3.0 * std::f64::consts::PI * b.radius.powi(3);
            }
        }
        if sim.density_scaling {
            let Some(dt) = explicit_dt else {
                return Err(self.invalid(
                    "simulation.density_scaling",
                    true,
                    "needs an explicit simulation.dt",
                ));
            };
            // Scale inertia until every sphere's critical step is dt / dt_safety.
            let target = dt / dt_safety;
            for s in spheres.iter_mut() {
                let crit =
                    sphere_critical_step(s, &materials, &walls, s.inertial_mass, s.inertia, planar);
                if crit < target {
                    let factor = (target / crit).powi(2);
                    s.inertial_mass *= factor;
                    s.inertia *= factor;
                }
            }
        }
        // A clump member's springs push the clump at its surface: the mass they see is at least
        // 1 / (1/M + (|d| + r)^2 / I_min), and the member's own inertia bounds the rotation it sees from below.
        let mut contact_mass: Vec<f64> = spheres.iter().map(|s| s.inertial_mass).collect();
        for c in &clumps {
            let i_min = if planar.is_some() {
                c.principal.z
            } else {
                c.principal.min()
            };
            for (k, o) in c.offsets.iter().enumerate() {
                let arm = o.norm() + spheres[c.first + k].radius;
                contact_mass[c.first + k] = 1.0 / (1.0 / c.mass + arm * arm / i_min);
            }
        }
        let dt_crit = spheres
            .iter()
            .zip(&contact_mass)
            .map(|(s, &m)| sphere_critical_step(s, &materials, &walls, m, s.inertia, planar))
            .fold(f64::INFINITY, f64::min)
            .min(bond_critical_step(&spheres, &bonds));
        let dt = match explicit_dt {
            Some(dt) => {
                if dt > dt_crit {
                    return Err(self.invalid(
                        "simulation.dt",
                        dt,
                        format!("above the critical time step dt_crit = {dt_crit:.6e} s; use dt = \"auto\" or at most dt_crit"),
                    ));
                }
                dt
            }
            None => {
                if !dt_crit.is_finite() {
                    return Err(self.invalid(
                        "simulation.dt",
                        "\"auto\"",
                        "needs at least one sphere; give dt in seconds",
                    ));
                }
                dt_safety * dt_crit
            }
        };
        // A shrinking cell must stay at least 3 x (largest diameter + skin) long to the end.
        if let Some(cell) = periodic.filter(|c| c.deforms()) {
            let duration = match (sim.steps, sim.duration) {
                (Some(n), _) => n.max(0) as f64 * dt,
                (None, Some(d)) => d,
                (None, None) => 0.0,
            };
            let end = cell.at(duration);
            let r_max = spheres.iter().map(|s| s.radius).fold(0.0, f64::max);
            let need = 3.0 * (2.0 * r_max + skin);
            if let Some(a) = (0..3).find(|&a| cell.axes[a] && end.max[a] - end.min[a] < need) {
                return Err(self.invalid(
                    "periodic.strain_rate",
                    format!("{:?}", cell.strain_rate.as_slice()),
                    format!(
                        "the cell would shrink to {:.4e} m along {} by the end of the run, less than 3 x (largest diameter + skin) = {need:.4e} m",
                        end.max[a] - end.min[a],
                        ["x", "y", "z"][a]
                    ),
                ));
            }
        }
        let mut changes: Vec<FrictionChange> = change_times
            .iter()
            .map(|&(time, material, friction)| FrictionChange {
                step: (time / dt).round() as u64,
                material,
                friction,
            })
            .collect();
        changes.sort_by_key(|c| c.step);
        if let Some(cell) = periodic.filter(|c| c.deforms())
            && (!bonds.is_empty() || !bond_rules.is_empty())
        {
            return Err(self.invalid(
                "periodic.strain_rate",
                format!("{:?}", cell.strain_rate.as_slice()),
                "a deforming cell cannot hold bonds yet",
            ));
        }
        let mut bond_rules = bond_rules;
        for r in &mut bond_rules {
            if let Some(t) = r.time {
                r.step = ((t / dt).round() as u64).max(1);
            }
        }
        bond_rules.sort_by_key(|r| r.step);
        let steps = match (sim.steps, sim.duration) {
            (Some(_), Some(_)) => {
                return Err(self.invalid(
                    "simulation.duration",
                    sim.duration.unwrap_or(0.0),
                    "give steps or duration, not both",
                ));
            }
            (Some(n), None) if n > 0 => n as u64,
            (Some(n), None) => {
                return Err(self.invalid("simulation.steps", n, "must be a positive integer"));
            }
            (None, Some(d)) => (self.positive("simulation.duration", d)? / dt - 1e-9)
                .ceil()
                .max(1.0) as u64,
            (None, None) => {
                return Err(SceneError::Parse {
                    at: self.at("simulation"),
                    message: "missing field `steps` or `duration` in [simulation]".into(),
                });
            }
        };
        let max_initial_overlap = match sim.max_initial_overlap {
            Some(v) if (0.0..1.0).contains(&v) => v,
            Some(v) => {
                return Err(self.invalid("simulation.max_initial_overlap", v, "must be in [0, 1)"));
            }
            None => DEFAULT_MAX_INITIAL_OVERLAP,
        };
        self.check_initial_state(&spheres, &provenance, &walls, max_initial_overlap, &clumps)?;
        let output = self.output(&f, steps, dt)?;
        let mut domain =
            match sim.domain {
                Some([lo, hi]) => {
                    let min = self.finite3("simulation.domain", lo)?;
                    let max = self.finite3("simulation.domain", hi)?;
                    if (0..3).any(|c| max[c] <= min[c]) {
                        return Err(self.invalid(
                            "simulation.domain",
                            format!("{:?}", [lo, hi]),
                            "the second corner must exceed the first on every axis",
                        ));
                    }
                    if let Some((k, s)) = spheres.iter().enumerate().find(|(_, s)| {
                        (0..3).any(|c| s.position[c] < min[c] || s.position[c] > max[c])
                    }) {
                        return Err(self.invalid(
                            "simulation.domain",
                            format!("{:?}", [lo, hi]),
                            format!(
                                "sphere {k} starts outside it, at {:?}",
                                s.position.as_slice()
                            ),
                        ));
                    }
                    Domain { min, max }
                }
                None => Domain::around(&spheres, &walls, gravity, steps as f64 * dt),
            };
        // Positions are wrapped along periodic axes: the domain does not bound them there.
        if let Some(p) = &periodic {
            for a in 0..3 {
                if p.axes[a] {
                    domain.min[a] = f64::NEG_INFINITY;
                    domain.max[a] = f64::INFINITY;
                }
            }
        }
        let scene = Scene {
            file: self.path.to_path_buf(),
            text: self.text.to_string(),
            dimension,
            thickness: planar,
            gravity,
            backend,
            materials,
            spheres,
            walls,
            boxes,
            meshes,
            changes,
            dt,
            dt_crit,
            dt_auto: explicit_dt.is_none(),
            dt_safety,
            steps,
            density_scaling: sim.density_scaling,
            max_initial_overlap,
            skin,
            output,
            render: f.render.clone().unwrap_or_default(),
            domain,
            fluid,
            loads,
            periodic,
            bonds,
            bond_rules,
            clumps,
        };
        // A plot names columns the scene's series.csv has, and a plain file name.
        let header = series::series_header(&scene);
        let columns: Vec<&str> = header.split(',').collect();
        for (i, plot) in scene.output.plots.iter().enumerate() {
            let (file, x, ys) = (&plot.file, &plot.x, &plot.y);
            let t = format!("output.plot[{i}]");
            if !plot.from.is_finite() {
                return Err(self.invalid(&format!("{t}.from"), plot.from, "must be finite"));
            }
            if !file.ends_with(".png") || file.contains(['/', '\\']) {
                return Err(self.invalid(
                    &format!("{t}.file"),
                    format!("\"{file}\""),
                    "must be a file name ending in .png (it is written into the output directory)",
                ));
            }
            for (field, name) in std::iter::once(("x", x)).chain(ys.iter().map(|y| ("y", y))) {
                if !columns.contains(&name.as_str()) {
                    return Err(self.invalid(
                        &format!("{t}.{field}"),
                        format!("\"{name}\""),
                        format!(
                            "is not a column of this scene's series.csv ({})",
                            columns.join(", ")
                        ),
                    ));
                }
            }
            if ys.is_empty() {
                return Err(self.invalid(&format!("{t}.y"), "[]", "names no column"));
            }
        }
        Ok(scene)
    }
}

/// The scene's allowed initial overlap (used before the value is validated, for the lattice spacing check).
pub(super) fn self_max_overlap(f: &SceneFile) -> f64 {
    f.simulation
        .max_initial_overlap
        .unwrap_or(DEFAULT_MAX_INITIAL_OVERLAP)
        .clamp(0.0, 1.0)
}

/// PFC's critical step of one sphere against its stiffest possible partner (any sphere material or wall):
/// sqrt(m/kn) and sqrt(I/(ks r^2)) for linear springs, the Rayleigh step for Hertz–Mindlin.
/// The critical step of the bonded spheres: per sphere, its bonds' normal and bending stiffnesses summed (PFC sums
/// a body's springs), k = sum kn A and k_rot = sum kn I, against its mass and moment of inertia.
pub(super) fn bond_critical_step(
    spheres: &[SphereInit],
    bonds: &[(u32, u32, crate::physics::bond::BondLaw)],
) -> f64 {
    if bonds.is_empty() {
        return f64::INFINITY;
    }
    let mut k = vec![(0.0, 0.0); spheres.len()];
    // A contact bond has the contact's springs, already in the spheres' own steps.
    for &(i, j, law) in bonds
        .iter()
        .filter(|b| b.2.kind == crate::physics::bond::BondKind::Parallel)
    {
        let r = law.radius_multiplier * spheres[i as usize].radius.min(spheres[j as usize].radius);
        let (area, inertia, _) = crate::physics::bond::bond_section(r, law.thickness);
        for b in [i as usize, j as usize] {
            k[b].0 += law.kn.max(law.ks) * area;
            k[b].1 += law.kn.max(law.ks) * inertia;
        }
    }
    spheres
        .iter()
        .zip(&k)
        .filter(|(_, k)| k.0 > 0.0)
        .map(|(s, k)| (s.inertial_mass / k.0).sqrt().min((s.inertia / k.1).sqrt()))
        .fold(f64::INFINITY, f64::min)
}

pub(super) fn sphere_critical_step(
    s: &SphereInit,
    materials: &[Material],
    walls: &[Wall],
    mass: f64,
    inertia: f64,
    planar: Option<f64>,
) -> f64 {
    let own = &materials[s.material];
    match own.model {
        MaterialModel::HertzMindlin {
            youngs_modulus,
            poisson_ratio,
        } => {
            // Rayleigh step with the inertial density (density scaling raises it).
            let density = mass / body_mass(1.0, s.radius, planar).0;
            timestep::rayleigh_step(s.radius, density, youngs_modulus, poisson_ratio)
        }
        MaterialModel::Linear { .. } => {
            let partners = materials.iter().map(|m| mix(own, m, false)).chain(
                walls
                    .iter()
                    .map(|w| mix(own, &materials[w.material], false)),
            );
            partners
                .map(|law| match law.model {
                    ContactModel::Linear { kn, ks } => {
                        timestep::critical_step_linear(mass, inertia, s.radius, kn, ks)
                    }
                    ContactModel::HertzMindlin { .. } => f64::INFINITY,
                })
                .fold(f64::INFINITY, f64::min)
        }
    }
}
