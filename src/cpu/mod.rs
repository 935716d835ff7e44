//! The f64 reference engine (nalgebra): PFC's ball model with central-difference integration. The GPU engine is
//! checked against it stage by stage: `physics::cell_grid` <-> `shaders/hash.wgsl`, `contacts` <-> `shaders/contacts.wgsl`,
//! `integrate` <-> `shaders/integrate.wgsl`.
pub mod clumps;
pub mod contacts;
mod contacts_pairs;
pub mod energy;
mod forces;
pub mod integrate;
pub mod mesh;
pub mod render;
pub mod renumber;
pub mod servo;
mod state;

use crate::Vec3;
pub use crate::engine::EngineError;
use crate::engine::{ContactRow, Engine, Observation, Partner, SphereRow};
use crate::engine::{ContactStats, Energies};
use crate::physics::PairLaw;
use crate::physics::cell_grid::CellGrid;
use crate::scene::Scene;
use contacts::{Contact, WallContact};
use nalgebra::UnitQuaternion;

/// Work items per parallel task; fixed chunks summed in order keep results independent of the thread count. Small
/// enough that two threads end a loop together (at 2048 the 10k bed had five sphere chunks: one thread idled for
/// a whole chunk in the velocity update and the wall detection).
pub const CHUNK: usize = 512;

/// A parallel bond of the reference engine (i < j).
#[derive(Clone, Copy, Debug)]
pub struct Bond {
    pub i: u32,
    pub j: u32,
    pub law: crate::physics::bond::BondLaw,
    pub state: crate::physics::bond::BondState,
    pub intact: bool,
}

/// Sphere state in structure-of-arrays form.
#[derive(Clone, Debug, Default)]
pub struct Spheres {
    pub position: Vec<Vec3>,
    /// Velocity at t - dt/2 before `step_one`, at t + dt/2 after it.
    pub velocity: Vec<Vec3>,
    pub spin: Vec<Vec3>,
    pub radius: Vec<f64>,
    pub material: Vec<u32>,
    pub fixed: Vec<bool>,
    /// Gravitational mass.
    pub mass: Vec<f64>,
    pub inv_inertial_mass: Vec<f64>,
    pub inertial_mass: Vec<f64>,
    pub inv_inertia: Vec<f64>,
    pub inertia: Vec<f64>,
    pub local_damping: Vec<f64>,
    pub force: Vec<Vec3>,
    pub torque: Vec<Vec3>,
    /// Velocities at t - dt/2, kept during a step for the velocities at t (`velocity_at_step`) that observations
    /// report (where the caller announces its observations, only at the steps it announced).
    pub velocity_before: Vec<Vec3>,
    pub spin_before: Vec<Vec3>,
    /// The dashpots' part of `force` and `torque` (for their dissipation, `VelocityTotals::viscous`; empty where
    /// no law has one).
    pub viscous_force: Vec<Vec3>,
    pub viscous_torque: Vec<Vec3>,
    /// Periods crossed along each axis of a periodic cell (empty without one): the unwrapped position is
    /// position + image * period.
    pub image: Vec<[i32; 3]>,
}

impl Spheres {
    pub fn len(&self) -> usize {
        self.position.len()
    }
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }
    /// Velocity at the whole step: the mean of the two half-step velocities (valid after `step_one`).
    pub fn velocity_at_step(&self, i: usize) -> Vec3 {
        0.5 * (self.velocity_before[i] + self.velocity[i])
    }
    pub fn spin_at_step(&self, i: usize) -> Vec3 {
        0.5 * (self.spin_before[i] + self.spin[i])
    }
}

/// Bytes of per-sphere state of the CPU engine (for `wgdem check`): the seven vectors and seven scalars of
/// `Spheres`, its material and fixed flag, and the cell list's order and cell (the reference positions of the
/// neighbour list, the periodic images and applied loads are counted where they exist).
pub const BYTES_PER_SPHERE: usize = 7 * std::mem::size_of::<Vec3>()
    + 7 * std::mem::size_of::<f64>()
    + std::mem::size_of::<u32>()
    + 1
    + 2 * std::mem::size_of::<u32>();
/// The peak resident set of a run per sphere as measured (BENCHMARKS.md, 2026-12-23: 1,100 B at 1e6 with the scene,
/// the engine and an observation's rows held); the memory a run is refused without (`memory_needed`).
pub const PEAK_BYTES_PER_SPHERE: u64 = 1_100;

/// The memory a run of `scene` on this engine needs at its peak: the measured peak per sphere, or the counted state
/// (`BYTES_PER_SPHERE`, dashpots, 6 contacts a sphere) where that is more.
pub fn memory_needed(scene: &Scene) -> u64 {
    let counted = BYTES_PER_SPHERE
        + if scene.has_viscous_damping() {
            BYTES_PER_DAMPED_SPHERE
        } else {
            0
        }
        + 3 * BYTES_PER_CONTACT;
    scene.spheres.len() as u64 * PEAK_BYTES_PER_SPHERE.max(counted as u64)
}

/// Refuse a scene whose run would need more memory than `available` bytes (`MemAvailable`), with the estimate and
/// about how many spheres fit, instead of being killed part-way.
pub fn check_memory(scene: &Scene, available: u64) -> Result<(), String> {
    let needed = memory_needed(scene);
    if needed <= available {
        return Ok(());
    }
    let n = scene.spheres.len() as u64;
    Err(format!(
        "the cpu engine would need about {:.1} GB for the scene's {n} spheres ({} B a sphere at its peak), more \
         than the {:.1} GB this machine has available (MemAvailable in /proc/meminfo); about {} spheres fit",
        needed as f64 / 1e9,
        needed / n.max(1),
        available as f64 / 1e9,
        (n as u128 * available as u128 / needed as u128) as u64
    ))
}

/// The memory available to a new process [bytes], from /proc/meminfo's MemAvailable (None where there is none).
pub fn memory_available() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Bytes more per sphere where a law has a dashpot (`Spheres::viscous_force`, `viscous_torque`).
pub const BYTES_PER_DAMPED_SPHERE: usize = 2 * std::mem::size_of::<Vec3>();
/// Bytes per sphere–sphere contact: its history this step and the last, and what it did this step.
pub const BYTES_PER_CONTACT: usize =
    2 * std::mem::size_of::<Contact>() + std::mem::size_of::<contacts::ContactRecord>();

/// The reference engine.
pub struct CpuEngine {
    pub spheres: Spheres,
    pub step: u64,
    pub time: f64,
    pub dt: f64,
    dt_crit: f64,
    gravity: Vec3,
    n_materials: usize,
    /// Pair laws by material pair `a * n + b`.
    laws: Vec<PairLaw>,
    /// Wall laws by `material * n_walls + wall`.
    wall_laws: Vec<PairLaw>,
    walls: Vec<contacts::WallState>,
    pub(crate) contacts: Vec<Contact>,
    /// What each of `contacts` did this step, in the same order.
    pub(crate) contact_records: Vec<contacts::ContactRecord>,
    /// Where each chunk of `pair_contacts`' contacts starts and its largest body j (for summing in parts).
    pair_chunks: Vec<(usize, u32)>,
    /// The previous step's `pair_chunks` while pass two runs (where the neighbour list is the same, chunk c's
    /// previous contacts start where it put them), kept to reuse the allocation.
    previous_pair_chunks: Vec<(usize, u32)>,
    /// The previous step's contacts (their history is carried over), kept to reuse the allocation.
    previous_contacts: Vec<Contact>,
    /// Which neighbour pairs touch this step (scratch of `pair_contacts`, kept to reuse the allocation).
    touching: Vec<bool>,
    /// The sphere pairs' totals from `pair_contacts`, for `compute_forces`.
    pair_totals: contacts::ForceTotals,
    pub(crate) wall_contacts: Vec<WallContact>,
    grid: CellGrid,
    /// Verlet list: candidate pairs within the skin, sorted by (i, j); positions when it was built.
    neighbours: Vec<(u32, u32)>,
    reference_positions: Vec<Vec3>,
    /// The step the list was built at.
    neighbour_step: u64,
    /// Whether a sphere has moved past half the skin since the list was built, as step two found while it moved
    /// them (`integrate::advance_positions`); `None` where positions changed after that (clumps, a deforming cell,
    /// a restored state), so `update_neighbours` tests them itself.
    moved_past_skin: Option<bool>,
    skin: f64,
    /// How many times the neighbour list was rebuilt.
    pub neighbour_builds: u64,
    /// Whether pass two runs its AVX-512 build (`contacts::has_avx512`: where the CPU has it).
    pub(crate) avx512: bool,
    /// Cumulative dissipation and boundary work, and this step's increments.
    cumulative: Energies,
    increments: energy::Increments,
    initial_total: Option<f64>,
    initial_potential: f64,
    max_scale: f64,
    stats: ContactStats,
    report: Energies,
    domain: crate::scene::Domain,
    /// Any contact with friction or rolling resistance (else no history is carried and no moment summed).
    friction: bool,
    /// Any contact with rolling resistance.
    rolling: bool,
    /// With rolling resistance: the rolling moment on body j of each contact, in contact order (its history), and
    /// the previous step's; and those of the wall contacts. Empty without it.
    pub(crate) rolling_moments: Vec<Vec3>,
    previous_rolling: Vec<Vec3>,
    pub(crate) wall_rolling: Vec<Vec3>,
    /// `engine::overlap_limit` of the scene.
    overlap_limit: f64,
    /// The scene's fluid, when it has drag.
    fluid: Option<crate::scene::Fluid>,
    /// Applied force and moment per sphere (empty without `[[loads]]`).
    applied: Vec<(Vec3, Vec3)>,
    /// The periodic cell, if any.
    pub(crate) periodic: Option<crate::physics::periodic::Periodic>,
    /// The periodic cell at t = 0 (a deforming cell is `cell0.at(t)` at time t).
    cell0: Option<crate::physics::periodic::Periodic>,
    /// Bonds, sorted by (i, j) (empty without `[[bonds]]`).
    pub bonds: Vec<Bond>,
    /// `[[bonds]]` tables still to apply (by step), and the scene they need.
    bond_rules: Vec<crate::scene::BondRule>,
    /// `[[changes]]` still to apply (by step).
    changes: Vec<crate::scene::FrictionChange>,
    scene: Option<std::sync::Arc<Scene>>,
    /// 2D: discs in the plane z = 0 (velocity z and spin x, y held at zero).
    pub(crate) planar: bool,
    /// Clumps (empty without), and each sphere's clump (`u32::MAX`: none; empty without clumps).
    pub clumps: Vec<clumps::ClumpBody>,
    pub(crate) clump_of: Vec<u32>,
    /// Servo-controlled walls (wall index, servo; empty without), each wall's box face, the boxes and the 2D
    /// thickness (for face areas).
    pub(crate) servos: Vec<(usize, crate::scene::WallServo)>,
    /// The plane walls' count (`walls` holds them, then a plane per mesh contact), the mesh walls and their laws
    /// by `material * n_meshes + mesh`.
    pub(crate) n_walls: usize,
    pub(crate) meshes: Vec<mesh::MeshBody>,
    pub(crate) mesh_laws: Vec<PairLaw>,
    pub(crate) wall_faces: Vec<Option<(usize, usize)>>,
    pub(crate) boxes: Vec<crate::scene::BoxWalls>,
    pub(crate) thickness: Option<f64>,
    /// The caller announces every step it observes (`Engine::observe_only_announced`): the other steps do not
    /// keep the velocities before the update (`Spheres::velocity_before`, `spin_before`: 48 B a sphere written).
    announced: bool,
    /// The next step one is to be observed (`Engine::observe_next_step`).
    observing: bool,
    /// The last step whose step one kept what an observation reads.
    observed_step: Option<u64>,
}

impl CpuEngine {
    pub fn new(scene: &Scene) -> Self {
        let nm = scene.materials.len();
        let mut laws = Vec::with_capacity(nm * nm);
        for a in 0..nm {
            for b in 0..nm {
                laws.push(scene.pair_law(a, b));
            }
        }
        let mut wall_laws = Vec::with_capacity(nm * scene.walls.len());
        for m in 0..nm {
            for w in &scene.walls {
                wall_laws.push(scene.wall_law(m, w));
            }
        }
        let mut s = Spheres::default();
        for b in &scene.spheres {
            s.position.push(b.position);
            s.velocity.push(b.velocity);
            s.spin.push(b.spin);
            s.radius.push(b.radius);
            s.material.push(b.material as u32);
            s.fixed.push(b.fixed);
            s.mass.push(b.mass);
            s.inertial_mass.push(b.inertial_mass);
            s.inv_inertial_mass.push(1.0 / b.inertial_mass);
            s.inertia.push(b.inertia);
            s.inv_inertia.push(1.0 / b.inertia);
            s.local_damping
                .push(scene.materials[b.material].local_damping);
        }
        if scene.periodic.is_some() {
            s.image = vec![[0; 3]; s.len()];
        }
        let n = s.len();
        s.force = vec![Vec3::zeros(); n];
        s.torque = vec![Vec3::zeros(); n];
        s.velocity_before = s.velocity.clone();
        s.spin_before = s.spin.clone();
        let walls = scene
            .walls
            .iter()
            .map(|w| contacts::WallState::new(w.point, w.normal, w.motion))
            .collect();
        CpuEngine {
            spheres: s,
            step: 0,
            time: 0.0,
            dt: scene.dt,
            dt_crit: scene.dt_crit,
            gravity: scene.gravity,
            n_materials: nm,
            laws,
            wall_laws,
            walls,
            contacts: Vec::new(),
            contact_records: Vec::new(),
            pair_chunks: Vec::new(),
            previous_pair_chunks: Vec::new(),
            previous_contacts: Vec::new(),
            touching: Vec::new(),
            pair_totals: Default::default(),
            wall_contacts: Vec::new(),
            grid: CellGrid::periodic(scene.periodic),
            neighbours: Vec::new(),
            reference_positions: Vec::new(),
            neighbour_step: 0,
            moved_past_skin: None,
            skin: scene.skin,
            neighbour_builds: 0,
            avx512: contacts_pairs::has_avx512(),
            cumulative: Energies::default(),
            increments: energy::Increments::default(),
            initial_total: None,
            initial_potential: 0.0,
            max_scale: 0.0,
            stats: ContactStats::default(),
            report: Energies::default(),
            domain: scene.domain,
            friction: scene.has_friction() || scene.has_rolling_resistance(),
            rolling: scene.has_rolling_resistance(),
            rolling_moments: Vec::new(),
            previous_rolling: Vec::new(),
            wall_rolling: Vec::new(),
            overlap_limit: crate::engine::overlap_limit(scene),
            periodic: scene.periodic,
            cell0: scene.periodic,
            planar: scene.thickness.is_some(),
            clumps: scene.clumps.iter().map(clumps::ClumpBody::new).collect(),
            clump_of: crate::scene::Clump::membership(&scene.clumps, scene.spheres.len()),
            n_walls: scene.walls.len(),
            meshes: scene
                .meshes
                .iter()
                .map(|m| mesh::MeshBody::new(std::sync::Arc::new(m.clone())))
                .collect(),
            mesh_laws: (0..nm)
                .flat_map(|a| scene.meshes.iter().map(move |m| (a, m)))
                .map(|(a, m)| scene.mesh_law(a, m))
                .collect(),
            servos: scene
                .walls
                .iter()
                .enumerate()
                .filter_map(|(k, w)| w.servo.map(|s| (k, s)))
                .collect(),
            wall_faces: scene.walls.iter().map(|w| w.face).collect(),
            boxes: scene.boxes.clone(),
            thickness: scene.thickness,
            announced: false,
            observing: false,
            observed_step: None,
            bonds: {
                let p: Vec<Vec3> = scene.spheres.iter().map(|b| b.position).collect();
                scene
                    .bonds
                    .iter()
                    .map(|b| Bond {
                        i: b.0,
                        j: b.1,
                        law: b.2,
                        state: scene.bond_start(b, &p),
                        intact: true,
                    })
                    .collect()
            },
            bond_rules: scene.bond_rules.clone(),
            // Only a scene that makes bonds later keeps a copy (for its radii, materials and clumps).
            scene: (!scene.bond_rules.is_empty() || !scene.changes.is_empty())
                .then(|| std::sync::Arc::new(scene.clone())),
            changes: scene.changes.clone(),
            fluid: scene
                .fluid
                .filter(|f| f.drag != crate::physics::fluid::DragLaw::None),
            applied: if scene.loads.is_empty() {
                Vec::new()
            } else {
                let mut a = vec![(Vec3::zeros(), Vec3::zeros()); scene.spheres.len()];
                for &(i, f, t) in &scene.loads {
                    a[i] = (f, t);
                }
                a
            },
        }
    }

    /// The engine with every feature on, whatever the scene uses (to measure what specialisation saves).
    pub fn unspecialised(scene: &Scene) -> Self {
        // As `gpu::shader::Features::ALL`: history, moments and rolling moments whatever the laws say.
        CpuEngine {
            friction: true,
            rolling: true,
            ..CpuEngine::new(scene)
        }
    }

    /// Step one of the leapfrog at t = step * dt: contacts and forces from x(t) and v(t - dt/2), then
    /// v(t + dt/2). Afterwards `energies()` and `stats()` describe time t.
    pub fn step_one(&mut self) -> Result<(), EngineError> {
        for w in self.walls.iter_mut().take(self.n_walls) {
            w.at(self.time);
        }
        for m in &mut self.meshes {
            m.at(self.time);
        }
        if self.changes.first().is_some_and(|c| c.step <= self.step) {
            self.apply_changes();
        }
        while self.bond_rules.first().is_some_and(|r| r.step <= self.step) {
            let rule = self.bond_rules.remove(0);
            self.make_bonds(&rule);
        }
        let released = self.detect_contacts();
        let forces = self.compute_forces();
        self.servo_walls();
        // Where the caller announces its observations, only an announced step keeps the velocities before.
        let keep = !self.announced || std::mem::take(&mut self.observing);
        let inc = self.integrate_velocities(keep)?;
        if keep {
            self.observed_step = Some(self.step);
        }
        let viscous = inc.viscous + forces.viscous_moving;
        self.increments = energy::Increments {
            viscous,
            local_damping: inc.local_damping,
            boundary_work: forces.boundary_work + inc.boundary_work,
        };
        let c = &mut self.cumulative;
        c.viscous += self.increments.viscous;
        c.local_damping += self.increments.local_damping;
        c.boundary_work += self.increments.boundary_work;
        // Energy a breaking bond releases is booked with the friction losses.
        c.friction += forces.slip_energy + released + forces.bond_released;
        self.stats = ContactStats {
            sphere_contacts: self.contacts.len(),
            ..forces.stats
        };
        self.report = Energies {
            kinetic: inc.kinetic,
            rotational: inc.rotational,
            potential: inc.potential,
            strain: forces.strain_energy,
            viscous: c.viscous - 0.5 * self.increments.viscous,
            local_damping: c.local_damping - 0.5 * self.increments.local_damping,
            friction: c.friction,
            boundary_work: c.boundary_work - 0.5 * self.increments.boundary_work,
        };
        self.check_balance()
    }

    /// The contact laws of the materials as `[[changes]]` have them at the current step; those changes are done.
    fn apply_changes(&mut self) {
        let step = self.step;
        self.changes.retain(|c| c.step > step);
        if let Some(scene) = &self.scene {
            (self.laws, self.wall_laws, self.mesh_laws) =
                scene.law_tables(&scene.materials_at(step));
        }
    }

    /// Bond the pairs `rule` picks at the current positions; pairs already bonded keep their bond.
    fn make_bonds(&mut self, rule: &crate::scene::BondRule) {
        let Some(scene) = self.scene.clone() else {
            return;
        };
        let p = &self.spheres.position;
        let fresh = scene.bonds_by_rule(rule, p);
        let mut all: std::collections::BTreeMap<(u32, u32), Bond> =
            self.bonds.drain(..).map(|b| ((b.i, b.j), b)).collect();
        for b in fresh {
            all.entry((b.0, b.1)).or_insert(Bond {
                i: b.0,
                j: b.1,
                law: b.2,
                state: scene.bond_start(&b, p),
                intact: true,
            });
        }
        self.bonds = all.into_values().collect();
    }

    /// Step two: x(t + dt) = x(t) + v(t + dt/2) dt (and the clumps' orientations); the clock advances.
    pub fn step_two(&mut self) {
        let moved = integrate::advance_positions(
            &mut self.spheres,
            self.dt,
            &self.reference_positions,
            0.5 * self.skin,
            self.periodic,
        );
        let deforms = self.cell0.is_some_and(|c| c.deforms());
        self.moved_past_skin = (self.clumps.is_empty() && !deforms).then_some(moved);
        if !self.clumps.is_empty() {
            self.advance_clumps();
        }
        if let (Some(old), Some(start)) = (self.periodic, self.cell0.filter(|c| c.deforms())) {
            // The cell deforms about its centre; the homogeneous flow carries the spheres with it.
            let new = start.at((self.step + 1) as f64 * self.dt);
            let c = 0.5 * (new.min + new.max);
            let f = Vec3::from_fn(|a, _| {
                if new.axes[a] {
                    (new.max[a] - new.min[a]) / (old.max[a] - old.min[a])
                } else {
                    1.0
                }
            });
            for p in self.spheres.position.iter_mut() {
                *p = c + (*p - c).component_mul(&f);
            }
            self.periodic = Some(new);
            self.grid.set_cell(new);
        }
        if let Some(cell) = &self.periodic {
            let s = &mut self.spheres;
            for (p, image) in s.position.iter_mut().zip(s.image.iter_mut()) {
                let (q, k) = cell.wrap(*p);
                *p = q;
                for a in 0..3 {
                    image[a] += k[a];
                }
            }
        }
        self.step += 1;
        self.time = self.step as f64 * self.dt;
    }

    /// One full step.
    pub fn advance(&mut self) -> Result<(), EngineError> {
        self.step_one()?;
        self.step_two();
        Ok(())
    }

    /// Energies at the current step (valid after `step_one`).
    pub fn energies(&self) -> Energies {
        self.report
    }

    pub fn stats(&self) -> ContactStats {
        self.stats
    }

    /// Sphere–sphere contacts as (i, j, overlap, normal force, sliding) at the current step.
    pub fn contact_pairs(&self) -> impl Iterator<Item = (u32, u32, f64, f64, bool)> + '_ {
        self.contacts
            .iter()
            .zip(&self.contact_records)
            .map(|(c, r)| (c.i, c.j, r.overlap, r.normal_force, r.sliding))
    }

    /// Number of contacts (sphere–sphere and sphere–wall) of each sphere at the current step.
    pub fn coordination(&self) -> Vec<u32> {
        let mut z = vec![0u32; self.spheres.len()];
        for c in &self.contacts {
            z[c.i as usize] += 1;
            z[c.j as usize] += 1;
        }
        for c in &self.wall_contacts {
            z[c.sphere as usize] += 1;
        }
        z
    }

    fn check_balance(&mut self) -> Result<(), EngineError> {
        let e = self.report;
        let initial = *self.initial_total.get_or_insert_with(|| e.total());
        if self.step == 0 {
            self.initial_potential = e.potential;
        }
        self.max_scale = self.max_scale.max(e.scale(self.initial_potential));
        let residual = (e.total() - initial).abs();
        // A stable run keeps the residual a small fraction of the energy in play; an unstable one makes energy
        // from nothing, so the residual approaches everything in play.
        if self.max_scale > 0.0 && residual > 0.5 * self.max_scale && self.step > 10 {
            let (sphere, speed) = self
                .spheres
                .velocity
                .iter()
                .map(|v| v.norm())
                .enumerate()
                .fold(
                    (0, 0.0),
                    |best, (i, v)| if v > best.1 { (i, v) } else { best },
                );
            return Err(EngineError::EnergyRunaway {
                step: self.step,
                time: self.time,
                sphere,
                speed,
                residual,
                scale: self.max_scale,
                dt: self.dt,
                dt_crit: self.dt_crit,
            });
        }
        Ok(())
    }
}

impl CpuEngine {
    /// Store the spheres in another order at a step boundary: sphere k takes what sphere `take[k]` held (its
    /// constants, load, clump and, for bonds made later, its place in the scene). The state (positions,
    /// contacts, bonds) must follow by `restore_state` in the new numbering, which also rebuilds the neighbour
    /// list; `renumber::Renumbered` does both.
    pub(crate) fn permute_spheres(&mut self, take: &[u32]) {
        fn gather<T: Copy>(v: &mut Vec<T>, take: &[u32]) {
            if !v.is_empty() {
                *v = take.iter().map(|&k| v[k as usize]).collect();
            }
        }
        let s = &mut self.spheres;
        for v in [
            &mut s.position,
            &mut s.velocity,
            &mut s.spin,
            &mut s.force,
            &mut s.torque,
            &mut s.velocity_before,
            &mut s.spin_before,
            &mut s.viscous_force,
            &mut s.viscous_torque,
        ] {
            gather(v, take);
        }
        for v in [
            &mut s.radius,
            &mut s.mass,
            &mut s.inv_inertial_mass,
            &mut s.inertial_mass,
            &mut s.inv_inertia,
            &mut s.inertia,
            &mut s.local_damping,
        ] {
            gather(v, take);
        }
        gather(&mut s.material, take);
        gather(&mut s.fixed, take);
        gather(&mut s.image, take);
        gather(&mut self.applied, take);
        gather(&mut self.clump_of, take);
        if let Some(scene) = self.scene.take() {
            let scene = std::sync::Arc::unwrap_or_clone(scene);
            self.scene = Some(std::sync::Arc::new(scene.renumbered(take)));
        }
        self.reference_positions.clear();
        self.moved_past_skin = None;
    }
}

impl Engine for CpuEngine {
    fn step_one(&mut self) -> Result<(), EngineError> {
        CpuEngine::step_one(self)
    }

    fn step_two(&mut self) {
        CpuEngine::step_two(self)
    }

    fn observe(&mut self, spheres: bool) -> Result<Observation, EngineError> {
        crate::engine::require_announced(self.announced, self.observed_step, self.step)?;
        let clock = crate::engine::Clock {
            step: self.step,
            time: self.time,
            dt: self.dt,
            dt_crit: self.dt_crit,
        };
        crate::engine::check_domain(&self.domain, clock, self.spheres.position.iter().copied())?;
        let s = &self.spheres;
        let mut deepest = vec![0.0f64; s.len()];
        for (c, r) in self.contacts.iter().zip(&self.contact_records) {
            let (i, j) = (c.i as usize, c.j as usize);
            deepest[i] = deepest[i].max(r.overlap / s.radius[i]);
            deepest[j] = deepest[j].max(r.overlap / s.radius[j]);
        }
        for c in &self.wall_contacts {
            let i = c.sphere as usize;
            deepest[i] = deepest[i].max(c.record.overlap / s.radius[i]);
        }
        crate::engine::check_motion(
            clock,
            (0..s.len()).map(|i| {
                if s.fixed[i] {
                    0.0
                } else {
                    s.velocity[i].norm()
                }
            }),
            deepest
                .iter()
                .zip(&s.fixed)
                .map(|(d, f)| if *f { 0.0 } else { *d }),
            s.radius.iter().copied().fold(f64::INFINITY, f64::min),
            self.overlap_limit,
        )?;
        let rows = if spheres {
            let z = self.coordination();
            let s = &self.spheres;
            (0..s.len())
                .map(|i| SphereRow {
                    position: s.position[i],
                    velocity: s.velocity_at_step(i),
                    spin: s.spin_at_step(i),
                    force: s.force[i],
                    coordination: z[i],
                })
                .collect()
        } else {
            Vec::new()
        };
        Ok(Observation {
            step: self.step,
            time: self.time,
            energies: self.report,
            stats: self.stats,
            spheres: rows,
            walls: self
                .walls
                .iter()
                .take(self.n_walls)
                .map(|w| w.pose)
                .collect(),
            meshes: self
                .meshes
                .iter()
                .map(|m| m.pose.centre - m.mesh.motion.pivot)
                .collect(),
        })
    }

    fn contacts(&mut self) -> Result<Vec<ContactRow>, EngineError> {
        let s = &self.spheres;
        let pairs = self
            .contacts
            .iter()
            .zip(&self.contact_records)
            .map(|(c, r)| ContactRow {
                i: c.i,
                partner: Partner::Sphere(c.j),
                point: s.position[c.i as usize] + r.normal * r.arm(s.radius[c.i as usize]),
                normal: r.normal,
                overlap: r.overlap,
                force: r.force,
                sliding: r.sliding,
            });
        let walls = self.wall_contacts.iter().map(|c| ContactRow {
            i: c.sphere,
            partner: if c.mesh == contacts::NO_MESH {
                Partner::Wall(c.wall)
            } else {
                Partner::Mesh(c.mesh)
            },
            point: s.position[c.sphere as usize]
                - c.record.normal * c.record.arm(s.radius[c.sphere as usize]),
            normal: c.record.normal,
            overlap: c.record.overlap,
            force: c.record.force,
            sliding: c.record.sliding,
        });
        Ok(pairs.chain(walls).collect())
    }

    /// Contact rows are kept every step; this announces the step's observation.
    fn record_next_step(&mut self) {
        self.observing = true;
    }

    fn observe_only_announced(&mut self) -> Result<(), EngineError> {
        self.announced = true;
        Ok(())
    }

    fn observe_next_step(&mut self) {
        self.observing = true;
    }

    fn label(&self) -> String {
        "cpu".into()
    }

    fn neighbour_builds(&self) -> u64 {
        self.neighbour_builds
    }

    fn save_state(&mut self) -> Result<crate::engine::EngineState, EngineError> {
        Ok(crate::engine::EngineState::Cpu(Box::new(
            CpuEngine::save_state(self),
        )))
    }

    fn restore_state(&mut self, state: &crate::engine::EngineState) -> Result<(), String> {
        match state {
            crate::engine::EngineState::Cpu(s) => CpuEngine::restore_state(self, s),
            _ => Err(
                "the checkpoint was written by the GPU engine; resume it with --backend gpu".into(),
            ),
        }
    }

    fn memory_bytes(&self) -> u64 {
        let contacts = (self.contacts.capacity() + self.previous_contacts.capacity())
            * std::mem::size_of::<Contact>()
            + self.contact_records.capacity() * std::mem::size_of::<contacts::ContactRecord>()
            + self.wall_contacts.capacity() * std::mem::size_of::<WallContact>()
            + (self.rolling_moments.capacity()
                + self.previous_rolling.capacity()
                + self.wall_rolling.capacity())
                * std::mem::size_of::<Vec3>();
        let neighbours = self.neighbours.capacity() * 8
            + self.touching.capacity()
            + self.reference_positions.capacity() * 24;
        let optional = self.spheres.image.capacity() * std::mem::size_of::<[i32; 3]>()
            + (self.spheres.viscous_force.capacity() + self.spheres.viscous_torque.capacity())
                * std::mem::size_of::<Vec3>()
            + self.applied.capacity() * std::mem::size_of::<(Vec3, Vec3)>();
        (self.spheres.len() * BYTES_PER_SPHERE
            + contacts
            + neighbours
            + optional
            + self.grid.cell_count() * 4) as u64
    }
}
