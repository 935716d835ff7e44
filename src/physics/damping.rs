//! Damping: restitution <-> damping ratio (closed form, and calibrated for a clipped normal force) and PFC's
//! local damping. GPU twin of `local_damping_force`: `shaders/shared/damping.wgsl` (to come with the GPU engine).
use crate::Vec3;

/// Which normal law a damping ratio is calibrated for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NormalLaw {
    Linear,
    Hertz,
}

/// zeta = -ln e / sqrt(pi^2 + ln^2 e): exact for a linear spring-dashpot whose force may attract, and for the
/// Tsuji-type Hertz dashpot of `contact::dashpot_coefficient` (whose restitution is speed-independent).
pub fn damping_ratio_from_restitution(e: f64) -> f64 {
    let l = e.ln();
    -l / (std::f64::consts::PI.powi(2) + l * l).sqrt()
}

/// Restitution of a normal impact with damping ratio `zeta`, integrated in dimensionless form (unit mass, unit
/// stiffness, unit approach speed) with RK4. `clipped`: the normal force never goes below zero, so the contact
/// ends when the force vanishes. Speed-independent for both laws, so it holds for every impact.
pub fn restitution_for_damping_ratio(law: NormalLaw, zeta: f64, clipped: bool) -> f64 {
    // Dimensionless force: linear f = x + 2 zeta v; Hertz f = x^1.5 + sqrt(5) zeta x^0.25 v (see module docs).
    let force = |x: f64, v: f64| -> f64 {
        let xp = x.max(0.0);
        let f = match law {
            NormalLaw::Linear => xp + 2.0 * zeta * v,
            NormalLaw::Hertz => xp.powf(1.5) + 5f64.sqrt() * zeta * xp.powf(0.25) * v,
        };
        if clipped { f.max(0.0) } else { f }
    };
    let h = 1e-3;
    let (mut x, mut v) = (0.0f64, 1.0f64);
    for _ in 0..1_000_000 {
        let a1 = -force(x, v);
        let (x2, v2) = (x + 0.5 * h * v, v + 0.5 * h * a1);
        let a2 = -force(x2, v2);
        let (x3, v3) = (x + 0.5 * h * v2, v + 0.5 * h * a2);
        let a3 = -force(x3, v3);
        let (x4, v4) = (x + h * v3, v + h * a3);
        let a4 = -force(x4, v4);
        let xn = x + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4);
        let vn = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
        if xn <= 0.0 && vn < 0.0 {
            // Interpolate the exit speed at x = 0.
            let s = x / (x - xn);
            return -(v + s * (vn - v));
        }
        if clipped && vn < 0.0 && force(xn, vn) <= 0.0 {
            // From here on no force acts: the sphere leaves at constant speed.
            return -vn;
        }
        x = xn;
        v = vn;
    }
    0.0
}

/// The damping ratio that gives restitution `e` (0 < e <= 1) for the given law and clipping convention.
/// Unclipped: the closed form. Clipped: bisection on `restitution_for_damping_ratio`, since clipping ends the
/// contact early and raises the restitution (the table of case C/D in ../shared/validation).
pub fn damping_ratio_for_restitution(law: NormalLaw, e: f64, clipped: bool) -> Result<f64, String> {
    if !(e > 0.0 && e <= 1.0) {
        return Err(format!("restitution must be in (0, 1], got {e}"));
    }
    if e == 1.0 {
        return Ok(0.0);
    }
    if !clipped {
        return Ok(damping_ratio_from_restitution(e));
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    while restitution_for_damping_ratio(law, hi, true) > e {
        hi *= 2.0;
        if hi > 64.0 {
            return Err(format!(
                "restitution {e} cannot be reached with a clipped normal force"
            ));
        }
    }
    // 36 halvings: zeta to about 1e-11, far below what the restitution tolerance needs.
    for _ in 0..36 {
        let mid = 0.5 * (lo + hi);
        if restitution_for_damping_ratio(law, mid, true) > e {
            lo = mid
        } else {
            hi = mid
        }
    }
    Ok(0.5 * (lo + hi))
}

/// PFC local damping, per component: F_d = -alpha |F| sign(v) with v the velocity at t - dt/2 (sign(0) = 0).
/// Works for forces with velocities and for moments with angular velocities alike.
pub fn local_damping_force(force: Vec3, velocity: Vec3, alpha: f64) -> Vec3 {
    Vec3::from_fn(|k, _| {
        let s = if velocity[k] > 0.0 {
            1.0
        } else if velocity[k] < 0.0 {
            -1.0
        } else {
            0.0
        };
        -alpha * force[k].abs() * s
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_matches_validation_case_d() {
        // ../shared/validation case D: e = 0.9, 0.5, 0.1 -> zeta = 0.033518, 0.215454, 0.591155.
        for (e, z) in [(0.9, 0.033518), (0.5, 0.215454), (0.1, 0.591155)] {
            assert!((damping_ratio_from_restitution(e) - z).abs() < 1e-6);
        }
    }

    #[test]
    fn integrated_restitution_reproduces_the_published_clipping_tables() {
        // Linear (case D): clipped e for e_target = 0.9, 0.5, 0.1 is 0.90203, 0.55028, 0.25273.
        for (e, clipped) in [(0.9, 0.90203), (0.5, 0.55028), (0.1, 0.25273)] {
            let z = damping_ratio_from_restitution(e);
            assert!((restitution_for_damping_ratio(NormalLaw::Linear, z, false) - e).abs() < 1e-5);
            assert!(
                (restitution_for_damping_ratio(NormalLaw::Linear, z, true) - clipped).abs() < 1e-4
            );
        }
        // Hertz with the Tsuji-type dashpot (case C): 0.1 -> 0.2527, 0.3 -> 0.3971, 0.7 -> 0.7182, 0.9 -> 0.9020.
        for (e, clipped) in [(0.1, 0.2527), (0.3, 0.3971), (0.7, 0.7182), (0.9, 0.9020)] {
            let z = damping_ratio_from_restitution(e);
            assert!(
                (restitution_for_damping_ratio(NormalLaw::Hertz, z, false) - e).abs() < 1e-4,
                "e={e}"
            );
            assert!(
                (restitution_for_damping_ratio(NormalLaw::Hertz, z, true) - clipped).abs() < 1e-4,
                "e={e}"
            );
        }
    }

    #[test]
    fn clipped_calibration_inverts() {
        for law in [NormalLaw::Linear, NormalLaw::Hertz] {
            for e in [0.2, 0.4, 0.6, 0.8] {
                let z = damping_ratio_for_restitution(law, e, true).expect("reachable");
                assert!((restitution_for_damping_ratio(law, z, true) - e).abs() < 1e-6);
            }
        }
        assert!(damping_ratio_for_restitution(NormalLaw::Linear, 0.0, true).is_err());
    }

    #[test]
    fn local_damping_opposes_velocity() {
        let f = local_damping_force(Vec3::new(2.0, -3.0, 1.0), Vec3::new(1.0, 1.0, 0.0), 0.7);
        assert!((f - Vec3::new(-1.4, -2.1, 0.0)).norm() < 1e-15, "{f}");
    }
}
