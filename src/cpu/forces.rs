//! Stage `forces` of the reference engine: every wall contact's force, then each sphere's contact forces and
//! moments summed in contact order (in parallel by ranges of spheres, each sphere's additions in the same order
//! whatever the ranges), the bonds' after them, and the step's totals. GPU twin: `shaders/forces.wgsl`.
use super::contacts::*;
use super::contacts_pairs::*;
use super::{CHUNK, CpuEngine, Spheres};
use crate::Vec3;
use crate::physics::bond::BondKind;
use rayon::prelude::*;

impl CpuEngine {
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
pub(super) struct SphereSums {
    pub(super) force: Vec<Vec3>,
    pub(super) torque: Vec<Vec3>,
    pub(super) viscous_force: Vec<Vec3>,
    pub(super) viscous_torque: Vec<Vec3>,
}

impl SphereSums {
    /// The spheres' sums, taken out of them, of the spheres' number but not zeroed: `add_contacts` zeroes each
    /// part's range on the thread that sums it.
    pub(super) fn take(s: &mut Spheres, viscous: bool) -> Self {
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

    pub(super) fn put_back(self, s: &mut Spheres) {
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
    pub(super) fn add_contacts(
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
pub(super) struct SumsPart<'a> {
    pub(super) first: usize,
    pub(super) force: &'a mut [Vec3],
    pub(super) torque: &'a mut [Vec3],
    pub(super) viscous_force: &'a mut [Vec3],
    pub(super) viscous_torque: &'a mut [Vec3],
}

impl SumsPart<'_> {
    /// Whether sphere k is one of this part's.
    #[inline(always)]
    pub(super) fn owns(&self, k: usize) -> bool {
        k.wrapping_sub(self.first) < self.force.len()
    }

    /// The sphere pairs' forces on j (i gets the opposite), their moments (with the rolling moments `moments`
    /// on j, in contact order; none without friction, where every force is along its normal) and their
    /// dashpots', for the contacts `range`, on the part's spheres. The contacts are sorted by body i, so body
    /// i's sums are carried in registers over its run of contacts, loaded once at its first: every contact
    /// where it is body j comes before (its partner, body i there, is smaller). The same additions in the same
    /// order as one contact at a time.
    pub(super) fn add_pairs(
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
    pub(super) fn get(&self, i: usize, viscous: bool) -> [Vec3; 4] {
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
    pub(super) fn put(&mut self, i: usize, sum: &[Vec3; 4], viscous: bool) {
        (self.force[i], self.torque[i]) = (sum[0], sum[1]);
        if viscous {
            (self.viscous_force[i], self.viscous_torque[i]) = (sum[2], sum[3]);
        }
    }

    /// A wall contact's force on its sphere (one of the part's), its moments and its dashpot's, likewise.
    pub(super) fn add_wall(&mut self, c: &WallContact, m: Vec3, radius: f64, friction: bool) {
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
pub(super) const PREFETCH_AHEAD: usize = 16;

/// Ask the cache for the line of `x` (a hint: no effect on the result).
#[inline(always)]
pub(super) fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch reads nothing into the program and cannot fault; `x` is a valid reference anyway.
    unsafe {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        _mm_prefetch::<_MM_HINT_T0>((x as *const T).cast::<i8>());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}
