//! Central-difference (leapfrog) integration exactly as PFC states it, with local damping, gravity and fixed
//! spheres. GPU twin: `shaders/integrate.wgsl` (the velocity update in `shaders/shared/velocity.wgsl`, which
//! `forces` runs itself where fused). Spheres are updated in parallel in fixed chunks whose energy sums are added
//! in chunk order, so results do not depend on the number of threads.
use super::{CHUNK, CpuEngine, EngineError, Spheres};
use crate::Vec3;
use crate::physics::damping::local_damping_force;
use crate::physics::fluid::drag_coefficient;
use rayon::prelude::*;

/// Energies of the velocity update.
#[derive(Clone, Copy, Debug, Default)]
pub struct VelocityTotals {
    pub kinetic: f64,
    pub rotational: f64,
    pub potential: f64,
    pub local_damping: f64,
    /// Work of fixed (prescribed-velocity) spheres on the others.
    pub boundary_work: f64,
    /// Energy taken by the dashpots over this step at the spheres' velocities. It is -F_visc . u(t) dt over the
    /// contacts, with u(t) the mean of the relative velocities at t - dt/2 and t + dt/2 (the geometry held at
    /// t); u is linear in the bodies' velocities, so the sum is taken per sphere: its dashpot force and moment
    /// from `compute_forces` times its velocity and spin at t. The walls' and a deforming cell's motion add the
    /// rest (`ForceTotals::viscous_moving`).
    pub viscous: f64,
}

impl VelocityTotals {
    pub(crate) fn add(&mut self, o: &VelocityTotals) {
        self.kinetic += o.kinetic;
        self.rotational += o.rotational;
        self.potential += o.potential;
        self.local_damping += o.local_damping;
        self.boundary_work += o.boundary_work;
        self.viscous += o.viscous;
    }
}

impl CpuEngine {
    /// v(t + dt/2) = v(t - dt/2) + (F(t) + F_d) / m dt with F_d = -alpha |F| sign(v(t - dt/2)) per component, and
    /// the same for spins with moments; F includes gravity (with buoyancy) and applied loads. With fluid drag
    /// F = beta (u - v), beta from `physics::fluid` at v(t - dt/2), is taken at the mean of the two half-step
    /// velocities (trapezoidal: second order, stable for any beta dt / m). Fixed spheres keep their velocity.
    /// Drag and loads do work from outside, booked as boundary work. `keep`: the velocities and spins before the
    /// update are kept (`Spheres::velocity_before`, `spin_before`) for an observation of this step.
    pub(crate) fn integrate_velocities(
        &mut self,
        keep: bool,
    ) -> Result<VelocityTotals, EngineError> {
        let dt = self.dt;
        let clumped = if self.clumps.is_empty() {
            VelocityTotals::default()
        } else {
            self.integrate_clumps()?
        };
        let s = &mut self.spheres;
        let inputs = VelocityInputs {
            dt,
            g: self.gravity,
            fluid: self.fluid,
            applied: &self.applied,
            periodic: self.periodic,
            planar: self.planar,
            clump_of: &self.clump_of,
            force: &s.force,
            torque: &s.torque,
            mass: &s.mass,
            inv_m: &s.inv_inertial_mass,
            inv_i: &s.inv_inertia,
            m_in: &s.inertial_mass,
            inertia: &s.inertia,
            fixed: &s.fixed,
            alpha: &s.local_damping,
            position: &s.position,
            radius: &s.radius,
            image: &s.image,
            viscous_force: &s.viscous_force,
            viscous_torque: &s.viscous_torque,
        };
        // Without fluid, loads, a periodic cell, 2D or clumps, a chunk without fixed spheres takes the plain path.
        let plain = inputs.fluid.is_none()
            && inputs.applied.is_empty()
            && inputs.periodic.is_none()
            && !inputs.planar
            && inputs.clump_of.is_empty();
        let parts: Vec<Result<VelocityTotals, usize>> = s
            .velocity
            .par_chunks_mut(CHUNK)
            .zip(s.spin.par_chunks_mut(CHUNK))
            .zip(s.velocity_before.par_chunks_mut(CHUNK))
            .zip(s.spin_before.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (((vel, spin), vel0), spin0))| {
                let first = c * CHUNK;
                let plain = plain && !inputs.fixed[first..first + vel.len()].contains(&true);
                match (plain, keep) {
                    (true, true) => inputs.chunk::<true, true>(first, vel, spin, vel0, spin0),
                    (true, false) => inputs.chunk::<true, false>(first, vel, spin, vel0, spin0),
                    (false, true) => inputs.chunk::<false, true>(first, vel, spin, vel0, spin0),
                    (false, false) => inputs.chunk::<false, false>(first, vel, spin, vel0, spin0),
                }
            })
            .collect();
        let mut total = clumped;
        for p in parts {
            match p {
                Ok(t) => total.add(&t),
                Err(sphere) => {
                    return Err(EngineError::NonFinite {
                        step: self.step,
                        time: self.time,
                        sphere,
                        what: "velocity",
                        dt,
                        dt_crit: self.dt_crit,
                    });
                }
            }
        }
        Ok(total)
    }
}

/// What the velocity update reads of the engine (`CpuEngine::integrate_velocities`).
struct VelocityInputs<'a> {
    dt: f64,
    g: Vec3,
    fluid: Option<crate::scene::Fluid>,
    applied: &'a [(Vec3, Vec3)],
    periodic: Option<crate::physics::periodic::Periodic>,
    planar: bool,
    clump_of: &'a [u32],
    force: &'a [Vec3],
    torque: &'a [Vec3],
    mass: &'a [f64],
    inv_m: &'a [f64],
    inv_i: &'a [f64],
    m_in: &'a [f64],
    inertia: &'a [f64],
    fixed: &'a [bool],
    alpha: &'a [f64],
    position: &'a [Vec3],
    radius: &'a [f64],
    image: &'a [[i32; 3]],
    /// Empty where no law has a dashpot.
    viscous_force: &'a [Vec3],
    viscous_torque: &'a [Vec3],
}

impl VelocityInputs<'_> {
    /// The spheres `first..first + vel.len()`: their new velocities and spins, the old ones kept in `vel0` and
    /// `spin0` where `KEEP` (clump members' are the clumps' to keep), and their energies in sphere order;
    /// `Err(sphere)` where one is not finite. `PLAIN`: the chunk has no fluid, loads, periodic cell, 2D, clumps or
    /// fixed spheres (the same arithmetic without their tests).
    #[inline(always)]
    fn chunk<const PLAIN: bool, const KEEP: bool>(
        &self,
        first: usize,
        vel: &mut [Vec3],
        spin: &mut [Vec3],
        vel0: &mut [Vec3],
        spin0: &mut [Vec3],
    ) -> Result<VelocityTotals, usize> {
        let (dt, g, n) = (self.dt, self.g, vel.len());
        let range = first..first + n;
        let (force, torque, mass) = (
            &self.force[range.clone()],
            &self.torque[range.clone()],
            &self.mass[range.clone()],
        );
        let (inv_m, inv_i, m_in, inertia) = (
            &self.inv_m[range.clone()],
            &self.inv_i[range.clone()],
            &self.m_in[range.clone()],
            &self.inertia[range.clone()],
        );
        let (fixed, alpha, position) = (
            &self.fixed[range.clone()],
            &self.alpha[range.clone()],
            &self.position[range.clone()],
        );
        let viscous = !self.viscous_force.is_empty();
        let (viscous_force, viscous_torque) = if viscous {
            (
                &self.viscous_force[range.clone()],
                &self.viscous_torque[range.clone()],
            )
        } else {
            (&[][..], &[][..])
        };
        // The dashpots' work on sphere k over the step at its velocity and spin at t.
        let dashpot_work = |k: usize, v: Vec3, w: Vec3| {
            (viscous_force[k].dot(&v) + viscous_torque[k].dot(&w)) * dt
        };
        let (spin0, vel0, spin) = (&mut spin0[..n], &mut vel0[..n], &mut spin[..n]);
        let mut t = VelocityTotals::default();
        for k in 0..n {
            let i = first + k;
            let (v0, w0) = (vel[k], spin[k]);
            // Clump members moved with their clump (`integrate_clumps`), a fixed sphere as prescribed: both only
            // give their dashpots' dissipation here.
            let moved = !PLAIN && self.clump_of.get(i).is_some_and(|&c| c != u32::MAX);
            if KEEP && !moved {
                vel0[k] = v0;
                spin0[k] = w0;
            }
            if !PLAIN && (moved || fixed[k]) {
                if fixed[k] && !moved {
                    // What the others push against a fixed sphere is work from outside.
                    t.boundary_work -= (force[k].dot(&v0) + torque[k].dot(&w0)) * dt;
                }
                if viscous {
                    // A clump member's velocity before is its clump's; a fixed sphere's has not changed.
                    let (vb, wb) = if moved { (vel0[k], spin0[k]) } else { (v0, w0) };
                    t.viscous -= dashpot_work(k, 0.5 * (vb + vel[k]), 0.5 * (wb + spin[k]));
                }
                continue;
            }
            let (load, moment) = if PLAIN {
                (Vec3::zeros(), Vec3::zeros())
            } else {
                self.applied.get(i).copied().unwrap_or_default()
            };
            let f = force[k] + g * mass[k] + load;
            let m = torque[k] + moment;
            let fd = if alpha[k] > 0.0 {
                local_damping_force(f, v0, alpha[k])
            } else {
                Vec3::zeros()
            };
            let fluid = if PLAIN { None } else { self.fluid };
            let v1 = match fluid {
                None => v0 + (f + fd) * (inv_m[k] * dt),
                Some(fl) => {
                    let beta = drag_coefficient(
                        fl.drag,
                        fl.density,
                        fl.viscosity,
                        2.0 * self.radius[i],
                        (fl.velocity - v0).norm(),
                    );
                    let h = 0.5 * beta * inv_m[k] * dt;
                    let v1 = (v0 * (1.0 - h) + (f + fd + fl.velocity * beta) * (inv_m[k] * dt))
                        / (1.0 + h);
                    let drag = (fl.velocity - 0.5 * (v0 + v1)) * beta;
                    t.boundary_work += drag.dot(&(0.5 * (v0 + v1))) * dt;
                    v1
                }
            };
            let md = if alpha[k] > 0.0 {
                local_damping_force(m, w0, alpha[k])
            } else {
                Vec3::zeros()
            };
            let mut w1 = w0 + (m + md) * (inv_i[k] * dt);
            let mut v1 = v1;
            if !PLAIN && self.planar {
                // 2D: a disc moves in x and y and turns about z only (three degrees of freedom).
                v1.z = 0.0;
                w1.x = 0.0;
                w1.y = 0.0;
            }
            let (v_mean, w_mean) = (0.5 * (v0 + v1), 0.5 * (w0 + w1));
            if !PLAIN {
                // Loads do work from outside (without any, this adds zero to zero).
                t.boundary_work += (load.dot(&v_mean) + moment.dot(&w_mean)) * dt;
            }
            // One test for the six components (`&`: no branch on each).
            let finite = v1
                .iter()
                .chain(w1.iter())
                .fold(true, |ok, x| ok & x.is_finite());
            if !finite {
                return Err(i);
            }
            vel[k] = v1;
            spin[k] = w1;
            t.local_damping -= (fd.dot(&v_mean) + md.dot(&w_mean)) * dt;
            t.kinetic += 0.25 * m_in[k] * (v0.norm_squared() + v1.norm_squared());
            t.rotational += 0.25 * inertia[k] * (w0.norm_squared() + w1.norm_squared());
            if viscous {
                t.viscous -= dashpot_work(k, v_mean, w_mean);
            }
            // With the unwrapped position in a periodic cell.
            let periodic = if PLAIN { None } else { self.periodic };
            let x = match (periodic, self.image.get(i)) {
                (Some(c), Some(im)) => {
                    position[k]
                        + c.lengths().component_mul(&Vec3::new(
                            im[0] as f64,
                            im[1] as f64,
                            im[2] as f64,
                        ))
                }
                _ => position[k],
            };
            t.potential -= mass[k] * g.dot(&x);
        }
        Ok(t)
    }
}

/// x(t + dt) = x(t) + v(t + dt/2) dt. A sphere's orientation is not kept: nothing about a sphere depends on it
/// (a clump's is, `cpu::clumps`). Returns whether a sphere is now farther than `half` from its place in
/// `reference` (the neighbour list's, `CpuEngine::update_neighbours`; nearest image in a periodic `cell`), and
/// true where `reference` does not hold every sphere: the stale test of the next step's list, in the same loop.
pub fn advance_positions(
    s: &mut Spheres,
    dt: f64,
    reference: &[Vec3],
    half: f64,
    cell: Option<crate::physics::periodic::Periodic>,
) -> bool {
    if reference.len() != s.position.len() {
        s.position
            .par_iter_mut()
            .zip(s.velocity.par_iter())
            .with_min_len(CHUNK)
            .for_each(|(x, v)| *x += v * dt);
        return true;
    }
    s.position
        .par_iter_mut()
        .zip(s.velocity.par_iter())
        .zip(reference.par_iter())
        .with_min_len(CHUNK)
        .map(|((x, v), q)| {
            *x += v * dt;
            let d = *x - q;
            cell.map_or(d, |c| c.min_image(d)).norm_squared() > half * half
        })
        // `|`, not `any`: every sphere moves.
        .reduce(|| false, |a, b| a | b)
}
