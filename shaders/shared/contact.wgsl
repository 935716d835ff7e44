// Contact laws as small pure functions; twin of Rust `physics::contact` (same names, same arguments, in `real`: f32, or f64 in the f64 variant; the
// model is the override constant HERTZ instead of an argument).
//! include shared/real.wgsl
override HERTZ: bool = false;
// Specialisations a scene opts out of (Rust `gpu::Features`): without friction no tangential force exists (the
// Coulomb limit is zero), so the shear history is never read or kept; without dashpots their terms are skipped.
// Either way the results equal the general code's on such a scene up to rounding (there, moments of normal
// forces are zero only to rounding).
override FRICTION: bool = true;
override VISCOUS: bool = true;

// Twin of Rust `gpu::layout::GpuLaw`: a resolved `physics::PairLaw`.
struct Law {
    // Linear: kn, ks [N/m]; Hertz–Mindlin: E*, G* [Pa].
    k_normal: real,
    k_shear: real,
    friction: real,
    damping_ratio_normal: real,
    damping_ratio_shear: real,
    // 1.0 when the normal force is clipped at zero.
    clip_attractive: real,
    // PFC's rolling-resistance coefficient mu_r.
    rolling_friction: real,
    _pad1: real,
}

struct NormalResponse {
    force: real,
    normal_stiffness: real,
    shear_stiffness: real,
    strain_energy: real,
}

fn linear_normal(kn: real, ks: real, overlap: real) -> NormalResponse {
    return NormalResponse(kn * overlap, kn, ks, 0.5 * kn * overlap * overlap);
}

fn hertz_normal(e_star: real, g_star: real, r_star: real, overlap: real) -> NormalResponse {
    let a = sqrt(r_star * overlap);
    let force = 4.0 / 3.0 * e_star * a * overlap;
    return NormalResponse(force, 2.0 * e_star * a, 8.0 * g_star * a, 0.4 * force * overlap);
}

fn dashpot_coefficient(zeta: real, stiffness: real, m_star: real) -> real {
    let factor = select(real(2.0), real(2.0 * sqrt(5.0 / 6.0)), HERTZ);
    return factor * zeta * sqrt(stiffness * m_star);
}

fn rotate_shear(shear: vec3<real>, normal: vec3<real>, twist: real) -> vec3<real> {
    let magnitude = length(shear);
    let projected = shear - normal * dot(normal, shear);
    let p = length(projected);
    if (p <= 0.0 || magnitude <= 0.0) {
        return vec3<real>(0.0);
    }
    let v = projected * (magnitude / p);
    if (twist == 0.0) {
        return v;
    }
    let sc = sin_cos(twist);
    return v * sc.y + cross(normal, v) * sc.x;
}

struct Limited {
    shear: vec3<real>,
    sliding: bool,
}

fn coulomb_limit(trial: vec3<real>, limit: real) -> Limited {
    let t = length(trial);
    if (t > limit) {
        var scaled = vec3<real>(0.0);
        if (t > 0.0) {
            scaled = trial * (max(limit, 0.0) / t);
        }
        return Limited(scaled, true);
    }
    return Limited(trial, false);
}

fn slip_dissipation(before: vec3<real>, after: vec3<real>, displacement: vec3<real>, ks: real) -> real {
    let work = -0.5 * dot(before + after, displacement);
    var stored: real = 0.0;
    if (ks > 0.0) {
        stored = (dot(after, after) - dot(before, before)) / (2.0 * ks);
    }
    return work - stored;
}

struct ContactGeometry {
    normal: vec3<real>,
    overlap: real,
    relative_velocity: vec3<real>,
    twist: real,
    r_star: real,
    m_star: real,
}

struct ContactOutcome {
    force_on_j: vec3<real>,
    normal_force: real,
    viscous_force: vec3<real>,
    strain_energy: real,
    shear_strain_energy: real,
    slip_energy: real,
    sliding: bool,
    // The updated history (Rust: `ContactState::shear`).
    shear: vec3<real>,
    // Elastic normal force and shear tangent stiffness (for `rolling_resistance`).
    elastic_force: real,
    shear_stiffness: real,
}

// The elastic normal response of the scene's model (Rust `physics::contact::normal_response`).
fn normal_response(law: Law, r_star: real, overlap: real) -> NormalResponse {
    if (HERTZ) {
        return hertz_normal(law.k_normal, law.k_shear, r_star, overlap);
    }
    return linear_normal(law.k_normal, law.k_shear, overlap);
}

fn contact_force(law: Law, geo: ContactGeometry, shear_before: vec3<real>, dt: real) -> ContactOutcome {
    let n = geo.normal;
    let elastic = normal_response(law, geo.r_star, geo.overlap);
    let un = dot(geo.relative_velocity, n);
    let ut = geo.relative_velocity - n * un;

    var cn: real = 0.0;
    if (VISCOUS) {
        cn = dashpot_coefficient(law.damping_ratio_normal, elastic.normal_stiffness, geo.m_star);
    }
    var normal_force = elastic.force - cn * un;
    if (law.clip_attractive > 0.5 && normal_force < 0.0) {
        normal_force = 0.0;
    }
    let normal_viscous = normal_force - elastic.force;

    let ks = elastic.shear_stiffness;
    var limited = Limited(vec3<real>(0.0), dot(ut, ut) > 0.0 && ks > 0.0 && dt > 0.0);
    var slip_energy: real = 0.0;
    var shear_viscous = vec3<real>(0.0);
    if (FRICTION) {
        let carried = rotate_shear(shear_before, n, geo.twist);
        let displacement = ut * dt;
        limited = coulomb_limit(carried - displacement * ks, law.friction * elastic.force);
        if (limited.sliding) {
            slip_energy = slip_dissipation(carried, limited.shear, displacement, ks);
        }
        if (VISCOUS && !limited.sliding && law.damping_ratio_shear != 0.0) {
            shear_viscous = -ut * dashpot_coefficient(law.damping_ratio_shear, ks, geo.m_star);
        }
    }
    var shear_strain: real = 0.0;
    if (ks > 0.0) {
        shear_strain = dot(limited.shear, limited.shear) / (2.0 * ks);
    }
    return ContactOutcome(
        n * normal_force + limited.shear + shear_viscous,
        normal_force,
        n * normal_viscous + shear_viscous,
        elastic.strain_energy + shear_strain,
        shear_strain,
        slip_energy,
        limited.sliding,
        limited.shear,
        elastic.force,
        ks,
    );
}

struct RollingOutcome {
    moment: vec3<real>,
    rolling: bool,
    strain_energy: real,
    slip_energy: real,
}

// Twin of Rust `physics::contact::rolling_resistance`: PFC's rolling-resistance linear model, k_r = k_s R*^2 on
// the bending part of the relative rotation, history carried like the shear force, limit mu_r R* F_n.
fn rolling_resistance(before: vec3<real>, normal: vec3<real>, twist: real, relative_rotation: vec3<real>, ks: real, r_star: real, mu_r: real, normal_force: real) -> RollingOutcome {
    let kr = ks * r_star * r_star;
    let carried = rotate_shear(before, normal, twist);
    let bending = relative_rotation - normal * dot(relative_rotation, normal);
    let limited = coulomb_limit(carried - bending * kr, mu_r * r_star * normal_force);
    var strain: real = 0.0;
    if (kr > 0.0) {
        strain = dot(limited.shear, limited.shear) / (2.0 * kr);
    }
    var slip: real = 0.0;
    if (limited.sliding) {
        slip = slip_dissipation(carried, limited.shear, bending, kr);
    }
    return RollingOutcome(limited.shear, limited.sliding, strain, slip);
}

// Twin of Rust `physics::damping::local_damping_force`.
fn local_damping_force(force: vec3<real>, velocity: vec3<real>, alpha: real) -> vec3<real> {
    return -alpha * abs(force) * sign(velocity);
}
