//! Stage `contacts` of the reference engine, its pair pass: each fixed chunk of the neighbour list's touching
//! pairs, their histories carried from the previous contacts and their forces from the contact law, four at a
//! time in SIMD lanes where the scene allows (`physics::contact_lanes`), compiled a second time for AVX-512.
//! Called by `contacts::pair_contacts`; GPU twin: `shaders/contacts.wgsl` with `shaders/forces.wgsl`.
use super::contacts::*;
use super::{CHUNK, Spheres};
use crate::Vec3;
use crate::physics::PairLaw;
use crate::physics::contact::{ContactGeometry, ContactState, contact_force};
use crate::physics::contact_lanes::{
    GeometryX4, LinearLaw, V3x4, linear_contact_force_x4, states as lane_states,
};
use wide::f64x4;

/// What pass two of `pair_contacts` reads, for a chunk of the neighbour list at a time (`PassTwo::chunk`).
pub(super) struct PassTwo<'a> {
    pub(super) s: &'a Spheres,
    pub(super) laws: &'a [PairLaw],
    pub(super) nm: usize,
    pub(super) dt: f64,
    pub(super) cell: Option<crate::physics::periodic::Periodic>,
    pub(super) friction: bool,
    pub(super) rolling: bool,
    pub(super) old: &'a [Contact],
    pub(super) old_rolling: &'a [Vec3],
    /// The previous step's `pair_chunks` (`first_old`'s first guess).
    pub(super) old_chunks: &'a [(usize, u32)],
    pub(super) neighbours: &'a [(u32, u32)],
    pub(super) lane_law: Option<LinearLaw>,
}

impl PassTwo<'_> {
    /// Where the previous contacts from `key`, the first pair of chunk c, on start: where the previous step's
    /// chunk c put its first where that is so (the neighbour list is the same: no search), else by bisection.
    pub(super) fn first_old(&self, c: usize, key: (u32, u32)) -> usize {
        first_from(self.old, self.old_chunks.get(c).map(|h| h.0), key)
    }

    /// Chunk c of the neighbour list (`pairs`, their touching `marks`): its contacts, records and rolling moments
    /// written into the chunk's slots; the energy its broken contacts released, its totals, its largest body j.
    #[inline(always)]
    pub(super) fn chunk(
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
pub(super) fn first_from(old: &[Contact], guess: Option<usize>, key: (u32, u32)) -> usize {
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
pub(super) fn pass_two_avx512(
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
pub(super) fn split_by<T>(
    mut items: &mut [T],
    lengths: impl Iterator<Item = usize>,
) -> Vec<&mut [T]> {
    let mut pieces = Vec::new();
    for n in lengths {
        let (head, tail) = items.split_at_mut(n);
        pieces.push(head);
        items = tail;
    }
    pieces
}

/// One sphere–sphere contact at this step, and its energies.
pub(super) fn sphere_contact(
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
pub(super) struct ChunkContacts<'a> {
    pub(super) contacts: &'a mut [std::mem::MaybeUninit<Contact>],
    pub(super) records: &'a mut [std::mem::MaybeUninit<ContactRecord>],
    pub(super) totals: ForceTotals,
    pub(super) max_j: u32,
    pub(super) k: usize,
}

impl ChunkContacts<'_> {
    /// The next contact, what it did and its energies.
    #[inline(always)]
    pub(super) fn push(&mut self, contact: Contact, record: ContactRecord, energy: ContactEnergy) {
        accumulate(&mut self.totals, &record, energy);
        self.max_j = self.max_j.max(contact.j);
        self.contacts[self.k].write(contact);
        self.records[self.k].write(record);
        self.k += 1;
    }

    /// The first `count` of four waiting contacts (i, j, history), on the lane path.
    #[inline(always)]
    pub(super) fn push_lanes(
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
pub(super) fn sphere_contacts_x4(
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
