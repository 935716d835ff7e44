//! Fluid–particle forces on single spheres in a prescribed uniform flow: Stokes drag and a Di Felice-type drag, as
//! a drag coefficient beta [N s/m] such that F = beta (u - v). WGSL twin: `drag_coefficient` in
//! `shaders/shared/velocity.wgsl`. Buoyancy is applied as a reduced gravitational mass (`scene`).

/// The drag law of a scene's fluid.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DragLaw {
    #[default]
    None,
    /// F = 3 pi mu d (u - v).
    Stokes,
    /// F = 1/2 rho_f C_d (pi d^2 / 4) |u - v| (u - v) eps^(2 - chi), C_d = (0.63 + 4.8 / sqrt(Re))^2 (Dallavalle),
    /// Re = rho_f d |u - v| / mu; the voidage eps is taken as 1 (dilute: no local porosity is computed), so the
    /// Di Felice correction eps^(2 - chi) is 1.
    DiFelice,
}

/// The drag coefficient beta of a sphere of diameter `d` moving at `relative_speed` = |u - v| through a fluid of
/// density `rho_f` and viscosity `mu`: F = beta (u - v).
pub fn drag_coefficient(law: DragLaw, rho_f: f64, mu: f64, d: f64, relative_speed: f64) -> f64 {
    match law {
        DragLaw::None => 0.0,
        DragLaw::Stokes => 3.0 * std::f64::consts::PI * mu * d,
        DragLaw::DiFelice => {
            let re = rho_f * d * relative_speed / mu;
            if re <= 0.0 {
                // The Re -> 0 limit of C_d |u - v| is 4.8^2 mu / (rho_f d): Stokes-like.
                return 0.5 * std::f64::consts::PI * d * d / 4.0 * 4.8 * 4.8 * mu / d;
            }
            let cd = (0.63 + 4.8 / re.sqrt()).powi(2);
            0.5 * rho_f * cd * std::f64::consts::PI * d * d / 4.0 * relative_speed
        }
    }
}

/// The drag law's terminal speed of a sphere (diameter `d`, density `rho_s`) under gravity `g` in the fluid,
/// settling or (lighter than the fluid) rising, by bisection on the force balance (for tests).
pub fn terminal_speed(law: DragLaw, rho_s: f64, rho_f: f64, mu: f64, d: f64, g: f64) -> f64 {
    let weight = (rho_s - rho_f).abs() * std::f64::consts::PI * d * d * d / 6.0 * g;
    let (mut lo, mut hi) = (0.0, 1.0);
    while drag_coefficient(law, rho_f, mu, d, hi) * hi < weight && hi < 1e12 {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if drag_coefficient(law, rho_f, mu, d, mid) * mid < weight {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stokes_terminal_speed_is_the_closed_form_and_di_felice_tends_to_stokes_like_at_small_re() {
        let (rho_s, rho_f, mu, d, g) = (2500.0, 1000.0, 1.0, 1e-3, 9.81);
        let v = terminal_speed(DragLaw::Stokes, rho_s, rho_f, mu, d, g);
        let closed = (rho_s - rho_f) * g * d * d / (18.0 * mu);
        assert!((v / closed - 1.0).abs() < 1e-12, "{v} against {closed}");
        // Dallavalle's C_d is 24/Re-like only in order of magnitude (4.8^2 = 23.04): within 5 % of Stokes at Re ~ 1e-6.
        let vd = terminal_speed(DragLaw::DiFelice, rho_s, rho_f, mu, d, g);
        assert!((vd / v - 24.0 / 23.04).abs() < 0.05, "{vd} against {v}");
    }
}
