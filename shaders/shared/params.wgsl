// Shared by every stage: the run parameters and the status counters. Twins: Rust `gpu::layout::GpuParams` and
// `gpu::layout::GpuStatus`.
//! include shared/real.wgsl
struct Params {
    n: u32,
    n_walls: u32,
    n_materials: u32,
    capacity: u32,
    // Cells along x, y, z; w = total cells.
    grid_dims: vec4<u32>,
    // xyz = lower corner of the grid; w = 1 / cell edge.
    grid_origin: vec4<f32>,
    // xyz = gravity; w = dt.
    gravity: vec4<f32>,
    // What f32 could not hold of gravity and dt (zero for the f32 kernels): the f64 kernels add it back.
    gravity_lo: vec4<f32>,
    // Threads per row of a two-dimensional dispatch.
    row_threads: u32,
    // Exactly 1.0, unknown to the compiler: multiplying by it keeps error-free sums from being simplified away
    // (compilers may rewrite (a + b) - a as b).
    unit: f32,
    _pad1: u32,
    _pad2: u32,
}

// The status counters as plain numbers (read-only views).
struct StatusView {
    step: u32,
    overflow: u32,
    contacts: u32,
    max_contacts: u32,
}

fn time_step() -> real {
    return real(params.gravity.w) + real(params.gravity_lo.w);
}

fn gravity() -> vec3<real> {
    return vec3<real>(params.gravity.xyz) + vec3<real>(params.gravity_lo.xyz);
}

fn thread_index(gid: vec3<u32>) -> u32 {
    return gid.x + gid.y * params.row_threads;
}

// Positions are stored as two reals (hi + lo, the low part holding what hi cannot), so that differences between
// nearby spheres keep about 48 bits wherever they are. Sterbenz: hi_j - hi_i is exact when the two are close.
fn separation(hi_i: vec3<real>, lo_i: vec3<real>, hi_j: vec3<real>, lo_j: vec3<real>) -> vec3<real> {
    return (hi_j - hi_i) + (lo_j - lo_i);
}
