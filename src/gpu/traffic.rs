//! Device memory traffic of one step, counted kernel by kernel from the buffer accesses each WGSL kernel makes
//! (every load and store counted, as if no cache helped: an upper bound on DRAM traffic), and the floor a step
//! cannot go below (each sphere's state read and written once, each contact's list entry and history once).
//! Kept beside the shaders it describes: change a kernel's accesses, change its line here.
use super::shader::Features;
use crate::engine::KernelTraffic;
use crate::physics::fluid::DragLaw;

/// What the counts depend on, for one step.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepShape {
    pub spheres: u64,
    /// Directed list entries (each listed pair twice): the pairs within the skin.
    pub entries: u64,
    /// Directed entries touching (each sphere–sphere contact twice).
    pub touching: u64,
    pub cells: u64,
    pub walls: u64,
    /// Plane-wall contact slots per sphere (`GpuParams::wall_slots`).
    pub wall_slots: u64,
    /// Sphere–wall and sphere–mesh contacts.
    pub wall_contacts: u64,
    /// Spheres without a wall or mesh contact (at this step: as many as touched none at the step before, which
    /// `forces` tests, to a few).
    pub wall_free: u64,
    /// Rows of the tables (laws, walls, meshes; `shaders/forces.wgsl` loads the first 128 once per workgroup), and
    /// the first wall row (`GpuParams::wall_rows`).
    pub table_rows: u64,
    pub first_wall_row: u64,
    /// Spheres visited by the contact search: the sum over spheres of the population of their 27 cells.
    pub candidates: u64,
    /// The candidates whose search keys do not rule them out (`shaders/contacts.wgsl`'s `key_near`: those within
    /// the reach bound, a few more), whose index and position the search reads.
    pub passed: u64,
    /// The spheres whose lists are longer than `STAGED` (searched a second time, straight into the entries), their
    /// candidates, those of them the keys passed and their list entries.
    pub restaged: [u64; 4],
    /// List builds per step (1 without a skin): the build's kernels do their work at that share of the steps and
    /// return at once at the others.
    pub builds_per_step: f64,
    /// The share of steps the host observes (1 unless it announces its observations, `Engine::observe_next_step`):
    /// only those write the per-sphere diagnostics.
    pub observed_per_step: f64,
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

/// Table rows `forces` keeps in workgroup memory (WGSL `TILE_ROWS` in `shaders/forces.wgsl`), and the walls whose
/// poses `forces` and step two's guard compute once per workgroup (`POSE_WALLS` in `shaders/shared/wall.wgsl`).
const TILE_ROWS: u64 = 128;
const POSE_WALLS: u64 = 16;

/// Partners a thread of `contacts_fill` keeps in registers (WGSL `STAGED` in `shaders/contacts.wgsl`): a longer
/// list is searched again.
pub const STAGED: u64 = 16;

/// The status words a gated kernel's workgroup reads (step, overflow, rebuild_at: one read per workgroup of 64,
/// all its threads reading the same address) for `threads` threads.
fn gate(threads: u64) -> u64 {
    12 * threads.div_ceil(64)
}

/// The traffic of every kernel of a step, in dispatch order: the list build's kernels as the average over steps
/// that build (at `builds_per_step`) and steps that reuse the lists.
pub fn per_step(s: StepShape, f: Features) -> Vec<KernelTraffic> {
    let (n, e, t, c, w, cand, pass) = (
        s.spheres,
        s.entries,
        s.touching,
        s.cells + 1,
        s.walls,
        s.candidates,
        s.passed,
    );
    let b = s.builds_per_step.clamp(0.0, 1.0);
    // Built at a share b of the steps, `reuse` at the others; the gate always.
    let mix = |kernel, threads: u64, (br, bw): (u64, u64), (rr, rw): (u64, u64)| KernelTraffic {
        kernel,
        read: gate(threads) + (b * br as f64 + (1.0 - b) * rr as f64).round() as u64,
        write: (b * bw as f64 + (1.0 - b) * rw as f64).round() as u64,
    };
    let k = |kernel, read, write| KernelTraffic {
        kernel,
        read,
        write,
    };
    let (cell_scan_r, cell_scan_w) = scan(c);
    // One vec4<real> row: 16 B in the f32 kernels, 32 B in the f64 ones.
    let v = f.precision.row();
    // One real (a component loaded alone).
    let scalar = f.precision.bytes();
    let rows = f.history_rows();
    // The contact search of one sphere: its own position (hi, lo), the ends of 9 rows of three cells (27 cells
    // where x wraps around a period), then for every candidate its search key, for those the keys pass its index
    // in `sorted` and its position's high part, and the low part of those listed (read where the high parts
    // cannot tell: the listed ones and the few within 2^-12 of the reach, not counted).
    let ranges = if f.periodic { 27 } else { 9 };
    let visit = n * (2 * v + ranges * 8) + cand * 4 + pass * (4 + v) + e * v;
    // A list longer than `STAGED`, searched again (the own position kept), sorted in the entries (each read and
    // written about twice) and read back for the history's carry.
    let [rs, rc, rp, re] = s.restaged;
    let revisit = (
        rs * ranges * 8 + rc * 4 + rp * (4 + v) + re * v + 8 * re + 4 * re,
        4 * re + 8 * re,
    );
    // Each workgroup's block taken (`status.list_fill`).
    let blocks = 4 * n.div_ceil(64);
    // A list entry's history (three or six words), a wall contact's (one or two rows): read, written.
    let h = f.pair_history_bytes();
    let hw = if f.friction { v * rows } else { 0 };
    // forces: per sphere its offsets and own pos, pos_lo, vel, spin and material; per workgroup of 64 the tables'
    // first 128 rows (laws and walls, read from workgroup memory after); per entry the partner's id and pos; per
    // touching entry also its pos_lo (read where the high parts cannot tell it apart: the touching entries and the
    // few within 2^-12 of the reach, not counted), vel (with the inverse mass), spin, material and the history;
    // with friction every wall slot's wall word (`.w` of its first row: one real), except for the spheres that
    // touched no wall at the step before (`Features::fresh_slots`; counted as those without a wall contact now); per wall contact the sphere's
    // pos, pos_lo, vel, spin and inertial mass (`plane_contact`) and the history; the rows of the walls past the
    // tile (scenes with many walls) come from the buffer, once per workgroup for the first 16 (their poses are
    // shared), by every sphere for the others. Each touching entry's history written, each wall contact's; force,
    // torque, diag written; a contact's HELD flag written in its partner word only at the steps it begins or ends
    // (not counted: a few entries a step in a settled bed). Fused (`Features::fused`), step one's update adds
    // the gravitational mass and damping (two reals of props) and writes diag, the force, the velocity and (with
    // friction) the spin instead; the torque only at recorded steps (not counted). Diag (and fused, the force)
    // only at the steps the host observes.
    let wall_end = s.first_wall_row + super::layout::WALL_ROWS as u64 * w;
    let rows_past_tile = |from: u64, to: u64| to.saturating_sub(from.max(TILE_ROWS));
    let shared_end = s.first_wall_row + super::layout::WALL_ROWS as u64 * w.min(POSE_WALLS);
    let (shared_past_tile, own_past_tile) = (
        rows_past_tile(s.first_wall_row, shared_end),
        rows_past_tile(shared_end, wall_end),
    );
    // A material word (none read where every sphere is of material 0, `Features::one_material`).
    let mat = if f.one_material { 0 } else { 4 };
    let forces_read = n * (8 + 4 * v + mat)
        + n.div_ceil(64) * s.table_rows.min(TILE_ROWS) * v
        + e * (4 + v)
        + t * (3 * v + mat + h)
        + if f.friction {
            // Not for the spheres that touched no wall at the step before (`Features::fresh_slots`).
            let readers = if f.fresh_slots() {
                n.saturating_sub(s.wall_free)
            } else {
                n
            };
            readers * s.wall_slots * scalar
        } else {
            0
        }
        + s.wall_contacts * (4 * v + scalar + hw)
        + (n.div_ceil(64) * shared_past_tile + n * own_past_tile) * v;
    let observed = |bytes: u64| (s.observed_per_step.clamp(0.0, 1.0) * bytes as f64).round() as u64;
    let (step_one_read, step_one_write) = if f.fused {
        (
            // The gravitational mass and (unless one material's, from the parameters) the damping.
            if f.one_material { scalar } else { 2 * scalar },
            if f.friction { 2 * v } else { v } + observed(2 * v),
        )
    } else {
        (0, 2 * v + observed(v))
    };
    let forces_read = forces_read + n * step_one_read;
    let forces_write = t * h + s.wall_contacts * hw + n * step_one_write;
    // Step two's wall-slot guard (scenes with more plane walls than slots), at the position `advance_positions`
    // has just computed: the walls' rows, those of the first 16 once per workgroup of 64 (`POSE_WALLS` in
    // `shaders/shared/wall.wgsl`), the rest by every sphere.
    let guard = if s.wall_slots < w {
        let rows = super::layout::WALL_ROWS as u64;
        (n.div_ceil(64) * w.min(POSE_WALLS) + n * w.saturating_sub(POSE_WALLS)) * rows * v
    } else {
        0
    };
    let mut kernels = vec![
        mix("hash_count", n, (v * n, 4 * n + 8 * n), (0, 0)),
        // The counts' sums into cell_start (the scatter counts the counts down to zero again).
        mix("scan (cells)", c, (cell_scan_r, cell_scan_w), (0, 0)),
        mix(
            "hash_scatter",
            n,
            (4 * n + 4 * n + 8 * n, 4 * n + 4 * n),
            (0, 0),
        ),
        // Each cell's range of `sorted` read and written about twice by the insertion sort of a few entries; each
        // sphere's index read again with its position, its search key written.
        mix(
            "hash_sort_cells",
            c,
            (8 * c + 8 * n + (4 + v) * n, 8 * n + 4 * n),
            (0, 0),
        ),
        // The search (each partner placed by its rank from registers), the blocks, the lists in use (read once
        // into registers, or a binary search of about three entries for each new one where longer than `STAGED`;
        // the lists in use counted as long as the new ones) and the history of their HELD entries (the touching
        // ones), which the new entries take with their flags; each sphere's range, entries and position written
        // once.
        mix(
            "contacts_fill",
            n,
            (
                visit
                    + blocks
                    + revisit.0
                    + if f.friction {
                        8 * n + 4 * (e - re.min(e)) + 12 * re + t * h
                    } else {
                        0
                    },
                blocks + 8 * n + 4 * e + revisit.1 + if f.friction { h * t } else { 0 } + v * n,
            ),
            (0, 0),
        ),
        // The entries taken (`status.list_fill`, once per workgroup) and the most needed kept (`max_contacts`), the
        // new lists copied over the ones in use (ranges, entries, the history of their HELD entries only).
        mix(
            "contacts_commit",
            n,
            (
                4 * n.div_ceil(64) + 4 + 8 * n + 4 * e + h * t,
                8 + 8 * n + 4 * e + h * t,
            ),
            (0, 0),
        ),
        k("forces", forces_read, forces_write),
    ];
    if !f.fused {
        // vel, spin, force, torque, the gravitational mass and damping (two reals of props), material, the radius
        // with drag; writes the two rows before step one, vel (and spin with rotation).
        kernels.push(k(
            "integrate_velocities",
            n * (4 * v + 2 * scalar + 4 + if f.drag == DragLaw::None { 0 } else { scalar }),
            n * (2 * v + if f.friction { 2 * v } else { v }),
        ));
    }
    kernels.extend([
        // pos, pos_lo, vel, the position at the last build (`check_lists`), the material (with clumps, for the
        // members), the status words; writes pos, pos_lo (a sphere has no orientation to turn); the guard.
        k(
            "advance_positions",
            n * (4 * v + if f.clumps { 4 } else { 0 }) + gate(n) + guard,
            n * 2 * v,
        ),
        // One thread: the step counter, the overflow flag and the wall slots needed; the fill counter cleared.
        k("step_end", 12, 8),
    ]);
    kernels
}

/// The least a step must move: every sphere's state (position hi and lo, velocity, spin) read and written once,
/// its properties read once (the material word only where spheres differ in it), and every contact's partner and history read and written once (a wall contact's
/// history only where the sphere touches the wall).
pub fn floor(s: StepShape, f: Features) -> u64 {
    let v = f.precision.row();
    let state = 4 * v;
    let n = s.spheres * (2 * state + v + if f.one_material { 0 } else { 4 });
    let entries = s.touching * (4 + 2 * f.pair_history_bytes());
    let walls = if f.friction {
        s.wall_contacts * 2 * v * f.history_rows()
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
            entries: 70_000,
            touching: 47_000,
            cells: 80_064,
            walls: 5,
            wall_slots: 3,
            wall_contacts: 2_000,
            wall_free: 8_000,
            table_rows: 40,
            first_wall_row: 10,
            candidates: 10_000 * 31,
            passed: 10_000 * 9,
            restaged: [0; 4],
            builds_per_step: 1.0,
            observed_per_step: 1.0,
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
        // Reusing the lists moves less than building them every step, and the floor does not move.
        let reused = StepShape {
            builds_per_step: 1.0 / 40.0,
            ..s
        };
        assert!(
            2 * total(Features::ALL)
                > 3 * per_step(reused, Features::ALL)
                    .iter()
                    .map(|k| k.read + k.write)
                    .sum::<u64>()
        );
        assert_eq!(floor(reused, Features::ALL), floor(s, Features::ALL));
        // A step nobody observes writes no diagnostics or forces (fused: 32 B per sphere less).
        let quiet = StepShape {
            observed_per_step: 0.0,
            ..s
        };
        let quiet_total = per_step(quiet, Features::ALL)
            .iter()
            .map(|k| k.read + k.write)
            .sum::<u64>();
        assert_eq!(total(Features::ALL) - quiet_total, 32 * s.spheres);
    }

    #[test]
    fn the_tiles_and_stages_are_the_ones_the_kernels_keep() {
        let wgsl = include_str!("../../shaders/forces.wgsl");
        assert!(wgsl.contains(&format!("const TILE_ROWS: u32 = {TILE_ROWS}u;")));
        let wgsl = include_str!("../../shaders/shared/wall.wgsl");
        assert!(wgsl.contains(&format!("const POSE_WALLS: u32 = {POSE_WALLS}u;")));
        let wgsl = include_str!("../../shaders/contacts.wgsl");
        assert!(wgsl.contains(&format!("const STAGED: u32 = {STAGED}u;")));
    }
}
