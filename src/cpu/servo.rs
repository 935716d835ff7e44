//! Stage `servo` of the reference engine: after the forces, each servo-controlled wall's velocity for the next
//! step from its contacts (`physics::servo`). GPU twin: `shaders/servo.wgsl`.
use super::CpuEngine;
use crate::Vec3;
use crate::physics::contact::{dashpot_coefficient, normal_response};
use crate::physics::servo::servo_velocity;

impl CpuEngine {
    /// Per wall: the normal force (from its contacts' forces on the spheres, pushing them off the wall), and the
    /// sums of those contacts' normal tangent stiffnesses and normal dashpot coefficients.
    pub(crate) fn wall_loads(&self) -> Vec<[f64; 3]> {
        let nw = self.n_walls;
        let mut loads = vec![[0.0; 3]; nw];
        for c in self.wall_contacts.iter().filter(|c| c.mesh == super::contacts::NO_MESH) {
            let (w, i) = (c.wall as usize, c.sphere as usize);
            let law = &self.wall_laws[self.spheres.material[i] as usize * nw + w];
            let k = normal_response(law, self.spheres.radius[i], c.record.overlap).normal_stiffness;
            let m = self.spheres.inertial_mass[i];
            let l = &mut loads[w];
            l[0] += c.record.force.dot(&c.record.normal);
            l[1] += k;
            l[2] += dashpot_coefficient(&law.model, law.damping_ratio_normal, k, m);
        }
        loads
    }

    /// Set each servo wall's velocity for the coming step and move it by one step of it.
    pub(crate) fn servo_walls(&mut self) {
        if self.servos.is_empty() {
            return;
        }
        let loads = self.wall_loads();
        let points: Vec<Vec3> = self.walls.iter().take(self.n_walls).map(|w| w.point).collect();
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
                    law.stress * area,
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
    }
}
