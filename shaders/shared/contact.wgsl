// Contact laws as small pure functions; twin of Rust `physics::contact` (same names, same arguments, f32; the
// model is the override constant HERTZ instead of an argument).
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
    k_normal: f32,
    k_shear: f32,
    friction: f32,
    damping_ratio_normal: f32,
    damping_ratio_shear: f32,
    // 1.0 when the normal force is clipped at zero.
    clip_attractive: f32,
    _pad0: f32,
    _pad1: f32,
}

struct NormalResponse {
    force: f32,
    normal_stiffness: f32,
    shear_stiffness: f32,
    strain_energy: f32,
}

fn linear_normal(kn: f32, ks: f32, overlap: f32) -> NormalResponse {
    return NormalResponse(kn * overlap, kn, ks, 0.5 * kn * overlap * overlap);
}

fn hertz_normal(e_star: f32, g_star: f32, r_star: f32, overlap: f32) -> NormalResponse {
    let a = sqrt(r_star * overlap);
    let force = 4.0 / 3.0 * e_star * a * overlap;
    return NormalResponse(force, 2.0 * e_star * a, 8.0 * g_star * a, 0.4 * force * overlap);
}

fn dashpot_coefficient(zeta: f32, stiffness: f32, m_star: f32) -> f32 {
    let factor = select(2.0, 2.0 * sqrt(5.0 / 6.0), HERTZ);
    return factor * zeta * sqrt(stiffness * m_star);
}

fn rotate_shear(shear: vec3<f32>, normal: vec3<f32>, twist: f32) -> vec3<f32> {
    let magnitude = length(shear);
    let projected = shear - normal * dot(normal, shear);
    let p = length(projected);
    if (p <= 0.0 || magnitude <= 0.0) {
        return vec3<f32>(0.0);
    }
    let v = projected * (magnitude / p);
    if (twist == 0.0) {
        return v;
    }
    return v * cos(twist) + cross(normal, v) * sin(twist);
}

struct Limited {
    shear: vec3<f32>,
    sliding: bool,
}

fn coulomb_limit(trial: vec3<f32>, limit: f32) -> Limited {
    let t = length(trial);
    if (t > limit) {
        var scaled = vec3<f32>(0.0);
        if (t > 0.0) {
            scaled = trial * (max(limit, 0.0) / t);
        }
        return Limited(scaled, true);
    }
    return Limited(trial, false);
}

fn slip_dissipation(before: vec3<f32>, after: vec3<f32>, displacement: vec3<f32>, ks: f32) -> f32 {
    let work = -0.5 * dot(before + after, displacement);
    var stored = 0.0;
    if (ks > 0.0) {
        stored = (dot(after, after) - dot(before, before)) / (2.0 * ks);
    }
    return work - stored;
}

struct ContactGeometry {
    normal: vec3<f32>,
    overlap: f32,
    relative_velocity: vec3<f32>,
    twist: f32,
    r_star: f32,
    m_star: f32,
}

struct ContactOutcome {
    force_on_j: vec3<f32>,
    normal_force: f32,
    viscous_force: vec3<f32>,
    strain_energy: f32,
    shear_strain_energy: f32,
    slip_energy: f32,
    sliding: bool,
    // The updated history (Rust: `ContactState::shear`).
    shear: vec3<f32>,
}

fn contact_force(law: Law, geo: ContactGeometry, shear_before: vec3<f32>, dt: f32) -> ContactOutcome {
    let n = geo.normal;
    var elastic: NormalResponse;
    if (HERTZ) {
        elastic = hertz_normal(law.k_normal, law.k_shear, geo.r_star, geo.overlap);
    } else {
        elastic = linear_normal(law.k_normal, law.k_shear, geo.overlap);
    }
    let un = dot(geo.relative_velocity, n);
    let ut = geo.relative_velocity - n * un;

    var cn = 0.0;
    if (VISCOUS) {
        cn = dashpot_coefficient(law.damping_ratio_normal, elastic.normal_stiffness, geo.m_star);
    }
    var normal_force = elastic.force - cn * un;
    if (law.clip_attractive > 0.5 && normal_force < 0.0) {
        normal_force = 0.0;
    }
    let normal_viscous = normal_force - elastic.force;

    let ks = elastic.shear_stiffness;
    var limited = Limited(vec3<f32>(0.0), dot(ut, ut) > 0.0 && ks > 0.0 && dt > 0.0);
    var slip_energy = 0.0;
    var shear_viscous = vec3<f32>(0.0);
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
    var shear_strain = 0.0;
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
    );
}

// Twin of Rust `physics::damping::local_damping_force`.
fn local_damping_force(force: vec3<f32>, velocity: vec3<f32>, alpha: f32) -> vec3<f32> {
    return -alpha * abs(force) * sign(velocity);
}
