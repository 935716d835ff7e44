//! Stage `hash` (`shaders/hash.wgsl`): a cell per sphere, a counting sort by cell, id order inside a cell, and
//! the sorted spheres' search keys. CPU twin: `twin`, the same f32 arithmetic and the same order.
use super::GpuError;
use super::kernel::{Slot, Stage};
use super::layout::GpuParams;

/// params, pos, cell_count, cell_start, sorted (the ids, then the cells or the keys), status (see
/// `shaders/hash.wgsl`).
pub const BINDINGS: [(&str, Slot); 6] = [
    ("params", Slot::Uniform),
    ("pos", Slot::Read),
    ("cell_count", Slot::ReadWrite),
    ("cell_start", Slot::ReadWrite),
    ("sorted", Slot::ReadWrite),
    ("status", Slot::Read),
];
pub const ENTRIES: [(&str, u32); 3] = [
    ("hash_count", 64),
    ("hash_scatter", 64),
    ("hash_sort_cells", 64),
];

pub fn stage(
    device: &wgpu::Device,
    precision: super::shader::Precision,
) -> Result<Stage, GpuError> {
    Stage::new_in(device, "hash", precision, &BINDINGS, &ENTRIES, &[])
}

/// A position in cells from the grid's lower corner, as `shared/grid.wgsl`'s `grid_scaled`.
pub(super) fn grid_scaled(p: [f32; 3], params: &GpuParams) -> [f32; 3] {
    [0, 1, 2].map(|k| (p[k] - params.grid_origin[k]) * params.grid_inv[k])
}

/// The cell of a position, exactly as `shared/grid.wgsl` computes it.
pub fn cell_of(p: [f32; 3], params: &GpuParams) -> u32 {
    let s = grid_scaled(p, params);
    let c: [u32; 3] =
        [0, 1, 2].map(|k| s[k].floor().clamp(0.0, (params.grid_dims[k] - 1) as f32) as u32);
    c[0] + params.grid_dims[0] * (c[1] + params.grid_dims[1] * c[2])
}

/// A search key's steps per cell along each axis and its flag for a position outside the grid
/// (`shared/grid.wgsl`'s `key_steps` and `KEY_EXACT`).
pub const KEY_STEPS: [u32; 3] = [1024, 1024, 512];
pub const KEY_EXACT: u32 = 1 << 31;

/// A position's search key, exactly as `shared/grid.wgsl`'s `search_key`: where it lies in its cell in
/// `KEY_STEPS` per axis (x in bits 0-9, y 10-19, z 20-28), its cell's x modulo 4 (bits 29-30); `KEY_EXACT`
/// outside the grid or for a position that is not a number.
pub fn search_key(p: [f32; 3], params: &GpuParams) -> u32 {
    let s = grid_scaled(p, params);
    let mut key = 0;
    for k in 0..3 {
        let q = s[k].floor();
        if !(q >= 0.0 && q <= (params.grid_dims[k] - 1) as f32) {
            return KEY_EXACT;
        }
        let b = (((s[k] - q) * KEY_STEPS[k] as f32) as u32).min(KEY_STEPS[k] - 1);
        key |= b << (10 * k);
        if k == 0 {
            key |= (q as u32 & 3) << 29;
        }
    }
    key
}

/// The steps of a key along each axis (`shared/grid.wgsl`'s `key_fraction`).
pub fn key_fraction(key: u32) -> [i32; 3] {
    [0, 1, 2].map(|k| ((key >> (10 * k)) & (KEY_STEPS[k] - 1)) as i32)
}

/// What the stage leaves: each sphere's cell (whose words then hold the keys: see `shaders/hash.wgsl`), the cell
/// starts (cells + 1), the sphere ids sorted by cell then id, and the search keys in sorted order.
#[derive(Clone, Debug, PartialEq)]
pub struct Hashed {
    pub cell_of: Vec<u32>,
    pub cell_start: Vec<u32>,
    pub sorted: Vec<u32>,
    pub keys: Vec<u32>,
}

/// CPU twin of the whole stage.
pub fn twin(positions: &[[f32; 3]], params: &GpuParams) -> Hashed {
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
    let keys = sorted
        .iter()
        .map(|&i| search_key(positions[i as usize], params))
        .collect();
    Hashed {
        cell_of: cell,
        cell_start: start,
        sorted,
        keys,
    }
}

/// Each sphere's cell from the sorted order and the cell starts (the spheres of cell c are
/// `sorted[cell_start[c]..cell_start[c + 1]]`).
pub fn cells_from_sorted(cell_start: &[u32], sorted: &[u32]) -> Vec<u32> {
    let mut cell = vec![0; sorted.len()];
    for (c, w) in cell_start.windows(2).enumerate() {
        for &i in sorted.get(w[0] as usize..w[1] as usize).unwrap_or_default() {
            if let Some(x) = cell.get_mut(i as usize) {
                *x = c as u32;
            }
        }
    }
    cell
}
