//! Stage `integrate` (`shaders/integrate.wgsl`): step one (velocities, local damping, gravity, fixed spheres),
//! step two (positions; where they now are, the next step's list build and wall-slot guard) and the step's end
//! (the clock). CPU twin: `cpu::integrate`.
use super::GpuError;
use super::kernel::{Slot, Stage};

/// params, pos, vel, spin, before, force, torque, props, material, status, pos_lo, applied, image, tables, built
/// (`shaders/integrate.wgsl`).
pub const BINDINGS: [(&str, Slot); 15] = [
    ("params", Slot::Uniform),
    ("pos", Slot::ReadWrite),
    ("vel", Slot::ReadWrite),
    ("spin", Slot::ReadWrite),
    ("before", Slot::ReadWrite),
    ("force", Slot::Read),
    ("torque", Slot::Read),
    ("props", Slot::Read),
    ("material", Slot::Read),
    ("status", Slot::ReadWrite),
    ("pos_lo", Slot::ReadWrite),
    ("applied", Slot::Read),
    ("image", Slot::ReadWrite),
    ("tables", Slot::Read),
    ("built", Slot::Read),
];
pub const ENTRIES: [(&str, u32); 3] = [
    ("integrate_velocities", 64),
    ("advance_positions", 64),
    ("step_end", 1),
];

/// The integrate stage; without friction spins are not updated (ROTATION), without local damping its term is
/// skipped (LOCAL_DAMPING); fluid drag (DRAG) and applied loads (APPLIED) only where the scene has them.
pub fn stage(device: &wgpu::Device, features: super::shader::Features) -> Result<Stage, GpuError> {
    Stage::new_in(
        device,
        "integrate",
        features.precision,
        &BINDINGS,
        &ENTRIES,
        &features.constants("integrate"),
    )
}
