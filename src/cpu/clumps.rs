//! Clumps in the reference engine: members' forces and moments summed into each clump's, the rigid-body leapfrog
//! (`physics::clump::rigid_velocities`), members' velocities and positions from the clump's motion. GPU twin:
//! `shaders/clumps.wgsl` (`clump_velocities`, `clump_positions`).
use super::integrate::VelocityTotals;
use super::{CpuEngine, EngineError};
use crate::Vec3;
use crate::physics::clump::rigid_velocities;
use crate::physics::damping::local_damping_force;
use nalgebra::UnitQuaternion;

/// One clump's state: velocity, angular momentum and spin at t - dt/2 (t + dt/2 after step one), centre of mass
/// and orientation at t.
#[derive(Clone, Debug)]
pub struct ClumpBody {
    pub first: usize,
    pub count: usize,
    pub mass: f64,
    pub principal: Vec3,
    pub offsets: Vec<Vec3>,
    pub position: Vec3,
    pub velocity: Vec3,
    pub angular_momentum: Vec3,
    pub spin: Vec3,
    pub orientation: UnitQuaternion<f64>,
    pub fixed: bool,
    pub alpha: f64,
}

impl ClumpBody {
    pub fn new(c: &crate::scene::Clump) -> Self {
        ClumpBody {
            first: c.first,
            count: c.count,
            mass: c.mass,
            principal: c.principal,
            offsets: c.offsets.clone(),
            position: c.position,
            velocity: c.velocity,
            angular_momentum: c.angular_momentum(),
            spin: c.spin,
            orientation: c.orientation,
            fixed: c.fixed,
            alpha: c.local_damping,
        }
    }
}

impl CpuEngine {
    /// Step one for the clumps: F = sum of the members' forces (and loads) + M g, T = sum of arm x force plus the
    /// members' moments about the centre of mass, local damping on both (PFC applies it to the clump), then V, L
    /// and w at t + dt/2; each member gets v = V + w x arm and the clump's spin. Energies are summed per member
    /// (their own masses and inertias: the sum is the clump's kinetic energy), as the GPU does.
    pub(crate) fn integrate_clumps(&mut self) -> Result<VelocityTotals, EngineError> {
        let (dt, g, planar) = (self.dt, self.gravity, self.planar);
        let mut t = VelocityTotals::default();
        let s = &mut self.spheres;
        for body in self.clumps.iter_mut() {
            let members = body.first..body.first + body.count;
            let (mut f, mut m) = (Vec3::zeros(), Vec3::zeros());
            for i in members.clone() {
                let arm = s.position[i] - body.position;
                let (load, moment) = self.applied.get(i).copied().unwrap_or_default();
                f += s.force[i] + load;
                m += arm.cross(&(s.force[i] + load)) + s.torque[i] + moment;
            }
            let (v0, w0) = (body.velocity, body.spin);
            if body.fixed {
                // Prescribed motion: what the others push against it is work from outside.
                let power: f64 = members
                    .clone()
                    .map(|i| s.force[i].dot(&s.velocity[i]) + s.torque[i].dot(&s.spin[i]))
                    .sum();
                t.boundary_work -= power * dt;
            } else {
                f += g * body.mass;
                let (fd, md) = if body.alpha > 0.0 {
                    (
                        local_damping_force(f, v0, body.alpha),
                        local_damping_force(m, w0, body.alpha),
                    )
                } else {
                    (Vec3::zeros(), Vec3::zeros())
                };
                let (mut v1, mut l1, mut w1) = rigid_velocities(
                    &body.orientation,
                    body.principal,
                    1.0 / body.mass,
                    v0,
                    body.angular_momentum,
                    f + fd,
                    m + md,
                    dt,
                );
                if planar {
                    v1.z = 0.0;
                    l1 = Vec3::new(0.0, 0.0, l1.z);
                    w1 = Vec3::new(0.0, 0.0, w1.z);
                }
                if !(v1.iter().chain(w1.iter()).all(|x| x.is_finite())) {
                    return Err(EngineError::NonFinite {
                        step: self.step,
                        time: self.time,
                        sphere: body.first,
                        what: "clump velocity",
                        dt,
                        dt_crit: self.dt_crit,
                    });
                }
                t.local_damping -= (fd.dot(&(0.5 * (v0 + v1))) + md.dot(&(0.5 * (w0 + w1)))) * dt;
                (body.velocity, body.angular_momentum, body.spin) = (v1, l1, w1);
            }
            let w1 = body.spin;
            for i in members {
                let arm = s.position[i] - body.position;
                let v = body.velocity + w1.cross(&arm);
                let (load, moment) = self.applied.get(i).copied().unwrap_or_default();
                t.boundary_work +=
                    (load.dot(&(0.5 * (s.velocity[i] + v))) + moment.dot(&(0.5 * (w0 + w1)))) * dt;
                s.velocity_before[i] = s.velocity[i];
                s.spin_before[i] = s.spin[i];
                // As for fixed spheres, a fixed clump's energy is not the system's.
                if !body.fixed {
                    t.kinetic +=
                        0.25 * s.mass[i] * (s.velocity[i].norm_squared() + v.norm_squared());
                    t.rotational +=
                        0.25 * s.inertia[i] * (s.spin[i].norm_squared() + w1.norm_squared());
                    t.potential -= s.mass[i] * g.dot(&s.position[i]);
                }
                s.velocity[i] = v;
                s.spin[i] = w1;
            }
        }
        Ok(t)
    }

    /// Step two for the clumps: X(t + dt) = X + V dt, q(t + dt) = exp(w dt) q, and every member placed rigidly.
    pub(crate) fn advance_clumps(&mut self) {
        let dt = self.dt;
        let s = &mut self.spheres;
        for body in &mut self.clumps {
            body.position += body.velocity * dt;
            if body.spin != Vec3::zeros() {
                body.orientation =
                    UnitQuaternion::from_scaled_axis(body.spin * dt) * body.orientation;
            }
            for (k, o) in body.offsets.iter().enumerate() {
                let i = body.first + k;
                s.position[i] = body.position + body.orientation.transform_vector(o);
            }
        }
    }
}
