//! Device memory traffic of one step, counted kernel by kernel from the buffer accesses each WGSL kernel makes
//! (every load and store counted, as if no cache helped: an upper bound on DRAM traffic), and the floor a step
//! cannot go below (each sphere's state read and written once, each contact's list entry and history once).
//! Kept beside the shaders it describes: change a kernel's accesses, change its line here.
use super::shader::Features;

/// What the counts depend on, for one step.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepShape {
    pub spheres: u64,
    /// Directed contact-list entries (each sphere–sphere contact twice).
    pub entries: u64,
    pub cells: u64,
    pub walls: u64,
    /// Spheres visited by the contact search: the sum over spheres of the population of their 27 cells.
    pub candidates: u64,
}

/// Bytes one kernel (or copy/clear) reads and writes in a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KernelTraffic {
    pub kernel: &'static str,
    pub read: u64,
    pub write: u64,
}

/// Bytes a prefix sum of `count` u32 moves: each block pass reads and writes every element, the add pass again.
fn scan(count: u64) -> (u64, u64) {
    let mut read = 0;
    let mut write = 0;
    let mut c = count;
    loop {
        read += 4 * c;
        write += 4 * c + 4 * c.div_ceil(256);
        if c <= 256 {
            break;
        }
        let blocks = c.div_ceil(256);
        read += 4 * c + 4 * blocks;
        write += 4 * c;
        c = blocks;
    }
    (read, write)
}

/// The traffic of every kernel of a step, in dispatch order.
pub fn per_step(s: StepShape, f: Features) -> Vec<KernelTraffic> {
    let (n, e, c, w, cand) = (s.spheres, s.entries, s.cells + 1, s.walls, s.candidates);
    let k = |kernel, read, write| KernelTraffic {
        kernel,
        read,
        write,
    };
    let (cell_scan_r, cell_scan_w) = scan(c);
    let (list_scan_r, list_scan_w) = scan(n + 1);
    // One vec4<real> row: 16 B in the f32 kernels, 32 B in the f64 ones.
    let v = f.precision.row();
    // The contact search of one sphere: its own position (hi, lo), 27 cell ranges, then for every candidate its
    // index in `sorted` and its position (hi, lo).
    let visit = n * (2 * v + 27 * 8) + cand * (4 + 2 * v);
    // forces, per entry: the partner's id, its pos, pos_lo, vel, spin, props and material, and the law (the
    // sphere's own state is read once, below).
    let per_entry = 4 + (5 * v + 4) + 2 * v;
    // A history row read and written.
    let history = if f.friction {
        2 * v * f.history_rows()
    } else {
        0
    };
    vec![
        k("clear cell_count", 0, 4 * c),
        k("hash_count", v * n, 4 * n + 8 * n),
        k("copy counts", 4 * c, 4 * c),
        k("clear cell_count", 0, 4 * c),
        k("scan (cells)", cell_scan_r, cell_scan_w),
        k("hash_scatter", 4 * n + 4 * n + 8 * n, 4 * n + 4 * n),
        // Each cell's range of `sorted` read and written about twice by the insertion sort of a few entries.
        k("hash_sort_cells", 8 * c + 8 * n, 8 * n),
        k("contacts_count", visit, 4 * n),
        k("scan (lists)", list_scan_r, list_scan_w),
        k(
            "contacts_fill",
            visit
                + 4
                + 8 * n
                + 8 * e
                + if f.friction {
                    8 * n + e * (12 + v * f.history_rows())
                } else {
                    0
                },
            4 * e
                + 8 * e
                + if f.friction {
                    v * f.history_rows() * e
                } else {
                    0
                },
        ),
        // Per sphere: its offsets and own pos, pos_lo, vel, spin, props and material; per wall: the wall and its
        // motion (`layout::WALL_ROWS` rows), its law (2 rows), the sphere's props; written: force, torque, diag.
        k(
            "forces",
            n * (8 + 5 * v + 4)
                + e * (per_entry + history / 2)
                + n * w * ((super::layout::WALL_ROWS as u64 + 3) * v + history / 2),
            e * history / 2 + n * w * history / 2 + 3 * v * n,
        ),
        // vel, spin, force, torque, props, material; writes vel_before, spin_before, vel (and spin with rotation).
        k(
            "integrate_velocities",
            n * (5 * v + 4),
            n * (2 * v + if f.friction { 2 * v } else { v }),
        ),
        k("advance_positions", n * 5 * v, n * 3 * v),
    ]
}

/// The least a step must move: every sphere's state (position hi and lo, velocity, spin) read and written once,
/// its properties read once, and every list entry (partner) and contact history read and written once.
pub fn floor(s: StepShape, f: Features) -> u64 {
    let v = f.precision.row();
    let state = 4 * v;
    let n = s.spheres * (2 * state + v + 4);
    let entries = s.entries
        * (4 + if f.friction {
            2 * v * f.history_rows()
        } else {
            0
        });
    let walls = if f.friction {
        s.spheres * s.walls * 2 * v * f.history_rows()
    } else {
        0
    };
    n + entries + walls
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frictionless_moves_less_and_the_count_exceeds_the_floor() {
        let s = StepShape {
            spheres: 10_000,
            entries: 47_000,
            cells: 80_064,
            walls: 5,
            candidates: 10_000 * 31,
        };
        let total = |f| per_step(s, f).iter().map(|k| k.read + k.write).sum::<u64>();
        let frictionless = Features {
            friction: false,
            ..Features::ALL
        };
        assert!(total(frictionless) < total(Features::ALL));
        assert!(total(Features::ALL) > floor(s, Features::ALL));
        assert!(floor(s, frictionless) < floor(s, Features::ALL));
        let f64 = Features {
            precision: super::super::shader::Precision::F64,
            ..Features::ALL
        };
        assert!(total(f64) > total(Features::ALL) && total(f64) < 2 * total(Features::ALL));
        assert!(floor(s, f64) > floor(s, Features::ALL));
    }
}
