//! Materials as the engines see them, and the pairwise mixing rules that turn two materials into one contact law.
use serde::Serialize;

/// Contact stiffness model of a material.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "model", rename_all = "kebab-case")]
pub enum MaterialModel {
    /// Linear springs: `kn`, `ks` are the contact stiffnesses [N/m] of two bodies of this material.
    Linear { kn: f64, ks: f64 },
    /// Hertz–Mindlin from Young's modulus [Pa] and Poisson's ratio.
    HertzMindlin {
        youngs_modulus: f64,
        poisson_ratio: f64,
    },
}

/// A resolved material (the scene layer has already turned restitution into damping ratios).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Material {
    pub name: String,
    /// Density [kg/m^3].
    pub density: f64,
    pub model: MaterialModel,
    /// Coulomb friction coefficient.
    pub friction: f64,
    /// Rolling-resistance coefficient mu_r (PFC's rolling-resistance linear model).
    pub rolling_friction: f64,
    /// Normal viscous damping as a fraction of critical damping.
    pub damping_ratio_normal: f64,
    /// Shear viscous damping as a fraction of critical damping.
    pub damping_ratio_shear: f64,
    /// Clip the normal force at zero (no attractive dashpot force).
    pub clip_attractive: bool,
    /// Local (non-viscous) damping coefficient alpha of spheres of this material.
    pub local_damping: f64,
}

/// Contact stiffness model of a pair.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContactModel {
    Linear {
        kn: f64,
        ks: f64,
    },
    /// Effective moduli: 1/E* = (1-nu1^2)/E1 + (1-nu2^2)/E2, 1/G* = 2(2-nu1)(1+nu1)/E1 + 2(2-nu2)(1+nu2)/E2.
    HertzMindlin {
        e_star: f64,
        g_star: f64,
    },
}

/// The contact law between two materials (sphere-sphere, or sphere-wall with the wall's material).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairLaw {
    pub model: ContactModel,
    pub friction: f64,
    /// Rolling-resistance coefficient mu_r: the rolling moment is limited to mu_r R* |F_n|.
    pub rolling_friction: f64,
    pub damping_ratio_normal: f64,
    pub damping_ratio_shear: f64,
    pub clip_attractive: bool,
}

impl PairLaw {
    /// Whether the law has a normal or shear dashpot.
    pub fn has_dashpot(&self) -> bool {
        self.damping_ratio_normal != 0.0 || self.damping_ratio_shear != 0.0
    }
}

/// Mixing rules (documented in the README):
/// - linear stiffness: springs in series, scaled so that equal materials keep their value, k = 2 k1 k2 / (k1 + k2);
/// - Hertz–Mindlin: E*, G* as above; `rigid_b` makes body b infinitely stiff (walls are rigid unless deformable);
/// - friction and rolling friction: the smaller coefficient; damping ratios: the mean; clipping: if either material clips.
///
/// Both materials must use the same model family; the scene layer refuses mixed scenes before this is called.
pub fn mix(a: &Material, b: &Material, rigid_b: bool) -> PairLaw {
    let model = match (a.model, b.model) {
        (MaterialModel::Linear { kn: k1, ks: s1 }, MaterialModel::Linear { kn: k2, ks: s2 }) => {
            ContactModel::Linear {
                kn: series(k1, k2),
                ks: series(s1, s2),
            }
        }
        (
            MaterialModel::HertzMindlin {
                youngs_modulus: e1,
                poisson_ratio: n1,
            },
            MaterialModel::HertzMindlin {
                youngs_modulus: e2,
                poisson_ratio: n2,
            },
        ) => {
            let (inv_e2, inv_g2) = if rigid_b {
                (0.0, 0.0)
            } else {
                ((1.0 - n2 * n2) / e2, 2.0 * (2.0 - n2) * (1.0 + n2) / e2)
            };
            let inv_e = (1.0 - n1 * n1) / e1 + inv_e2;
            let inv_g = 2.0 * (2.0 - n1) * (1.0 + n1) / e1 + inv_g2;
            ContactModel::HertzMindlin {
                e_star: 1.0 / inv_e,
                g_star: 1.0 / inv_g,
            }
        }
        // Unreachable for validated scenes; fall back to the first material's model so that nothing panics.
        (MaterialModel::Linear { kn, ks }, _) => ContactModel::Linear { kn, ks },
        (
            MaterialModel::HertzMindlin {
                youngs_modulus,
                poisson_ratio,
            },
            _,
        ) => {
            let inv_e = 2.0 * (1.0 - poisson_ratio * poisson_ratio) / youngs_modulus;
            let inv_g = 4.0 * (2.0 - poisson_ratio) * (1.0 + poisson_ratio) / youngs_modulus;
            ContactModel::HertzMindlin {
                e_star: 1.0 / inv_e,
                g_star: 1.0 / inv_g,
            }
        }
    };
    PairLaw {
        model,
        friction: a.friction.min(b.friction),
        rolling_friction: a.rolling_friction.min(b.rolling_friction),
        damping_ratio_normal: 0.5 * (a.damping_ratio_normal + b.damping_ratio_normal),
        damping_ratio_shear: 0.5 * (a.damping_ratio_shear + b.damping_ratio_shear),
        clip_attractive: a.clip_attractive || b.clip_attractive,
    }
}

/// Series combination scaled so that equal stiffnesses are kept: 2 k1 k2 / (k1 + k2); zero if either is zero.
fn series(k1: f64, k2: f64) -> f64 {
    if k1 + k2 > 0.0 {
        2.0 * k1 * k2 / (k1 + k2)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hertz(e: f64, nu: f64) -> Material {
        Material {
            name: "m".into(),
            density: 2500.0,
            model: MaterialModel::HertzMindlin {
                youngs_modulus: e,
                poisson_ratio: nu,
            },
            friction: 0.5,
            rolling_friction: 0.0,
            damping_ratio_normal: 0.1,
            damping_ratio_shear: 0.0,
            clip_attractive: false,
            local_damping: 0.0,
        }
    }

    #[test]
    fn hertz_mixing_matches_validation_definitions() {
        // ../shared/validation: two identical spheres E* = E/(2(1-nu^2)); rigid wall E* = E/(1-nu^2).
        let m = hertz(4.8e10, 0.2);
        let pair = mix(&m, &m, false);
        let wall = mix(&m, &m, true);
        let ContactModel::HertzMindlin { e_star, g_star } = pair.model else {
            panic!("not hertz")
        };
        assert!((e_star - 4.8e10 / (2.0 * 0.96)).abs() < 1.0);
        let g = 4.8e10 / 2.4;
        // G* = G / (2 (2 - nu)) for two identical spheres.
        assert!((g_star - g / (2.0 * 1.8)).abs() / g_star < 1e-12);
        let ContactModel::HertzMindlin { e_star: ew, .. } = wall.model else {
            panic!("not hertz")
        };
        assert!((ew - 4.8e10 / 0.96).abs() < 1.0);
    }

    #[test]
    fn linear_mixing_keeps_equal_stiffness_and_takes_min_friction() {
        let mut a = hertz(1.0, 0.0);
        a.model = MaterialModel::Linear { kn: 1e6, ks: 2e5 };
        let mut b = a.clone();
        b.model = MaterialModel::Linear { kn: 3e6, ks: 2e5 };
        b.friction = 0.2;
        let same = mix(&a, &a, false);
        assert_eq!(same.model, ContactModel::Linear { kn: 1e6, ks: 2e5 });
        let ab = mix(&a, &b, false);
        assert_eq!(ab.model, ContactModel::Linear { kn: 1.5e6, ks: 2e5 });
        assert_eq!(ab.friction, 0.2);
    }
}
