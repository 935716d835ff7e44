//! Contact detection with history carried over by partner id, and the contact-force stage (sphere–sphere and
//! sphere–wall) of the reference engine. GPU twin: `shaders/contacts.wgsl`.
//!
//! Contacts are found and their forces computed in fixed chunks in parallel (each contact owns its history; a
//! sphere pair's force comes with its detection) and then summed per sphere in contact order, in parallel by
//! ranges of spheres (each sphere's additions in the same order whatever the ranges), so results do not depend
//! on the number of threads.
use super::{CHUNK, ContactStats, CpuEngine, Spheres};
use crate::Vec3;
use crate::physics::PairLaw;
use crate::physics::bond::BondKind;
use crate::physics::contact::{
    ContactGeometry, ContactOutcome, ContactState, contact_force, rolling_resistance,
};
use crate::physics::contact_lanes::{
    GeometryX4, LinearLaw, V3x4, linear_contact_force_x4, states as lane_states,
};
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
    fn of(out: &ContactOutcome) -> Self {
        ContactEnergy {
            strain: out.strain_energy,
            slip: out.slip_energy,
            shear_strain: out.shear_strain_energy,
        }
    }
}

impl ContactRecord {
    fn new(normal: Vec3, overlap: f64, out: &ContactOutcome) -> Self {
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
    #[allow(clippy::too_many_arguments)]
    fn roll(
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
const WALL_CHUNK: usize = 256;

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
trait Keyed {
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
struct Carry<'a, T> {
    old: &'a [T],
    next: usize,
}

impl<'a, T: Keyed> Carry<'a, T> {
    fn new(old: &'a [T]) -> Self {
        Carry { old, next: 0 }
    }

    /// The history of contact `key` if it existed last step, else a fresh one; contacts passed over have broken
    /// and add their shear-spring energy to `released`.
    fn take(&mut self, key: (u32, u32), released: &mut f64) -> (ContactState, Option<usize>) {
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
    fn finish(self, released: &mut f64) {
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
    fn add(&mut self, o: &ForceTotals) {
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
    fn pair_contacts(&mut self) -> f64 {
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
    fn update_neighbours(&mut self) {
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

    /// Contact forces and torques at x(t) with velocities at t - dt/2: each wall contact in parallel (the sphere
    /// pairs' came with their detection), then the sphere pairs' forces and the wall contacts' summed per sphere
    /// in contact order, a range of spheres per thread (`SphereSums::add_contacts`). The totals (energies,
    /// statistics) by fixed chunks in parallel, added in chunk order.
    pub(crate) fn compute_forces(&mut self) -> ForceTotals {
        let dt = self.dt;
        // Only where a law has a dashpot: the viscous forces and moments on each sphere (`VelocityTotals::viscous`).
        let viscous = self
            .laws
            .iter()
            .chain(&self.wall_laws)
            .chain(&self.mesh_laws)
            .any(|l| l.has_dashpot());
        // The sums are taken out of the spheres, which the wall contacts read meanwhile, and put back after.
        let mut sums = SphereSums::take(&mut self.spheres, viscous);
        let (s, walls, wall_laws) = (&self.spheres, &self.walls, &self.wall_laws);
        let (nw, mesh_laws, n_meshes) = (self.n_walls, &self.mesh_laws, self.meshes.len());
        let (rolling, friction) = (self.rolling, self.friction);
        let (contacts, records, moments) =
            (&self.contacts, &self.contact_records, &self.rolling_moments);
        let (wall_contacts, wall_rolling) = (&mut self.wall_contacts, &mut self.wall_rolling);
        let wall = |c: &mut WallContact, rolling: Option<&mut Vec3>| -> ContactEnergy {
            let i = c.sphere as usize;
            let m = s.material[i] as usize;
            let law = if c.mesh == NO_MESH {
                &wall_laws[m * nw + c.wall as usize]
            } else {
                &mesh_laws[m * n_meshes + c.mesh as usize]
            };
            let energy = wall_contact(
                s,
                law,
                &walls[c.wall as usize],
                i,
                (&mut c.state, rolling, &mut c.record),
                dt,
            );
            c.shear_strain_energy = energy.shear_strain;
            energy
        };
        // What a wall contact adds to its chunk's totals.
        let add_to = |t: &mut ForceTotals, c: &WallContact, energy: ContactEnergy| {
            let (i, r) = (c.sphere as usize, &c.record);
            // The wall's work on the sphere: the force times the wall's velocity at the contact point.
            let x = s.position[i] - r.normal * r.arm(s.radius[i]);
            let wall_velocity = walls[c.wall as usize].pose.velocity_at(x);
            t.boundary_work += r.force.dot(&wall_velocity) * dt;
            if viscous {
                t.viscous_moving += r.viscous_force.dot(&wall_velocity) * dt;
            }
            accumulate(t, r, energy);
        };
        // The rolling moments (only with rolling resistance) sit beside the contacts, in the same order. Fixed
        // chunks of wall contacts, their totals in chunk order.
        let parts: Vec<ForceTotals> = if rolling {
            wall_contacts
                .par_chunks_mut(WALL_CHUNK)
                .zip(wall_rolling.par_chunks_mut(WALL_CHUNK))
                .map(|(cs, ms)| {
                    let mut t = ForceTotals::default();
                    for (c, m) in cs.iter_mut().zip(ms) {
                        let energy = wall(c, Some(m));
                        add_to(&mut t, c, energy);
                    }
                    t
                })
                .collect()
        } else {
            wall_contacts
                .par_chunks_mut(WALL_CHUNK)
                .map(|cs| {
                    let mut t = ForceTotals::default();
                    for c in cs.iter_mut() {
                        let energy = wall(c, None);
                        add_to(&mut t, c, energy);
                    }
                    t
                })
                .collect()
        };
        sums.add_contacts(
            (contacts, records, moments),
            &self.pair_chunks,
            (&self.wall_contacts, &self.wall_rolling),
            &self.spheres.radius,
            friction,
            rayon::current_num_threads(),
        );
        sums.put_back(&mut self.spheres);
        let mut totals = self.pair_totals;
        parts.iter().for_each(|p| totals.add(p));
        self.bond_forces(&mut totals);
        totals
    }

    /// Bonds: each intact bond in parallel (`physics::bond::parallel_bond`, `contact_bond`), then summed per
    /// sphere in bond order; a bond past its strength breaks for good and its energy is released.
    fn bond_forces(&mut self, totals: &mut ForceTotals) {
        if self.bonds.is_empty() {
            return;
        }
        let (s, dt, cell) = (&self.spheres, self.dt, self.periodic);
        type Done = Option<(crate::physics::bond::BondOutcome, Vec3, f64, f64)>;
        let out: Vec<Done> = self
            .bonds
            .par_iter()
            .with_min_len(CHUNK)
            .map(|b| {
                if !b.intact {
                    return None;
                }
                let (i, j) = (b.i as usize, b.j as usize);
                let d = s.position[j] - s.position[i];
                let d = cell.map_or(d, |c| c.min_image(d));
                let dist = d.norm();
                let n = d / dist;
                let gap = dist - s.radius[i] - s.radius[j];
                // The contact point: midway between the surfaces (through the overlap when they touch).
                let (arm_i, arm_j) = (s.radius[i] + 0.5 * gap, s.radius[j] + 0.5 * gap);
                let u = relative_velocity(
                    s.velocity[i],
                    s.spin[i],
                    s.velocity[j],
                    s.spin[j],
                    n,
                    arm_i,
                    arm_j,
                );
                let o = match b.law.kind {
                    BondKind::Parallel => crate::physics::bond::parallel_bond(
                        &b.law,
                        &b.state,
                        (s.radius[i], s.radius[j]),
                        n,
                        u,
                        s.spin[j] - s.spin[i],
                        dt,
                    ),
                    BondKind::Contact => {
                        crate::physics::bond::contact_bond(&b.law, &b.state, n, u, dt)
                    }
                };
                Some((o, n, arm_i, arm_j))
            })
            .collect();
        let s = &mut self.spheres;
        totals.stats.broken_bonds = 0;
        for (b, o) in self.bonds.iter_mut().zip(out) {
            let Some((o, n, arm_i, arm_j)) = o else {
                totals.stats.broken_bonds += 1;
                continue;
            };
            if o.broken {
                b.intact = false;
                b.state = Default::default();
                totals.bond_released += o.strain_energy;
                totals.stats.broken_bonds += 1;
                continue;
            }
            b.state = o.state;
            let (i, j, f) = (b.i as usize, b.j as usize, o.force_on_j);
            s.force[j] += f;
            s.force[i] -= f;
            s.torque[j] += (-n * arm_j).cross(&f) + o.moment_on_j;
            s.torque[i] += (n * arm_i).cross(&(-f)) - o.moment_on_j;
            totals.strain_energy += o.strain_energy;
            totals.stats.bonds += 1;
            totals.stats.bond_energy += o.strain_energy;
        }
    }
}

/// Each sphere's contact forces and moments, and the dashpots' share of them (empty where no law has a dashpot),
/// while they are summed (`compute_forces`).
struct SphereSums {
    force: Vec<Vec3>,
    torque: Vec<Vec3>,
    viscous_force: Vec<Vec3>,
    viscous_torque: Vec<Vec3>,
}

impl SphereSums {
    /// The spheres' sums, taken out of them, of the spheres' number but not zeroed: `add_contacts` zeroes each
    /// part's range on the thread that sums it.
    fn take(s: &mut Spheres, viscous: bool) -> Self {
        let n = s.len();
        let mut sums = SphereSums {
            force: std::mem::take(&mut s.force),
            torque: std::mem::take(&mut s.torque),
            viscous_force: std::mem::take(&mut s.viscous_force),
            viscous_torque: std::mem::take(&mut s.viscous_torque),
        };
        for (v, len) in [
            (&mut sums.force, n),
            (&mut sums.torque, n),
            (&mut sums.viscous_force, if viscous { n } else { 0 }),
            (&mut sums.viscous_torque, if viscous { n } else { 0 }),
        ] {
            v.resize(len, Vec3::zeros());
        }
        sums
    }

    fn put_back(self, s: &mut Spheres) {
        (s.force, s.torque, s.viscous_force, s.viscous_torque) = (
            self.force,
            self.torque,
            self.viscous_force,
            self.viscous_torque,
        );
    }

    /// Each sphere's sums from the sphere pairs' contacts and then the wall contacts, in contact order, in
    /// `parts` parts at once: each part owns a range of spheres (cut where the contacts are about equal in
    /// number) and reads the contacts that can touch them (`pair_chunks`: where each chunk of pass two's
    /// contacts starts and its largest body j). Every sphere gets the same additions in the same order as from
    /// one part, so the sums do not depend on the number of parts. Each part zeroes its range first.
    fn add_contacts(
        &mut self,
        (contacts, records, moments): (&[Contact], &[ContactRecord], &[Vec3]),
        pair_chunks: &[(usize, u32)],
        (walls, wall_moments): (&[WallContact], &[Vec3]),
        radius: &[f64],
        friction: bool,
        parts: usize,
    ) {
        let n = self.force.len();
        let viscous = !self.viscous_force.is_empty();
        // Part p owns spheres bounds[p]..bounds[p + 1].
        let mut bounds = vec![0];
        for p in 1..parts {
            let cut = contacts
                .get(p * contacts.len() / parts)
                .map_or(n, |c| c.i as usize);
            bounds.push(cut.max(bounds[p - 1]));
        }
        bounds.push(n);
        let lengths = bounds.windows(2).map(|b| b[1] - b[0]);
        let lengths_v = lengths.clone().map(|l| if viscous { l } else { 0 });
        let pieces = split_by(&mut self.force, lengths.clone())
            .into_iter()
            .zip(split_by(&mut self.torque, lengths))
            .zip(split_by(&mut self.viscous_force, lengths_v.clone()))
            .zip(split_by(&mut self.viscous_torque, lengths_v))
            .zip(bounds.windows(2));
        let planes = walls.partition_point(|c| c.mesh == NO_MESH);
        let part = |((((force, torque), viscous_force), viscous_torque), b): PartSlices| {
            let (first, last) = (b[0], b[1]);
            for v in [
                &mut *force,
                &mut *torque,
                &mut *viscous_force,
                &mut *viscous_torque,
            ] {
                v.fill(Vec3::zeros());
            }
            let mut part = SumsPart {
                first,
                force,
                torque,
                viscous_force,
                viscous_torque,
            };
            // The contacts that can touch the part: from the first chunk reaching body j = first (before it,
            // i < j < first), to the last one with body i < last.
            let lo = if first == 0 {
                0
            } else {
                pair_chunks
                    .iter()
                    .find(|c| c.1 as usize >= first)
                    .map_or(contacts.len(), |c| c.0)
            };
            let hi = contacts.partition_point(|c| (c.i as usize) < last);
            part.add_pairs(
                lo.min(hi)..hi,
                (contacts, records, moments),
                radius,
                friction,
            );
            // The plane walls' contacts are sorted by sphere, the meshes' after them are read whole.
            let a = walls[..planes].partition_point(|c| (c.sphere as usize) < first);
            let z = walls[..planes].partition_point(|c| (c.sphere as usize) < last);
            for k in (a..z).chain(planes..walls.len()) {
                let c = &walls[k];
                let i = c.sphere as usize;
                if part.owns(i) {
                    let m = wall_moments.get(k).copied().unwrap_or_default();
                    part.add_wall(c, m, radius[i], friction);
                }
            }
        };
        if parts == 1 {
            pieces.for_each(part);
        } else {
            pieces.collect::<Vec<_>>().into_par_iter().for_each(part);
        }
    }
}

/// One part's slices of the sums, and its range of spheres (`SphereSums::add_contacts`).
type PartSlices<'a> = (
    (
        ((&'a mut [Vec3], &'a mut [Vec3]), &'a mut [Vec3]),
        &'a mut [Vec3],
    ),
    &'a [usize],
);

/// The sums of the spheres from `first` on (`force.len()` of them; the viscous ones empty without dashpots).
struct SumsPart<'a> {
    first: usize,
    force: &'a mut [Vec3],
    torque: &'a mut [Vec3],
    viscous_force: &'a mut [Vec3],
    viscous_torque: &'a mut [Vec3],
}

impl SumsPart<'_> {
    /// Whether sphere k is one of this part's.
    #[inline(always)]
    fn owns(&self, k: usize) -> bool {
        k.wrapping_sub(self.first) < self.force.len()
    }

    /// The sphere pairs' forces on j (i gets the opposite), their moments (with the rolling moments `moments`
    /// on j, in contact order; none without friction, where every force is along its normal) and their
    /// dashpots', for the contacts `range`, on the part's spheres. The contacts are sorted by body i, so body
    /// i's sums are carried in registers over its run of contacts, loaded once at its first: every contact
    /// where it is body j comes before (its partner, body i there, is smaller). The same additions in the same
    /// order as one contact at a time.
    fn add_pairs(
        &mut self,
        range: std::ops::Range<usize>,
        (contacts, records, moments): (&[Contact], &[ContactRecord], &[Vec3]),
        radius: &[f64],
        friction: bool,
    ) {
        let viscous = !self.viscous_force.is_empty();
        let rolling = !moments.is_empty();
        let (first, len, start) = (self.first, self.force.len(), range.start);
        // Body i of the run (the part's index; usize::MAX: none yet), and its force, moment, viscous force and
        // viscous moment so far.
        let mut run = usize::MAX;
        let mut sum = [Vec3::zeros(); 4];
        let ahead = &contacts[range.clone()];
        let pairs = ahead.iter().zip(&records[range]);
        for (k, (c, r)) in pairs.enumerate() {
            let (i, j) = (c.i as usize, c.j as usize);
            if let Some(next) = ahead.get(k + PREFETCH_AHEAD) {
                let lj = (next.j as usize).wrapping_sub(first);
                if lj < len {
                    prefetch(&self.force[lj]);
                    if friction {
                        prefetch(&self.torque[lj]);
                    }
                    if viscous {
                        prefetch(&self.viscous_force[lj]);
                        if friction {
                            prefetch(&self.viscous_torque[lj]);
                        }
                    }
                }
            }
            let m = if rolling {
                moments.get(start + k).copied().unwrap_or_default()
            } else {
                Vec3::zeros()
            };
            // The part's indices of i and j (past its length where not its own).
            let (li, lj) = (i.wrapping_sub(first), j.wrapping_sub(first));
            // n x f and n x f_viscous, once for both bodies' moments (none without friction).
            let (turn, turn_viscous) = if friction {
                (
                    r.normal.cross(&r.force),
                    if viscous {
                        r.normal.cross(&r.viscous_force)
                    } else {
                        Vec3::zeros()
                    },
                )
            } else {
                (Vec3::zeros(), Vec3::zeros())
            };
            if li < len {
                if li != run {
                    if run != usize::MAX {
                        self.put(run, &sum, viscous);
                    }
                    run = li;
                    sum = self.get(li, viscous);
                }
                sum[0] -= r.force;
                if friction {
                    // Both moments are multiples of n x f: on i, (a_i n) x (-f); on j, (-a_j n) x f.
                    let arm_i = r.arm(radius[i]);
                    sum[1] -= arm_i * turn + m;
                    if viscous {
                        sum[3] -= arm_i * turn_viscous;
                    }
                }
                if viscous {
                    sum[2] -= r.viscous_force;
                }
            }
            if lj < len {
                self.force[lj] += r.force;
                if viscous {
                    self.viscous_force[lj] += r.viscous_force;
                }
                if friction {
                    let arm_j = r.arm(radius[j]);
                    self.torque[lj] += m - arm_j * turn;
                    if viscous {
                        self.viscous_torque[lj] -= arm_j * turn_viscous;
                    }
                }
            }
        }
        if run != usize::MAX {
            self.put(run, &sum, viscous);
        }
    }

    /// The part's sphere i's force, moment, viscous force and viscous moment (the last two zero without
    /// dashpots).
    #[inline(always)]
    fn get(&self, i: usize, viscous: bool) -> [Vec3; 4] {
        if viscous {
            [
                self.force[i],
                self.torque[i],
                self.viscous_force[i],
                self.viscous_torque[i],
            ]
        } else {
            [self.force[i], self.torque[i], Vec3::zeros(), Vec3::zeros()]
        }
    }

    #[inline(always)]
    fn put(&mut self, i: usize, sum: &[Vec3; 4], viscous: bool) {
        (self.force[i], self.torque[i]) = (sum[0], sum[1]);
        if viscous {
            (self.viscous_force[i], self.viscous_torque[i]) = (sum[2], sum[3]);
        }
    }

    /// A wall contact's force on its sphere (one of the part's), its moments and its dashpot's, likewise.
    fn add_wall(&mut self, c: &WallContact, m: Vec3, radius: f64, friction: bool) {
        let (i, r) = (c.sphere as usize - self.first, &c.record);
        self.force[i] += r.force;
        let arm = -r.normal * r.arm(radius);
        if friction {
            self.torque[i] += arm.cross(&r.force) + m;
        }
        if !self.viscous_force.is_empty() {
            self.viscous_force[i] += r.viscous_force;
            if friction {
                self.viscous_torque[i] += arm.cross(&r.viscous_force);
            }
        }
    }
}

/// How many contacts ahead `SumsPart::add_pairs` asks for body j's sums.
const PREFETCH_AHEAD: usize = 16;

/// Ask the cache for the line of `x` (a hint: no effect on the result).
#[inline(always)]
fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch reads nothing into the program and cannot fault; `x` is a valid reference anyway.
    unsafe {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        _mm_prefetch::<_MM_HINT_T0>((x as *const T).cast::<i8>());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// What pass two of `pair_contacts` reads, for a chunk of the neighbour list at a time (`PassTwo::chunk`).
struct PassTwo<'a> {
    s: &'a Spheres,
    laws: &'a [PairLaw],
    nm: usize,
    dt: f64,
    cell: Option<crate::physics::periodic::Periodic>,
    friction: bool,
    rolling: bool,
    old: &'a [Contact],
    old_rolling: &'a [Vec3],
    /// The previous step's `pair_chunks` (`first_old`'s first guess).
    old_chunks: &'a [(usize, u32)],
    neighbours: &'a [(u32, u32)],
    lane_law: Option<LinearLaw>,
}

impl PassTwo<'_> {
    /// Where the previous contacts from `key`, the first pair of chunk c, on start: where the previous step's
    /// chunk c put its first where that is so (the neighbour list is the same: no search), else by bisection.
    fn first_old(&self, c: usize, key: (u32, u32)) -> usize {
        first_from(self.old, self.old_chunks.get(c).map(|h| h.0), key)
    }

    /// Chunk c of the neighbour list (`pairs`, their touching `marks`): its contacts, records and rolling moments
    /// written into the chunk's slots; the energy its broken contacts released, its totals, its largest body j.
    #[inline(always)]
    fn chunk(
        &self,
        c: usize,
        pairs: &[(u32, u32)],
        marks: &[bool],
        out: &mut [std::mem::MaybeUninit<Contact>],
        out_records: &mut [std::mem::MaybeUninit<ContactRecord>],
        out_moments: &mut [Vec3],
    ) -> (f64, ForceTotals, u32) {
        let PassTwo {
            s,
            laws,
            nm,
            dt,
            cell,
            friction,
            rolling,
            old,
            old_rolling,
            neighbours,
            lane_law,
            ..
        } = *self;
        // The previous contacts whose keys fall in this chunk's range (the first chunk's starts at the
        // beginning, the last one's runs to the end).
        let lo = if c == 0 {
            0
        } else {
            self.first_old(c, pairs[0])
        };
        let hi = neighbours
            .get((c + 1) * CHUNK)
            .map_or(old.len(), |&k| self.first_old(c + 1, k));
        let mut carry = Carry::new(&old[lo..hi]);
        let mut released = 0.0;
        let mut done = ChunkContacts {
            contacts: out,
            records: out_records,
            totals: ForceTotals::default(),
            max_j: 0,
            k: 0,
        };
        // The contacts waiting for the lane path, and how many.
        let mut waiting = [(0u32, 0u32, ContactState::default()); 4];
        let mut queued = 0;
        let marked = pairs.iter().zip(marks).filter(|(_, m)| **m);
        for (&(i, j), _) in marked {
            let (a, b) = (i as usize, j as usize);
            // Without friction no contact has a history to carry.
            let (mut state, was) = if friction {
                carry.take((i, j), &mut released)
            } else {
                (ContactState::default(), None)
            };
            if let Some(law) = &lane_law {
                waiting[queued] = (i, j, state);
                queued += 1;
                if queued == 4 {
                    done.push_lanes(s, law, &waiting, 4, dt);
                    queued = 0;
                }
                continue;
            }
            let mut moment = match was {
                Some(w) if rolling => old_rolling[lo + w],
                _ => Vec3::zeros(),
            };
            let law = &laws[s.material[a] as usize * nm + s.material[b] as usize];
            let (record, energy) = sphere_contact(
                s,
                law,
                (a, b),
                cell.as_ref(),
                (&mut state, rolling.then_some(&mut moment)),
                dt,
            );
            // A deforming cell's work on the pair: its flow moves j against the contact force (and its
            // dashpot).
            if let Some(c) = cell.filter(|c| c.deforms()) {
                let arms = record.arm(s.radius[a]) + record.arm(s.radius[b]);
                let flow = c.flow(record.normal * arms);
                done.totals.boundary_work -= record.force.dot(&flow) * dt;
                done.totals.viscous_moving -= record.viscous_force.dot(&flow) * dt;
            }
            if rolling {
                out_moments[done.k] = moment;
            }
            done.push(
                Contact {
                    i,
                    j,
                    state,
                    shear_strain_energy: energy.shear_strain,
                },
                record,
                energy,
            );
        }
        // The lane path's last few (the spare lanes repeat the last and are dropped).
        if let (Some(law), 1..) = (&lane_law, queued) {
            for l in queued..4 {
                waiting[l] = waiting[queued - 1];
            }
            done.push_lanes(s, law, &waiting, queued, dt);
        }
        let ChunkContacts {
            totals,
            max_j,
            k,
            contacts,
            ..
        } = done;
        // The pairs pass one marked, so its count: `set_len` below relies on it.
        assert_eq!(
            k,
            contacts.len(),
            "pass two wrote as many contacts as pass one counted"
        );
        carry.finish(&mut released);
        (released, totals, max_j)
    }
}

/// Where the contacts from `key` on start in `old` (sorted by key): `guess` where it is that place (checked
/// against its neighbours), else by bisection.
fn first_from(old: &[Contact], guess: Option<usize>, key: (u32, u32)) -> usize {
    match guess {
        Some(k)
            if k <= old.len()
                && (k == 0 || old[k - 1].key() < key)
                && (k == old.len() || old[k].key() >= key) =>
        {
            k
        }
        _ => old.partition_point(|c| c.key() < key),
    }
}

/// `PassTwo::chunk` compiled for AVX-512 (32 vector registers instead of 16; the same operations, so the same
/// bits), for a CPU that has it (`has_avx512`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,avx512cd")]
fn pass_two_avx512(
    pass: &PassTwo,
    c: usize,
    pairs: &[(u32, u32)],
    marks: &[bool],
    out: &mut [std::mem::MaybeUninit<Contact>],
    out_records: &mut [std::mem::MaybeUninit<ContactRecord>],
    out_moments: &mut [Vec3],
) -> (f64, ForceTotals, u32) {
    pass.chunk(c, pairs, marks, out, out_records, out_moments)
}

/// Whether this CPU has the AVX-512 subsets of `x86-64-v4` (std caches the detection; an engine asks once).
pub(crate) fn has_avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512bw")
            && std::arch::is_x86_feature_detected!("avx512cd")
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// `items` cut into consecutive pieces of the given lengths (which must not exceed it together).
fn split_by<T>(mut items: &mut [T], lengths: impl Iterator<Item = usize>) -> Vec<&mut [T]> {
    let mut pieces = Vec::new();
    for n in lengths {
        let (head, tail) = items.split_at_mut(n);
        pieces.push(head);
        items = tail;
    }
    pieces
}

/// One sphere–sphere contact at this step, and its energies.
fn sphere_contact(
    s: &Spheres,
    law: &PairLaw,
    (i, j): (usize, usize),
    cell: Option<&crate::physics::periodic::Periodic>,
    (state, rolling): (&mut ContactState, Option<&mut Vec3>),
    dt: f64,
) -> (ContactRecord, ContactEnergy) {
    // The nearest image of j in a periodic cell.
    let d = s.position[j] - s.position[i];
    let d = cell.map_or(d, |c| c.min_image(d));
    let dist = d.norm();
    let n = d * (1.0 / dist);
    let overlap = s.radius[i] + s.radius[j] - dist;
    let (arm_i, arm_j) = (s.radius[i] - 0.5 * overlap, s.radius[j] - 0.5 * overlap);
    // In a deforming cell the homogeneous flow moves j relative to i too.
    let u = relative_velocity(
        s.velocity[i],
        s.spin[i],
        s.velocity[j],
        s.spin[j],
        n,
        arm_i,
        arm_j,
    ) + cell.map_or(Vec3::zeros(), |c| c.flow(d));
    let geo = ContactGeometry {
        normal: n,
        overlap,
        relative_velocity: u,
        twist: 0.5 * (s.spin[i] + s.spin[j]).dot(&n) * dt,
        r_star: s.radius[i] * s.radius[j] / (s.radius[i] + s.radius[j]),
        m_star: effective_mass(s, i, j),
    };
    let out = contact_force(law, &geo, state, dt);
    let record = ContactRecord::new(n, overlap, &out);
    let mut energy = ContactEnergy::of(&out);
    record.roll(
        &mut energy,
        law,
        &out,
        rolling,
        (s.spin[i], s.spin[j]),
        geo.twist,
        geo.r_star,
        dt,
    );
    (record, energy)
}

/// The slots of a chunk's contacts and records in pass two (`pair_contacts`), how many are written, and their
/// totals so far.
struct ChunkContacts<'a> {
    contacts: &'a mut [std::mem::MaybeUninit<Contact>],
    records: &'a mut [std::mem::MaybeUninit<ContactRecord>],
    totals: ForceTotals,
    max_j: u32,
    k: usize,
}

impl ChunkContacts<'_> {
    /// The next contact, what it did and its energies.
    #[inline(always)]
    fn push(&mut self, contact: Contact, record: ContactRecord, energy: ContactEnergy) {
        accumulate(&mut self.totals, &record, energy);
        self.max_j = self.max_j.max(contact.j);
        self.contacts[self.k].write(contact);
        self.records[self.k].write(record);
        self.k += 1;
    }

    /// The first `count` of four waiting contacts (i, j, history), on the lane path.
    #[inline(always)]
    fn push_lanes(
        &mut self,
        s: &Spheres,
        law: &LinearLaw,
        waiting: &[(u32, u32, ContactState); 4],
        count: usize,
        dt: f64,
    ) {
        let pair = |l: usize| (waiting[l].0 as usize, waiting[l].1 as usize);
        let mut states = [waiting[0].2, waiting[1].2, waiting[2].2, waiting[3].2];
        let out = sphere_contacts_x4(
            s,
            law,
            [pair(0), pair(1), pair(2), pair(3)],
            &mut states,
            dt,
        );
        for (l, (record, energy)) in out.into_iter().enumerate().take(count) {
            let (i, j) = (waiting[l].0, waiting[l].1);
            let contact = Contact {
                i,
                j,
                state: states[l],
                shear_strain_energy: energy.shear_strain,
            };
            self.push(contact, record, energy);
        }
    }
}

/// `sphere_contact` on four pairs at once, lane by lane (the same bits): one linear law, no periodic cell, no
/// rolling resistance, no fixed sphere (`pair_contacts` takes this path only then); `states` are updated in place.
#[inline(always)]
fn sphere_contacts_x4(
    s: &Spheres,
    law: &LinearLaw,
    pairs: [(usize, usize); 4],
    states: &mut [ContactState; 4],
    dt: f64,
) -> [(ContactRecord, ContactEnergy); 4] {
    let [(i0, j0), (i1, j1), (i2, j2), (i3, j3)] = pairs;
    let (is, js) = ([i0, i1, i2, i3], [j0, j1, j2, j3]);
    let of = |v: &[Vec3], k: [usize; 4]| V3x4::gather([v[k[0]], v[k[1]], v[k[2]], v[k[3]]]);
    let scalar = |v: &[f64], k: [usize; 4]| f64x4::new([v[k[0]], v[k[1]], v[k[2]], v[k[3]]]);
    let (pi, pj) = (of(&s.position, is), of(&s.position, js));
    let (ri, rj) = (scalar(&s.radius, is), scalar(&s.radius, js));
    let d = pj - pi;
    let dist = d.norm_squared().sqrt();
    let n = d.scale(f64x4::ONE / dist);
    let overlap = ri + rj - dist;
    let half = f64x4::splat(0.5);
    let (arm_i, arm_j) = (ri - half * overlap, rj - half * overlap);
    let (vi, vj) = (of(&s.velocity, is), of(&s.velocity, js));
    let (wi, wj) = (of(&s.spin, is), of(&s.spin, js));
    // relative_velocity, and the zero flow of no cell
    let u = (vj + wj.cross((-n).scale(arm_j))) - (vi + wi.cross(n.scale(arm_i))) + V3x4::ZERO;
    let (mi, mj) = (scalar(&s.inertial_mass, is), scalar(&s.inertial_mass, js));
    let geo = GeometryX4 {
        normal: n,
        overlap,
        relative_velocity: u,
        twist: half * (wi + wj).dot(n) * f64x4::splat(dt),
        m_star: mi * mj / (mi + mj),
    };
    let mut shear = V3x4::gather([
        states[0].shear,
        states[1].shear,
        states[2].shear,
        states[3].shear,
    ]);
    let out = linear_contact_force_x4(law, &geo, &mut shear, dt);
    *states = lane_states(shear);
    // `ContactRecord::new` and `ContactEnergy::of`, lane by lane.
    let (normals, overlaps) = (n.lanes(), overlap.to_array());
    let (force, viscous) = (out.force_on_j.lanes(), out.viscous_force.lanes());
    let (normal_force, sliding) = (out.normal_force.to_array(), out.sliding.to_array());
    let (strain, slip, shear_strain) = (
        out.strain_energy.to_array(),
        out.slip_energy.to_array(),
        out.shear_strain_energy.to_array(),
    );
    let lane = |l: usize| {
        (
            ContactRecord {
                normal: normals[l],
                overlap: overlaps[l],
                force: force[l],
                normal_force: normal_force[l],
                viscous_force: viscous[l],
                sliding: sliding[l].to_bits() != 0,
            },
            ContactEnergy {
                strain: strain[l],
                slip: slip[l],
                shear_strain: shear_strain[l],
            },
        )
    };
    [lane(0), lane(1), lane(2), lane(3)]
}

/// Whether a sphere at `p` of radius `r` reaches the plane of `wall` (its side of the normal, at most r from it).
#[inline(always)]
fn touches_wall(p: &Vec3, r: f64, wall: &WallState) -> bool {
    (p - wall.point).dot(&wall.normal) < r
}

/// `touches_wall` for the spheres `k..k + 4` (those before `end`; the other lanes repeat the last and get no
/// bits) against every wall (at most 32), lane by lane (the same bits): bit w of a lane's mask is wall w.
#[inline(always)]
fn walls_touched_x4(s: &Spheres, walls: &[WallState], k: usize, end: usize) -> [u32; 4] {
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
fn wall_contact(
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
fn effective_mass(s: &Spheres, i: usize, j: usize) -> f64 {
    match (s.fixed[i], s.fixed[j]) {
        (false, false) => {
            s.inertial_mass[i] * s.inertial_mass[j] / (s.inertial_mass[i] + s.inertial_mass[j])
        }
        (true, false) => s.inertial_mass[j],
        (false, true) => s.inertial_mass[i],
        (true, true) => 0.5 * (s.inertial_mass[i] + s.inertial_mass[j]),
    }
}

fn accumulate(t: &mut ForceTotals, r: &ContactRecord, energy: ContactEnergy) {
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
