//! The reference engine with its spheres stored along a Morton curve of their positions, so that partners in
//! contact sit near each other in memory; every output stays in the scene's numbering. Wraps `cpu::CpuEngine`.
//!
//! From `RENUMBER_FROM` spheres up, the state outgrows the caches and the gathers of a partner's state (the
//! contact passes, the per-sphere sums, the neighbour build) miss them when neighbours are far apart in the
//! scene's numbering. As LAMMPS's `atom_modify sort`, the order is remade every `RESORT_EVERY` steps, for
//! flowing scenes. Clump members keep their places (a clump's members are contiguous at the end).
use crate::Vec3;
use crate::cpu::CpuEngine;
use crate::engine::{ContactRow, Engine, EngineError, Observation, Partner};
use crate::engine::{CpuState, EngineState};
use crate::scene::Scene;

/// Scenes with at least this many spheres are renumbered (`engine_for`). Their per-sphere state (about 240 B a
/// sphere, `cpu::BYTES_PER_SPHERE`) is then 48 MB or more, past the 32 MiB last-level cache of the machines
/// measured. On the lattice-ordered benchmark bed (2 threads, BENCHMARKS.md) the Morton order gave 0.78-0.97 of
/// the scene's order at 1e5 (one round in four 1.21), 0.80-1.10 at 1.5e5 and 1.26-1.57 at 2.1e5.
pub const RENUMBER_FROM: usize = 200_000;

/// Bytes more per sphere when renumbered: the order and its inverse.
pub const BYTES_PER_SPHERE: usize = 2 * std::mem::size_of::<u32>();

/// Steps between two orderings (as LAMMPS's default `atom_modify sort 1000`).
pub const RESORT_EVERY: u64 = 1000;

/// The reference engine for a scene, built by `build` (`CpuEngine::new`, or `unspecialised`): renumbered from
/// `RENUMBER_FROM` spheres up.
pub fn engine_for(scene: &Scene, build: fn(&Scene) -> CpuEngine) -> Box<dyn Engine> {
    if scene.spheres.len() >= RENUMBER_FROM {
        Box::new(Renumbered::new(scene, build, RESORT_EVERY))
    } else {
        Box::new(build(scene))
    }
}

/// Spread the low 21 bits of `v` to every third bit (bit k to bit 3k).
fn spread(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | x << 32) & 0x001f_0000_0000_ffff;
    x = (x | x << 16) & 0x001f_0000_ff00_00ff;
    x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
    x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
    x = (x | x << 2) & 0x1249_2492_4924_9249;
    x
}

/// The Morton code of a lattice cell (21 bits per axis).
pub fn morton_code(cell: [u64; 3]) -> u64 {
    spread(cell[0]) | spread(cell[1]) << 1 | spread(cell[2]) << 2
}

/// The first `free` of `positions` ordered by the Morton code of their cell in a lattice of spacing `spacing`
/// (ties by index), then the rest in place: `order[k]` is the index of the sphere to store k-th.
pub fn morton_order(positions: &[[f64; 3]], free: usize, spacing: f64) -> Vec<u32> {
    let free = free.min(positions.len());
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in &positions[..free] {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    // A lattice of at most 2^21 cells an axis.
    let top = ((1u64 << 21) - 1) as f64;
    let extent = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max);
    let h = spacing.max(extent / top);
    let mut keyed: Vec<(u64, u32)> = positions[..free]
        .iter()
        .enumerate()
        .map(|(k, p)| {
            // `as` saturates: a non-finite coordinate lands in cell 0, not outside the lattice.
            let cell = [0, 1, 2].map(|a| (((p[a] - lo[a]) / h).floor().clamp(0.0, top)) as u64);
            (morton_code(cell), k as u32)
        })
        .collect();
    keyed.sort_unstable();
    keyed
        .into_iter()
        .map(|(_, k)| k)
        .chain(free as u32..positions.len() as u32)
        .collect()
}

/// `order`'s inverse: `rank[order[k]] = k`.
fn inverse(order: &[u32]) -> Vec<u32> {
    let mut rank = vec![0u32; order.len()];
    for (k, &s) in order.iter().enumerate() {
        rank[s as usize] = k as u32;
    }
    rank
}

/// Whether `order` numbers `n` spheres: a permutation of them that leaves those from `free` on in place.
fn is_order(order: &[u32], n: usize, free: usize) -> bool {
    let mut seen = vec![false; n];
    order.len() == n
        && order.iter().enumerate().all(|(k, &s)| {
            let s = s as usize;
            let fresh = s < n && !seen[s] && (k < free || s == k);
            if s < n {
                seen[s] = true;
            }
            fresh
        })
}

/// Sphere k's value moved to `map[k]` in place, cycle by cycle (`rows` empty, as the periodic images without a
/// periodic cell, or one per sphere): no second copy (an observation's rows are 104 B a sphere).
fn scatter_in_place<T: Copy>(rows: &mut [T], map: &[u32]) {
    let mut placed = vec![false; rows.len()];
    for start in 0..rows.len() {
        if placed[start] {
            continue;
        }
        // Carry the row that belongs at `to` there, picking up the one it displaces, until the cycle closes.
        let mut carried = rows[start];
        let mut to = map[start] as usize;
        placed[start] = true;
        while to != start {
            std::mem::swap(&mut carried, &mut rows[to]);
            placed[to] = true;
            to = map[to] as usize;
        }
        rows[start] = carried;
    }
}

/// A state with sphere i renamed `map[i]` (`relabel_in_place` on a copy).
pub fn relabel(st: &CpuState, map: &[u32]) -> CpuState {
    let mut out = st.clone();
    relabel_in_place(&mut out, map);
    out
}

/// Sphere i of `st` renamed `map[i]`, in place: no second copy of the contacts is held (the state of 1e7 spheres is
/// gigabytes, and the order is remade every `RESORT_EVERY` steps). A contact or bond whose bodies change order
/// (i < j is kept) has its shear force, rolling moment and bond moment on the other body, so they change sign;
/// lists are re-sorted as the engine keeps them: contacts and bonds by (i, j), wall and mesh contacts by sphere
/// (stable: a sphere's mesh contacts keep their order), the rolling moments beside their contacts (left as they
/// are where their count does not match the contacts', which `CpuEngine::restore_state` refuses).
pub fn relabel_in_place(st: &mut CpuState, map: &[u32]) {
    let m = |i: u32| map[i as usize];
    let neg = |v: &mut [f64; 3]| v.iter_mut().for_each(|x| *x = -*x);
    let (np, nw, nm) = (
        st.contacts.len(),
        st.wall_contacts.len(),
        st.mesh_contacts.len(),
    );
    let mut rolling: &mut [[f64; 3]] = if st.rolling.len() == np + nw + nm {
        &mut st.rolling
    } else {
        &mut []
    };
    for (k, c) in st.contacts.iter_mut().enumerate() {
        let (a, b) = (m(c.i), m(c.j));
        (c.i, c.j) = (a.min(b), a.max(b));
        if a > b {
            neg(&mut c.shear);
            if let Some(r) = rolling.get_mut(k) {
                neg(r);
            }
        }
    }
    st.wall_contacts
        .iter_mut()
        .for_each(|c| c.sphere = m(c.sphere));
    st.mesh_contacts
        .iter_mut()
        .for_each(|c| c.sphere = m(c.sphere));
    // Pair keys are unique, so an unstable sort gives the one order.
    sort_beside(
        &mut st.contacts,
        take_front(&mut rolling, np),
        |c| (c.i, c.j),
        true,
    );
    sort_beside(
        &mut st.wall_contacts,
        take_front(&mut rolling, nw),
        |c| c.sphere,
        false,
    );
    sort_beside(&mut st.mesh_contacts, rolling, |c| c.sphere, false);
    for r in &mut st.bonds {
        let (a, b) = (m(r.i), m(r.j));
        if a > b {
            // The shear force and moment on the other body.
            neg(&mut r.shear);
            neg(&mut r.moment);
        }
        (r.i, r.j) = (a.min(b), a.max(b));
    }
    st.bonds.sort_unstable_by_key(|b| (b.i, b.j));
    scatter_in_place(&mut st.position, map);
    scatter_in_place(&mut st.velocity, map);
    scatter_in_place(&mut st.spin, map);
    scatter_in_place(&mut st.image, map);
    scatter_in_place(&mut st.neighbour_positions, map);
}

/// The first `len` of `rest` (none where `rest` is empty), `rest` left with the others.
fn take_front<'a>(rest: &mut &'a mut [[f64; 3]], len: usize) -> &'a mut [[f64; 3]] {
    let all = std::mem::take(rest);
    let (head, tail) = all.split_at_mut(if all.is_empty() { 0 } else { len });
    *rest = tail;
    head
}

/// Sort `items` by `key` (stably unless the keys are `unique`), and `beside` (their rolling moments: as many, or
/// none) into the same order.
fn sort_beside<T: Copy, K: Ord>(
    items: &mut Vec<T>,
    beside: &mut [[f64; 3]],
    key: impl Fn(&T) -> K,
    unique: bool,
) {
    if beside.is_empty() {
        if unique {
            items.sort_unstable_by_key(key);
        } else {
            items.sort_by_key(key);
        }
        return;
    }
    let mut by: Vec<u32> = (0..items.len() as u32).collect();
    if unique {
        by.sort_unstable_by_key(|&k| key(&items[k as usize]));
    } else {
        by.sort_by_key(|&k| key(&items[k as usize]));
    }
    *items = by.iter().map(|&k| items[k as usize]).collect();
    let moved: Vec<[f64; 3]> = by.iter().map(|&k| beside[k as usize]).collect();
    beside.copy_from_slice(&moved);
}

/// The sphere of an engine error in the scene's numbering (`order[k]`: the scene index of stored sphere k).
fn scene_error(mut e: EngineError, order: &[u32]) -> EngineError {
    if let Some(sphere) = e.sphere_mut()
        && let Some(&s) = order.get(*sphere)
    {
        *sphere = s as usize;
    }
    e
}

/// `CpuEngine` with its spheres stored in Morton order (see the module's text).
pub struct Renumbered {
    inner: CpuEngine,
    /// `order[k]`: the scene index of stored sphere k; `rank` its inverse.
    order: Vec<u32>,
    rank: Vec<u32>,
    /// Spheres that may move in the order (those before the first clump member).
    free: usize,
    /// The lattice spacing of the Morton code: a neighbour-list cell (largest diameter plus the skin).
    spacing: f64,
    /// Steps between orderings (0: never again).
    every: u64,
    /// A failed re-ordering at the end of a step, reported by the next `step_one`.
    failed: Option<String>,
}

impl Renumbered {
    /// The engine `build` makes for `scene`, its spheres stored in the Morton order of their start positions;
    /// re-ordered every `every` steps (0: never).
    pub fn new(scene: &Scene, build: fn(&Scene) -> CpuEngine, every: u64) -> Self {
        let (free, spacing) = Self::lattice(scene);
        let positions: Vec<[f64; 3]> = scene
            .spheres
            .iter()
            .map(|b| [b.position.x, b.position.y, b.position.z])
            .collect();
        let order = morton_order(&positions, free, spacing);
        Self::arranged(scene, build, order, (free, spacing), every)
    }

    /// The spheres that may move in the order (those before the first clump member) and the Morton lattice's
    /// spacing: a neighbour-list cell (their largest diameter plus the skin).
    fn lattice(scene: &Scene) -> (usize, f64) {
        let free = scene
            .clumps
            .iter()
            .map(|c| c.first)
            .min()
            .unwrap_or(scene.spheres.len());
        let largest = scene.spheres[..free]
            .iter()
            .map(|b| b.radius)
            .fold(0.0, f64::max);
        (free, 2.0 * largest + scene.skin)
    }

    /// The engine with the spheres stored in a given order (`order[k]`: the scene index of stored sphere k), which
    /// must be a permutation that leaves clump members in place. Tests use it to reverse the order.
    pub fn with_order(
        scene: &Scene,
        build: fn(&Scene) -> CpuEngine,
        order: Vec<u32>,
        every: u64,
    ) -> Result<Self, String> {
        let lattice = Self::lattice(scene);
        if !is_order(&order, scene.spheres.len(), lattice.0) {
            return Err(
                "not an order of the scene's spheres that keeps clump members in place".into(),
            );
        }
        Ok(Self::arranged(scene, build, order, lattice, every))
    }

    /// `with_order` for an order known to be one, with the scene's `lattice`.
    fn arranged(
        scene: &Scene,
        build: fn(&Scene) -> CpuEngine,
        order: Vec<u32>,
        (free, spacing): (usize, f64),
        every: u64,
    ) -> Self {
        Renumbered {
            inner: build(&scene.clone().renumbered(&order)),
            rank: inverse(&order),
            order,
            free,
            spacing,
            every,
            failed: None,
        }
    }

    /// The stored order (`order[k]`: the scene index of stored sphere k).
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// The engine's state in the scene's numbering.
    fn scene_state(&self) -> CpuState {
        let mut st = self.inner.save_state();
        relabel_in_place(&mut st, &self.order);
        st.numbering.clone_from(&self.order);
        st
    }

    /// Store the spheres in `order` (scene indices) and continue from `st` (in the scene's numbering).
    fn arrange(&mut self, order: Vec<u32>, st: &CpuState) -> Result<(), String> {
        let take: Vec<u32> = order.iter().map(|&s| self.rank[s as usize]).collect();
        self.inner.permute_spheres(&take);
        self.rank = inverse(&order);
        self.order = order;
        let mine = CpuState {
            numbering: Vec::new(),
            ..relabel(st, &self.rank)
        };
        self.inner.restore_state(&mine)
    }

    /// Remake the order from the current positions (ties by the current order), relabelling the state once.
    fn resort(&mut self) -> Result<(), String> {
        let mut st = self.inner.save_state();
        let take = morton_order(&st.position, self.free, self.spacing);
        self.inner.permute_spheres(&take);
        self.order = take.iter().map(|&k| self.order[k as usize]).collect();
        self.rank = inverse(&self.order);
        relabel_in_place(&mut st, &inverse(&take));
        self.inner.restore_state(&st)
    }
}

impl Engine for Renumbered {
    fn step_one(&mut self) -> Result<(), EngineError> {
        if let Some(message) = self.failed.take() {
            return Err(EngineError::Renumber {
                step: self.inner.step,
                message,
            });
        }
        self.inner
            .step_one()
            .map_err(|e| scene_error(e, &self.order))
    }

    fn step_two(&mut self) {
        self.inner.step_two();
        if self.every > 0 && self.inner.step.is_multiple_of(self.every) {
            self.failed = self.resort().err();
        }
    }

    fn observe(&mut self, spheres: bool) -> Result<Observation, EngineError> {
        let mut o =
            Engine::observe(&mut self.inner, spheres).map_err(|e| scene_error(e, &self.order))?;
        scatter_in_place(&mut o.spheres, &self.order);
        Ok(o)
    }

    fn record_next_step(&mut self) {
        self.inner.record_next_step();
    }

    fn observe_only_announced(&mut self) -> Result<(), EngineError> {
        self.inner.observe_only_announced()
    }

    fn observe_next_step(&mut self) {
        self.inner.observe_next_step();
    }

    /// The rows in the order the engine gives them unrenumbered: sphere pairs by (i, j), then the plane-wall
    /// contacts and the mesh contacts, each by sphere.
    fn contacts(&mut self) -> Result<Vec<ContactRow>, EngineError> {
        let rows = Engine::contacts(&mut self.inner).map_err(|e| scene_error(e, &self.order))?;
        let name = |i: u32| self.order[i as usize];
        let (position, cell) = (&self.inner.spheres.position, self.inner.periodic);
        let (mut pairs, mut planes, mut meshes) = (Vec::new(), Vec::new(), Vec::new());
        for r in rows {
            let i = name(r.i);
            match r.partner {
                Partner::Sphere(stored_j) => {
                    let j = name(stored_j);
                    pairs.push(if i < j {
                        ContactRow {
                            i,
                            partner: Partner::Sphere(j),
                            ..r
                        }
                    } else {
                        // Body j is now the other sphere: the normal and the force on it turn round, and
                        // in a periodic cell the point moves to the image beside the new body i.
                        let d = position[stored_j as usize] - position[r.i as usize];
                        let shift = cell.map_or(Vec3::zeros(), |c| d - c.min_image(d));
                        ContactRow {
                            i: j,
                            partner: Partner::Sphere(i),
                            point: r.point + shift,
                            normal: -r.normal,
                            force: -r.force,
                            ..r
                        }
                    });
                }
                Partner::Wall(_) => planes.push(ContactRow { i, ..r }),
                Partner::Mesh(_) => meshes.push(ContactRow { i, ..r }),
            }
        }
        let j = |r: &ContactRow| match r.partner {
            Partner::Sphere(j) => j,
            _ => 0,
        };
        pairs.sort_by_key(|r| (r.i, j(r)));
        planes.sort_by_key(|r| r.i);
        meshes.sort_by_key(|r| r.i);
        pairs.extend(planes);
        pairs.extend(meshes);
        Ok(pairs)
    }

    fn label(&self) -> String {
        self.inner.label()
    }

    fn neighbour_builds(&self) -> u64 {
        self.inner.neighbour_builds
    }

    fn memory_bytes(&self) -> u64 {
        Engine::memory_bytes(&self.inner)
            + ((self.order.capacity() + self.rank.capacity()) * std::mem::size_of::<u32>()) as u64
    }

    fn save_state(&mut self) -> Result<EngineState, EngineError> {
        Ok(EngineState::Cpu(Box::new(self.scene_state())))
    }

    /// A checkpoint this engine wrote continues in the order it had (so the run goes on bit for bit); one the
    /// plain engine wrote is ordered by its positions.
    fn restore_state(&mut self, state: &EngineState) -> Result<(), String> {
        let EngineState::Cpu(st) = state else {
            return Engine::restore_state(&mut self.inner, state);
        };
        if st.position.len() != self.order.len() {
            return Err(format!(
                "the checkpoint holds {} spheres, the scene {}",
                st.position.len(),
                self.order.len()
            ));
        }
        let order = if st.numbering.is_empty() {
            morton_order(&st.position, self.free, self.spacing)
        } else if is_order(&st.numbering, self.order.len(), self.free) {
            st.numbering.clone()
        } else {
            return Err(
                "its sphere numbering (numbering) is not an order of the scene's spheres that keeps clump members in place"
                    .into(),
            );
        };
        self.arrange(order, st)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_moves_bit_k_to_bit_3k() {
        for k in 0..21 {
            assert_eq!(spread(1 << k), 1 << (3 * k), "bit {k}");
        }
        assert_eq!(spread(u64::MAX), 0x1249_2492_4924_9249);
        assert_eq!(morton_code([1, 0, 0]), 1);
        assert_eq!(morton_code([0, 1, 0]), 2);
        assert_eq!(morton_code([0, 0, 1]), 4);
        assert_eq!(morton_code([3, 3, 3]), 63);
    }

    /// A 4 x 4 x 4 lattice listed z fastest comes out x fastest within each 2 x 2 x 2 block, blocks in Morton
    /// order; a clump tail stays.
    #[test]
    fn morton_order_walks_the_lattice_block_by_block() {
        let mut p = Vec::new();
        for x in 0..4 {
            for y in 0..4 {
                for z in 0..4 {
                    p.push([x as f64, y as f64, z as f64]);
                }
            }
        }
        p.push([0.5, 0.5, 0.5]);
        let order = morton_order(&p, 64, 1.0);
        assert_eq!(order.len(), 65);
        assert_eq!(order[64], 64);
        for (k, &s) in order[..64].iter().enumerate() {
            let [x, y, z] = p[s as usize].map(|c| c as u64);
            assert_eq!(morton_code([x, y, z]), k as u64, "stored {k} is sphere {s}");
        }
    }

    #[test]
    fn relabel_and_its_inverse_give_the_state_back() {
        use crate::engine::{BondRecord, PairHistory, WallHistory};
        let pair = |i, j, shear, energy| PairHistory {
            i,
            j,
            shear,
            energy,
        };
        let wall = |sphere, wall, shear, energy| WallHistory {
            sphere,
            wall,
            shear,
            energy,
        };
        let st = CpuState {
            step: 7,
            position: vec![[0.0; 3], [1.0; 3], [2.0; 3]],
            velocity: vec![[0.1; 3], [1.1; 3], [2.1; 3]],
            spin: vec![[0.2; 3], [1.2; 3], [2.2; 3]],
            contacts: vec![
                pair(0, 1, [1.0, 2.0, 3.0], 0.5),
                pair(1, 2, [4.0, 5.0, 6.0], 0.25),
            ],
            wall_contacts: vec![wall(0, 0, [7.0; 3], 0.1), wall(2, 1, [8.0; 3], 0.2)],
            rolling: vec![[1.0; 3], [2.0; 3], [3.0; 3], [4.0; 3]],
            bonds: vec![BondRecord {
                i: 0,
                j: 2,
                normal: -9.0,
                shear: [1.0, 0.0, 0.0],
                moment: [2.0, 0.0, 0.0],
                ..BondRecord::default()
            }],
            ..CpuState::default()
        };
        let map = [2, 0, 1];
        let there = relabel(&st, &map);
        // Pair (0, 1) becomes (2, 0): stored as (0, 2) with its shear and rolling moment turned round.
        assert_eq!(there.contacts[0], pair(0, 1, [4.0, 5.0, 6.0], 0.25));
        assert_eq!(there.contacts[1], pair(0, 2, [-1.0, -2.0, -3.0], 0.5));
        assert_eq!(there.rolling[..2], [[2.0; 3], [-1.0; 3]]);
        assert_eq!(
            there.wall_contacts,
            vec![wall(1, 1, [8.0; 3], 0.2), wall(2, 0, [7.0; 3], 0.1)]
        );
        assert_eq!(there.rolling[2..], [[4.0; 3], [3.0; 3]]);
        assert_eq!(there.position[2], [0.0; 3]);
        // Bond (0, 2) becomes (2, 1): (1, 2), its normal force kept, shear and moment turned round.
        let b = &there.bonds[0];
        assert_eq!(
            (b.i, b.j, b.normal, b.shear, b.moment),
            (1, 2, -9.0, [-1.0, 0.0, 0.0], [-2.0, 0.0, 0.0])
        );
        assert_eq!(relabel(&there, &inverse(&map)), st);
    }
}
