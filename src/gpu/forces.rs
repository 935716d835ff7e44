//! Stage `forces` (`shaders/forces.wgsl`): per-sphere gather of contact forces and torques, spheres and walls, in
//! canonical pair order, and where the scene allows (`Features::fused`) step one's velocity update. CPU twin:
//! `cpu::contacts` with `physics::contact_force` (and `cpu::integrate`).
use super::GpuError;
use super::kernel::{Slot, Stage};
use super::shader::Features;

/// Bindings: params, pos, vel, spin, props, material, tables, record, ranges, partners (their `HELD` flags
/// written), history, wall_history, force or the next velocities, torque or the next spins, diag (with the forces
/// where fused), status (written only when a wall contact finds no slot), pos_lo (see `shaders/forces.wgsl`).
pub const BINDINGS: [(&str, Slot); 17] = [
    ("params", Slot::Uniform),
    ("pos", Slot::Read),
    ("vel", Slot::Read),
    ("spin", Slot::Read),
    ("props", Slot::Read),
    ("material", Slot::Read),
    ("tables", Slot::Read),
    ("record", Slot::ReadWrite),
    ("ranges", Slot::Read),
    ("partners", Slot::ReadWrite),
    ("history", Slot::ReadWrite),
    ("wall_history", Slot::ReadWrite),
    ("force_or_vel", Slot::ReadWrite),
    ("torque_or_spin", Slot::ReadWrite),
    ("diag", Slot::ReadWrite),
    ("status", Slot::ReadWrite),
    ("pos_lo", Slot::Read),
];
pub const ENTRIES: [(&str, u32); 1] = [("forces", 64)];

/// Which per-contact forces the recording variant keeps (override constants RECORD_PAIRS, RECORD_WALLS).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Record {
    pub pairs: bool,
    pub walls: bool,
}

impl Record {
    pub fn any(&self) -> bool {
        self.pairs || self.walls
    }
}

/// The override constants of one variant; `pair_rows`: the record buffer holds pair rows before the wall rows
/// (the scene records pairs), whichever variant runs; `torques`: a fused variant keeps the torques (its recording
/// variant, for `GpuEngine::read_forces`); `observed`: the diagnostics (and fused, the forces) are written.
pub fn constants(
    features: Features,
    record: Record,
    pair_rows: bool,
    torques: bool,
    observed: bool,
) -> Vec<(&'static str, f64)> {
    let b = |x: bool| if x { 1.0 } else { 0.0 };
    let mut c = features.constants("forces");
    c.push(("RECORD_PAIRS", b(record.pairs)));
    c.push(("RECORD_WALLS", b(record.walls)));
    c.push(("PAIR_ROWS", b(pair_rows)));
    // Without friction every torque is zero: none kept.
    c.push((
        "RECORD_TORQUE",
        b(torques && features.fused && features.friction),
    ));
    c.push(("OBSERVE", b(observed)));
    c
}

/// What the variant of the unobserved steps records: the wall rows when servo walls read them, else nothing.
pub fn every_step(features: Features) -> Record {
    Record {
        pairs: false,
        walls: features.servo,
    }
}

/// The forces stage specialised for the scene's physics (`Features`): variant 0 records what every step needs
/// (`every_step`); variant 1, built only when the scene's outputs need per-contact forces or the stage is fused
/// (`recording_variant`), records what `record` names and, fused, the torques; with `quiet` (the host announces
/// its observations) a last variant, `quiet_variant`, for the steps nobody observes writes no diagnostics.
pub fn stage(
    device: &wgpu::Device,
    features: Features,
    record: Record,
    quiet: bool,
) -> Result<Stage, GpuError> {
    let every = every_step(features);
    let mut variants = vec![constants(features, every, record.pairs, false, true)];
    if recording_variant(features, record) {
        variants.push(constants(features, record, record.pairs, true, true));
    }
    if quiet {
        variants.push(constants(features, every, record.pairs, false, false));
    }
    Stage::with_variants(
        device,
        "forces",
        features.precision,
        &BINDINGS,
        &ENTRIES,
        &variants,
    )
}

/// Whether the stage has a recording variant: the scene's outputs need per-contact forces, or the stage is fused
/// (its torques are kept only when the host asks, `Engine::record_next_step`).
pub fn recording_variant(features: Features, record: Record) -> bool {
    record.any() || features.fused
}

/// The index of the variant for the steps nobody observes (a stage built with `quiet`).
pub fn quiet_variant(features: Features, record: Record) -> usize {
    1 + usize::from(recording_variant(features, record))
}
