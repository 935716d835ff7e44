//! Stage `integrate` (`shaders/integrate.wgsl`): step one (velocities, local damping, gravity, fixed spheres),
//! step two (positions; where they now are, the next step's list build and wall-slot guard) and the step's end
//! (the clock). CPU twin: `cpu::integrate`.
use super::GpuError;
use super::kernel::{Slot, Stage};

/// params, pos, vel, spin, before, force, torque, props, material, status, pos_lo, applied, image, tables, built
/// (`shaders/integrate.wgsl`).
pub const SLOTS: [Slot; 15] = [
    Slot::Uniform,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::Read,
    Slot::Read,
    Slot::Read,
    Slot::Read,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::Read,
    Slot::ReadWrite,
    Slot::Read,
    Slot::Read,
];
pub const ENTRIES: [&str; 3] = ["integrate_velocities", "advance_positions", "step_end"];

/// The integrate stage; without friction spins are not updated (ROTATION), without local damping its term is
/// skipped (LOCAL_DAMPING); fluid drag (DRAG) and applied loads (APPLIED) only where the scene has them.
pub fn stage(device: &wgpu::Device, features: super::shader::Features) -> Result<Stage, GpuError> {
    Stage::new_in(
        device,
        "integrate",
        features.precision,
        &SLOTS,
        &ENTRIES,
        &features.constants("integrate"),
    )
}
