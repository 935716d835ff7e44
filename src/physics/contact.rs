//! Contact laws as small pure functions (normal response, dashpot, shear history, Coulomb limit) and their
//! composition `contact_force`, shared by sphere–sphere and sphere–wall contacts. GPU twin:
//! `shaders/shared/contact.wgsl` (the same functions; this copy takes a few shortcuts exact to rounding, each said
//! where it is taken).
use super::material::{ContactModel, PairLaw};
use crate::Vec3;

/// Elastic normal response at a given overlap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NormalResponse {
    /// Elastic normal force [N], repulsive, >= 0.
    pub force: f64,
    /// Tangent normal stiffness dF/d(overlap) [N/m], used by the dashpot.
    pub normal_stiffness: f64,
    /// Shear stiffness [N/m] of the incremental tangential spring.
    pub shear_stiffness: f64,
    /// Elastic energy stored in the normal spring [J].
    pub strain_energy: f64,
}

/// Linear springs: F = kn u_N, shear stiffness ks.
pub fn linear_normal(kn: f64, ks: f64, overlap: f64) -> NormalResponse {
    NormalResponse {
        force: kn * overlap,
        normal_stiffness: kn,
        shear_stiffness: ks,
        strain_energy: 0.5 * kn * overlap * overlap,
    }
}

/// Hertz–Mindlin (the Hertz/Mindlin forms used by LIGGGHTS and EDEM, equivalent to PFC's):
/// F = 4/3 E* sqrt(R*) u^(3/2), tangent stiffness S_n = 2 E* sqrt(R* u), shear stiffness S_t = 8 G* sqrt(R* u).
pub fn hertz_normal(e_star: f64, g_star: f64, r_star: f64, overlap: f64) -> NormalResponse {
    let a = (r_star * overlap).sqrt();
    let force = 4.0 / 3.0 * e_star * a * overlap;
    NormalResponse {
        force,
        normal_stiffness: 2.0 * e_star * a,
        shear_stiffness: 8.0 * g_star * a,
        strain_energy: 0.4 * force * overlap,
    }
}

/// Dashpot coefficient [N s/m] for a damping ratio zeta.
/// Linear: c = 2 zeta sqrt(k m*), so zeta is the fraction of critical damping.
/// Hertz: Tsuji-type c = 2 sqrt(5/6) zeta sqrt(S m*) with the tangent stiffness S, so that the same zeta gives
/// the same restitution as the linear law when the attractive force is allowed.
pub fn dashpot_coefficient(model: &ContactModel, zeta: f64, stiffness: f64, m_star: f64) -> f64 {
    let factor = match model {
        ContactModel::Linear { .. } => 2.0,
        ContactModel::HertzMindlin { .. } => 2.0 * (5.0f64 / 6.0).sqrt(),
    };
    factor * zeta * (stiffness * m_star).sqrt()
}

/// Carry the shear-force history into the current tangent plane: project out the normal component, keep its
/// magnitude, and turn it about the normal by `twist` radians (the pair's mean spin about n times dt).
#[inline(always)]
pub fn rotate_shear(shear: Vec3, normal: Vec3, twist: f64) -> Vec3 {
    let m2 = shear.norm_squared();
    let along = normal.dot(&shear);
    let projected = shear - normal * along;
    let p2 = projected.norm_squared();
    if p2 <= 0.0 || m2 <= 0.0 {
        return Vec3::zeros();
    }
    // |shear| / |projected| = (1 - c)^(-1/2), c = along^2 / |shear|^2: from its series where c < 1e-6 (the first
    // term left out, 5/16 c^3, is below 1e-18), so that the common case waits on no square root or division.
    let c = along * along * (1.0 / m2);
    let scale = if c < 1e-6 {
        1.0 + c * (0.5 + 0.375 * c)
    } else {
        (m2 / p2).sqrt()
    };
    let v = projected * scale;
    if twist == 0.0 {
        v
    } else {
        let (sin, cos) = small_sin_cos(twist);
        v * cos + normal.cross(&v) * sin
    }
}

/// The angle below which `small_sin_cos` takes its series [rad].
pub(crate) const SMALL_TWIST: f64 = 1e-3;

/// sin and cos of an angle, below 1e-3 rad (a pair's twist in one step, nearly always) from their series to the
/// a^5 and a^4 terms, whose first omitted terms are below 1e-20 of the result: the same to rounding as libm's,
/// without its call.
pub(crate) fn small_sin_cos(a: f64) -> (f64, f64) {
    if a.abs() < SMALL_TWIST {
        let a2 = a * a;
        (
            a - a * a2 * (1.0 / 6.0 - a2 * (1.0 / 120.0)),
            1.0 - a2 * (0.5 - a2 * (1.0 / 24.0)),
        )
    } else {
        a.sin_cos()
    }
}

/// Coulomb limit |T| <= limit: returns the admissible shear force and whether the contact slides.
pub fn coulomb_limit(trial: Vec3, limit: f64) -> (Vec3, bool) {
    // |T| > limit compared squared: a sticking contact (most of them) takes no square root.
    let t2 = trial.norm_squared();
    if limit < 0.0 || t2 > limit * limit {
        let scaled = if t2 > 0.0 {
            trial * (limit.max(0.0) / t2.sqrt())
        } else {
            Vec3::zeros()
        };
        (scaled, true)
    } else {
        (trial, false)
    }
}

/// Energy lost by sliding over one step: the work of the shear force over the tangential displacement (force taken
/// as the mean of its value before and after the step) less the change of the spring's stored energy. Zero for a
/// sticking contact, mu F_n |displacement| for steady sliding.
pub fn slip_dissipation(before: Vec3, after: Vec3, displacement: Vec3, ks: f64) -> f64 {
    let work = -0.5 * (before + after).dot(&displacement);
    let stored = if ks > 0.0 {
        (after.norm_squared() - before.norm_squared()) / (2.0 * ks)
    } else {
        0.0
    };
    work - stored
}

/// What the rolling-resistance spring does in one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RollingOutcome {
    /// Rolling moment on body j (body i receives the opposite) [N m]; also the new history.
    pub moment: Vec3,
    /// The limit mu_r R* F_n was reached.
    pub rolling: bool,
    /// Energy stored in the rolling spring after this step [J].
    pub strain_energy: f64,
    /// Energy dissipated by rolling at the limit this step [J].
    pub slip_energy: f64,
}

/// PFC's rolling-resistance linear model: an incremental rolling spring k_r = k_s R*^2 on the bending part of the
/// relative rotation (j relative to i over the step, twist about the normal removed), its history carried like
/// the shear force's (`rotate_shear`), limited to mu_r R* F_n with F_n the elastic normal force. Its arguments are
/// those of its WGSL twin (`shaders/shared/contact.wgsl`), one by one.
#[allow(
    clippy::too_many_arguments,
    reason = "a pure law with the same arguments as its WGSL twin"
)]
pub fn rolling_resistance(
    before: Vec3,
    normal: Vec3,
    twist: f64,
    relative_rotation: Vec3,
    ks: f64,
    r_star: f64,
    mu_r: f64,
    normal_force: f64,
) -> RollingOutcome {
    let kr = ks * r_star * r_star;
    let carried = rotate_shear(before, normal, twist);
    let bending = relative_rotation - normal * relative_rotation.dot(&normal);
    let (moment, rolling) = coulomb_limit(carried - bending * kr, mu_r * r_star * normal_force);
    RollingOutcome {
        moment,
        rolling,
        strain_energy: if kr > 0.0 {
            moment.norm_squared() / (2.0 * kr)
        } else {
            0.0
        },
        slip_energy: if rolling {
            slip_dissipation(carried, moment, bending, kr)
        } else {
            0.0
        },
    }
}

/// Geometry and kinematics of one contact at the current step.
#[derive(Clone, Copy, Debug)]
pub struct ContactGeometry {
    /// Unit normal from body i to body j (for walls: the wall normal, pointing at the sphere).
    pub normal: Vec3,
    /// Overlap u_N > 0 [m].
    pub overlap: f64,
    /// Velocity of j relative to i at the contact point, at t - dt/2 [m/s].
    pub relative_velocity: Vec3,
    /// Twist of the pair about the normal over the step [rad].
    pub twist: f64,
    /// Effective radius R* and mass m*.
    pub r_star: f64,
    pub m_star: f64,
}

/// Per-contact history kept across steps.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactState {
    /// Elastic shear force on body j [N].
    pub shear: Vec3,
}

/// What one contact does in one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactOutcome {
    /// Total force on body j (body i receives the opposite) [N].
    pub force_on_j: Vec3,
    /// Applied normal force (elastic + dashpot, after clipping) [N].
    pub normal_force: f64,
    /// The viscous part of `force_on_j` [N] (for the dissipation bookkeeping).
    pub viscous_force: Vec3,
    /// Elastic energy stored in the contact after this step [J] (normal and shear springs).
    pub strain_energy: f64,
    /// The shear spring's part of `strain_energy` [J]: dropped with the history when the contact breaks.
    pub shear_strain_energy: f64,
    /// Energy removed from the shear spring by sliding this step [J].
    pub slip_energy: f64,
    pub sliding: bool,
    /// Elastic normal force and shear tangent stiffness (for `rolling_resistance`).
    pub elastic_force: f64,
    pub shear_stiffness: f64,
}

/// The elastic normal response of a pair's model at an overlap (WGSL twin: `normal_response`).
pub fn normal_response(law: &PairLaw, r_star: f64, overlap: f64) -> NormalResponse {
    match law.model {
        ContactModel::Linear { kn, ks } => linear_normal(kn, ks, overlap),
        ContactModel::HertzMindlin { e_star, g_star } => {
            hertz_normal(e_star, g_star, r_star, overlap)
        }
    }
}

/// One contact: elastic normal force, normal dashpot (optionally clipped so that the normal force never
/// attracts), incremental shear spring with history, Coulomb limit mu * F_n(elastic) as in PFC, and a shear
/// dashpot that is inactive while sliding (PFC's convention).
#[inline(always)]
pub fn contact_force(
    law: &PairLaw,
    geo: &ContactGeometry,
    state: &mut ContactState,
    dt: f64,
) -> ContactOutcome {
    let n = geo.normal;
    let elastic = normal_response(law, geo.r_star, geo.overlap);
    let un = geo.relative_velocity.dot(&n);
    let ut = geo.relative_velocity - n * un;

    let cn = dashpot_coefficient(
        &law.model,
        law.damping_ratio_normal,
        elastic.normal_stiffness,
        geo.m_star,
    );
    let mut normal_force = elastic.force - cn * un;
    if law.clip_attractive && normal_force < 0.0 {
        normal_force = 0.0;
    }
    let normal_viscous = normal_force - elastic.force;

    let ks = elastic.shear_stiffness;
    let carried = rotate_shear(state.shear, n, geo.twist);
    let displacement = ut * dt;
    let (shear, sliding) = coulomb_limit(carried - displacement * ks, law.friction * elastic.force);
    let slip_energy = if sliding {
        slip_dissipation(carried, shear, displacement, ks)
    } else {
        0.0
    };
    state.shear = shear;

    let shear_viscous = if sliding || law.damping_ratio_shear == 0.0 {
        Vec3::zeros()
    } else {
        -ut * dashpot_coefficient(&law.model, law.damping_ratio_shear, ks, geo.m_star)
    };
    let shear_strain = if ks > 0.0 {
        shear.norm_squared() / (2.0 * ks)
    } else {
        0.0
    };
    ContactOutcome {
        force_on_j: n * normal_force + shear + shear_viscous,
        normal_force,
        viscous_force: n * normal_viscous + shear_viscous,
        strain_energy: elastic.strain_energy + shear_strain,
        shear_strain_energy: shear_strain,
        slip_energy,
        sliding,
        elastic_force: elastic.force,
        shear_stiffness: ks,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hertz_normal_is_the_derivative_of_its_energy() {
        let (e, g, r) = (1e9, 4e8, 0.01);
        let u = 1e-5;
        let h = 1e-9;
        let de = (hertz_normal(e, g, r, u + h).strain_energy
            - hertz_normal(e, g, r, u - h).strain_energy)
            / (2.0 * h);
        let f = hertz_normal(e, g, r, u).force;
        assert!((de - f).abs() / f < 1e-6);
        let df =
            (hertz_normal(e, g, r, u + h).force - hertz_normal(e, g, r, u - h).force) / (2.0 * h);
        assert!((df - hertz_normal(e, g, r, u).normal_stiffness).abs() / df < 1e-6);
    }

    #[test]
    fn rolling_resistance_sticks_ignores_twist_and_dissipates_at_its_limit() {
        let n = Vec3::new(0.0, 0.0, 1.0);
        let (ks, r, fn_) = (1e5, 0.01, 0.3);
        let kr = ks * r * r;
        // Sticking: the moment opposes the bending rotation; the twist about n adds nothing.
        let small = Vec3::new(1e-6, 0.0, 5e-3);
        let out = rolling_resistance(Vec3::zeros(), n, 0.0, small, ks, r, 0.2, fn_);
        assert!(!out.rolling);
        assert!((out.moment - Vec3::new(-kr * 1e-6, 0.0, 0.0)).norm() < 1e-15);
        assert!((out.strain_energy - 0.5 * kr * 1e-12).abs() < 1e-18);
        assert_eq!(out.slip_energy, 0.0);
        // At the limit: |M| = mu_r R Fn, and steady rolling dissipates mu_r R Fn |dtheta| per step.
        let limit = 0.2 * r * fn_;
        let before = Vec3::new(-limit, 0.0, 0.0);
        let step = Vec3::new(1e-3, 0.0, 0.0);
        let out = rolling_resistance(before, n, 0.0, step, ks, r, 0.2, fn_);
        assert!(out.rolling);
        assert!((out.moment.norm() - limit).abs() < 1e-15);
        assert!((out.slip_energy - limit * 1e-3).abs() < 1e-12 * limit);
        // No rolling friction: no moment.
        let out = rolling_resistance(Vec3::zeros(), n, 0.0, step, ks, r, 0.0, fn_);
        assert_eq!(out.moment, Vec3::zeros());
    }

    #[test]
    fn rotate_shear_keeps_magnitude_and_lies_in_the_plane() {
        let s = Vec3::new(1.0, 2.0, 0.5);
        let n = Vec3::new(0.1, 0.2, 1.0).normalize();
        let r = rotate_shear(s, n, 0.3);
        assert!((r.norm() - s.norm()).abs() < 1e-12);
        assert!(r.dot(&n).abs() < 1e-12);
    }

    #[test]
    fn rotate_shear_series_agree_with_the_closed_forms_to_rounding() {
        // The small-angle series (twist below 1e-3 rad, a normal turned by less than 1e-3 rad from the shear's
        // plane) against the closed forms they replace: |s| / |p| and libm's sin and cos.
        let exact = |s: Vec3, n: Vec3, twist: f64| {
            let p = s - n * n.dot(&s);
            let v = p * (s.norm() / p.norm());
            v * twist.cos() + n.cross(&v) * twist.sin()
        };
        let s = Vec3::new(3.0, -1.5, 0.0);
        for (tilt, twist) in [(0.0, 1e-7), (2e-5, -4e-4), (9e-4, 9.9e-4), (3e-3, 2e-3)] {
            let n = Vec3::new(tilt, 0.5 * tilt, 1.0).normalize();
            let (r, e) = (rotate_shear(s, n, twist), exact(s, n, twist));
            assert!(
                (r - e).norm() <= 4.0 * f64::EPSILON * s.norm(),
                "{tilt} {twist}: {r} {e}"
            );
        }
        for a in [1e-9, -3e-6, 5e-4, -9.99e-4, 1e-3, 0.7] {
            let (sin, cos) = small_sin_cos(a);
            assert!((sin - a.sin()).abs() <= f64::EPSILON * a.abs(), "sin {a}");
            assert!((cos - a.cos()).abs() <= f64::EPSILON, "cos {a}");
        }
    }

    #[test]
    fn coulomb_limit_without_a_limit_slides_with_no_force() {
        assert_eq!(
            coulomb_limit(Vec3::new(1.0, 0.0, 0.0), -1.0),
            (Vec3::zeros(), true)
        );
        assert_eq!(coulomb_limit(Vec3::zeros(), 0.0), (Vec3::zeros(), false));
        let t = Vec3::new(0.3, 0.4, 0.0);
        assert_eq!(coulomb_limit(t, 0.5), (t, false));
    }

    #[test]
    fn slip_dissipation_is_zero_when_sticking_and_mu_fn_du_when_sliding() {
        let ks = 1e4;
        let before = Vec3::new(3.0, 0.0, 0.0);
        let du = Vec3::new(-1e-4, 2e-5, 0.0);
        assert!(slip_dissipation(before, before - du * ks, du, ks).abs() < 1e-15);
        // Steady sliding at the limit 3 N along -x (the force on j opposes its motion +x... here du = +x).
        let du = Vec3::new(1e-3, 0.0, 0.0);
        let limit = Vec3::new(-3.0, 0.0, 0.0);
        assert!((slip_dissipation(limit, limit, du, ks) - 3e-3).abs() < 1e-15);
    }

    #[test]
    fn coulomb_limit_scales_to_the_limit() {
        let (s, sliding) = coulomb_limit(Vec3::new(3.0, 4.0, 0.0), 2.5);
        assert!(sliding);
        assert!((s.norm() - 2.5).abs() < 1e-12);
        let (s, sliding) = coulomb_limit(Vec3::new(3.0, 4.0, 0.0), 6.0);
        assert!(!sliding && s == Vec3::new(3.0, 4.0, 0.0));
    }
}
