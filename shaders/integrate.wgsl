// Stage `integrate`: PFC's central difference, step one (velocities, with gravity and local damping; fixed spheres
// keep theirs; 2D discs keep three degrees of freedom) and step two (positions: a sphere's orientation is not kept;
// then, at each sphere's new position, whether the next step builds the lists and needs more wall slots), and the
// step's end (the clock). Rust: `gpu::integrate` (CPU twin: `cpu::integrate`).
//! include shared/params.wgsl
//! include shared/status.wgsl
//! include shared/contact.wgsl
//! include shared/wall.wgsl
//! include shared/velocity.wgsl

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read_write> pos: array<vec4<real>>;
// xyz = velocity at t - dt/2 (t + dt/2 after step one); w = 1 / inertial mass.
@group(0) @binding(2) var<storage, read_write> vel: array<vec4<real>>;
// xyz = spin; w = 1 / moment of inertia.
@group(0) @binding(3) var<storage, read_write> spin: array<vec4<real>>;
// The velocity (row 2i) and spin (row 2i + 1) at t - dt/2, kept by step one for the outputs at t: in the partners
// buffer of the lists being built, which holds nothing between a commit and the next build (Rust `gpu::Lists`).
@group(0) @binding(4) var<storage, read_write> before: array<vec4<real>>;
@group(0) @binding(5) var<storage, read> force: array<vec4<real>>;
@group(0) @binding(6) var<storage, read> torque: array<vec4<real>>;
// x = gravitational mass, y = local damping alpha, z = inertial mass, w = inertia.
@group(0) @binding(7) var<storage, read> props: array<vec4<real>>;
@group(0) @binding(8) var<storage, read> material: array<u32>;
@group(0) @binding(9) var<storage, read_write> status: Status;
// Low parts of the positions (see `separation` in shared/params.wgsl).
@group(0) @binding(10) var<storage, read_write> pos_lo: array<vec4<real>>;
// With APPLIED: per sphere the applied force then the applied moment (`[[loads]]`); else a one-row stand-in.
@group(0) @binding(11) var<storage, read> applied: array<vec4<real>>;
// With PERIODIC: the periods each sphere has crossed (xyz; Rust `cpu::Spheres::image`); else a stand-in.
@group(0) @binding(12) var<storage, read_write> image: array<vec4<i32>>;
// The scene's tables (`shaders/forces.wgsl`): step two's guard reads the walls from them.
@group(0) @binding(13) var<storage, read> tables: array<vec4<real>>;
// Each sphere's position (hi part) at the last list build (`contacts_fill`).
@group(0) @binding(14) var<storage, read> built: array<vec4<real>>;

// Row k of the tables (`shared/wall.wgsl`).
fn table_row(k: u32) -> vec4<real> {
    return tables[k];
}

// The guard: a sphere at x = hi + lo that will reach more plane walls at the next step (`time`) than it has
// slots for (`forces.wgsl`) says so (`status.wall_slots_needed`, as `walls_in_reach` counts); `step_end` then
// freezes the device and the host grows the slots. Scenes with no more walls than slots skip it.
fn guard_wall_slots(p: vec4<real>, lo: vec3<real>, time: real) {
    let count = walls_in_reach(p, lo, time);
    if (count > params.wall_slots) {
        atomicMax(&status.wall_slots_needed, count);
    }
}

const FIXED: u32 = 0x80000000u;
// A clump member: the `clumps` stage moves it with its clump (Rust `gpu::MEMBER`).
const MEMBER: u32 = 0x40000000u;

// Specialisations (Rust `gpu::Features`; local damping, drag and 2D discs in `shared/velocity.wgsl`): without
// friction no contact exerts a moment, so spins never change; applied loads only where the scene has them.
override ROTATION: bool = true;
override APPLIED: bool = false;
// Some spheres are clump members (Rust `Features::clumps`): step two reads the material words only then.
override CLUMPS: bool = true;

@compute @workgroup_size(64)
fn integrate_velocities(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = thread_index(gid);
    if (i >= params.n || atomicLoad(&status.overflow) != 0u) {
        return;
    }
    let dt = time_step();
    let v = vel[i];
    let w = spin[i];
    before[2u * i] = v;
    before[2u * i + 1u] = w;
    if ((material[i] & MEMBER) != 0u) {
        return;
    }
    if ((material[i] & FIXED) != 0u) {
        return;
    }
    let alpha = props[i].y;
    var f = force[i].xyz + gravity() * props[i].x;
    var m = torque[i].xyz;
    if (APPLIED) {
        f = f + applied[2u * i].xyz;
        m = m + applied[2u * i + 1u].xyz;
    }
    vel[i] = vec4<real>(velocity_after(v, f, alpha, pos[i].w, dt), v.w);
    if (ROTATION || APPLIED) {
        spin[i] = vec4<real>(spin_after(w, m, alpha, dt), w.w);
    }
}

fn largest(v: vec3<real>) -> real {
    let a = abs(v);
    return max(a.x, max(a.y, a.z));
}

// Whether the next step builds the lists (`shaders/contacts.wgsl`): this sphere, now at `p` (hi part), has moved
// more than half the skin since the last build, less what rounding could hide (the low parts of the positions,
// which are not compared, and the pairs' distances, which carry the error of the cell's size). A periodic wrap
// moves a sphere by a period: a rebuild. No skin: every step.
fn check_lists(i: u32, p: vec3<real>, step: u32) {
    let b = built[i].xyz;
    let d = p - b;
    let slack = 2.4e-7 * (largest(p) + largest(b) + real(1.0 / params.grid_origin.w));
    let half = 0.5 * real(params.skin) - slack;
    if (half <= 0.0 || !(dot(d, d) < half * half)) {
        atomicStore(&status.rebuild_at, step + 1u);
    }
}

// Step two. Clump members were placed by `clump_positions` (dispatched first); every sphere, at its new position,
// then asks for a list build and more wall slots where the next step needs them.
@compute @workgroup_size(64)
fn advance_positions(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let step = atomicLoad(&status.step);
    let guard = params.wall_slots < params.n_walls;
    let next = real(step + 1u) * time_step();
    // The walls where they will be at the next step, once per workgroup (`shared/wall.wgsl`).
    share_wall_poses(lid, next, guard);
    let i = thread_index(gid);
    if (i >= params.n || atomicLoad(&status.overflow) != 0u) {
        return;
    }
    let p = pos[i];
    if (CLUMPS && (material[i] & MEMBER) != 0u) {
        check_lists(i, p.xyz, step);
        if (guard) {
            guard_wall_slots(p, pos_lo[i].xyz, next);
        }
        return;
    }
    let dt = time_step();
    // x += v dt in double precision (two reals): an error-free sum of hi and the step, the error folded into lo, renormalised.
    let dx = vel[i].xyz * dt;
    let unit = real(params.unit);
    let s = (p.xyz + dx) * unit;
    let b = (s - p.xyz) * unit;
    let err = (p.xyz - (s - b)) + (dx - b);
    let lo = pos_lo[i].xyz + err;
    var hi = (s + lo) * unit;
    var rest = lo - (hi - s);
    if (DEFORM) {
        // The cell's flow: x = c + (x - c) f about the centre c, the change added to hi + lo exactly (two-sum).
        let rel = (hi - vec3<real>(params.cell_centre.xyz)) - vec3<real>(params.cell_centre_lo.xyz) + rest;
        let d = two_sum(hi, rel * vec3<real>(params.remap.xyz));
        let r = d[1] + rest;
        hi = (d[0] + r) * unit;
        rest = r - (hi - d[0]);
    }
    if (PERIODIC) {
        // Back into the cell: k = -1, 0 or 1 periods per axis (a step moves less than a radius), subtracted from
        // the hi + lo pair exactly (two-sum), then renormalised; the crossings are counted in `image`.
        let l = vec3<real>(params.period.xyz);
        let offset = (hi - vec3<real>(params.cell_min.xyz)) - vec3<real>(params.cell_min_lo.xyz) + rest;
        let wraps = l > vec3<real>(0.0);
        let k = select(vec3<real>(0.0), floor(offset / max(l, vec3<real>(1e-30))), wraps);
        if (any(k != vec3<real>(0.0))) {
            let d = two_sum(hi, -k * l);
            let r = d[1] + (rest - k * vec3<real>(params.period_lo.xyz));
            hi = (d[0] + r) * unit;
            rest = r - (hi - d[0]);
            image[i] = image[i] + vec4<i32>(vec3<i32>(k), 0);
        }
    }
    pos[i] = vec4<real>(hi, p.w);
    pos_lo[i] = vec4<real>(rest, 0.0);
    check_lists(i, hi, step);
    if (guard) {
        guard_wall_slots(vec4<real>(hi, p.w), rest, next);
    }
}

// The step's end, after every kernel that reads the clock: the device step counter + 1. Should step two's guard
// have found a sphere about to reach more plane walls than it has slots for, the device freezes at the new step,
// so that the host grows the slots and redoes it (`shared/status.wgsl`).
@compute @workgroup_size(1)
fn step_end() {
    // The next build takes its blocks from the first entry (`contacts_fill`).
    atomicStore(&status.list_fill, 0u);
    if (atomicLoad(&status.overflow) != 0u) {
        return;
    }
    atomicAdd(&status.step, 1u);
    if (atomicLoad(&status.wall_slots_needed) > params.wall_slots) {
        atomicStore(&status.overflow, 1u);
    }
}
