// The f64 variant of `shared/real.wgsl` (needs SHADER_F64; Rust `gpu::shader::Precision::F64`).
alias real = f64;

// (sin a, cos a) in f64 for any angle a wall's motion or a servo's cycle reaches. SPIR-V's GLSL.std.450 has no
// 64-bit sine or cosine (a driver may return anything), so: a = k pi/2 + r with |r| <= pi/4, pi/2 split in two
// (Cody and Waite; the first part's 33 bits make k * part exact for |k| < 2^20, i.e. |a| < 1.6e6 rad), then the
// Taylor series of sin r to r^15 and cos r to r^16 (truncation below 5e-17), then the quadrant k mod 4.
fn sin_cos(a: real) -> vec2<real> {
    let k = floor(a * 0.6366197723675814 + 0.5);
    let r = (a - k * 1.5707963267341256) - k * 6.077100506506192e-11;
    let r2 = r * r;
    let s = r * (1.0 - r2 / 6.0 * (1.0 - r2 / 20.0 * (1.0 - r2 / 42.0 * (1.0 - r2 / 72.0 * (1.0 - r2 / 110.0
        * (1.0 - r2 / 156.0 * (1.0 - r2 / 210.0)))))));
    let c = 1.0 - r2 / 2.0 * (1.0 - r2 / 12.0 * (1.0 - r2 / 30.0 * (1.0 - r2 / 56.0 * (1.0 - r2 / 90.0
        * (1.0 - r2 / 132.0 * (1.0 - r2 / 182.0 * (1.0 - r2 / 240.0)))))));
    let q = u32(k - 4.0 * floor(0.25 * k));
    switch q {
        case 0u: { return vec2<real>(s, c); }
        case 1u: { return vec2<real>(c, -s); }
        case 2u: { return vec2<real>(-s, -c); }
        default: { return vec2<real>(-c, s); }
    }
}
