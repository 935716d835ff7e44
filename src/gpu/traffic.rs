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
    // The contact search of one sphere: its own position (hi, lo), 27 cell ranges, then for every candidate its
    // index in `sorted` and its position (hi, lo).
    let visit = n * (32 + 27 * 8) + cand * (4 + 32);
    // forces, per entry: partners, then pos, pos_lo, vel, spin, props and material of both bodies, and the law.
    let per_entry = 4 + 2 * (16 + 16 + 16 + 16 + 16 + 4) + 32;
    let history = if f.friction { 32 } else { 0 };
    let wall_history = if f.friction { 32 } else { 0 };
    vec![
        k("clear cell_count", 0, 4 * c),
        k("hash_count", 16 * n, 4 * n + 8 * n),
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
            visit + 4 + 8 * n + 8 * e + if f.friction { 8 * n + e * (12 + 16) } else { 0 },
            4 * e + 8 * e + if f.friction { 16 * e } else { 0 },
        ),
        k(
            "forces",
            n * (8 + 16 + 16)
                + e * (per_entry + history / 2)
                + n * w * (48 + 32 + 16 + wall_history / 2),
            e * history / 2 + n * w * wall_history / 2 + 48 * n,
        ),
        k(
            "integrate_velocities",
            n * (32 + 32 + 16 + 4),
            n * (32 + if f.friction { 32 } else { 16 }),
        ),
        k(
            "advance_positions",
            n * (16 + 16 + 16 + 16 + 16),
            n * (16 + 16 + 16),
        ),
    ]
}

/// The least a step must move: every sphere's state (position hi and lo, velocity, spin) read and written once,
/// its properties read once, and every list entry (partner) and contact history read and written once.
pub fn floor(s: StepShape, f: Features) -> u64 {
    let state = 4 * 16;
    let n = s.spheres * (2 * state + 16 + 4);
    let entries = s.entries * (4 + if f.friction { 32 } else { 0 });
    let walls = if f.friction {
        s.spheres * s.walls * 32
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
    }
}
