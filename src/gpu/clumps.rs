//! Stage `clumps` (`shaders/clumps.wgsl`): the clumps' rigid-body step, `clump_velocities` after
//! `integrate_velocities` and `clump_positions` before `advance_positions`. CPU twin: `cpu::clumps`, the law
//! `physics::clump`. Built only for scenes with clumps.
use super::GpuError;
use super::kernel::{Slot, Stage};

pub const BINDINGS: [(&str, Slot); 12] = [
    ("params", Slot::Uniform),
    ("pos", Slot::ReadWrite),
    ("pos_lo", Slot::ReadWrite),
    ("vel", Slot::ReadWrite),
    ("spin", Slot::ReadWrite),
    ("force", Slot::Read),
    ("torque", Slot::Read),
    ("applied", Slot::Read),
    ("clump_state", Slot::ReadWrite),
    ("clump_first", Slot::Read),
    ("clump_offsets", Slot::Read),
    ("status", Slot::ReadWrite),
];
pub const ENTRIES: [(&str, u32); 2] = [("clump_velocities", 64), ("clump_positions", 64)];

pub fn stage(device: &wgpu::Device, features: super::shader::Features) -> Result<Stage, GpuError> {
    Stage::new_in(
        device,
        "clumps",
        features.precision,
        &BINDINGS,
        &ENTRIES,
        &features.constants("clumps"),
    )
}

/// The clumps' member ranges (n + 1 offsets into the spheres) and each member's centre in its clump's
/// principal frame, in sphere order from the first member.
pub fn members(clumps: &[crate::scene::Clump]) -> (Vec<u32>, Vec<[f64; 4]>) {
    let mut first: Vec<u32> = clumps.iter().map(|c| c.first as u32).collect();
    first.push(clumps.last().map_or(0, |c| (c.first + c.count) as u32));
    let offsets = clumps
        .iter()
        .flat_map(|c| c.offsets.iter().map(|o| [o.x, o.y, o.z, 0.0]))
        .collect();
    (first, offsets)
}
