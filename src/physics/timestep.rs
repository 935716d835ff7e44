//! Critical time step estimates: PFC's per-sphere sqrt(m/k) for linear springs, the Rayleigh step for Hertz.

/// PFC's estimate for one sphere with one linear contact: min(sqrt(m/kn), sqrt(I/(ks r^2))).
/// This is half the stability limit 2 sqrt(m/k) of a single spring-mass; the safety factor covers coordination.
pub fn critical_step_linear(mass: f64, inertia: f64, radius: f64, kn: f64, ks: f64) -> f64 {
    let translational = if kn > 0.0 {
        (mass / kn).sqrt()
    } else {
        f64::INFINITY
    };
    let rotational = if ks > 0.0 {
        (inertia / (ks * radius * radius)).sqrt()
    } else {
        f64::INFINITY
    };
    translational.min(rotational)
}

/// Rayleigh time step T_R = pi R sqrt(rho/G) / (0.1631 nu + 0.8766), G = E / (2 (1 + nu)).
pub fn rayleigh_step(radius: f64, density: f64, youngs_modulus: f64, poisson_ratio: f64) -> f64 {
    let g = youngs_modulus / (2.0 * (1.0 + poisson_ratio));
    std::f64::consts::PI * radius * (density / g).sqrt() / (0.1631 * poisson_ratio + 0.8766)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rayleigh_step_of_glass() {
        // R = 10 mm glass (case A): G = 2e10 Pa, T_R = pi 0.01 sqrt(2800/2e10) / 0.90922 = 12.93 us.
        let t = rayleigh_step(0.01, 2800.0, 4.8e10, 0.2);
        assert!((t - 12.929e-6).abs() < 0.01e-6, "{t}");
    }

    #[test]
    fn linear_step_is_sqrt_m_over_k() {
        let t = critical_step_linear(1.0, 0.4, 1.0, 100.0, 0.0);
        assert!((t - 0.1).abs() < 1e-15);
    }
}
