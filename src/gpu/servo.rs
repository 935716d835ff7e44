//! Stage `servo` (`shaders/servo.wgsl`): after `forces`, one workgroup per servo-controlled wall sets its velocity
//! for the next step and moves it, in the wall's rows of `tables`. CPU twin: `cpu::servo`, the law
//! `physics::servo`. Built only for scenes with servo walls.
use super::GpuError;
use super::kernel::{Slot, Stage};

/// Bindings: params, pos, pos_lo, material, tables, record, servo, status, props (see `shaders/servo.wgsl`).
pub const BINDINGS: [(&str, Slot); 9] = [
    ("params", Slot::Uniform),
    ("pos", Slot::Read),
    ("pos_lo", Slot::Read),
    ("material", Slot::Read),
    ("tables", Slot::ReadWrite),
    ("record", Slot::Read),
    ("servo", Slot::ReadWrite),
    ("status", Slot::Read),
    ("props", Slot::Read),
];
pub const ENTRIES: [(&str, u32); 2] = [("servo_walls", 64), ("servo_apply", 64)];

/// The override constants: the model's, and whether the record buffer has pair rows before the wall rows.
pub fn constants(features: super::shader::Features, pair_rows: bool) -> Vec<(&'static str, f64)> {
    let mut c = features.constants("servo");
    c.push(("PAIR_ROWS", if pair_rows { 1.0 } else { 0.0 }));
    c
}

pub fn stage(
    device: &wgpu::Device,
    features: super::shader::Features,
    pair_rows: bool,
) -> Result<Stage, GpuError> {
    Stage::new_in(
        device,
        "servo",
        features.precision,
        &BINDINGS,
        &ENTRIES,
        &constants(features, pair_rows),
    )
}
