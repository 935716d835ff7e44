//! Stage `contacts` (`shaders/contacts.wgsl`): per-sphere Verlet lists found in one pass (each workgroup takes one
//! block of entries), sorted by partner, with history carried by partner id, built when a sphere has moved half the
//! skin. CPU twin: the reference engine's `physics::cell_grid` (pairs within the skin).
use super::GpuError;
use super::hash::{KEY_EXACT, KEY_STEPS, key_fraction, search_key};
use super::kernel::{Slot, Stage};
use super::layout::GpuParams;

/// params, pos, cell_start, sorted (the ids, then the search keys), the lists being built (ranges, partners,
/// history), the lists in use (the same), status, pos_lo, clump_of, the bond lists (offsets, partners, state),
/// built (`shaders/contacts.wgsl`).
pub const BINDINGS: [(&str, Slot); 17] = [
    ("params", Slot::Uniform),
    ("pos", Slot::Read),
    ("cell_start", Slot::Read),
    ("sorted", Slot::Read),
    ("ranges", Slot::ReadWrite),
    ("partners", Slot::ReadWrite),
    ("history", Slot::ReadWrite),
    ("old_ranges", Slot::ReadWrite),
    ("old_partners", Slot::ReadWrite),
    ("old_history", Slot::ReadWrite),
    ("status", Slot::ReadWrite),
    ("pos_lo", Slot::Read),
    ("clump_of", Slot::Read),
    ("bond_offsets", Slot::Read),
    ("bond_partners", Slot::Read),
    ("bond_state", Slot::Read),
    ("built", Slot::ReadWrite),
];
pub const ENTRIES: [(&str, u32); 2] = [("contacts_fill", 64), ("contacts_commit", 64)];

/// The contacts stage; without friction it carries no history (HISTORY = false); with clumps it skips pairs
/// within a clump (CLUMPS), with contact bonds pairs glued by an intact one (CONTACT_BONDS).
pub fn stage(device: &wgpu::Device, features: super::shader::Features) -> Result<Stage, GpuError> {
    Stage::new_in(
        device,
        "contacts",
        features.precision,
        &BINDINGS,
        &ENTRIES,
        &features.constants("contacts"),
    )
}

/// CPU twin: the partners of each sphere (both directions) within r_i + r_j + `skin`, ascending, from the
/// reference broad phase.
pub fn twin(positions: &[crate::Vec3], radii: &[f64], skin: f64) -> Vec<Vec<u32>> {
    let mut lists = vec![Vec::new(); positions.len()];
    let mut grid = crate::physics::cell_grid::CellGrid::periodic(None);
    grid.rebuild(positions, radii, skin);
    let mut pairs = Vec::new();
    grid.pairs_into(positions, radii, skin, &mut pairs);
    for (i, j) in pairs {
        lists[i as usize].push(j);
        lists[j as usize].push(i);
    }
    for l in &mut lists {
        l.sort_unstable();
    }
    lists
}

/// `o[0]` of a row of three cells searched as one range: each candidate's cell told by its key (WGSL `KEY_ROW`).
pub const KEY_ROW: i32 = 2;

/// What the search of one sphere tests the candidates' keys against (WGSL `Near` in `shaders/contacts.wgsl`).
#[derive(Clone, Copy, Debug)]
pub struct Near {
    pub key: u32,
    pub slack: [f32; 3],
    pub edge: [f32; 3],
    pub reach: f32,
}

impl Near {
    /// As WGSL `near_of`: the sphere at `own` (hi part, radius) on the grid of `params`, whose periodic axes are
    /// `wraps`.
    pub fn of(own: [f32; 4], params: &GpuParams, wraps: [bool; 3]) -> Near {
        let p = [own[0], own[1], own[2]];
        let s = super::hash::grid_scaled(p, params);
        let inv = params.grid_inv;
        let slack = [0, 1, 2].map(|k| {
            if wraps[k] && params.grid_dims[k] < 4 {
                4.0
            } else {
                2.0 / KEY_STEPS[k] as f32 + 4e-6 * (p[k].abs() * inv[k] + 2.0) + 5e-7 * (s[k] + 4.0)
            }
        });
        Near {
            key: search_key(p, params),
            slack,
            edge: [0, 1, 2].map(|k| 1.0 / inv[k]),
            reach: (own[3] + inv[3]) * 1.001,
        }
    }
}

/// As WGSL `key_near`: whether the candidate with `key`, in the cell `o` away (`o[0] == KEY_ROW`: one of a
/// row's three), may lie within reach of the sphere of `near`.
pub fn key_near(near: &Near, key: u32, o: [i32; 3]) -> bool {
    if (near.key | key) & KEY_EXACT != 0 {
        return true;
    }
    let mut cells = o;
    if o[0] == KEY_ROW {
        cells[0] = (((key >> 29).wrapping_add(5).wrapping_sub(near.key >> 29)) & 3) as i32 - 1;
    }
    let (a, b) = (key_fraction(key), key_fraction(near.key));
    let mut d2 = 0.0;
    for k in 0..3 {
        let d = cells[k] as f32 + (a[k] - b[k]) as f32 / KEY_STEPS[k] as f32;
        let least = (d.abs() - near.slack[k]).max(0.0) * near.edge[k];
        d2 += least * least;
    }
    d2 <= near.reach * near.reach
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::generate::splitmix64;

    fn uniform(seed: &mut u64) -> f64 {
        *seed = splitmix64(*seed);
        (*seed >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Pairs at random directions and distances of 0.9 to 1.5 times the reach (half within 0.2 % of it), on grids
    /// far from and near the origin, with and without periodic axes of few cells: the keys pass every pair that
    /// `apart` cannot tell apart by the high parts (a search of every candidate's position would read it) and rule
    /// out every pair beyond 1.01 times their bound (r_i + the largest radius + the skin) and their slack (which
    /// grows with |position| / cell edge, as the positions' low parts do), on grids without periodic axes of fewer
    /// than four cells.
    #[test]
    fn the_keys_rule_out_no_pair_within_reach_and_the_far_ones() {
        let mut seed = 7;
        for (origin, edge, dims, wraps) in [
            ([0.0f32, 0.0, 0.0], 1.1e-3f32, [40u32, 40, 60], [false; 3]),
            ([-3.7, 12.1, 0.4], 2.3e-3, [300, 20, 9], [false; 3]),
            ([512.0, -900.0, 77.0], 0.05, [64, 64, 64], [false; 3]),
            ([0.0, 0.0, 0.0], 1.0e-3, [8, 3, 2], [true, true, true]),
        ] {
            let (r_max, skin) = (0.45 * edge, 0.1 * edge);
            let params = GpuParams {
                grid_dims: glam::UVec4::new(dims[0], dims[1], dims[2], dims.iter().product()),
                grid_origin: glam::Vec3::from_array(origin).extend(1.0 / edge),
                grid_inv: glam::Vec3::splat(1.0 / edge).extend(r_max + skin),
                ..Default::default()
            };
            let cell = |p: [f32; 3]| {
                [0, 1, 2].map(|k| ((p[k] - origin[k]) * params.grid_inv[k]).floor() as i32)
            };
            let slack = |near: &Near| -> f64 {
                (0..3).map(|k| (near.slack[k] * near.edge[k]) as f64).sum()
            };
            let (mut within, mut far, mut far_ruled_out) = (0, 0, 0);
            for _ in 0..200_000 {
                let ri = (r_max as f64) * (0.3 + 0.7 * uniform(&mut seed));
                // Half the partners of the largest radius: at the keys' bound.
                let rj = (r_max as f64)
                    * (0.3 + 0.7 * uniform(&mut seed)).max(uniform(&mut seed).round());
                let reach = ri + rj + skin as f64;
                let a: [f64; 3] = [0, 1, 2].map(|k| {
                    origin[k] as f64
                        + (1.0 + (dims[k] as f64 - 2.0).max(0.0) * uniform(&mut seed)) * edge as f64
                });
                let (z, phi) = (
                    2.0 * uniform(&mut seed) - 1.0,
                    std::f64::consts::TAU * uniform(&mut seed),
                );
                let dir = [
                    (1.0 - z * z).sqrt() * phi.cos(),
                    (1.0 - z * z).sqrt() * phi.sin(),
                    z,
                ];
                // Half the pairs within 0.2 % of the reach, where the keys' margins are all that is left.
                let u = uniform(&mut seed);
                let dist = reach
                    * if uniform(&mut seed) < 0.5 {
                        0.998 + 0.004 * u
                    } else {
                        0.9 + 0.6 * u
                    };
                let pi = a.map(|x| x as f32);
                let pj = [0, 1, 2].map(|k| (a[k] + dir[k] * dist) as f32);
                let (ci, cj) = (cell(pi), cell(pj));
                if (0..3).any(|k| {
                    cj[k] < 0 || cj[k] >= dims[k] as i32 || ci[k] < 0 || ci[k] >= dims[k] as i32
                }) {
                    continue;
                }
                let o = [0, 1, 2].map(|k| cj[k] - ci[k]);
                if o.iter().any(|d| d.abs() > 1) {
                    // Not among the 27 cells the search visits.
                    continue;
                }
                let near = Near::of([pi[0], pi[1], pi[2], ri as f32], &params, wraps);
                let key = search_key(pj, &params);
                let passes = key_near(&near, key, o);
                assert_eq!(
                    passes,
                    key_near(&near, key, [KEY_ROW, o[1], o[2]]),
                    "a row's cell told by the key"
                );
                let d32: f64 = (0..3)
                    .map(|k| ((pj[k] - pi[k]) as f64).powi(2))
                    .sum::<f64>()
                    .sqrt();
                // Where `apart` (`shared/params.wgsl`) cannot tell the pair apart by the high parts, the search
                // reads the positions: the keys must pass it.
                let reach32 = ri as f32 + rj as f32 + skin;
                let least: f32 = (0..3)
                    .map(|k| {
                        let low = (pi[k].abs() + pj[k].abs()) * 9.536_743e-7;
                        ((pj[k] - pi[k]).abs() - low).max(0.0).powi(2)
                    })
                    .sum();
                if least <= (reach32 * 1.000_244_1).powi(2) {
                    within += 1;
                    assert!(
                        passes,
                        "grid at {origin:?}: a pair {d32:e} apart, reach {reach:e}, ruled out"
                    );
                } else if d32 > 1.01 * (ri + (r_max + skin) as f64) + slack(&near)
                    && !wraps.iter().zip(dims).any(|(&w, d)| w && d < 4)
                {
                    far += 1;
                    far_ruled_out += usize::from(!passes);
                }
            }
            assert!(within > 10_000, "{within} pairs within reach");
            if !wraps.iter().any(|&w| w) {
                assert_eq!(
                    far_ruled_out, far,
                    "grid at {origin:?}: the pairs beyond 1.01 times the bound"
                );
                assert!(far > 2_000, "{far} far pairs");
            }
        }
    }
}
