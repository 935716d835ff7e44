//! Prescribed wall motion as functions of time: a translation (constant velocity, optionally ramped up, plus a
//! sinusoid) and a rotation at constant spin about a pivot that moves with the translation. WGSL twin:
//! `wall_pose` in `shaders/forces.wgsl`.
use crate::Vec3;

/// How a wall moves. All zero: at rest.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WallMotion {
    /// Translation velocity [m/s] (reached after `ramp_time`).
    pub velocity: Vec3,
    /// Time over which the velocity rises linearly from zero [s]; 0: from the start.
    pub ramp_time: f64,
    /// Sinusoidal displacement amplitude [m]: A (sin(2 pi f t + phase) - sin(phase)).
    pub amplitude: Vec3,
    /// Frequency f of the sinusoid [Hz].
    pub frequency: f64,
    /// Phase of the sinusoid [rad].
    pub phase: f64,
    /// Angular velocity [rad/s] about `pivot`.
    pub spin: Vec3,
    /// Centre of rotation at t = 0 (it moves with the translation).
    pub pivot: Vec3,
    /// The motion begins at this time [s]; before it the wall rests where it starts.
    pub start: f64,
}

impl WallMotion {
    pub fn is_rest(&self) -> bool {
        self.velocity == Vec3::zeros()
            && (self.amplitude == Vec3::zeros() || self.frequency == 0.0)
            && self.spin == Vec3::zeros()
    }
}

/// Where a wall is at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallPose {
    /// A point of the plane and its unit normal.
    pub point: Vec3,
    pub normal: Vec3,
    /// Translation velocity, angular velocity and the centre of rotation.
    pub velocity: Vec3,
    pub spin: Vec3,
    pub centre: Vec3,
}

impl WallPose {
    /// Velocity of the wall's material point at `x`.
    pub fn velocity_at(&self, x: Vec3) -> Vec3 {
        self.velocity + self.spin.cross(&(x - self.centre))
    }
}

/// Translation at time t: (displacement, velocity).
pub fn wall_translation(m: &WallMotion, t: f64) -> (Vec3, Vec3) {
    if t < m.start {
        return (Vec3::zeros(), Vec3::zeros());
    }
    let t = t - m.start;
    let (mut d, mut v) = if m.ramp_time > 0.0 && t < m.ramp_time {
        (
            m.velocity * (0.5 * t * t / m.ramp_time),
            m.velocity * (t / m.ramp_time),
        )
    } else {
        (m.velocity * (t - 0.5 * m.ramp_time), m.velocity)
    };
    if m.frequency != 0.0 {
        let w = 2.0 * std::f64::consts::PI * m.frequency;
        d += m.amplitude * ((w * t + m.phase).sin() - m.phase.sin());
        v += m.amplitude * (w * (w * t + m.phase).cos());
    }
    (d, v)
}

/// Rotate `v` by the angle |spin| t about the axis of `spin` (Rodrigues).
pub fn rotate(v: Vec3, spin: Vec3, t: f64) -> Vec3 {
    let rate = spin.norm();
    if rate == 0.0 {
        return v;
    }
    let axis = spin / rate;
    let (s, c) = (rate * t).sin_cos();
    v * c + axis.cross(&v) * s + axis * (axis.dot(&v) * (1.0 - c))
}

/// The pose at time t of a wall whose plane passes through `origin` with unit normal `normal` at t = 0.
pub fn wall_pose(m: &WallMotion, origin: Vec3, normal: Vec3, t: f64) -> WallPose {
    let (d, v) = wall_translation(m, t);
    let centre = m.pivot + d;
    let turned = (t - m.start).max(0.0);
    WallPose {
        point: centre + rotate(origin - m.pivot, m.spin, turned),
        normal: rotate(normal, m.spin, turned),
        velocity: v,
        spin: if t < m.start { Vec3::zeros() } else { m.spin },
        centre,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn translation_is_the_integral_of_its_velocity() {
        let m = WallMotion {
            velocity: Vec3::new(0.3, 0.0, -0.1),
            ramp_time: 0.2,
            amplitude: Vec3::new(0.0, 1e-3, 0.0),
            frequency: 7.0,
            phase: 0.4,
            ..WallMotion::default()
        };
        assert_eq!(wall_translation(&m, 0.0).0, Vec3::zeros());
        // Midpoint rule of the velocity against the displacement.
        let (n, t1) = (20_000, 0.5);
        let h = t1 / n as f64;
        let integral = (0..n).fold(Vec3::zeros(), |acc, k| {
            acc + wall_translation(&m, (k as f64 + 0.5) * h).1 * h
        });
        assert!((integral - wall_translation(&m, t1).0).norm() < 1e-9);
        // After the ramp: full velocity plus the sinusoid's.
        let (_, v) = wall_translation(&m, 0.3);
        let w = 2.0 * std::f64::consts::PI * 7.0;
        assert!((v - m.velocity - m.amplitude * (w * (w * 0.3 + 0.4).cos())).norm() < 1e-12);
    }

    #[test]
    fn a_spinning_wall_turns_about_its_pivot() {
        let m = WallMotion {
            spin: Vec3::new(0.0, 0.0, std::f64::consts::FRAC_PI_2),
            pivot: Vec3::new(1.0, 0.0, 0.0),
            ..WallMotion::default()
        };
        // A quarter turn in 1 s: the plane x = 2 with normal -x becomes y = 1 with normal -y.
        let p = wall_pose(&m, Vec3::new(2.0, 0.0, 0.0), Vec3::new(-1.0, 0.0, 0.0), 1.0);
        assert!((p.normal - Vec3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
        assert!((p.point - Vec3::new(1.0, 1.0, 0.0)).norm() < 1e-12);
        // The surface velocity is the spin's: omega x r.
        let v = p.velocity_at(Vec3::new(1.0, 2.0, 0.0));
        assert!((v - Vec3::new(-std::f64::consts::PI, 0.0, 0.0)).norm() < 1e-12);
        assert!(!m.is_rest() && WallMotion::default().is_rest());
    }

    #[test]
    fn a_motion_waits_for_its_start() {
        let m = WallMotion {
            velocity: Vec3::new(0.0, 0.0, -0.2),
            spin: Vec3::new(0.0, 0.0, 1.0),
            start: 0.5,
            ..WallMotion::default()
        };
        let (o, n) = (Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.0, 0.0, -1.0));
        let before = wall_pose(&m, o, n, 0.4);
        assert_eq!(
            (before.point, before.velocity, before.spin),
            (o, Vec3::zeros(), Vec3::zeros())
        );
        let after = wall_pose(&m, o, n, 0.75);
        assert!((after.point - Vec3::new(0.0, 0.0, 0.95)).norm() < 1e-15);
        assert_eq!((after.velocity, after.spin), (m.velocity, m.spin));
    }
}
