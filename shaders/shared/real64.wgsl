// The f64 variant of `shared/real.wgsl` (needs SHADER_F64; Rust `gpu::shader::Precision::F64`).
alias real = f64;

// (sin a, cos a) for the small angles of one step (spin x dt). SPIR-V has no f64 sine, so the half angle's sine is
// taken in f32 (relative error ~6e-8) and cos a = 1 - 2 sin^2(a/2), sin a = 2 sin(a/2) cos(a/2): both then carry
// an absolute error of about 1e-7 a, far below f32's own error for a 1-step rotation.
fn sin_cos(a: real) -> vec2<real> {
    let s = real(sin(f32(0.5 * a)));
    let c = 1.0 - 2.0 * s * s;
    let ch = sqrt(max(1.0 - s * s, 0.0));
    return vec2<real>(2.0 * s * ch, c);
}
