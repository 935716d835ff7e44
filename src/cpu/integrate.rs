//! Central-difference (leapfrog) integration exactly as PFC states it, with local damping, gravity and fixed
//! spheres. GPU twin: `shaders/integrate.wgsl`.
use super::{CpuEngine, EngineError, Spheres};
use crate::Vec3;
use crate::physics::damping::local_damping_force;
use nalgebra::UnitQuaternion;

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

impl CpuEngine {
    /// v(t + dt/2) = v(t - dt/2) + (F(t) + F_d) / m dt with F_d = -alpha |F| sign(v(t - dt/2)) per component, and
    /// the same for spins with moments. Fixed spheres keep their velocity.
    pub(crate) fn integrate_velocities(&mut self) -> Result<VelocityTotals, EngineError> {
        let dt = self.dt;
        let g = self.gravity;
        let s = &mut self.spheres;
        let mut t = VelocityTotals::default();
        for i in 0..s.len() {
            let (v0, w0) = (s.velocity[i], s.spin[i]);
            s.velocity_before[i] = v0;
            s.spin_before[i] = w0;
            if s.fixed[i] {
                // The sphere moves as prescribed: what the others push against it is work from outside.
                t.boundary_work -= (s.force[i].dot(&v0) + s.torque[i].dot(&w0)) * dt;
                continue;
            }
            let alpha = s.local_damping[i];
            let f = s.force[i] + g * s.mass[i];
            let fd = if alpha > 0.0 { local_damping_force(f, v0, alpha) } else { Vec3::zeros() };
            let v1 = v0 + (f + fd) * (s.inv_inertial_mass[i] * dt);
            let m = s.torque[i];
            let md = if alpha > 0.0 { local_damping_force(m, w0, alpha) } else { Vec3::zeros() };
            let w1 = w0 + (m + md) * (s.inv_inertia[i] * dt);
            if !(v1.iter().all(|x| x.is_finite()) && w1.iter().all(|x| x.is_finite())) {
                return Err(EngineError::NonFinite {
                    step: self.step,
                    time: self.time,
                    sphere: i,
                    what: "velocity",
                    dt,
                    dt_crit: self.dt_crit,
                });
            }
            s.velocity[i] = v1;
            s.spin[i] = w1;
            t.local_damping -= (fd.dot(&(0.5 * (v0 + v1))) + md.dot(&(0.5 * (w0 + w1)))) * dt;
            t.kinetic += 0.25 * s.inertial_mass[i] * (v0.norm_squared() + v1.norm_squared());
            t.rotational += 0.25 * s.inertia[i] * (w0.norm_squared() + w1.norm_squared());
            t.potential -= s.mass[i] * g.dot(&s.position[i]);
        }
        Ok(t)
    }
}

/// x(t + dt) = x(t) + v(t + dt/2) dt; orientation q(t + dt) = exp(w(t + dt/2) dt) q(t).
pub fn advance_positions(s: &mut Spheres, dt: f64) {
    for i in 0..s.len() {
        s.position[i] += s.velocity[i] * dt;
        let w = s.spin[i];
        if w != Vec3::zeros() {
            s.orientation[i] = UnitQuaternion::from_scaled_axis(w * dt) * s.orientation[i];
        }
    }
}
