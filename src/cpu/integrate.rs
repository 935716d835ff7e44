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
}

impl VelocityTotals {
    pub(crate) fn add(&mut self, o: &VelocityTotals) {
        self.kinetic += o.kinetic;
        self.rotational += o.rotational;
        self.potential += o.potential;
        self.local_damping += o.local_damping;
        self.boundary_work += o.boundary_work;
    }
}

impl CpuEngine {
    /// v(t + dt/2) = v(t - dt/2) + (F(t) + F_d) / m dt with F_d = -alpha |F| sign(v(t - dt/2)) per component, and
    /// the same for spins with moments; F includes gravity (with buoyancy) and applied loads. With fluid drag
    /// F = beta (u - v), beta from `physics::fluid` at v(t - dt/2), is taken at the mean of the two half-step
    /// velocities (trapezoidal: second order, stable for any beta dt / m). Fixed spheres keep their velocity.
    /// Drag and loads do work from outside, booked as boundary work.
    pub(crate) fn integrate_velocities(&mut self) -> Result<VelocityTotals, EngineError> {
        let (dt, g) = (self.dt, self.gravity);
        let clumped = if self.clumps.is_empty() {
            VelocityTotals::default()
        } else {
            self.integrate_clumps()?
        };
        let (fluid, applied, periodic, planar) =
            (self.fluid, &self.applied, self.periodic, self.planar);
        let clump_of = &self.clump_of;
        let s = &mut self.spheres;
        let (force, torque, mass, inv_m, inv_i) = (
            &s.force,
            &s.torque,
            &s.mass,
            &s.inv_inertial_mass,
            &s.inv_inertia,
        );
        let (m_in, inertia, fixed, alpha, position, radius) = (
            &s.inertial_mass,
            &s.inertia,
            &s.fixed,
            &s.local_damping,
            &s.position,
            &s.radius,
        );
        let image = &s.image;
        let parts: Vec<Result<VelocityTotals, usize>> = s
            .velocity
            .par_chunks_mut(CHUNK)
            .zip(s.spin.par_chunks_mut(CHUNK))
            .zip(s.velocity_before.par_chunks_mut(CHUNK))
            .zip(s.spin_before.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (((vel, spin), vel0), spin0))| {
                let mut t = VelocityTotals::default();
                for k in 0..vel.len() {
                    let i = c * CHUNK + k;
                    // Clump members moved with their clump (`integrate_clumps`).
                    if clump_of.get(i).is_some_and(|&c| c != u32::MAX) {
                        continue;
                    }
                    let (v0, w0) = (vel[k], spin[k]);
                    vel0[k] = v0;
                    spin0[k] = w0;
                    if fixed[i] {
                        // The sphere moves as prescribed: what the others push against it is work from outside.
                        t.boundary_work -= (force[i].dot(&v0) + torque[i].dot(&w0)) * dt;
                        continue;
                    }
                    let (load, moment) = applied.get(i).copied().unwrap_or_default();
                    let f = force[i] + g * mass[i] + load;
                    let m = torque[i] + moment;
                    let fd = if alpha[i] > 0.0 {
                        local_damping_force(f, v0, alpha[i])
                    } else {
                        Vec3::zeros()
                    };
                    let v1 = match fluid {
                        None => v0 + (f + fd) * (inv_m[i] * dt),
                        Some(fl) => {
                            let beta = drag_coefficient(
                                fl.drag,
                                fl.density,
                                fl.viscosity,
                                2.0 * radius[i],
                                (fl.velocity - v0).norm(),
                            );
                            let h = 0.5 * beta * inv_m[i] * dt;
                            let v1 = (v0 * (1.0 - h)
                                + (f + fd + fl.velocity * beta) * (inv_m[i] * dt))
                                / (1.0 + h);
                            let drag = (fl.velocity - 0.5 * (v0 + v1)) * beta;
                            t.boundary_work += drag.dot(&(0.5 * (v0 + v1))) * dt;
                            v1
                        }
                    };
                    let md = if alpha[i] > 0.0 {
                        local_damping_force(m, w0, alpha[i])
                    } else {
                        Vec3::zeros()
                    };
                    let mut w1 = w0 + (m + md) * (inv_i[i] * dt);
                    let mut v1 = v1;
                    if planar {
                        // 2D: a disc moves in x and y and turns about z only (three degrees of freedom).
                        v1.z = 0.0;
                        w1.x = 0.0;
                        w1.y = 0.0;
                    }
                    t.boundary_work +=
                        (load.dot(&(0.5 * (v0 + v1))) + moment.dot(&(0.5 * (w0 + w1)))) * dt;
                    if !(v1.iter().all(|x| x.is_finite()) && w1.iter().all(|x| x.is_finite())) {
                        return Err(i);
                    }
                    vel[k] = v1;
                    spin[k] = w1;
                    t.local_damping -=
                        (fd.dot(&(0.5 * (v0 + v1))) + md.dot(&(0.5 * (w0 + w1)))) * dt;
                    t.kinetic += 0.25 * m_in[i] * (v0.norm_squared() + v1.norm_squared());
                    t.rotational += 0.25 * inertia[i] * (w0.norm_squared() + w1.norm_squared());
                    // With the unwrapped position in a periodic cell.
                    let x = match (periodic, image.get(i)) {
                        (Some(c), Some(k)) => {
                            position[i]
                                + c.lengths().component_mul(&Vec3::new(
                                    k[0] as f64,
                                    k[1] as f64,
                                    k[2] as f64,
                                ))
                        }
                        _ => position[i],
                    };
                    t.potential -= mass[i] * g.dot(&x);
                }
                Ok(t)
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

/// x(t + dt) = x(t) + v(t + dt/2) dt. A sphere's orientation is not kept: nothing about a sphere depends on it
/// (a clump's is, `cpu::clumps`).
pub fn advance_positions(s: &mut Spheres, dt: f64) {
    s.position
        .par_iter_mut()
        .zip(s.velocity.par_iter())
        .with_min_len(CHUNK)
        .for_each(|(x, v)| *x += v * dt);
}
