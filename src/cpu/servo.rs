//! Stage `servo` of the reference engine: after the forces, each servo-controlled wall's velocity for the next
//! step from its contacts (`physics::servo`). GPU twin: `shaders/servo.wgsl`.
use super::CpuEngine;
use crate::Vec3;
use crate::physics::contact::{dashpot_coefficient, normal_response};
use crate::physics::servo::servo_velocity;

impl CpuEngine {
    /// Per wall, then per mesh: the force along its servo direction (a plane's normal, a mesh's axis) from its
    /// contacts' forces on the spheres (its push on them), and the sums of those contacts' normal tangent
    /// stiffnesses and normal dashpot coefficients, each times (n . direction)^2 (what a move along the
    /// direction does to the overlap).
    pub(crate) fn wall_loads(&self) -> Vec<[f64; 3]> {
        let (nw, nm) = (self.n_walls, self.meshes.len());
        let mut loads = vec![[0.0; 3]; nw + nm];
        for c in &self.wall_contacts {
            let i = c.sphere as usize;
            let m = self.spheres.material[i] as usize;
            let (slot, law, direction) = if c.mesh == super::contacts::NO_MESH {
                let w = c.wall as usize;
                (w, &self.wall_laws[m * nw + w], c.record.normal)
            } else {
                let k = c.mesh as usize;
                let Some(servo) = self.meshes[k].mesh.servo else {
                    continue;
                };
                (nw + k, &self.mesh_laws[m * nm + k], servo.axis)
            };
            let along = c.record.normal.dot(&direction);
            let k = normal_response(law, self.spheres.radius[i], c.record.overlap).normal_stiffness;
            let mass = self.spheres.inertial_mass[i];
            let l = &mut loads[slot];
            l[0] += c.record.force.dot(&direction);
            l[1] += k * along * along;
            l[2] +=
                dashpot_coefficient(&law.model, law.damping_ratio_normal, k, mass) * along * along;
        }
        loads
    }

    /// Set each servo wall's velocity for the coming step and move it by one step of it.
    pub(crate) fn servo_walls(&mut self) {
        let meshes = self.meshes.iter().any(|m| m.mesh.servo.is_some());
        if self.servos.is_empty() && !meshes {
            return;
        }
        let loads = self.wall_loads();
        let points: Vec<Vec3> = self
            .walls
            .iter()
            .take(self.n_walls)
            .map(|w| w.point)
            .collect();
        for &(k, servo) in &self.servos {
            let law = servo.law;
            let v = if law.active(self.time) {
                let area = crate::scene::wall_area(
                    servo.area,
                    self.wall_faces[k],
                    &self.boxes,
                    self.thickness,
                    &points,
                );
                let [force, stiffness, damping] = loads[k];
                servo_velocity(
                    law.target(self.time) * area,
                    force,
                    stiffness,
                    damping,
                    law.gain,
                    self.dt,
                    law.max_velocity,
                )
            } else {
                0.0
            };
            let w = &mut self.walls[k];
            w.servo_velocity = v;
            w.servo_offset += v * self.dt;
        }
        let (time, dt, nw) = (self.time, self.dt, self.n_walls);
        for (k, body) in self.meshes.iter_mut().enumerate() {
            let Some(servo) = body.mesh.servo else {
                continue;
            };
            let law = servo.law;
            let [force, stiffness, damping] = loads[nw + k];
            let v = if law.active(time) {
                servo_velocity(
                    law.target(time),
                    force,
                    stiffness,
                    damping,
                    law.gain,
                    dt,
                    law.max_velocity,
                )
            } else {
                0.0
            };
            body.servo_velocity = v;
            body.servo_offset += v * dt;
        }
    }
}
