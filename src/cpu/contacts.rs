//! Stage `contacts` of the reference engine: the Verlet list, contact detection with history carried over by
//! partner id (sphere pairs in `contacts_pairs`, plane walls here), and the contact types. GPU twin:
//! `shaders/contacts.wgsl`; the per-sphere sums are stage `forces` (`cpu/forces.rs`).
//!
//! Contacts are found and their forces computed in fixed chunks in parallel (each contact owns its history; a
//! sphere pair's force comes with its detection) and then summed per sphere in contact order (`forces`), so
//! results do not depend on the number of threads.
use super::contacts_pairs::*;
use super::{CHUNK, ContactStats, CpuEngine, Spheres};
use crate::Vec3;
use crate::physics::PairLaw;
use crate::physics::bond::BondKind;
use crate::physics::contact::{
    ContactGeometry, ContactOutcome, ContactState, contact_force, rolling_resistance,
};
use crate::physics::contact_lanes::{LinearLaw, V3x4};
use crate::physics::motion::{WallMotion, WallPose, wall_pose};
use rayon::prelude::*;
use wide::f64x4;

/// A plane wall at the current step: its plane at t = 0, its motion and where that puts it now.
#[derive(Clone, Copy, Debug)]
pub struct WallState {
    pub origin: Vec3,
    pub origin_normal: Vec3,
    pub motion: WallMotion,
    pub point: Vec3,
    pub normal: Vec3,
    pub pose: WallPose,
    /// A servo wall's displacement along its normal so far and its velocity this step (`cpu::servo`); zero for
    /// other walls.
    pub servo_offset: f64,
    pub servo_velocity: f64,
}

impl WallState {
    pub fn new(origin: Vec3, normal: Vec3, motion: WallMotion) -> Self {
        let pose = wall_pose(&motion, origin, normal, 0.0);
        WallState {
            origin,
            origin_normal: normal,
            motion,
            point: pose.point,
            normal: pose.normal,
            pose,
            servo_offset: 0.0,
            servo_velocity: 0.0,
        }
    }

    /// Move to time t: the prescribed motion plus the servo's displacement and velocity along the normal.
    pub fn at(&mut self, t: f64) {
        let n = self.origin_normal;
        self.pose = wall_pose(&self.motion, self.origin + n * self.servo_offset, n, t);
        self.pose.velocity += n * self.servo_velocity;
        self.point = self.pose.point;
        self.normal = self.pose.normal;
    }
}

/// What one contact did this step, kept for the sums and the bookkeeping after integration (its energies go
/// straight into the totals: `ContactEnergy`).
#[derive(Clone, Copy, Debug, Default)]
pub struct ContactRecord {
    /// Unit normal from body i to body j.
    pub normal: Vec3,
    pub overlap: f64,
    /// Force on j (i gets the opposite).
    pub force: Vec3,
    pub normal_force: f64,
    pub viscous_force: Vec3,
    pub sliding: bool,
}

/// The energies of one contact this step: stored in its springs after the step, and lost by sliding in it.
#[derive(Clone, Copy, Debug, Default)]
pub struct ContactEnergy {
    pub strain: f64,
    pub slip: f64,
    /// The part of `strain` in the springs the history keeps (shear and rolling): released if the contact breaks.
    pub shear_strain: f64,
}

impl ContactEnergy {
    /// The springs' energies and the slip of a contact's force law; `ContactRecord::roll` adds its rolling spring's.
    pub(super) fn of(out: &ContactOutcome) -> Self {
        ContactEnergy {
            strain: out.strain_energy,
            slip: out.slip_energy,
            shear_strain: out.shear_strain_energy,
        }
    }
}

impl ContactRecord {
    pub(super) fn new(normal: Vec3, overlap: f64, out: &ContactOutcome) -> Self {
        ContactRecord {
            normal,
            overlap,
            force: out.force_on_j,
            normal_force: out.normal_force,
            viscous_force: out.viscous_force,
            sliding: out.sliding,
        }
    }

    /// The distance from the centre of a sphere of this radius to the contact point, midway through the overlap
    /// (for a wall contact, its sphere's).
    #[inline(always)]
    pub fn arm(&self, radius: f64) -> f64 {
        radius - 0.5 * self.overlap
    }

    /// Add the rolling-resistance spring of the contact (body j's spin `wj` relative to body i's `wi`), whose
    /// moment on j (`rolling`, the history) is updated in place, and its energies to `energy`; `None`: the scene
    /// has none.
    #[allow(
        clippy::too_many_arguments,
        reason = "the rolling law's inputs, as `physics::contact::rolling_resistance` takes them"
    )]
    pub(super) fn roll(
        &self,
        energy: &mut ContactEnergy,
        law: &PairLaw,
        out: &ContactOutcome,
        rolling: Option<&mut Vec3>,
        (wi, wj): (Vec3, Vec3),
        twist: f64,
        r_star: f64,
        dt: f64,
    ) {
        let Some(moment) = rolling else {
            return;
        };
        if law.rolling_friction <= 0.0 {
            *moment = Vec3::zeros();
            return;
        }
        let r = rolling_resistance(
            *moment,
            self.normal,
            twist,
            (wj - wi) * dt,
            out.shear_stiffness,
            r_star,
            law.rolling_friction,
            out.elastic_force,
        );
        *moment = r.moment;
        energy.strain += r.strain_energy;
        energy.shear_strain += r.strain_energy;
        energy.slip += r.slip_energy;
    }
}

/// A sphere–sphere contact (i < j) with its history: what carries over to the next step (and into checkpoints).
/// What it did this step is beside it, in `CpuEngine::contact_records` (the same order): the next step's merge
/// reads only these 40 bytes of each previous contact.
#[derive(Clone, Copy, Debug, Default)]
pub struct Contact {
    pub i: u32,
    pub j: u32,
    pub state: ContactState,
    /// The energy of the springs in `state` and the rolling moment (`ContactEnergy::shear_strain`): released if
    /// the contact breaks.
    pub shear_strain_energy: f64,
}

/// Wall contacts per parallel task of their forces: a box of spheres has a few thousand, so `CHUNK` would
/// leave them on one thread.
pub(super) const WALL_CHUNK: usize = 256;

/// `WallContact::mesh` of a plane wall's contact.
pub const NO_MESH: u32 = u32::MAX;

/// A sphere–wall contact; the wall plays body i, the sphere body j.
#[derive(Clone, Copy, Debug, Default)]
pub struct WallContact {
    pub sphere: u32,
    /// The wall, or for a mesh contact the plane through its closest point (`CpuEngine::walls` after the plane
    /// walls, made anew each step).
    pub wall: u32,
    /// For a mesh contact the mesh and triangle; `NO_MESH` for a plane wall.
    pub mesh: u32,
    pub triangle: u32,
    pub state: ContactState,
    /// As `Contact::shear_strain_energy`.
    pub shear_strain_energy: f64,
    pub record: ContactRecord,
}

/// A contact list sorted by key, as the history of the previous step.
pub(super) trait Keyed {
    fn key(&self) -> (u32, u32);
    fn state(&self) -> ContactState;
    fn shear_strain_energy(&self) -> f64;
}

impl Keyed for Contact {
    fn key(&self) -> (u32, u32) {
        (self.i, self.j)
    }
    fn state(&self) -> ContactState {
        self.state
    }
    fn shear_strain_energy(&self) -> f64 {
        self.shear_strain_energy
    }
}

impl Keyed for WallContact {
    fn key(&self) -> (u32, u32) {
        (self.sphere, self.wall)
    }
    fn state(&self) -> ContactState {
        self.state
    }
    fn shear_strain_energy(&self) -> f64 {
        self.shear_strain_energy
    }
}

/// Merges the new contacts (visited in key order) with the previous ones.
pub(super) struct Carry<'a, T> {
    pub(super) old: &'a [T],
    pub(super) next: usize,
}

impl<'a, T: Keyed> Carry<'a, T> {
    pub(super) fn new(old: &'a [T]) -> Self {
        Carry { old, next: 0 }
    }

    /// The history of contact `key` if it existed last step, else a fresh one; contacts passed over have broken
    /// and add their shear-spring energy to `released`.
    pub(super) fn take(
        &mut self,
        key: (u32, u32),
        released: &mut f64,
    ) -> (ContactState, Option<usize>) {
        while self.next < self.old.len() && self.old[self.next].key() < key {
            *released += self.old[self.next].shear_strain_energy();
            self.next += 1;
        }
        if self.next < self.old.len() && self.old[self.next].key() == key {
            self.next += 1;
            (self.old[self.next - 1].state(), Some(self.next - 1))
        } else {
            (ContactState::default(), None)
        }
    }

    /// The contacts left over have broken.
    pub(super) fn finish(self, released: &mut f64) {
        *released += self.old[self.next..]
            .iter()
            .map(|c| c.shear_strain_energy())
            .sum::<f64>();
    }
}

/// What the force stage sums up.
#[derive(Clone, Copy, Debug, Default)]
pub struct ForceTotals {
    pub strain_energy: f64,
    pub slip_energy: f64,
    /// Elastic energy of the bonds that broke this step.
    pub bond_released: f64,
    /// Work of moving walls on the spheres over this step.
    pub boundary_work: f64,
    /// The dashpots' share of the dissipation that does not depend on the spheres' velocities: their forces times
    /// the moving walls' velocities and a deforming cell's flow at the contacts, times dt
    /// (`VelocityTotals::viscous` has the rest).
    pub viscous_moving: f64,
    pub stats: ContactStats,
}

impl ForceTotals {
    /// Add the totals of the contacts after these.
    pub(super) fn add(&mut self, o: &ForceTotals) {
        self.strain_energy += o.strain_energy;
        self.slip_energy += o.slip_energy;
        self.bond_released += o.bond_released;
        self.boundary_work += o.boundary_work;
        self.viscous_moving += o.viscous_moving;
        self.stats.contacts += o.stats.contacts;
        self.stats.max_overlap = self.stats.max_overlap.max(o.stats.max_overlap);
        self.stats.max_normal_force = self.stats.max_normal_force.max(o.stats.max_normal_force);
    }
}

impl CpuEngine {
    /// Rebuild the contact lists from the neighbour list, carrying each surviving contact's history (matched by
    /// partner id: both lists are sorted, so this is a merge) and dropping the history of broken contacts.
    /// Returns the shear-spring energy of the contacts that broke: sliding would have released it as the normal
    /// force vanished, so it is booked as friction loss.
    pub(crate) fn detect_contacts(&mut self) -> f64 {
        self.update_neighbours();
        std::mem::swap(&mut self.contacts, &mut self.previous_contacts);
        std::mem::swap(&mut self.rolling_moments, &mut self.previous_rolling);
        let mut released = self.pair_contacts();
        let s = &self.spheres;
        let rolling = self.rolling;

        let previous = std::mem::take(&mut self.wall_contacts);
        let previous_rolling = std::mem::take(&mut self.wall_rolling);
        // Plane-wall contacts come first, then the mesh contacts.
        let planes = previous.iter().take_while(|c| c.mesh == NO_MESH).count();
        self.walls.truncate(self.n_walls);
        let (walls, friction) = (&self.walls, self.friction);
        let old = &previous[..planes];
        let first_old = |sphere: usize| old.partition_point(|c| (c.sphere as usize) < sphere);
        // Fixed chunks of spheres in parallel, each merging the previous contacts of its spheres.
        let pieces: Vec<(Vec<WallContact>, Vec<Vec3>, f64)> = (0..s.len().div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let (start, end) = (c * CHUNK, ((c + 1) * CHUNK).min(s.len()));
                let (lo, hi) = (first_old(start), first_old(end));
                let mut carry = Carry::new(&old[lo..hi]);
                // About as many as the step before: room for those and a few more, so the lists seldom grow.
                let room = hi - lo + 64;
                let mut contacts = Vec::with_capacity(room);
                let mut moments = Vec::with_capacity(if rolling { room } else { 0 });
                let mut released = 0.0;
                // Sphere i touches wall w, with its history.
                let mut touch = |i: usize, w: usize| {
                    let (state, was) = if friction {
                        carry.take((i as u32, w as u32), &mut released)
                    } else {
                        (ContactState::default(), None)
                    };
                    if rolling {
                        moments.push(was.map_or(Vec3::zeros(), |k| previous_rolling[lo + k]));
                    }
                    contacts.push(WallContact {
                        sphere: i as u32,
                        wall: w as u32,
                        mesh: NO_MESH,
                        triangle: 0,
                        state,
                        shear_strain_energy: 0.0,
                        record: ContactRecord::default(),
                    });
                };
                if walls.len() <= 32 {
                    // Four spheres at a time: bit w of a lane's mask says it touches wall w.
                    for k in (start..end).step_by(4) {
                        let masks = walls_touched_x4(s, walls, k, end);
                        for (l, &mask) in masks.iter().enumerate() {
                            let mut m = mask;
                            while m != 0 {
                                touch(k + l, m.trailing_zeros() as usize);
                                m &= m - 1;
                            }
                        }
                    }
                } else {
                    for i in start..end {
                        for (w, wall) in walls.iter().enumerate() {
                            if touches_wall(&s.position[i], s.radius[i], wall) {
                                touch(i, w);
                            }
                        }
                    }
                }
                carry.finish(&mut released);
                (contacts, moments, released)
            })
            .collect();
        self.wall_contacts
            .reserve(pieces.iter().map(|p| p.0.len()).sum::<usize>() + 64);
        for (contacts, moments, r) in &pieces {
            self.wall_contacts.extend_from_slice(contacts);
            self.wall_rolling.extend_from_slice(moments);
            released += r;
        }
        if !self.meshes.is_empty() {
            let rolling_old = previous_rolling.get(planes..).unwrap_or(&[]);
            released += self.detect_mesh_contacts(&previous[planes..], rolling_old);
        }
        released
    }

    /// The sphere–sphere contacts of this step and their forces, from the neighbour list in fixed chunks (in
    /// parallel): each touching pair carries its history from the previous step's contact of the same key (both
    /// lists are sorted, so each chunk merges its key range) and gets its force at once. Returns the shear-spring
    /// energy of the previous contacts that broke.
    pub(super) fn pair_contacts(&mut self) -> f64 {
        let (s, laws, nm, dt, cell) = (
            &self.spheres,
            &self.laws,
            self.n_materials,
            self.dt,
            self.periodic,
        );
        let (friction, rolling) = (self.friction, self.rolling);
        let (old, old_rolling, neighbours) = (
            &self.previous_contacts,
            &self.previous_rolling,
            &self.neighbours,
        );
        // A pair glued by an intact contact bond is the bond's, not a contact (`bond_forces`).
        let glued: Vec<(u32, u32)> = self
            .bonds
            .iter()
            .filter(|b| b.intact && b.law.kind == BondKind::Contact)
            .map(|b| (b.i, b.j))
            .collect();
        // Four contacts at a time in SIMD lanes (`physics::contact_lanes`, the same bits) where the scene is one
        // material with the linear law, without a periodic cell, rolling resistance or fixed spheres.
        let lane_law = match laws[..] {
            [law] if cell.is_none() && !rolling && !s.fixed.iter().any(|&f| f) => {
                LinearLaw::of(&law)
            }
            _ => None,
        };
        let (position, radius) = (&s.position[..], &s.radius[..]);
        let touching = |&(i, j): &(u32, u32)| {
            let (a, b) = (i as usize, j as usize);
            let reach = radius[a] + radius[b];
            let d = position[b] - position[a];
            let d = cell.map_or(d, |c| c.min_image(d));
            // `&`, not `&&`: no branch on whether the pair touches (about every other one does).
            (d.norm_squared() < reach * reach)
                & (glued.is_empty() || glued.binary_search(&(i, j)).is_err())
        };
        // Pass one marks the touching pairs and counts each chunk's, so that pass two writes them in place.
        let mut marks = std::mem::take(&mut self.touching);
        marks.clear();
        marks.resize(neighbours.len(), false);
        let counts: Vec<usize> = neighbours
            .par_chunks(CHUNK)
            .zip(marks.par_chunks_mut(CHUNK))
            .map(|(pairs, marks)| {
                let mut count = 0;
                for (p, m) in pairs.iter().zip(marks.iter_mut()) {
                    *m = touching(p);
                    count += *m as usize;
                }
                count
            })
            .collect();
        let total: usize = counts.iter().sum();
        let mut contacts = std::mem::take(&mut self.contacts);
        let mut records = std::mem::take(&mut self.contact_records);
        let mut moments = std::mem::take(&mut self.rolling_moments);
        contacts.clear();
        contacts.reserve(total);
        records.clear();
        records.reserve(total);
        moments.clear();
        moments.resize(if rolling { total } else { 0 }, Vec3::zeros());
        let slots = split_by(
            &mut contacts.spare_capacity_mut()[..total],
            counts.iter().copied(),
        );
        let record_slots = split_by(
            &mut records.spare_capacity_mut()[..total],
            counts.iter().copied(),
        );
        let moment_slots = split_by(
            &mut moments,
            counts.iter().map(|&n| if rolling { n } else { 0 }),
        );
        let mut pair_totals = ForceTotals::default();
        let mut pair_chunks = std::mem::take(&mut self.previous_pair_chunks);
        pair_chunks.clear();
        let old_chunks = std::mem::take(&mut self.pair_chunks);
        let mut start = 0;
        let pass = PassTwo {
            s,
            laws,
            nm,
            dt,
            cell,
            friction,
            rolling,
            old,
            old_rolling,
            old_chunks: &old_chunks,
            neighbours,
            lane_law,
        };
        #[cfg(target_arch = "x86_64")]
        let avx512 = self.avx512;
        let released: f64 = neighbours
            .par_chunks(CHUNK)
            .zip(marks.par_chunks(CHUNK))
            .zip(slots.into_par_iter())
            .zip(record_slots.into_par_iter())
            .zip(moment_slots.into_par_iter())
            .enumerate()
            .map(|(c, ((((pairs, marks), out), out_records), out_moments))| {
                #[cfg(target_arch = "x86_64")]
                if avx512 {
                    // SAFETY: `has_avx512` found every feature `pass_two_avx512` is compiled for.
                    return unsafe {
                        pass_two_avx512(&pass, c, pairs, marks, out, out_records, out_moments)
                    };
                }
                pass.chunk(c, pairs, marks, out, out_records, out_moments)
            })
            .collect::<Vec<(f64, ForceTotals, u32)>>()
            .iter()
            .zip(&counts)
            .fold(0.0, |sum, ((released, totals, max_j), count)| {
                pair_totals.add(totals);
                // Where the chunk's contacts start, and their largest body j (`SphereSums::add_contacts`).
                pair_chunks.push((start, *max_j));
                start += count;
                sum + released
            });
        // SAFETY: pass two wrote every one of the `total` slots of both: each chunk as many as pass one counted in
        // it.
        unsafe {
            contacts.set_len(total);
            records.set_len(total);
        }
        self.pair_totals = pair_totals;
        self.contacts = contacts;
        self.contact_records = records;
        self.pair_chunks = pair_chunks;
        self.previous_pair_chunks = old_chunks;
        self.rolling_moments = moments;
        self.touching = marks;
        // No neighbours: every previous contact broke.
        if neighbours.is_empty() {
            let mut all = 0.0;
            Carry::new(&self.previous_contacts[..]).finish(&mut all);
            return all;
        }
        released
    }

    /// Verlet neighbour list: all pairs closer than r_i + r_j + skin, rebuilt from the cell grid when a sphere has
    /// moved more than skin/2 since the last build, so no contact can be missed (skin 0: rebuilt every step).
    pub(super) fn update_neighbours(&mut self) {
        let s = &self.spheres;
        let half = 0.5 * self.skin;
        let cell = self.periodic;
        // Step two tested the positions as it moved them, unless something moved them after.
        let moved = self.moved_past_skin.take();
        let stale = self.reference_positions.len() != s.len()
            || self.skin == 0.0
            || moved.unwrap_or_else(|| {
                s.position
                    .par_iter()
                    .zip(&self.reference_positions)
                    .any(|(p, q)| {
                        cell.map_or(p - q, |c| c.min_image(p - q)).norm_squared() > half * half
                    })
            });
        if stale {
            self.reference_positions.clone_from(&s.position);
            self.build_neighbours();
            self.neighbour_step = self.step;
        }
    }

    /// The Verlet list of the positions in `reference_positions` (those it is built at: the current ones, or a
    /// checkpoint's, so that a resumed run has the list the run had, and sums its energies in the same chunks).
    pub(crate) fn build_neighbours(&mut self) {
        let (p, r) = (&self.reference_positions, &self.spheres.radius);
        self.grid.rebuild(p, r, self.skin);
        self.grid.pairs_into(p, r, self.skin, &mut self.neighbours);
        // Members of one clump never touch each other.
        if !self.clump_of.is_empty() {
            let of = &self.clump_of;
            self.neighbours.retain(|&(i, j)| {
                let c = of[i as usize];
                c == u32::MAX || c != of[j as usize]
            });
        }
        self.neighbour_builds += 1;
    }
}

/// Whether a sphere at `p` of radius `r` reaches the plane of `wall` (its side of the normal, at most r from it).
#[inline(always)]
pub(super) fn touches_wall(p: &Vec3, r: f64, wall: &WallState) -> bool {
    (p - wall.point).dot(&wall.normal) < r
}

/// `touches_wall` for the spheres `k..k + 4` (those before `end`; the other lanes repeat the last and get no
/// bits) against every wall (at most 32), lane by lane (the same bits): bit w of a lane's mask is wall w.
#[inline(always)]
pub(super) fn walls_touched_x4(s: &Spheres, walls: &[WallState], k: usize, end: usize) -> [u32; 4] {
    let at = |l: usize| (k + l).min(end - 1);
    let p = V3x4::gather([
        s.position[at(0)],
        s.position[at(1)],
        s.position[at(2)],
        s.position[at(3)],
    ]);
    let r = f64x4::new([
        s.radius[at(0)],
        s.radius[at(1)],
        s.radius[at(2)],
        s.radius[at(3)],
    ]);
    let mut masks = [0u32; 4];
    for (w, wall) in walls.iter().enumerate() {
        let hit = (p - V3x4::splat(wall.point))
            .dot(V3x4::splat(wall.normal))
            .simd_lt(r)
            .to_bitmask();
        for (l, m) in masks.iter_mut().enumerate() {
            *m |= ((hit >> l) & 1) << w;
        }
    }
    // Lanes past `end` repeat the last sphere: no contacts of theirs.
    for m in masks.iter_mut().skip(end - k) {
        *m = 0;
    }
    masks
}

/// One sphere–wall contact at this step (the wall is body i: its velocity at the contact point, its spin); its
/// energies.
pub(super) fn wall_contact(
    s: &Spheres,
    law: &PairLaw,
    wall: &WallState,
    i: usize,
    (state, rolling, record): (&mut ContactState, Option<&mut Vec3>, &mut ContactRecord),
    dt: f64,
) -> ContactEnergy {
    let n = wall.normal;
    let overlap = s.radius[i] - (s.position[i] - wall.point).dot(&n);
    let arm = s.radius[i] - 0.5 * overlap;
    let u = relative_velocity(
        wall.pose.velocity_at(s.position[i] - n * arm),
        Vec3::zeros(),
        s.velocity[i],
        s.spin[i],
        n,
        0.0,
        arm,
    );
    let geo = ContactGeometry {
        normal: n,
        overlap,
        relative_velocity: u,
        twist: 0.5 * (s.spin[i] + wall.pose.spin).dot(&n) * dt,
        r_star: s.radius[i],
        m_star: s.inertial_mass[i],
    };
    let out = contact_force(law, &geo, state, dt);
    *record = ContactRecord::new(n, overlap, &out);
    let mut energy = ContactEnergy::of(&out);
    record.roll(
        &mut energy,
        law,
        &out,
        rolling,
        (wall.pose.spin, s.spin[i]),
        geo.twist,
        geo.r_star,
        dt,
    );
    energy
}

/// Velocity of body j relative to body i at the contact point; the point lies `arm_i` along n from i's centre
/// and `arm_j` along -n from j's centre.
pub fn relative_velocity(
    vi: Vec3,
    wi: Vec3,
    vj: Vec3,
    wj: Vec3,
    n: Vec3,
    arm_i: f64,
    arm_j: f64,
) -> Vec3 {
    (vj + wj.cross(&(-n * arm_j))) - (vi + wi.cross(&(n * arm_i)))
}

/// m* = m_i m_j / (m_i + m_j) from inertial masses; a fixed sphere counts as infinitely heavy.
pub(super) fn effective_mass(s: &Spheres, i: usize, j: usize) -> f64 {
    match (s.fixed[i], s.fixed[j]) {
        (false, false) => {
            s.inertial_mass[i] * s.inertial_mass[j] / (s.inertial_mass[i] + s.inertial_mass[j])
        }
        (true, false) => s.inertial_mass[j],
        (false, true) => s.inertial_mass[i],
        (true, true) => 0.5 * (s.inertial_mass[i] + s.inertial_mass[j]),
    }
}

pub(super) fn accumulate(t: &mut ForceTotals, r: &ContactRecord, energy: ContactEnergy) {
    t.strain_energy += energy.strain;
    t.slip_energy += energy.slip;
    t.stats.contacts += 1;
    t.stats.max_overlap = t.stats.max_overlap.max(r.overlap);
    t.stats.max_normal_force = t.stats.max_normal_force.max(r.normal_force);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::material::ContactModel;

    /// Pass two's start of a chunk's previous contacts: the guess where it is right, the bisection's answer for
    /// any other guess (a stale one after the neighbour list was rebuilt, one past the end, none).
    #[test]
    fn first_from_takes_only_a_right_guess() {
        let keys = [(0, 3), (0, 5), (2, 4), (2, 9), (7, 8)];
        let old: Vec<Contact> = keys
            .iter()
            .map(|&(i, j)| Contact {
                i,
                j,
                ..Default::default()
            })
            .collect();
        for key in [(0, 0), (0, 5), (1, 0), (2, 9), (3, 1), (7, 8), (9, 9)] {
            let right = old.partition_point(|c| c.key() < key);
            for guess in (0..=old.len() + 1).map(Some).chain([None]) {
                assert_eq!(
                    first_from(&old, guess, key),
                    right,
                    "key {key:?}, guess {guess:?}"
                );
            }
        }
        assert_eq!(first_from(&[], Some(0), (1, 2)), 0);
        assert_eq!(first_from(&[], Some(3), (1, 2)), 0);
    }

    /// The lane path (`sphere_contacts_x4`) against `sphere_contact`, pair by pair: the same bits in every record,
    /// energy and history, for touching pairs of spheres of unequal sizes, masses, velocities and spins, fresh and
    /// carried histories, sticking and sliding.
    #[test]
    fn lane_path_matches_sphere_contact_bit_for_bit() {
        let mut stream = crate::scene::generate::Stream::new(11);
        let mut r = |lo: f64, hi: f64| lo + (hi - lo) * stream.next_f64();
        let n = 64;
        let mut s = Spheres::default();
        for k in 0..n {
            // Pairs (2m, 2m + 1) overlap by up to 2 % of their radii.
            let radius = r(4e-4, 6e-4);
            let p = if k % 2 == 0 {
                Vec3::new(r(0.0, 1.0), r(0.0, 1.0), r(0.0, 1.0))
            } else {
                let dir = Vec3::new(r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0)).normalize();
                s.position[k - 1] + dir * ((s.radius[k - 1] + radius) * r(0.98, 1.0))
            };
            s.position.push(p);
            s.radius.push(radius);
            s.velocity
                .push(Vec3::new(r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0)) * 0.02);
            s.spin
                .push(Vec3::new(r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0)) * 30.0);
            s.inertial_mass.push(r(1e-6, 2e-6));
            s.material.push(0);
            s.fixed.push(false);
        }
        let (kn, ks) = (100.0, 28.6);
        let law = PairLaw {
            model: ContactModel::Linear { kn, ks },
            friction: 0.5,
            rolling_friction: 0.0,
            damping_ratio_normal: 0.2,
            damping_ratio_shear: 0.1,
            clip_attractive: true,
        };
        let lanes = LinearLaw::of(&law).expect("a linear law");
        let dt = 4.576456e-5;
        for group in 0..n / 8 {
            let pairs: [(usize, usize); 4] = std::array::from_fn(|l| {
                let m = 4 * group + l;
                (2 * (m % (n / 2)), 2 * (m % (n / 2)) + 1)
            });
            let mut states: [ContactState; 4] = std::array::from_fn(|l| ContactState {
                shear: if l == 0 {
                    Vec3::zeros()
                } else {
                    Vec3::new(r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0)) * r(0.0, 2e-3)
                },
            });
            let before = states;
            let got = sphere_contacts_x4(&s, &lanes, pairs, &mut states, dt);
            for l in 0..4 {
                let mut state = before[l];
                let (record, energy) =
                    sphere_contact(&s, &law, pairs[l], None, (&mut state, None), dt);
                let bits = |v: Vec3| [v.x, v.y, v.z].map(f64::to_bits);
                let (g, e) = (&got[l].0, &got[l].1);
                assert_eq!(bits(g.normal), bits(record.normal));
                assert_eq!(
                    bits(g.force),
                    bits(record.force),
                    "pair {l} of group {group}"
                );
                assert_eq!(bits(g.viscous_force), bits(record.viscous_force));
                assert_eq!(bits(states[l].shear), bits(state.shear));
                assert_eq!(g.sliding, record.sliding);
                for (a, b) in [
                    (g.overlap, record.overlap),
                    (g.normal_force, record.normal_force),
                    (e.strain, energy.strain),
                    (e.slip, energy.slip),
                    (e.shear_strain, energy.shear_strain),
                ] {
                    assert_eq!(a.to_bits(), b.to_bits());
                }
            }
        }
    }

    /// The wall test four spheres at a time (`walls_touched_x4`) against `touches_wall` one at a time: the same
    /// decision for every sphere and wall, for tilted walls, spheres on both sides and spheres within a few
    /// rounding steps of touching, over a range whose length is not a multiple of four.
    #[test]
    fn wall_lanes_match_touches_wall() {
        let mut stream = crate::scene::generate::Stream::new(5);
        let mut r = |lo: f64, hi: f64| lo + (hi - lo) * stream.next_f64();
        let walls: Vec<WallState> = (0..7)
            .map(|_| {
                let normal = Vec3::new(r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0)).normalize();
                let origin = Vec3::new(r(0.0, 1.0), r(0.0, 1.0), r(0.0, 1.0));
                WallState::new(origin, normal, WallMotion::default())
            })
            .collect();
        let mut s = Spheres::default();
        let n = 1003;
        for k in 0..n {
            let radius = r(0.01, 0.1);
            let wall = &walls[k % walls.len()];
            // Every third sphere sits at its radius from a wall, give or take a few units in the last place.
            let p = if k % 3 == 0 {
                let along = Vec3::new(r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0));
                let along = along - wall.normal * along.dot(&wall.normal);
                wall.point + along + wall.normal * (radius * (1.0 + r(-4.0, 4.0) * f64::EPSILON))
            } else {
                Vec3::new(r(-0.5, 1.5), r(-0.5, 1.5), r(-0.5, 1.5))
            };
            s.position.push(p);
            s.radius.push(radius);
        }
        let (mut touching, mut near) = (0, 0);
        for (start, end) in [(0, n), (5, 18), (7, 8)] {
            for k in (start..end).step_by(4) {
                let masks = walls_touched_x4(&s, &walls, k, end);
                for (l, &mask) in masks.iter().enumerate() {
                    for (w, wall) in walls.iter().enumerate() {
                        let expected =
                            k + l < end && touches_wall(&s.position[k + l], s.radius[k + l], wall);
                        assert_eq!(mask >> w & 1 == 1, expected, "sphere {}, wall {w}", k + l);
                        touching += expected as usize;
                        let gap = (s.position[(k + l).min(end - 1)] - wall.point).dot(&wall.normal);
                        near += (k + l < end && (gap - s.radius[k + l]).abs() < 1e-15) as usize;
                    }
                }
            }
        }
        // The test means something: many contacts, and spheres right at the edge.
        assert!(
            touching > 1000 && near > 100,
            "{touching} touching, {near} at the edge"
        );
    }

    /// Pass two's AVX-512 build (`pass_two_avx512`) against the same code built for AVX2 (`PassTwo::chunk`), on
    /// 1000 spheres of the benchmark bed falling onto its floor: the same bits in every position, velocity and
    /// spin, and in every contact's force and history, after 1000 steps. Where the CPU lacks AVX-512 there is
    /// nothing to compare, and the test says so.
    #[test]
    fn avx512_pass_two_gives_the_same_bits() {
        if !has_avx512() {
            eprintln!("this CPU has no AVX-512: pass two has one build here");
            return;
        }
        let scene = crate::cli::bench::scene(1000).expect("the benchmark scene");
        let mut wide = CpuEngine::new(&scene);
        let mut narrow = CpuEngine::new(&scene);
        narrow.avx512 = false;
        for _ in 0..1000 {
            wide.advance().expect("a stable step");
            narrow.advance().expect("a stable step");
        }
        // How many components of two lists differ in any bit.
        let differ = |a: &[Vec3], b: &[Vec3]| {
            a.iter()
                .zip(b)
                .flat_map(|(x, y)| x.iter().zip(y.iter()))
                .filter(|(x, y)| x.to_bits() != y.to_bits())
                .count()
        };
        let (a, b) = (&wide.spheres, &narrow.spheres);
        for (what, x, y) in [
            ("position", &a.position, &b.position),
            ("velocity", &a.velocity, &b.velocity),
            ("spin", &a.spin, &b.spin),
        ] {
            assert_eq!(differ(x, y), 0, "{what}: components that differ");
        }
        assert!(
            wide.contacts.len() > 1000,
            "{} contacts",
            wide.contacts.len()
        );
        assert_eq!(wide.contacts.len(), narrow.contacts.len());
        for ((c, d), (r, q)) in wide
            .contacts
            .iter()
            .zip(&narrow.contacts)
            .zip(wide.contact_records.iter().zip(&narrow.contact_records))
        {
            assert_eq!((c.i, c.j), (d.i, d.j));
            assert_eq!(
                differ(&[c.state.shear, r.force], &[d.state.shear, q.force]),
                0,
                "contact ({}, {}): history or force",
                c.i,
                c.j
            );
        }
    }
}
