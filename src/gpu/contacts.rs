//! Stage `contacts` (`shaders/contacts.wgsl`): per-sphere Verlet lists found in one pass (each workgroup takes one
//! block of entries), sorted by partner, with history carried by partner id, built when a sphere has moved half the
//! skin. CPU twin: the reference engine's `cpu::broad_phase` (pairs within the skin).
use super::GpuError;
use super::kernel::{Slot, Stage};

/// params, pos, cell_start, sorted, the lists being built (ranges, partners, history), the lists in use (the
/// same), status, pos_lo, clump_of, the bond lists (offsets, partners, state), built (`shaders/contacts.wgsl`).
pub const SLOTS: [Slot; 17] = [
    Slot::Uniform,
    Slot::Read,
    Slot::Read,
    Slot::Read,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::Read,
    Slot::Read,
    Slot::Read,
    Slot::Read,
    Slot::Read,
    Slot::ReadWrite,
];
pub const ENTRIES: [&str; 2] = ["contacts_fill", "contacts_commit"];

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

/// CPU twin: the partners of each sphere (both directions) within r_i + r_j + `skin`, ascending, from the
/// reference broad phase.
pub fn twin(positions: &[crate::Vec3], radii: &[f64], skin: f64) -> Vec<Vec<u32>> {
    let mut lists = vec![Vec::new(); positions.len()];
    let mut grid = crate::cpu::broad_phase::CellGrid::periodic(None);
    grid.rebuild(positions, radii, skin);
    let mut pairs = Vec::new();
    grid.pairs_into(positions, radii, skin, &mut pairs);
    for (i, j) in pairs {
        lists[i as usize].push(j);
        lists[j as usize].push(i);
    }
    for l in &mut lists {
        l.sort_unstable();
    }
    lists
}
