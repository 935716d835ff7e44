//! Stage `bonds` (`shaders/bonds.wgsl`): parallel bonds gathered per sphere after `forces`. CPU twin:
//! `cpu::contacts` (`bond_forces`), the law `physics::bond::parallel_bond`. Built only for scenes with bonds.
use super::GpuError;
use super::kernel::{Slot, Stage};

pub const SLOTS: [Slot; 12] = [
    Slot::Uniform,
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
];
pub const ENTRIES: [&str; 1] = ["bonds"];

pub fn stage(device: &wgpu::Device, features: super::shader::Features) -> Result<Stage, GpuError> {
    Stage::new_in(
        device,
        "bonds",
        features.precision,
        &SLOTS,
        &ENTRIES,
        &features.constants("bonds"),
    )
}

/// The bonds as per-sphere lists (CSR, each bond once from each sphere, partners ascending): offsets, partners
/// and, per entry, the bond's law.
pub fn lists(
    n: usize,
    bonds: &[(u32, u32, crate::physics::bond::BondLaw)],
) -> (Vec<u32>, Vec<u32>, Vec<crate::physics::bond::BondLaw>) {
    let mut per: Vec<Vec<(u32, crate::physics::bond::BondLaw)>> = vec![Vec::new(); n];
    for &(i, j, law) in bonds {
        per[i as usize].push((j, law));
        per[j as usize].push((i, law));
    }
    let mut offsets = vec![0u32];
    let (mut partners, mut laws) = (Vec::new(), Vec::new());
    for mut l in per {
        l.sort_by_key(|e| e.0);
        for (p, law) in l {
            partners.push(p);
            laws.push(law);
        }
        offsets.push(partners.len() as u32);
    }
    (offsets, partners, laws)
}
