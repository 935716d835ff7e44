//! Stage `contacts` (`shaders/contacts.wgsl`): per-sphere contact lists sized by a prefix sum, sorted by partner,
//! with history carried by partner id. CPU twin: the reference engine's `cpu::broad_phase` (touching pairs).
use super::GpuError;
use super::kernel::{Slot, Stage};

pub const SLOTS: [Slot; 16] = [
    Slot::Uniform,
    Slot::Read,
    Slot::Read,
    Slot::Read,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::Read,
    Slot::Read,
    Slot::Read,
    Slot::ReadWrite,
    Slot::Read,
    Slot::Read,
    Slot::Read,
    Slot::Read,
    Slot::Read,
];
pub const ENTRIES: [&str; 2] = ["contacts_count", "contacts_fill"];

/// The contacts stage; without friction it carries no history (HISTORY = false); with clumps it skips pairs
/// within a clump (CLUMPS), with contact bonds pairs glued by an intact one (CONTACT_BONDS).
pub fn stage(device: &wgpu::Device, features: super::shader::Features) -> Result<Stage, GpuError> {
    Stage::new_in(
        device,
        "contacts",
        features.precision,
        &SLOTS,
        &ENTRIES,
        &features.constants("contacts"),
    )
}

/// CPU twin: the partners of each sphere (both directions), ascending, from the reference broad phase.
pub fn twin(positions: &[crate::Vec3], radii: &[f64]) -> Vec<Vec<u32>> {
    let mut lists = vec![Vec::new(); positions.len()];
    for (i, j) in crate::cpu::broad_phase::CellGrid::build(positions, radii).pairs(positions, radii)
    {
        lists[i as usize].push(j);
        lists[j as usize].push(i);
    }
    for l in &mut lists {
        l.sort_unstable();
    }
    lists
}
