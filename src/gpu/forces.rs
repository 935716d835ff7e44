//! Stage `forces` (`shaders/forces.wgsl`): per-sphere gather of contact forces and torques, spheres and walls, in
//! canonical pair order. CPU twin: `cpu::contacts` with `physics::contact_force`.
use super::GpuError;
use super::kernel::{Slot, Stage};

pub const SLOTS: [Slot; 17] = [
    Slot::Uniform,
    Slot::Read,
    Slot::Read,
    Slot::Read,
    Slot::Read,
    Slot::Read,
    Slot::Read,
    Slot::Read,
    Slot::Read,
    Slot::Read,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::Read,
    Slot::Read,
];
pub const ENTRIES: [&str; 1] = ["forces"];

/// The forces stage specialised for the scene's contact model (override constant HERTZ).
pub fn stage(device: &wgpu::Device, hertz: bool) -> Result<Stage, GpuError> {
    Stage::new(
        device,
        "forces",
        &SLOTS,
        &ENTRIES,
        &[("HERTZ", if hertz { 1.0 } else { 0.0 })],
    )
}
