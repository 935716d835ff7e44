// The float type of the state buffers and of the contact arithmetic: f32 here; the f64 variant splices
// `shared/real64.wgsl` instead (Rust `gpu::shader::Precision`). The uniform `Params` stay f32 (hi + lo pairs).
alias real = f32;

// (sin a, cos a).
fn sin_cos(a: real) -> vec2<real> {
    return vec2<real>(sin(a), cos(a));
}
