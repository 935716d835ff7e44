//! Stage `hash` (`shaders/hash.wgsl`): a cell per sphere and a counting sort by cell, id order inside a cell.
//! CPU twin: `twin`, the same f32 arithmetic and the same order.
use super::GpuError;
use super::kernel::{Slot, Stage};
use super::layout::GpuParams;

/// params, pos, cell_of, cell_count, cell_start, sorted, status (see `shaders/hash.wgsl`).
pub const SLOTS: [Slot; 7] = [
    Slot::Uniform,
    Slot::Read,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::ReadWrite,
    Slot::Read,
];
pub const ENTRIES: [&str; 4] = ["hash_count", "hash_copy", "hash_scatter", "hash_sort_cells"];

pub fn stage(
    device: &wgpu::Device,
    precision: super::shader::Precision,
) -> Result<Stage, GpuError> {
    Stage::new_in(device, "hash", precision, &SLOTS, &ENTRIES, &[])
}

/// The cell of a position, exactly as `shared/grid.wgsl` computes it.
pub fn cell_of(p: [f32; 3], params: &GpuParams) -> u32 {
    let c: [u32; 3] = [0, 1, 2].map(|k| {
        let q = ((p[k] - params.grid_origin[k]) * params.grid_inv[k]).floor();
        q.clamp(0.0, (params.grid_dims[k] - 1) as f32) as u32
    });
    c[0] + params.grid_dims[0] * (c[1] + params.grid_dims[1] * c[2])
}

/// CPU twin of the whole stage: (cell of each sphere, cell starts (cells + 1), sphere ids sorted by cell then id).
pub fn twin(positions: &[[f32; 3]], params: &GpuParams) -> (Vec<u32>, Vec<u32>, Vec<u32>) {
    let cells = params.grid_dims[3] as usize;
    let cell: Vec<u32> = positions.iter().map(|p| cell_of(*p, params)).collect();
    let mut counts = vec![0u32; cells + 1];
    for &c in &cell {
        counts[c as usize] += 1;
    }
    let start = super::scan::twin(&counts);
    let mut fill = start.clone();
    let mut sorted = vec![0u32; positions.len()];
    for (i, &c) in cell.iter().enumerate() {
        sorted[fill[c as usize] as usize] = i as u32;
        fill[c as usize] += 1;
    }
    (cell, start, sorted)
}
