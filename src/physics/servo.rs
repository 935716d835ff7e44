//! Servo-controlled walls as PFC moves them: each step the wall's velocity into the domain follows the error
//! between the target and the measured normal force, with the adaptive gain G = alpha A / (k_n N_c dt). WGSL twin:
//! `servo_velocity` in `shaders/servo.wgsl`.

/// What a servo holds a wall to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Servo {
    /// Target normal stress on the wall [Pa], compression positive.
    pub stress: f64,
    /// PFC's relaxation factor alpha (0.8 by default): the fraction of the force error a step removes.
    pub gain: f64,
    /// The largest speed the servo may give the wall [m/s] (with no contact the gain is unbounded).
    pub max_velocity: f64,
    /// The servo acts for from <= t < until [s]; outside it the wall keeps only its prescribed motion.
    pub from: f64,
    pub until: f64,
    /// A cyclic target: `stress + amplitude sin(2 pi frequency (t - from))` (zero amplitude: constant).
    pub amplitude: f64,
    pub frequency: f64,
}

impl Servo {
    pub fn active(&self, t: f64) -> bool {
        t >= self.from && t < self.until
    }

    /// The target at time t (WGSL twin in `shaders/servo.wgsl`).
    pub fn target(&self, t: f64) -> f64 {
        self.stress
            + self.amplitude * (2.0 * std::f64::consts::PI * self.frequency * (t - self.from)).sin()
    }
}

/// The servo's wall velocity along the wall's normal (into the domain: positive compresses) for one step:
/// v = G (sigma_target - sigma) with PFC's G = alpha A / (K dt), K the sum of the normal stiffnesses of the wall's
/// contacts (k_n N_c): the displacement that would remove `gain` of the force error if the contacts kept their
/// stiffness. Contact dashpots (C, the sum of their coefficients) answer a wall velocity at once with C v, so the
/// gain here is alpha A / (K dt + C) (PFC's without dashpots); with PFC's it would oscillate once
/// alpha C > K dt, which normal damping and a small step reach easily. Limited to `max_velocity`, and at full
/// speed towards the target when nothing touches.
pub fn servo_velocity(
    target_force: f64,
    force: f64,
    stiffness: f64,
    damping: f64,
    gain: f64,
    dt: f64,
    max_velocity: f64,
) -> f64 {
    let error = target_force - force;
    let response = stiffness * dt + damping;
    let v = if response > 0.0 {
        gain * error / response
    } else if error > 0.0 {
        max_velocity
    } else if error < 0.0 {
        -max_velocity
    } else {
        0.0
    };
    v.clamp(-max_velocity, max_velocity)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_gain_removes_its_fraction_of_the_error() {
        // 10 contacts of 1e6 N/m, 50 N short of the target: moving 0.8 * 50 / 1e7 m in one step.
        let (k, dt) = (1e7, 1e-6);
        let v = servo_velocity(150.0, 100.0, k, 0.0, 0.8, dt, 10.0);
        assert!((v * dt - 0.8 * 50.0 / k).abs() < 1e-18);
        // Too much force: the wall backs off; the speed limit holds; no contact: full speed in.
        assert!(servo_velocity(100.0, 150.0, k, 0.0, 0.8, dt, 10.0) < 0.0);
        assert_eq!(servo_velocity(1e9, 0.0, k, 0.0, 0.8, dt, 0.5), 0.5);
        assert_eq!(servo_velocity(10.0, 0.0, 0.0, 0.0, 0.8, dt, 0.5), 0.5);
        assert_eq!(servo_velocity(0.0, 10.0, 0.0, 0.0, 0.8, dt, 0.5), -0.5);
        assert_eq!(servo_velocity(0.0, 0.0, 0.0, 0.0, 0.8, dt, 0.5), 0.0);
    }

    #[test]
    fn a_cyclic_target_swings_about_its_mean() {
        let s = Servo {
            stress: 100.0,
            gain: 0.8,
            max_velocity: 1.0,
            from: 0.5,
            until: f64::INFINITY,
            amplitude: 40.0,
            frequency: 2.0,
        };
        assert!((s.target(0.5) - 100.0).abs() < 1e-12);
        assert!((s.target(0.625) - 140.0).abs() < 1e-12);
        assert!((s.target(0.875) - 60.0).abs() < 1e-12);
        assert!(!s.active(0.4) && s.active(0.5));
    }

    #[test]
    fn a_servo_tracks_a_spring_and_dashpot_to_its_target() {
        // A wall pressing springs K with dashpots C: F = K x + C v. The servo settles at x = F_target / K, even
        // with C = 50 K dt (PFC's gain, alpha A / (K dt), would oscillate without bound there).
        let (k, dt, target) = (5e6, 1e-5, 200.0);
        for c in [0.0, 50.0 * k * dt] {
            let (mut x, mut v): (f64, f64) = (0.0, 0.0);
            for _ in 0..3000 {
                let touching = x > 0.0;
                let f = if touching { k * x + c * v } else { 0.0 };
                let (ks, cs) = if touching { (k, c) } else { (0.0, 0.0) };
                v = servo_velocity(target, f, ks, cs, 0.8, dt, 1.0);
                x += v * dt;
            }
            assert!((k * x - target).abs() < 1e-9 * target, "C = {c}: {}", k * x);
        }
        let pfc = |v: f64, x: f64| 0.8 * (200.0 - k * x - 50.0 * k * dt * v) / (k * dt);
        assert!(
            pfc(1e-3, 0.0).abs() > 1e-3 * 30.0,
            "PFC's gain amplifies the dashpot's answer"
        );
    }
}
