// Stage `servo`: after `forces`, each servo-controlled wall's velocity for the next step from its contacts (PFC's
// adaptive gain) and its displacement, written into the wall's rows of `tables` for the next step's `forces`.
// One workgroup per servo wall sums its contacts' normal forces and stiffnesses. Rust: `gpu::servo` (CPU twin:
// `cpu::servo`; the law `physics::servo`).
//! include shared/params.wgsl
//! include shared/status.wgsl
//! include shared/contact.wgsl
//! include shared/wall.wgsl

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> pos: array<vec4<real>>;
@group(0) @binding(2) var<storage, read> pos_lo: array<vec4<real>>;
@group(0) @binding(3) var<storage, read> material: array<u32>;
@group(0) @binding(4) var<storage, read_write> tables: array<vec4<real>>;

// Row k of the tables (`shared/wall.wgsl`).
fn table_row(k: u32) -> vec4<real> {
    return tables[k];
}
// The forces stage's wall rows (after the pair rows when PAIR_ROWS), `params.wall_slots` per sphere: xyz = force on
// the sphere, w = 0 empty, else 1 + sliding + 2 wall.
@group(0) @binding(5) var<storage, read> record: array<vec4<real>>;
// Per servo wall, Rust `gpu::layout::servo_rows` (SERVO_ROWS rows): 0: wall, target stress, gain, max velocity;
// 1: from, until, given area (0: a box face's; 1 for a mesh, whose target is a force), -; 2: the walls bounding
// the face on its two other axes (lower, upper, lower, upper; -1 where open); 3: those axes' extents when a face is
// open (2D: the thickness second), the cyclic target's amplitude and frequency; 4: xyz = the wall's point at
// t = 0, a mesh's axis; 5 (state): displacement for the next step as hi + lo, the velocity for the
// next step and the one of this step.
@group(0) @binding(6) var<storage, read_write> servo: array<vec4<real>>;
@group(0) @binding(7) var<storage, read> status: StatusView;
// z = the inertial mass (what the dashpots see), as in `forces`.
@group(0) @binding(8) var<storage, read> props: array<vec4<real>>;

override PAIR_ROWS: bool = false;
const SERVO_ROWS: u32 = 6u;
const MATERIAL_BITS: u32 = 0x3fffffffu;

// Twin of Rust `physics::servo::servo_velocity`.
fn servo_velocity(target_force: real, force: real, stiffness: real, damping: real, gain: real, dt: real, max_velocity: real) -> real {
    let error = target_force - force;
    let response = stiffness * dt + damping;
    var v: real = 0.0;
    if (response > 0.0) {
        v = gain * error / response;
    } else if (error > 0.0) {
        v = max_velocity;
    } else if (error < 0.0) {
        v = -max_velocity;
    }
    return clamp(v, -max_velocity, max_velocity);
}

// The current length of one axis of the face's box: between its two walls, or the given extent if one is open.
fn extent(lower: real, upper: real, fallback: real, time: real) -> real {
    if (lower < 0.0 || upper < 0.0) {
        return fallback;
    }
    let lo = wall_pose(wall_at(u32(lower)), time);
    let hi = wall_pose(wall_at(u32(upper)), time);
    return dot(hi.point - lo.point, lo.normal);
}

var<workgroup> partial: array<vec3<real>, 64>;

// The mesh contacts' rows of `record` (after the wall rows): per sphere MESH_SLOTS pairs of rows, force and code
// (0: none, else 1 + sliding + 2 mesh), then normal and overlap (`shared/mesh.wgsl`).
const MESH_SLOTS: u32 = 6u;

// Twin of Rust `physics::servo::Servo::target`.
fn servo_target(mean: real, amplitude: real, frequency: real, time: real, since: real) -> real {
    return mean + amplitude * sin_cos(6.283185307179586 * frequency * (time - since)).x;
}

// One sphere's contribution to servo `w` (a wall, or n_walls + a mesh): force along the servo's direction, and
// normal stiffness and dashpot coefficient times (n . direction)^2.
fn wall_load(i: u32, w: u32, n: vec3<real>, point: vec3<real>, first: u32) -> vec3<real> {
    let p = pos[i];
    let nm = params.n_materials;
    let mat = material[i] & MATERIAL_BITS;
    var sum = vec3<real>(0.0);
    if (w < params.n_walls) {
        for (var s = 0u; s < params.wall_slots; s = s + 1u) {
            let r = record[first + i * params.wall_slots + s];
            if (r.w < 0.5 || (u32(r.w) - 1u) / 2u != w) {
                continue;
            }
            let overlap = plane_overlap_at(p, pos_lo[i].xyz, point, n);
            let law = law_at(nm * nm + mat * params.n_walls + w);
            let k = normal_response(law, p.w, overlap).normal_stiffness;
            var c: real = 0.0;
            if (VISCOUS) {
                c = dashpot_coefficient(law.damping_ratio_normal, k, props[i].z);
            }
            sum = vec3<real>(dot(r.xyz, n), k, c);
        }
        return sum;
    }
    let m = w - params.n_walls;
    let law = law_at(nm * nm + nm * params.n_walls + mat * params.n_meshes + m);
    let base = first + params.n * params.wall_slots + 2u * MESH_SLOTS * i;
    for (var s = 0u; s < MESH_SLOTS; s = s + 1u) {
        let r = record[base + 2u * s];
        if (r.w < 0.5 || (u32(r.w) - 1u) / 2u != m) {
            continue;
        }
        let geo = record[base + 2u * s + 1u];
        let along = dot(geo.xyz, n);
        let k = normal_response(law, p.w, geo.w).normal_stiffness;
        var c: real = 0.0;
        if (VISCOUS) {
            c = dashpot_coefficient(law.damping_ratio_normal, k, props[i].z);
        }
        sum = sum + vec3<real>(dot(r.xyz, n), k * along * along, c * along * along);
    }
    return sum;
}

@compute @workgroup_size(64)
fn servo_walls(@builtin(workgroup_id) group: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let base = SERVO_ROWS * group.x;
    let head = servo[base];
    let w = u32(head.x);
    let is_mesh = w >= params.n_walls;
    let dt = time_step();
    let time = real(status.step) * dt;
    // The servo's direction: a wall's normal where it is now, a mesh's axis.
    var n = servo[base + 4u].xyz;
    var point = vec3<real>(0.0);
    if (!is_mesh) {
        let pose = wall_pose(wall_at(w), time);
        n = pose.normal;
        point = pose.point;
    }
    let first = select(0u, params.capacity, PAIR_ROWS);
    var sum = vec3<real>(0.0);
    for (var i = lid; i < params.n; i = i + 64u) {
        sum = sum + wall_load(i, w, n, point, first);
    }
    partial[lid] = sum;
    workgroupBarrier();
    for (var half = 32u; half > 0u; half = half / 2u) {
        if (lid < half) {
            partial[lid] = partial[lid] + partial[lid + half];
        }
        workgroupBarrier();
    }
    if (lid != 0u || status.overflow != 0u) {
        return;
    }
    let total = partial[0];
    let window = servo[base + 1u];
    let faces = servo[base + 2u];
    let open = servo[base + 3u];
    var area = window.z;
    if (area <= 0.0) {
        area = extent(faces.x, faces.y, open.x, time) * extent(faces.z, faces.w, open.y, time);
    }
    var v: real = 0.0;
    if (time >= window.x && time < window.y) {
        let aim = servo_target(head.y, open.z, open.w, time, window.x);
        v = servo_velocity(aim * area, total.x, total.y, total.z, head.z, dt, head.w);
    }
    // The displacement as an unevaluated sum hi + lo (Fast2Sum: |hi| >= |v dt| once it has grown), so that
    // small steps are not lost to f32 rounding.
    let state = servo[base + 5u];
    let unit = real(params.unit);
    let s = (state.x + v * dt) * unit;
    let e = (v * dt - (s - state.x) * unit) + state.y;
    let hi = (s + e) * unit;
    let lo = e - (hi - s) * unit;
    servo[base + 5u] = vec4<real>(hi, lo, v, state.z);
}

// After `servo_walls` (a dispatch of its own, so that every servo read the walls where they were this step — a
// box face's area depends on its neighbours): each servo wall or mesh moved in the tables for the next `forces`.
@compute @workgroup_size(64)
fn servo_apply(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if (k >= arrayLength(&servo) / SERVO_ROWS || status.overflow != 0u) {
        return;
    }
    let base = SERVO_ROWS * k;
    let w = u32(servo[base].x);
    let state = servo[base + 5u];
    let v = state.z;
    if (w >= params.n_walls) {
        // The mesh's header (`shared/mesh.wgsl`): velocity along its axis in row 3's w, displacement in row 4's w.
        let row = params.mesh_rows + 9u * (w - params.n_walls);
        tables[row + 3u] = vec4<real>(tables[row + 3u].xyz, v);
        tables[row + 4u] = vec4<real>(tables[row + 4u].xyz, state.x + state.y);
        return;
    }
    // A servo wall keeps its orientation: its normal at t = 0 is its normal.
    let row = wall_base(w);
    let origin = servo[base + 4u];
    let n = tables[row + 1u].xyz;
    tables[row] = vec4<real>(origin.xyz + n * (state.x + state.y), tables[row].w);
    tables[row + 3u] = vec4<real>(tables[row + 3u].xyz, v);
}
