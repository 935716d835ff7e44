// Step one's velocity update of one sphere (PFC's central difference: v(t + dt/2) from v(t - dt/2) and the force
// at t), shared by `integrate_velocities` (`shaders/integrate.wgsl`) and by `forces` where it does step one itself
// (FUSED, `shaders/forces.wgsl`). CPU twin: `cpu::integrate`.

// Specialisations (Rust `gpu::Features`): without local damping its term is skipped; fluid drag (Rust
// `physics::fluid::DragLaw`): 0 none, 1 Stokes, 2 Di Felice; 2D discs (`Features::planar`): velocity z and spin
// x, y held at zero (three degrees of freedom). The results equal the general code's on such a scene up to
// rounding.
override LOCAL_DAMPING: bool = true;
override DRAG: u32 = 0u;
override PLANAR: bool = false;

// Twin of Rust `physics::fluid::drag_coefficient`: beta with F = beta (u - v).
fn drag_coefficient(rho_f: real, mu: real, d: real, relative_speed: real) -> real {
    let pi = real(3.141592653589793);
    if (DRAG == 1u) {
        return 3.0 * pi * mu * d;
    }
    let re = rho_f * d * relative_speed / mu;
    if (re <= 0.0) {
        return 0.5 * pi * d * d / 4.0 * 4.8 * 4.8 * mu / d;
    }
    let c = 0.63 + 4.8 / sqrt(re);
    return 0.5 * rho_f * c * c * pi * d * d / 4.0 * relative_speed;
}

// v(t + dt/2) of a sphere of radius `radius` from v = (v(t - dt/2), 1 / inertial mass), the force f on it at t
// (contacts, gravity, loads) and its local damping alpha.
fn velocity_after(v: vec4<real>, f: vec3<real>, alpha: real, radius: real, dt: real) -> vec3<real> {
    var fd = vec3<real>(0.0);
    if (LOCAL_DAMPING) {
        fd = local_damping_force(f, v.xyz, alpha);
    }
    var v1 = v.xyz + (f + fd) * (v.w * dt);
    if (DRAG != 0u) {
        // Trapezoidal in the drag (as the CPU engine): stable for any beta dt / m.
        let u = vec3<real>(params.fluid.xyz);
        let beta = drag_coefficient(real(params.fluid_density), real(params.fluid.w), 2.0 * radius, length(u - v.xyz));
        let h = 0.5 * beta * v.w * dt;
        v1 = (v.xyz * (1.0 - h) + (f + fd + u * beta) * (v.w * dt)) / (1.0 + h);
    }
    if (PLANAR) {
        v1.z = 0.0;
    }
    return v1;
}

// The spin at t + dt/2 from w = (spin at t - dt/2, 1 / inertia) and the moment m at t.
fn spin_after(w: vec4<real>, m: vec3<real>, alpha: real, dt: real) -> vec3<real> {
    var md = vec3<real>(0.0);
    if (LOCAL_DAMPING) {
        md = local_damping_force(m, w.xyz, alpha);
    }
    var w1 = w.xyz + (m + md) * (w.w * dt);
    if (PLANAR) {
        w1 = vec3<real>(0.0, 0.0, w1.z);
    }
    return w1;
}
