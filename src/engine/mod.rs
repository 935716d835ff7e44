//! The contract between the run loop and an engine (CPU reference or GPU): the two leapfrog half-steps, an
//! observation of the state at the current step, and the vocabulary both engines report in — energies and
//! contact statistics (`energies`), checkpoint states (`state`), device-traffic rows (`traffic`) and what a
//! picture is made of (`picture`). Implemented by `cpu::CpuEngine` and `gpu::GpuEngine`.
pub mod energies;
pub mod picture;
pub mod state;
pub mod traffic;

use crate::Vec3;
pub use energies::{ContactStats, Energies};
pub use state::{
    BondKindRecord, BondRecord, ClumpRecord, DeviceBuffer, MeshHistory, PairHistory, ServoRecord,
    WallHistory,
};
pub use state::{CpuState, EngineState, GpuState};
pub use traffic::KernelTraffic;

/// Why a run had to stop.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    #[error(
        "step {step} (t = {time:.6e} s): sphere {sphere} has a non-finite {what}; the run is unstable (dt = {dt:.3e} s, dt_crit = {dt_crit:.3e} s)"
    )]
    NonFinite {
        step: u64,
        time: f64,
        sphere: usize,
        what: &'static str,
        dt: f64,
        dt_crit: f64,
    },
    #[error(
        "step {step} (t = {time:.6e} s): energy runaway — the energy balance is off by {residual:.3e} J against {scale:.3e} J in play, sphere {sphere} moving fastest ({speed:.3e} m/s); dt = {dt:.3e} s is too large (dt_crit = {dt_crit:.3e} s)"
    )]
    EnergyRunaway {
        step: u64,
        time: f64,
        sphere: usize,
        speed: f64,
        residual: f64,
        scale: f64,
        dt: f64,
        dt_crit: f64,
    },
    #[error(
        "step {step} (t = {time:.6e} s): sphere {sphere} left the domain at {position}; the domain is {domain} (simulation.domain); a sphere thrown out like this means an unstable step (dt = {dt:.3e} s, dt_crit = {dt_crit:.3e} s) or a pass through a wall"
    )]
    LeftDomain {
        step: u64,
        time: f64,
        sphere: usize,
        position: String,
        domain: String,
        dt: f64,
        dt_crit: f64,
    },
    #[error(
        "step {step} (t = {time:.6e} s): sphere {sphere} {detail}: the impact is too fast for dt = {dt:.3e} s (dt_crit = {dt_crit:.3e} s); lower simulation.dt or dt_safety"
    )]
    TooFast {
        step: u64,
        time: f64,
        sphere: usize,
        detail: String,
        dt: f64,
        dt_crit: f64,
    },
    #[error("GPU engine: {0}")]
    Gpu(String),
    /// The reference engine could not store its spheres in a new order (`cpu::renumber`).
    #[error("step {step}: renumbering the spheres along the Morton curve failed: {message}")]
    Renumber { step: u64, message: String },
    /// `observe` after a step one that was not announced (`Engine::observe_only_announced`).
    #[error(
        "step {step}: its state was not kept for observation (observe_next_step before step one)"
    )]
    NotAnnounced { step: u64 },
}

impl EngineError {
    /// The sphere the error names (an index into the engine's spheres), where it names one.
    pub fn sphere_mut(&mut self) -> Option<&mut usize> {
        match self {
            EngineError::NonFinite { sphere, .. }
            | EngineError::EnergyRunaway { sphere, .. }
            | EngineError::LeftDomain { sphere, .. }
            | EngineError::TooFast { sphere, .. } => Some(sphere),
            EngineError::Gpu(_)
            | EngineError::Renumber { .. }
            | EngineError::NotAnnounced { .. } => None,
        }
    }
}

/// Where the caller announces the steps it observes (`Engine::observe_only_announced`), an observation of `step`
/// needs that step's step one to have kept what it reads (`kept`: the last step that did).
pub fn require_announced(announced: bool, kept: Option<u64>, step: u64) -> Result<(), EngineError> {
    if announced && kept != Some(step) {
        return Err(EngineError::NotAnnounced { step });
    }
    Ok(())
}

/// The deepest overlap allowed, as a fraction of a sphere's radius: half a radius (a resolved impact stays far
/// below it), or 1.5 times what the scene allows initially (`simulation.max_initial_overlap`) if that is more.
pub fn overlap_limit(scene: &crate::scene::Scene) -> f64 {
    (1.5 * scene.max_initial_overlap).max(0.5)
}

/// Impacts too fast for the step: a sphere that moves more than the smallest radius per step can pass through a
/// partner unseen; an overlap deeper than `limit` (`overlap_limit`) of a moving sphere's radius means an impact
/// was not resolved. `relative_overlaps[i]` is sphere i's deepest overlap over its radius (0 for fixed spheres).
pub fn check_motion(
    clock: Clock,
    speeds: impl Iterator<Item = f64>,
    relative_overlaps: impl Iterator<Item = f64>,
    smallest_radius: f64,
    limit: f64,
) -> Result<(), EngineError> {
    let err = |sphere: usize, detail: String| EngineError::TooFast {
        step: clock.step,
        time: clock.time,
        sphere,
        detail,
        dt: clock.dt,
        dt_crit: clock.dt_crit,
    };
    for (i, v) in speeds.enumerate() {
        if v * clock.dt > smallest_radius {
            return Err(err(
                i,
                format!(
                    "moves {:.3e} m per step ({v:.3e} m/s), more than the smallest radius {smallest_radius:.3e} m, so it can pass through a partner within one step",
                    v * clock.dt
                ),
            ));
        }
    }
    for (i, o) in relative_overlaps.enumerate() {
        if o > limit {
            return Err(err(
                i,
                format!("overlaps a partner by {o:.3} of its radius (more than {limit})"),
            ));
        }
    }
    Ok(())
}

/// Where the engines are when they check the state: step, time, dt and dt_crit (for the error messages).
#[derive(Clone, Copy, Debug)]
pub struct Clock {
    pub step: u64,
    pub time: f64,
    pub dt: f64,
    pub dt_crit: f64,
}

/// The first sphere outside the domain, as an error.
pub fn check_domain(
    domain: &crate::scene::Domain,
    clock: Clock,
    positions: impl Iterator<Item = Vec3>,
) -> Result<(), EngineError> {
    let fmt = |v: &Vec3| format!("({:.6e}, {:.6e}, {:.6e}) m", v.x, v.y, v.z);
    for (i, p) in positions.enumerate() {
        if !domain.contains(&p) {
            return Err(EngineError::LeftDomain {
                step: clock.step,
                time: clock.time,
                sphere: i,
                position: fmt(&p),
                domain: format!("{} to {}", fmt(&domain.min), fmt(&domain.max)),
                dt: clock.dt,
                dt_crit: clock.dt_crit,
            });
        }
    }
    Ok(())
}

/// One sphere as written to a snapshot.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SphereRow {
    pub position: Vec3,
    /// Velocity and spin at the whole step (mean of the two half steps).
    pub velocity: Vec3,
    pub spin: Vec3,
    /// Contact force sum.
    pub force: Vec3,
    pub coordination: u32,
}

/// What body j of a contact is: a sphere (i < j) or a wall (the wall is then body i and `i` names the sphere).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Partner {
    Sphere(u32),
    Wall(u32),
    /// A mesh wall (by index in `Scene::meshes`).
    Mesh(u32),
}

/// One contact at an observed step (the contact network and the measurements are made of these).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactRow {
    /// The sphere with the lower id (the only sphere of a wall contact).
    pub i: u32,
    pub partner: Partner,
    pub point: Vec3,
    /// Unit normal from body i to body j (for a wall contact: the wall's normal, towards the sphere).
    pub normal: Vec3,
    pub overlap: f64,
    /// Total contact force (spring, dashpot, friction) on body j; body i gets the opposite.
    pub force: Vec3,
    pub sliding: bool,
}

impl ContactRow {
    /// Normal force on body j along the normal (positive when the contact pushes the bodies apart).
    pub fn normal_force(&self) -> f64 {
        self.force.dot(&self.normal)
    }
    /// The tangential part of the force on body j.
    pub fn shear_force(&self) -> Vec3 {
        self.force - self.normal * self.normal_force()
    }
}

/// The state at one step, as outputs need it.
#[derive(Clone, Debug, Default)]
pub struct Observation {
    pub step: u64,
    pub time: f64,
    /// Energies at the step; quantities an engine does not track are NaN.
    pub energies: Energies,
    pub stats: ContactStats,
    /// Per-sphere rows (empty unless asked for).
    pub spheres: Vec<SphereRow>,
    /// Where each wall is at the step (servo walls move as their loads say, the others as prescribed).
    pub walls: Vec<crate::physics::motion::WallPose>,
    /// How far each mesh wall's centre has moved from where its file put it.
    pub meshes: Vec<Vec3>,
}

pub trait Engine {
    /// Forces at t from x(t) and v(t - dt/2), then v(t + dt/2).
    fn step_one(&mut self) -> Result<(), EngineError>;
    /// x(t + dt) from v(t + dt/2); the clock advances.
    fn step_two(&mut self);
    /// The state at the current step, valid after `step_one`; `spheres` asks for the per-sphere rows.
    fn observe(&mut self, spheres: bool) -> Result<Observation, EngineError>;
    /// Ask the next `step_one` to keep per-contact forces for `contacts` (engines that always keep them ignore it).
    /// It announces an observation too (`observe_next_step`).
    fn record_next_step(&mut self) {}
    /// From now on the caller announces every step it observes (`observe_next_step` or `record_next_step` before
    /// its `step_one`), so that an engine may skip what only an observation reads at the other steps (the GPU's
    /// per-sphere diagnostics); `observe` after a step not announced is then an error. Engines that keep
    /// everything anyway ignore it.
    fn observe_only_announced(&mut self) -> Result<(), EngineError> {
        Ok(())
    }
    /// The next `step_one`'s state will be observed (after `observe_only_announced`).
    fn observe_next_step(&mut self) {}
    /// Every contact at the current step (after a `step_one` that was asked to record).
    fn contacts(&mut self) -> Result<Vec<ContactRow>, EngineError>;
    /// "cpu", or "gpu (<adapter>, <backend>)".
    fn label(&self) -> String;
    /// Neighbour-list rebuilds so far (engines that rebuild every step report 0).
    fn neighbour_builds(&self) -> u64 {
        0
    }
    /// Device traffic of the current step (after `step_one`), per kernel, and its floor (GPU only).
    /// `builds_per_step`: the share of steps that build the neighbour lists, over the steps measured.
    fn traffic(&mut self, _builds_per_step: f64) -> Option<(Vec<KernelTraffic>, u64)> {
        None
    }
    /// GPU time per kernel [ns per step] over the next `steps` steps, from timestamp queries (GPU adapters that
    /// have them; None otherwise).
    fn stage_times(&mut self, _steps: u32) -> Result<Option<Vec<(String, f64)>>, EngineError> {
        Ok(None)
    }
    /// Memory held by the engine's state [bytes] (device memory for the GPU).
    fn memory_bytes(&self) -> u64 {
        0
    }
    /// The complete state at a step boundary (after step two), for a checkpoint.
    fn save_state(&mut self) -> Result<EngineState, EngineError>;
    /// Continue from a saved state of the same scene, at a step boundary.
    fn restore_state(&mut self, state: &EngineState) -> Result<(), String>;
}
