//! Contact detection with history carried over by partner id, and the contact-force stage (sphere–sphere and
//! sphere–wall) of the reference engine. GPU twin: `shaders/contacts.wgsl`.
use super::{ContactStats, CpuEngine};
use crate::Vec3;
use crate::physics::contact::{ContactGeometry, ContactState, contact_force};

/// A plane wall at the current step.
#[derive(Clone, Copy, Debug)]
pub struct WallState {
    pub origin: Vec3,
    pub point: Vec3,
    pub normal: Vec3,
    pub velocity: Vec3,
}

/// A sphere–sphere contact (i < j) with its history and this step's bookkeeping.
#[derive(Clone, Copy, Debug, Default)]
pub struct Contact {
    pub i: u32,
    pub j: u32,
    pub state: ContactState,
    /// Energy in the shear spring at the last evaluation; counted as sliding loss when the contact breaks.
    pub shear_strain_energy: f64,
    /// Unit normal i -> j, and distances from the centres to the contact point, at this step.
    pub normal: Vec3,
    pub arm_i: f64,
    pub arm_j: f64,
    pub overlap: f64,
    pub normal_force: f64,
    pub sliding: bool,
    /// Viscous force on j and relative velocity (j w.r.t. i) at t - dt/2, for the dissipation bookkeeping.
    pub viscous_force: Vec3,
    pub relative_velocity: Vec3,
}

/// A sphere–wall contact; the wall plays body i, the sphere body j.
#[derive(Clone, Copy, Debug, Default)]
pub struct WallContact {
    pub sphere: u32,
    pub wall: u32,
    pub state: ContactState,
    pub shear_strain_energy: f64,
    pub arm: f64,
    pub overlap: f64,
    pub normal_force: f64,
    pub sliding: bool,
    pub viscous_force: Vec3,
    pub relative_velocity: Vec3,
}

/// What the force stage sums up.
#[derive(Clone, Copy, Debug, Default)]
pub struct ForceTotals {
    pub strain_energy: f64,
    pub slip_energy: f64,
    /// Work of moving walls on the spheres over this step.
    pub boundary_work: f64,
    pub stats: ContactStats,
}

impl CpuEngine {
    /// Rebuild the contact lists from the cell grid, carrying each surviving contact's history (matched by partner
    /// id: both lists are sorted, so this is a merge) and dropping the history of broken contacts.
    /// Returns the shear-spring energy of the contacts that broke.
    pub(crate) fn detect_contacts(&mut self) -> f64 {
        self.update_neighbours();
        let s = &self.spheres;
        // The energy left in the shear springs of broken contacts: sliding would have released it as the normal
        // force vanished, so it is booked as friction loss.
        let mut released = 0.0;
        let old = std::mem::take(&mut self.contacts);
        let mut k = 0;
        self.contacts.reserve(old.len());
        for &(i, j) in &self.neighbours {
            let reach = s.radius[i as usize] + s.radius[j as usize];
            if (s.position[j as usize] - s.position[i as usize]).norm_squared() >= reach * reach {
                continue;
            }
            while k < old.len() && (old[k].i, old[k].j) < (i, j) {
                released += old[k].shear_strain_energy;
                k += 1;
            }
            let state = if k < old.len() && (old[k].i, old[k].j) == (i, j) {
                k += 1;
                old[k - 1].state
            } else {
                ContactState::default()
            };
            self.contacts.push(Contact { i, j, state, ..Contact::default() });
        }
        released += old[k..].iter().map(|c| c.shear_strain_energy).sum::<f64>();

        let old = std::mem::take(&mut self.wall_contacts);
        let mut k = 0;
        for (i, (p, r)) in s.position.iter().zip(&s.radius).enumerate() {
            for (w, wall) in self.walls.iter().enumerate() {
                if (p - wall.point).dot(&wall.normal) < *r {
                    let key = (i as u32, w as u32);
                    while k < old.len() && (old[k].sphere, old[k].wall) < key {
                        released += old[k].shear_strain_energy;
                        k += 1;
                    }
                    let state = if k < old.len() && (old[k].sphere, old[k].wall) == key {
                        k += 1;
                        old[k - 1].state
                    } else {
                        ContactState::default()
                    };
                    self.wall_contacts.push(WallContact { sphere: key.0, wall: key.1, state, ..WallContact::default() });
                }
            }
        }
        released += old[k..].iter().map(|c| c.shear_strain_energy).sum::<f64>();
        released
    }

    /// Verlet neighbour list: all pairs closer than r_i + r_j + skin, rebuilt from the cell grid when a sphere has
    /// moved more than skin/2 since the last build, so no contact can be missed (skin 0: rebuilt every step).
    fn update_neighbours(&mut self) {
        let s = &self.spheres;
        let half = 0.5 * self.skin;
        let stale = self.reference_positions.len() != s.len()
            || self.skin == 0.0
            || s.position.iter().zip(&self.reference_positions).any(|(p, q)| (p - q).norm_squared() > half * half);
        if stale {
            self.grid.rebuild(&s.position, &s.radius, self.skin);
            self.grid.pairs_into(&s.position, &s.radius, self.skin, &mut self.neighbours);
            self.reference_positions.clone_from(&s.position);
            self.neighbour_builds += 1;
        }
    }

    /// Contact forces and torques at x(t) with velocities at t - dt/2, summed per sphere in contact order.
    pub(crate) fn compute_forces(&mut self) -> ForceTotals {
        let dt = self.dt;
        let mut totals = ForceTotals::default();
        let s = &mut self.spheres;
        s.force.iter_mut().for_each(|f| *f = Vec3::zeros());
        s.torque.iter_mut().for_each(|t| *t = Vec3::zeros());
        let mut contacts = std::mem::take(&mut self.contacts);
        for c in contacts.iter_mut() {
            let (i, j) = (c.i as usize, c.j as usize);
            let s = &self.spheres;
            let d = s.position[j] - s.position[i];
            let dist = d.norm();
            let n = d / dist;
            let overlap = s.radius[i] + s.radius[j] - dist;
            let (arm_i, arm_j) = (s.radius[i] - 0.5 * overlap, s.radius[j] - 0.5 * overlap);
            let u = relative_velocity(s.velocity[i], s.spin[i], s.velocity[j], s.spin[j], n, arm_i, arm_j);
            let geo = ContactGeometry {
                normal: n,
                overlap,
                relative_velocity: u,
                twist: 0.5 * (s.spin[i] + s.spin[j]).dot(&n) * dt,
                r_star: s.radius[i] * s.radius[j] / (s.radius[i] + s.radius[j]),
                m_star: effective_mass(s, i, j),
            };
            let law = *self.law(s.material[i], s.material[j]);
            let out = contact_force(&law, &geo, &mut c.state, dt);
            let s = &mut self.spheres;
            s.force[j] += out.force_on_j;
            s.force[i] -= out.force_on_j;
            s.torque[i] += (n * arm_i).cross(&(-out.force_on_j));
            s.torque[j] += (-n * arm_j).cross(&out.force_on_j);
            c.normal = n;
            c.arm_i = arm_i;
            c.arm_j = arm_j;
            c.overlap = overlap;
            c.normal_force = out.normal_force;
            c.sliding = out.sliding;
            c.viscous_force = out.viscous_force;
            c.relative_velocity = u;
            c.shear_strain_energy = out.shear_strain_energy;
            accumulate(&mut totals, overlap, out.normal_force, out.strain_energy, out.slip_energy);
        }
        self.contacts = contacts;

        let mut wall_contacts = std::mem::take(&mut self.wall_contacts);
        for c in wall_contacts.iter_mut() {
            let (i, wall) = (c.sphere as usize, self.walls[c.wall as usize]);
            let s = &self.spheres;
            let n = wall.normal;
            let overlap = s.radius[i] - (s.position[i] - wall.point).dot(&n);
            let arm = s.radius[i] - 0.5 * overlap;
            let u = relative_velocity(wall.velocity, Vec3::zeros(), s.velocity[i], s.spin[i], n, 0.0, arm);
            let geo = ContactGeometry {
                normal: n,
                overlap,
                relative_velocity: u,
                twist: 0.5 * s.spin[i].dot(&n) * dt,
                r_star: s.radius[i],
                m_star: s.inertial_mass[i],
            };
            let law = *self.wall_law(s.material[i], c.wall);
            let out = contact_force(&law, &geo, &mut c.state, dt);
            let s = &mut self.spheres;
            s.force[i] += out.force_on_j;
            s.torque[i] += (-n * arm).cross(&out.force_on_j);
            c.arm = arm;
            c.overlap = overlap;
            c.normal_force = out.normal_force;
            c.sliding = out.sliding;
            c.viscous_force = out.viscous_force;
            c.relative_velocity = u;
            c.shear_strain_energy = out.shear_strain_energy;
            totals.boundary_work += out.force_on_j.dot(&wall.velocity) * dt;
            accumulate(&mut totals, overlap, out.normal_force, out.strain_energy, out.slip_energy);
        }
        self.wall_contacts = wall_contacts;
        totals
    }

    /// Energy taken by the dashpots over this step: -F_visc . u(t) dt, with u(t) the mean of the relative
    /// velocities at t - dt/2 and t + dt/2 (the geometry held at t).
    pub(crate) fn viscous_dissipation(&self) -> f64 {
        let s = &self.spheres;
        let mut total = 0.0;
        for c in &self.contacts {
            if c.viscous_force != Vec3::zeros() {
                let (i, j) = (c.i as usize, c.j as usize);
                let u = relative_velocity(s.velocity[i], s.spin[i], s.velocity[j], s.spin[j], c.normal, c.arm_i, c.arm_j);
                total -= c.viscous_force.dot(&(0.5 * (u + c.relative_velocity))) * self.dt;
            }
        }
        for c in &self.wall_contacts {
            if c.viscous_force != Vec3::zeros() {
                let (i, wall) = (c.sphere as usize, &self.walls[c.wall as usize]);
                let u = relative_velocity(wall.velocity, Vec3::zeros(), s.velocity[i], s.spin[i], wall.normal, 0.0, c.arm);
                total -= c.viscous_force.dot(&(0.5 * (u + c.relative_velocity))) * self.dt;
            }
        }
        total
    }
}

/// Velocity of body j relative to body i at the contact point; the point lies `arm_i` along n from i's centre
/// and `arm_j` along -n from j's centre.
pub fn relative_velocity(vi: Vec3, wi: Vec3, vj: Vec3, wj: Vec3, n: Vec3, arm_i: f64, arm_j: f64) -> Vec3 {
    (vj + wj.cross(&(-n * arm_j))) - (vi + wi.cross(&(n * arm_i)))
}

/// m* = m_i m_j / (m_i + m_j) from inertial masses; a fixed sphere counts as infinitely heavy.
fn effective_mass(s: &super::Spheres, i: usize, j: usize) -> f64 {
    match (s.fixed[i], s.fixed[j]) {
        (false, false) => s.inertial_mass[i] * s.inertial_mass[j] / (s.inertial_mass[i] + s.inertial_mass[j]),
        (true, false) => s.inertial_mass[j],
        (false, true) => s.inertial_mass[i],
        (true, true) => 0.5 * (s.inertial_mass[i] + s.inertial_mass[j]),
    }
}

fn accumulate(t: &mut ForceTotals, overlap: f64, normal_force: f64, strain: f64, slip: f64) {
    t.strain_energy += strain;
    t.slip_energy += slip;
    t.stats.contacts += 1;
    t.stats.max_overlap = t.stats.max_overlap.max(overlap);
    t.stats.max_normal_force = t.stats.max_normal_force.max(normal_force);
}
