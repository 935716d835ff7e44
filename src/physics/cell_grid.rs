//! The neighbour grid: a cell grid (counting sort by cell, id order inside a cell) that lists every touching pair
//! in O(N), and the O(N^2) brute-force search it is tested against. The CPU reference, the scene generators and
//! bond rules use it; GPU twin: `shaders/hash.wgsl`.
use super::periodic::Periodic;
use crate::Vec3;

/// Spheres sorted into cells of edge >= the largest diameter, so touching spheres are in adjacent cells. Along the
/// axes of a periodic cell the grid tiles the period exactly and neighbouring cells wrap around; distances are then
/// between nearest images.
#[derive(Clone, Debug, Default)]
pub struct CellGrid {
    origin: Vec3,
    inv_cell: [f64; 3],
    dims: [usize; 3],
    /// `start[c]..start[c + 1]` indexes `order` for cell c.
    start: Vec<u32>,
    /// Sphere ids sorted by cell, ascending id inside a cell.
    order: Vec<u32>,
    cell_of: Vec<u32>,
    periodic: Option<Periodic>,
}

impl CellGrid {
    /// A grid for contacts (margin 0).
    pub fn build(positions: &[Vec3], radii: &[f64]) -> Self {
        let mut g = CellGrid::default();
        g.rebuild(positions, radii, 0.0);
        g
    }

    /// An empty grid for a periodic cell (positions must lie in it).
    pub fn periodic(cell: Option<Periodic>) -> Self {
        CellGrid {
            periodic: cell,
            ..CellGrid::default()
        }
    }

    /// The periodic cell has moved on (a deforming cell): the next rebuild tiles it.
    pub fn set_cell(&mut self, cell: Periodic) {
        self.periodic = Some(cell);
    }

    /// Re-sort into cells of edge >= 2 r_max + margin, reusing the buffers. The grid spans the spheres' bounding
    /// box (the period along periodic axes); its cell count is kept below 8 N + 64 (cells grow for very dispersed
    /// scenes) so memory stays O(N).
    pub fn rebuild(&mut self, positions: &[Vec3], radii: &[f64], margin: f64) {
        let n = positions.len();
        let r_max = radii.iter().copied().fold(0.0, f64::max);
        let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
        for p in positions {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        if n == 0 {
            lo = Vec3::zeros();
            hi = Vec3::zeros();
        }
        if let Some(c) = &self.periodic {
            for a in 0..3 {
                if c.axes[a] {
                    lo[a] = c.min[a];
                    hi[a] = c.max[a];
                }
            }
        }
        let extent = hi - lo;
        let mut cell = (2.0 * r_max + margin)
            .max(extent.max() * 1e-9)
            .max(f64::MIN_POSITIVE);
        let max_cells = 8 * n + 64;
        let periodic_axis = |a: usize| self.periodic.is_some_and(|c| c.axes[a]);
        let dims = loop {
            // Periodic axes: whole cells of at least `cell` in the period; others: cover the box.
            let d = [0, 1, 2].map(|a| {
                if periodic_axis(a) {
                    ((extent[a] / cell).floor() as usize).max(1)
                } else {
                    (extent[a] / cell).floor() as usize + 1
                }
            });
            if d.iter().product::<usize>() <= max_cells {
                break d;
            }
            cell *= 1.26;
        };
        self.origin = lo;
        self.inv_cell = [0, 1, 2].map(|a| {
            if periodic_axis(a) {
                dims[a] as f64 / extent[a]
            } else {
                1.0 / cell
            }
        });
        self.dims = dims;
        let cells = dims.iter().product::<usize>();
        self.start.clear();
        self.start.resize(cells + 1, 0);
        self.cell_of.clear();
        for p in positions {
            let c = self.cell_index(p);
            self.cell_of.push(c as u32);
            self.start[c + 1] += 1;
        }
        for c in 0..cells {
            self.start[c + 1] += self.start[c];
        }
        self.order.clear();
        self.order.resize(n, 0);
        let mut fill: Vec<u32> = self.start[..cells].to_vec();
        for (i, &c) in self.cell_of.iter().enumerate() {
            self.order[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
    }

    fn coords(&self, p: &Vec3) -> [usize; 3] {
        // Offsets from the bounding-box corner are >= 0, so truncation is floor (and `as` saturates at 0).
        [0, 1, 2]
            .map(|c| (((p[c] - self.origin[c]) * self.inv_cell[c]) as usize).min(self.dims[c] - 1))
    }

    fn cell_index(&self, p: &Vec3) -> usize {
        let [x, y, z] = self.coords(p);
        x + self.dims[0] * (y + self.dims[1] * z)
    }

    /// The distinct cells next to (and including) cell index `c` along axis a: wrapped on periodic axes.
    fn around(&self, a: usize, c: usize) -> ([usize; 3], usize) {
        let d = self.dims[a];
        if self.periodic.is_some_and(|p| p.axes[a]) {
            let mut out = [c, (c + 1) % d, (c + d - 1) % d];
            let k = d.min(3);
            out[..k].sort_unstable();
            return (out, k);
        }
        let (first, last) = (c.saturating_sub(1), (c + 1).min(d - 1));
        let mut out = [0; 3];
        for (k, x) in (first..=last).enumerate() {
            out[k] = x;
        }
        (out, last - first + 1)
    }

    /// Separation from i to j (the nearest image in a periodic cell).
    #[inline]
    fn separation(&self, from: &Vec3, to: &Vec3) -> Vec3 {
        match &self.periodic {
            Some(c) => c.min_image(to - from),
            None => to - from,
        }
    }

    /// Number of cells (for memory reports).
    pub fn cell_count(&self) -> usize {
        self.start.len().saturating_sub(1)
    }

    /// Every pair i < j with |x_i - x_j| < r_i + r_j, sorted by (i, j).
    pub fn pairs(&self, positions: &[Vec3], radii: &[f64]) -> Vec<(u32, u32)> {
        let mut out = Vec::new();
        self.pairs_into(positions, radii, 0.0, &mut out);
        out
    }

    /// Every pair i < j with |x_i - x_j| < r_i + r_j + margin, sorted by (i, j), into a reused buffer. The grid
    /// must have been built with at least this margin.
    pub fn pairs_into(
        &self,
        positions: &[Vec3],
        radii: &[f64],
        margin: f64,
        out: &mut Vec<(u32, u32)>,
    ) {
        use rayon::prelude::*;
        // Fixed chunks of spheres in parallel, concatenated in order: the same list on any number of threads.
        const CHUNK: usize = 1024;
        let n = positions.len();
        let parts: Vec<Vec<(u32, u32)>> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut part = Vec::new();
                let mut js: Vec<u32> = Vec::new();
                for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    self.partners_of(i, positions, radii, margin, &mut js);
                    part.extend(js.iter().map(|&j| (i as u32, j)));
                }
                part
            })
            .collect();
        out.clear();
        for p in parts {
            out.extend(p);
        }
    }

    /// The partners j > i of sphere i within r_i + r_j + margin, ascending.
    fn partners_of(
        &self,
        i: usize,
        positions: &[Vec3],
        radii: &[f64],
        margin: f64,
        js: &mut Vec<u32>,
    ) {
        let p = &positions[i];
        let [cx, cy, cz] = self.coords(p);
        js.clear();
        let (zs, nz) = self.around(2, cz);
        let (ys, ny) = self.around(1, cy);
        let (xs, nx) = self.around(0, cx);
        // Without wrapping along x the cells of a row are contiguous in `order`: one range.
        let x_wraps = self.periodic.is_some_and(|c| c.axes[0]);
        let mut visit = |c0: usize, c1: usize| {
            for &j in &self.order[self.start[c0] as usize..self.start[c1 + 1] as usize] {
                if (j as usize) > i {
                    let reach = radii[i] + radii[j as usize] + margin;
                    if self.separation(p, &positions[j as usize]).norm_squared() < reach * reach {
                        js.push(j);
                    }
                }
            }
        };
        for &z in &zs[..nz] {
            for &y in &ys[..ny] {
                let row = self.dims[0] * (y + self.dims[1] * z);
                if x_wraps {
                    for &x in &xs[..nx] {
                        visit(row + x, row + x);
                    }
                } else {
                    visit(row + xs[0], row + xs[nx - 1]);
                }
            }
        }
        js.sort_unstable();
    }
}

/// O(N^2) reference: every pair i < j with |x_i - x_j| < r_i + r_j, sorted by (i, j).
pub fn brute_force_pairs(positions: &[Vec3], radii: &[f64]) -> Vec<(u32, u32)> {
    brute_force_pairs_in(positions, radii, None)
}

/// `brute_force_pairs` with nearest images in a periodic cell.
pub fn brute_force_pairs_in(
    positions: &[Vec3],
    radii: &[f64],
    cell: Option<&Periodic>,
) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for i in 0..positions.len() {
        for j in i + 1..positions.len() {
            let reach = radii[i] + radii[j];
            let d = positions[j] - positions[i];
            let d = cell.map_or(d, |c| c.min_image(d));
            if d.norm_squared() < reach * reach {
                out.push((i as u32, j as u32));
            }
        }
    }
    out
}
