//! Stage `bonds` (`shaders/bonds.wgsl`): parallel bonds gathered per sphere after `forces`. CPU twin:
//! `cpu::contacts` (`bond_forces`), the laws `physics::bond::parallel_bond` and `contact_bond`. Built only for
//! scenes with bonds.
use super::GpuError;
use super::kernel::{Slot, Stage};

pub const BINDINGS: [(&str, Slot); 13] = [
    ("params", Slot::Uniform),
    ("pos", Slot::Read),
    ("pos_lo", Slot::Read),
    ("vel", Slot::Read),
    ("spin", Slot::Read),
    ("bond_offsets", Slot::Read),
    ("bond_partners", Slot::Read),
    ("bond_laws", Slot::Read),
    ("bond_state", Slot::ReadWrite),
    ("force", Slot::ReadWrite),
    ("torque", Slot::ReadWrite),
    ("bond_diag", Slot::ReadWrite),
    ("status", Slot::ReadWrite),
];
pub const ENTRIES: [(&str, u32); 1] = [("bonds", 64)];

pub fn stage(device: &wgpu::Device, features: super::shader::Features) -> Result<Stage, GpuError> {
    Stage::new_in(
        device,
        "bonds",
        features.precision,
        &BINDINGS,
        &ENTRIES,
        &features.constants("bonds"),
    )
}

/// Set on a partner id in the bond lists: the bond is a contact bond (`contacts` then skips the pair while the bond
/// holds; WGSL `CONTACT_BOND`).
pub const CONTACT_BOND: u32 = 1 << 31;

/// Per-sphere bond lists (CSR, each bond once from each sphere, partners ascending): offsets, partners (flagged
/// with `CONTACT_BOND`), and per entry the law's rows and the state's rows (`shaders/bonds.wgsl`).
pub struct Lists {
    pub offsets: Vec<u32>,
    pub partners: Vec<u32>,
    pub laws: Vec<[f64; 4]>,
    pub states: Vec<[f64; 4]>,
}

/// The lists of `bonds` (i < j, law, state, intact).
pub fn lists(
    n: usize,
    bonds: &[(
        u32,
        u32,
        crate::physics::bond::BondLaw,
        crate::physics::bond::BondState,
        bool,
    )],
) -> Lists {
    use crate::physics::bond::BondKind;
    let mut per: Vec<Vec<(u32, usize)>> = vec![Vec::new(); n];
    for (k, b) in bonds.iter().enumerate() {
        per[b.0 as usize].push((b.1, k));
        per[b.1 as usize].push((b.0, k));
    }
    let mut out = Lists {
        offsets: vec![0],
        partners: Vec::new(),
        laws: Vec::new(),
        states: Vec::new(),
    };
    for mut l in per {
        l.sort_by_key(|e| e.0);
        for (p, k) in l {
            let (_, _, law, st, intact) = &bonds[k];
            let flag = if law.kind == BondKind::Contact {
                CONTACT_BOND
            } else {
                0
            };
            out.partners.push(p | flag);
            out.laws.extend(super::layout::bond_law_rows(law));
            let (f, m) = (st.shear, st.moment);
            out.states.extend([
                [f.x, f.y, f.z, st.normal],
                [m.x, m.y, m.z, if *intact { 1.0 } else { 0.0 }],
            ]);
        }
        out.offsets.push(out.partners.len() as u32);
    }
    out
}
