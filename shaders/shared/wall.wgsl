// Walls as the stages read them from the tables buffer: the plane at t = 0, its prescribed motion and a servo's
// velocity, and where that puts the wall at a time. Twin of Rust `physics::motion`; rows written by
// `gpu::layout::wall_rows`. The including stage declares `params` and `table_row(k)`, row k of the tables.
// A wall as Rust `gpu::layout::wall_rows` writes it: the plane at t = 0 and its motion (`physics::motion`).
struct Wall {
    // xyz = a point of the plane at t = 0, w = ramp time.
    origin: vec4<real>,
    // xyz = unit normal into the domain at t = 0, w = angular frequency 2 pi f of the sinusoid.
    normal: vec4<real>,
    // xyz = translation velocity, w = phase of the sinusoid.
    velocity: vec4<real>,
    // xyz = sinusoid amplitude, w = a servo's velocity along the normal this step (`shaders/servo.wgsl`).
    amplitude: vec4<real>,
    // xyz = angular velocity.
    spin: vec4<real>,
    // xyz = centre of rotation at t = 0, w = the time the motion starts.
    pivot: vec4<real>,
}

// Twin of Rust `physics::motion::WallPose`.
struct WallPose {
    point: vec3<real>,
    normal: vec3<real>,
    velocity: vec3<real>,
    spin: vec3<real>,
    centre: vec3<real>,
}

// Twin of Rust `physics::motion::rotate` (Rodrigues).
fn rotate(v: vec3<real>, spin: vec3<real>, t: real) -> vec3<real> {
    let rate = length(spin);
    if (rate == 0.0) {
        return v;
    }
    let axis = spin / rate;
    let sc = sin_cos(rate * t);
    return v * sc.y + cross(axis, v) * sc.x + axis * (dot(axis, v) * (1.0 - sc.y));
}

// Twin of Rust `physics::motion::wall_pose` (with `wall_translation`).
fn wall_pose(w: Wall, time: real) -> WallPose {
    let t = max(time - w.pivot.w, 0.0);
    let ramp = w.origin.w;
    var d = w.velocity.xyz * (t - 0.5 * ramp);
    var v = w.velocity.xyz;
    if (ramp > 0.0 && t < ramp) {
        d = w.velocity.xyz * (0.5 * t * t / ramp);
        v = w.velocity.xyz * (t / ramp);
    }
    let omega = w.normal.w;
    if (omega != 0.0) {
        let phase = w.velocity.w;
        let now = sin_cos(omega * t + phase);
        let start = sin_cos(phase);
        d = d + w.amplitude.xyz * (now.x - start.x);
        v = v + w.amplitude.xyz * (omega * now.y);
    }
    if (time < w.pivot.w) {
        d = vec3<real>(0.0);
        v = vec3<real>(0.0);
    }
    // A servo wall's velocity (it keeps its orientation, so the normal at t = 0 is its normal).
    v = v + w.normal.xyz * w.amplitude.w;
    let centre = w.pivot.xyz + d;
    let turning = select(vec3<real>(0.0), w.spin.xyz, time >= w.pivot.w);
    return WallPose(centre + rotate(w.origin.xyz - w.pivot.xyz, w.spin.xyz, t), rotate(w.normal.xyz, w.spin.xyz, t), v, turning, centre);
}

// How far a sphere (centre hi = p.xyz, lo, radius p.w) reaches into a plane: r - (x - point).n with x = hi + lo,
// the large parts cancelling exactly near contact before lo corrects.
fn plane_overlap(p: vec4<real>, lo: vec3<real>, pose: WallPose) -> real {
    return plane_overlap_at(p, lo, pose.point, pose.normal);
}

// The same for the plane through `point` along unit `normal`.
fn plane_overlap_at(p: vec4<real>, lo: vec3<real>, point: vec3<real>, normal: vec3<real>) -> real {
    return (p.w - dot(p.xyz - point, normal)) - dot(lo, normal);
}

// The first POSE_WALLS walls' poses at one time, for stages where every thread needs them (`forces`, step one's
// guard): computed once per workgroup by `share_wall_poses`, read with `pose_of` (the walls past them computed
// by each thread from their 6 rows of the tables).
const POSE_WALLS: u32 = 16u;
var<workgroup> shared_poses: array<WallPose, POSE_WALLS>;

// Called by every thread of the workgroup in uniform control flow, with the same `time`: thread `lid` computes
// wall `lid`'s pose (if `needed`), and all wait for them.
fn share_wall_poses(lid: u32, time: real, needed: bool) {
    if (needed && lid < min(params.n_walls, POSE_WALLS)) {
        shared_poses[lid] = wall_pose(wall_at(lid), time);
    }
    workgroupBarrier();
}

// Wall w's pose at the time `share_wall_poses` was given.
fn pose_of(w: u32, time: real) -> WallPose {
    if (w < POSE_WALLS) {
        return shared_poses[w];
    }
    return wall_pose(wall_at(w), time);
}

// Plane walls a sphere at x = hi + lo (radius p.w) reaches at `time`, or comes within 5 % of its radius of: what
// step two's guard counts for the next step's `forces`, which keeps a contact slot per touching wall. The margin
// covers the rounding of the positions by far. The poses come from
// `share_wall_poses`, called with the same `time`.
fn walls_in_reach(p: vec4<real>, lo: vec3<real>, time: real) -> u32 {
    var count = 0u;
    for (var w = 0u; w < params.n_walls; w = w + 1u) {
        if (within_reach(p, lo, pose_of(w, time))) {
            count = count + 1u;
        }
    }
    return count;
}

fn within_reach(p: vec4<real>, lo: vec3<real>, pose: WallPose) -> bool {
    return plane_overlap(p, lo, pose) > -0.05 * p.w;
}

fn wall_at(w: u32) -> Wall {
    let base = wall_base(w);
    return Wall(table_row(base), table_row(base + 1u), table_row(base + 2u), table_row(base + 3u), table_row(base + 4u), table_row(base + 5u));
}

// The first row of wall w in `tables` (after the sphere, wall and mesh laws, 2 rows each).
fn wall_base(w: u32) -> u32 {
    return params.wall_rows + 6u * w;
}

fn law_at(k: u32) -> Law {
    let a = table_row(2u * k);
    let b = table_row(2u * k + 1u);
    return Law(a.x, a.y, a.z, a.w, b.x, b.y, b.z, b.w);
}
