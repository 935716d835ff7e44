//! What the run loop needs from an engine (CPU reference or GPU): the two leapfrog half-steps and an observation
//! of the state at the current step. Implemented by `cpu::CpuEngine` and `gpu::GpuEngine`.
use crate::Vec3;
use crate::cpu::{ContactStats, Energies};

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
        "step {step} (t = {time:.6e} s): energy runaway — the energy balance is off by {residual:.3e} J against {scale:.3e} J in play; dt = {dt:.3e} s is too large (dt_crit = {dt_crit:.3e} s)"
    )]
    EnergyRunaway {
        step: u64,
        time: f64,
        residual: f64,
        scale: f64,
        dt: f64,
        dt_crit: f64,
    },
    #[error("GPU engine: {0}")]
    Gpu(String),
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
}

pub trait Engine {
    /// Forces at t from x(t) and v(t - dt/2), then v(t + dt/2).
    fn step_one(&mut self) -> Result<(), EngineError>;
    /// x(t + dt) from v(t + dt/2); the clock advances.
    fn step_two(&mut self);
    /// The state at the current step, valid after `step_one`; `spheres` asks for the per-sphere rows.
    fn observe(&mut self, spheres: bool) -> Result<Observation, EngineError>;
    /// "cpu", or "gpu (<adapter>, <backend>)".
    fn label(&self) -> String;
    /// Neighbour-list rebuilds so far (engines that rebuild every step report 0).
    fn neighbour_builds(&self) -> u64 {
        0
    }
    /// Memory held by the engine's state [bytes] (device memory for the GPU).
    fn memory_bytes(&self) -> u64 {
        0
    }
    /// The complete state at a step boundary (after step two), for a checkpoint.
    fn save_state(&mut self) -> Result<crate::io::checkpoint::EngineState, EngineError>;
    /// Continue from a saved state of the same scene, at a step boundary.
    fn restore_state(&mut self, state: &crate::io::checkpoint::EngineState) -> Result<(), String>;
}
