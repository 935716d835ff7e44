// Stage `clumps`: rigid groups of spheres, one thread per clump. `clump_velocities` (after `integrate_velocities`,
// which leaves members alone) sums the members' forces and moments into the clump's, takes the rigid-body
// leapfrog step and gives each member v = V + w x arm and the clump's spin; `clump_positions` (before
// `advance_positions`, which then checks every sphere where it now is) moves the centre (double-float, as spheres)
// and the orientation and places every member.
// Rust: `gpu::clumps` (CPU twin: `cpu::clumps`, law `physics::clump`).
//! include shared/params.wgsl
//! include shared/status.wgsl
//! include shared/contact.wgsl
//! include shared/quat.wgsl

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read_write> pos: array<vec4<real>>;
@group(0) @binding(2) var<storage, read_write> pos_lo: array<vec4<real>>;
@group(0) @binding(3) var<storage, read_write> vel: array<vec4<real>>;
@group(0) @binding(4) var<storage, read_write> spin: array<vec4<real>>;
@group(0) @binding(5) var<storage, read> force: array<vec4<real>>;
@group(0) @binding(6) var<storage, read> torque: array<vec4<real>>;
// With APPLIED: per sphere the applied force then moment; else a stand-in.
@group(0) @binding(7) var<storage, read> applied: array<vec4<real>>;
// Per clump `CLUMP_ROWS` rows (Rust `gpu::layout::clump_rows`): centre hi (w = mass), centre lo (w = local
// damping), velocity (w = 1 when fixed), angular momentum, spin, orientation, principal moments.
@group(0) @binding(8) var<storage, read_write> clump_state: array<vec4<real>>;
// n_clumps + 1 offsets: the members of clump c are spheres clump_first[c] .. clump_first[c + 1].
@group(0) @binding(9) var<storage, read> clump_first: array<u32>;
// Per member its centre in the clump's principal frame; members follow the free spheres, so member k's row is
// k - clump_first[0].
@group(0) @binding(10) var<storage, read> clump_offsets: array<vec4<real>>;
// Read for the overflow flag (atomics need read-write).
@group(0) @binding(11) var<storage, read_write> status: Status;

fn offset_of(k: u32) -> vec3<real> {
    return clump_offsets[k - clump_first[0]].xyz;
}

const CLUMP_ROWS: u32 = 7u;
override APPLIED: bool = false;
override PLANAR: bool = false;

// Twin of Rust `physics::clump::rigid_spin`: w = R diag(1 / I) R^T l.
fn rigid_spin(q: vec4<real>, principal: vec3<real>, l: vec3<real>) -> vec3<real> {
    let body = quat_rotate(vec4<real>(-q.xyz, q.w), l);
    return quat_rotate(q, body / principal);
}

struct RigidStep {
    velocity: vec3<real>,
    angular_momentum: vec3<real>,
    spin: vec3<real>,
}

// Twin of Rust `physics::clump::rigid_velocities` (Fincham's half-step update).
fn rigid_velocities(q: vec4<real>, principal: vec3<real>, inv_mass: real, velocity: vec3<real>, angular_momentum: vec3<real>, f: vec3<real>, t: vec3<real>, dt: real) -> RigidStep {
    let v1 = velocity + f * (inv_mass * dt);
    let l1 = angular_momentum + t * dt;
    let w_now = rigid_spin(q, principal, angular_momentum + t * (0.5 * dt));
    let q_half = normalize(quat_mul(quat_turn(w_now * (0.5 * dt)), q));
    return RigidStep(v1, l1, rigid_spin(q_half, principal, l1));
}

@compute @workgroup_size(64)
fn clump_velocities(@builtin(global_invocation_id) gid: vec3<u32>) {
    let c = thread_index(gid);
    if (c >= params.n_clumps || atomicLoad(&status.overflow) != 0u) {
        return;
    }
    let b = CLUMP_ROWS * c;
    let mass = clump_state[b].w;
    let alpha = clump_state[b + 1u].w;
    let v0 = clump_state[b + 2u];
    let w0 = clump_state[b + 4u].xyz;
    let q = clump_state[b + 5u];
    var f = vec3<real>(0.0);
    var m = vec3<real>(0.0);
    for (var k = clump_first[c]; k < clump_first[c + 1u]; k = k + 1u) {
        let arm = quat_rotate(q, offset_of(k));
        var fk = force[k].xyz;
        var mk = torque[k].xyz;
        if (APPLIED) {
            fk = fk + applied[2u * k].xyz;
            mk = mk + applied[2u * k + 1u].xyz;
        }
        f = f + fk;
        m = m + cross(arm, fk) + mk;
    }
    var v1 = v0.xyz;
    var w1 = w0;
    if (v0.w < 0.5) {
        f = f + gravity() * mass;
        let fd = local_damping_force(f, v0.xyz, alpha);
        let md = local_damping_force(m, w0, alpha);
        let r = rigid_velocities(q, clump_state[b + 6u].xyz, 1.0 / mass, v0.xyz, clump_state[b + 3u].xyz, f + fd, m + md, time_step());
        v1 = r.velocity;
        var l1 = r.angular_momentum;
        w1 = r.spin;
        if (PLANAR) {
            v1.z = 0.0;
            l1 = vec3<real>(0.0, 0.0, l1.z);
            w1 = vec3<real>(0.0, 0.0, w1.z);
        }
        clump_state[b + 2u] = vec4<real>(v1, 0.0);
        clump_state[b + 3u] = vec4<real>(l1, 0.0);
        clump_state[b + 4u] = vec4<real>(w1, 0.0);
    }
    for (var k = clump_first[c]; k < clump_first[c + 1u]; k = k + 1u) {
        let arm = quat_rotate(q, offset_of(k));
        let vk = v1 + cross(w1, arm);
        vel[k] = vec4<real>(vk, vel[k].w);
        spin[k] = vec4<real>(w1, spin[k].w);
    }
}

@compute @workgroup_size(64)
fn clump_positions(@builtin(global_invocation_id) gid: vec3<u32>) {
    let c = thread_index(gid);
    if (c >= params.n_clumps || atomicLoad(&status.overflow) != 0u) {
        return;
    }
    let b = CLUMP_ROWS * c;
    let dt = time_step();
    let unit = real(params.unit);
    // X += V dt as hi + lo (as `advance_positions`).
    let x = clump_state[b];
    let x_lo = clump_state[b + 1u];
    let step = two_sum(x.xyz, clump_state[b + 2u].xyz * dt);
    let lo = x_lo.xyz + step[1];
    let hi = (step[0] + lo) * unit;
    let rest = lo - (hi - step[0]);
    clump_state[b] = vec4<real>(hi, x.w);
    clump_state[b + 1u] = vec4<real>(rest, x_lo.w);
    var q = clump_state[b + 5u];
    let rot = clump_state[b + 4u].xyz * dt;
    if (any(rot != vec3<real>(0.0))) {
        q = normalize(quat_mul(quat_turn(rot), q));
        clump_state[b + 5u] = q;
    }
    for (var k = clump_first[c]; k < clump_first[c + 1u]; k = k + 1u) {
        let p = two_sum(hi, quat_rotate(q, offset_of(k)));
        let l = rest + p[1];
        let h = (p[0] + l) * unit;
        pos[k] = vec4<real>(h, pos[k].w);
        pos_lo[k] = vec4<real>(l - (h - p[0]), 0.0);
    }
}
