//! Stage `integrate` (`shaders/integrate.wgsl`): step one (velocities, local damping, gravity, fixed spheres) and
//! step two (positions). CPU twin: `cpu::integrate`.
use super::GpuError;
use super::kernel::{Slot, Stage};

pub const SLOTS: [Slot; 14] = [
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
];
pub const ENTRIES: [&str; 2] = ["integrate_velocities", "advance_positions"];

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
