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
    // The fluid's density (drag; Rust `scene::Fluid`).
    fluid_density: f32,
    // Clumps (the `clumps` stage's threads; 0 without).
    n_clumps: u32,
    // xyz = the fluid's velocity, w = its viscosity.
    fluid: vec4<f32>,
    // Cells per metre along each axis (the grid tiles a periodic axis exactly); w = the largest radius plus the
    // skin (the search keys' reach bound, `contacts.wgsl`).
    grid_inv: vec4<f32>,
    // The periodic cell (Rust `physics::periodic::Periodic`): xyz = period (0 on open axes) as hi + lo, and its lower corner.
    period: vec4<f32>,
    period_lo: vec4<f32>,
    cell_min: vec4<f32>,
    cell_min_lo: vec4<f32>,
    // Mesh walls, and the first rows of the walls and of the meshes in the tables (Rust `GpuParams`).
    n_meshes: u32,
    wall_rows: u32,
    mesh_rows: u32,
    // The Verlet skin [m] (`contacts.wgsl`); 0 rebuilds the lists every step.
    skin: f32,
    // A deforming periodic cell (Rust `GpuParams`, rewritten each step): strain rate, centre (hi + lo), and the
    // factor minus 1 this step stretches positions by about the centre.
    strain_rate: vec4<f32>,
    cell_centre: vec4<f32>,
    cell_centre_lo: vec4<f32>,
    remap: vec4<f32>,
    // Contact slots per sphere for plane walls (`forces.wgsl`; at most MAX_WALL_SLOTS), grown by the host.
    wall_slots: u32,
    // Fused (`forces.wgsl`): the record's first row of torques (Rust `GpuParams::torque_row`).
    torque_row: u32,
    // One material's local damping alpha (`forces.wgsl` with ONE_MATERIAL), as hi + lo (lo zero for f32 kernels).
    alpha: f32,
    alpha_lo: f32,
}

// A periodic cell along some axes (Rust `gpu::Features::periodic`): nearest-image separations, wrapped cells
// and positions.
override PERIODIC: bool = false;
// The periodic cell deforms (Rust `gpu::Features::deform`): positions are remapped each step and the cell's flow
// enters the pairs' relative velocity.
override DEFORM: bool = false;

// a + b as an unevaluated sum (s, e), exactly (Knuth's two-sum; `params.unit` keeps it from being simplified).
fn two_sum(a: vec3<real>, b: vec3<real>) -> array<vec3<real>, 2> {
    let unit = real(params.unit);
    let s = (a + b) * unit;
    let bb = (s - a) * unit;
    let e = (a - (s - bb)) + (b - bb);
    return array<vec3<real>, 2>(s, e);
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
// In a periodic cell the nearest image: the whole periods k are taken off the exact hi difference (two-sum, then
// Sterbenz: s - k L is exact), so a separation across a face is as accurate as one inside the cell.
fn separation(hi_i: vec3<real>, lo_i: vec3<real>, hi_j: vec3<real>, lo_j: vec3<real>) -> vec3<real> {
    if (!PERIODIC) {
        return (hi_j - hi_i) + (lo_j - lo_i);
    }
    let d = two_sum(hi_j, -hi_i);
    let l = vec3<real>(params.period.xyz);
    let l_lo = vec3<real>(params.period_lo.xyz);
    let approx = d[0] + (d[1] + (lo_j - lo_i));
    // k = round(d / L) on periodic axes, 0 on the others (their period is 0).
    let k = select(vec3<real>(0.0), round(approx / max(l, vec3<real>(1e-30))), l > vec3<real>(0.0));
    return (d[0] - k * l) + ((d[1] + (lo_j - lo_i)) - k * l_lo);
}

// Whether two spheres with centres hi_i + lo_i, hi_j + lo_j (the low parts unread) are certainly farther apart
// than `reach`, so that the exact test (`forces`, `listed` in `contacts.wgsl`) would find them apart too: a low
// part is at most half an ulp of its high part (`advance_positions` renormalises them), here taken as 2^-20 of
// it, and the rounding of the squared distance as 2^-12 of the reach.
fn apart(hi_i: vec3<real>, hi_j: vec3<real>, reach: real) -> bool {
    let d = separation(hi_i, vec3<real>(0.0), hi_j, vec3<real>(0.0));
    let low_parts = (abs(hi_i) + abs(hi_j)) * real(9.5367431640625e-7);
    let least = max(abs(d) - low_parts, vec3<real>(0.0));
    let r = reach * real(1.000244140625);
    return dot(least, least) > r * r;
}

// A list entry's word in `partners` (`contacts.wgsl`, `forces.wgsl`): the partner's index, with HELD set while the
// entry's spheres touch and so have a history. Clear, the entry's history words hold nothing (whatever was last
// there), and nobody reads them: a contact begins from zero, and an entry whose spheres part is only unflagged.
// Rust `gpu::HELD`.
const HELD: u32 = 0x80000000u;
const PARTNER_BITS: u32 = 0x7fffffffu;
