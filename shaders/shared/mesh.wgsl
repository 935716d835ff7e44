// Mesh walls in `forces`: each sphere finds its touching triangles through the mesh's grid (in the mesh's own
// frame), keeps one contact per touching region (a point on a shared edge or vertex is claimed by the best
// feature only), carries each contact's history by triangle or from a neighbouring triangle it slid over from,
// and feels each as a plane through the closest point (`plane_contact`). Twin of Rust `physics::mesh` and
// `cpu::mesh`; rows written by `gpu::layout::mesh_rows`. Included by `forces` after its bindings.

// Rust `gpu::Features::meshes`.
override MESHES: bool = false;
// Contacts a sphere may have with meshes at once (Rust `gpu::MESH_SLOTS`), and touching triangles it may weigh.
const MESH_SLOTS: u32 = 6u;
const MAX_TOUCHES: u32 = 16u;
const MESH_ROWS: u32 = 9u;

// Twin of Rust `physics::mesh::closest_point_on_triangle`; feature 0 = face, 1..3 = edges ab, bc, ca,
// 4..6 = vertices a, b, c (Rust `Feature::code`).
struct Closest {
    point: vec3<real>,
    feature: u32,
}

fn closest_point_on_triangle(p: vec3<real>, a: vec3<real>, b: vec3<real>, c: vec3<real>) -> Closest {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    if (d1 <= 0.0 && d2 <= 0.0) {
        return Closest(a, 4u);
    }
    let bp = p - b;
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if (d3 >= 0.0 && d4 <= d3) {
        return Closest(b, 5u);
    }
    let vc = d1 * d4 - d3 * d2;
    if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
        return Closest(a + ab * (d1 / (d1 - d3)), 1u);
    }
    let cp = p - c;
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if (d6 >= 0.0 && d5 <= d6) {
        return Closest(c, 6u);
    }
    let vb = d5 * d2 - d1 * d6;
    if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
        return Closest(a + ac * (d2 / (d2 - d6)), 3u);
    }
    let va = d3 * d6 - d5 * d4;
    if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
        return Closest(b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))), 2u);
    }
    let denom = 1.0 / (va + vb + vc);
    return Closest(a + ab * (vb * denom) + ac * (vc * denom), 0u);
}

// Faces before edges before vertices (Rust `Feature::rank`).
fn feature_rank(feature: u32) -> u32 {
    return select(select(2u, 1u, feature < 4u), 0u, feature == 0u);
}

// Whether triangle `other` (its corners' vertex indices) holds the edge or vertex `feature` of `corners`.
fn holds(corners: vec3<u32>, feature: u32, other: vec3<u32>) -> bool {
    if (feature >= 4u) {
        return any(other == vec3<u32>(corners[feature - 4u]));
    }
    let e = feature - 1u;
    return any(other == vec3<u32>(corners[e])) && any(other == vec3<u32>(corners[(e + 1u) % 3u]));
}

// Value k of the integers packed four a row from row `base` of the tables.
fn packed(base: u32, k: u32) -> u32 {
    return u32(tables[base + k / 4u][k % 4u]);
}

fn mesh_header(m: u32) -> u32 {
    return params.mesh_rows + MESH_ROWS * m;
}

// The first of a triangle's three rows (global triangle index).
fn triangle_row(t: u32) -> u32 {
    return params.mesh_rows + MESH_ROWS * params.n_meshes + 3u * t;
}

fn triangle_ids(t: u32) -> vec3<u32> {
    let r = triangle_row(t);
    return vec3<u32>(u32(tables[r].w), u32(tables[r + 1u].w), u32(tables[r + 2u].w));
}

// The mesh as a wall through its pivot (its first six header rows).
fn mesh_body(m: u32) -> Wall {
    let h = mesh_header(m);
    return Wall(tables[h], tables[h + 1u], tables[h + 2u], tables[h + 3u], tables[h + 4u], tables[h + 5u]);
}

// Where the mesh is: its pose as a wall through its pivot, moved along its axis (row 1) by a force control's
// displacement (row 4's w; `shaders/servo.wgsl`), whose velocity `wall_pose` adds.
fn mesh_pose(body: Wall, time: real) -> WallPose {
    var pose = wall_pose(body, time);
    pose.centre = pose.centre + body.normal.xyz * body.spin.w;
    return pose;
}

// History entry of a sphere's mesh slot (after the sphere-wall entries).
fn mesh_slot(me: u32, s: u32) -> u32 {
    return params.n * params.wall_slots + me * MESH_SLOTS + s;
}

struct MeshOut {
    force: vec3<real>,
    torque: vec3<real>,
    // x = contacts, y = largest overlap, z = largest normal force, w = spring energy.
    diag: vec4<real>,
}

fn mesh_contacts(me: u32, time: real, dt: real) -> MeshOut {
    let p = pos[me];
    let r = p.w;
    let nm = params.n_materials;
    // Last step's slots: triangle + 1 (0: empty) and histories.
    var old_tri: array<u32, MESH_SLOTS>;
    var old_shear: array<vec3<real>, MESH_SLOTS>;
    var old_roll: array<vec3<real>, MESH_SLOTS>;
    var used: array<bool, MESH_SLOTS>;
    if (FRICTION) {
        for (var s = 0u; s < MESH_SLOTS; s = s + 1u) {
            let row = history_row(mesh_slot(me, s));
            let h = wall_history[row];
            old_tri[s] = u32(h.w);
            old_shear[s] = h.xyz;
            if (ROLLING) {
                old_roll[s] = wall_history[row + 1u].xyz;
            }
        }
    }
    // This step's contacts: triangle + 1, mesh, normal (towards the sphere), overlap.
    var kept_tri: array<u32, MESH_SLOTS>;
    var kept_mesh: array<u32, MESH_SLOTS>;
    var kept_normal: array<vec3<real>, MESH_SLOTS>;
    var kept_overlap: array<real, MESH_SLOTS>;
    var n_kept = 0u;
    for (var m = 0u; m < params.n_meshes; m = m + 1u) {
        let h = mesh_header(m);
        let body = mesh_body(m);
        let pose = mesh_pose(body, time);
        let turned = max(time - body.pivot.w, 0.0);
        let range = tables[h + 6u];
        let grid = tables[h + 7u];
        let dims = tables[h + 8u].xyz;
        let local = body.pivot.xyz + rotate((p.xyz - pose.centre) + pos_lo[me].xyz, pose.spin, -turned);
        let g = floor((local - grid.xyz) / grid.w);
        if (any(g < vec3<real>(0.0)) || any(g >= dims)) {
            continue;
        }
        let cell = u32(g.x) + u32(dims.x) * (u32(g.y) + u32(dims.y) * u32(g.z));
        let first = u32(range.x);
        var t_tri: array<u32, MAX_TOUCHES>;
        var t_feature: array<u32, MAX_TOUCHES>;
        var t_ids: array<vec3<u32>, MAX_TOUCHES>;
        var t_normal: array<vec3<real>, MAX_TOUCHES>;
        var t_dist: array<real, MAX_TOUCHES>;
        var n_t = 0u;
        let end = packed(u32(range.z), cell + 1u);
        for (var k = packed(u32(range.z), cell); k < end && n_t < MAX_TOUCHES; k = k + 1u) {
            let tri = first + packed(u32(range.w), k);
            let row = triangle_row(tri);
            let a = tables[row];
            let b = tables[row + 1u];
            let c = tables[row + 2u];
            let cp = closest_point_on_triangle(local, a.xyz, b.xyz, c.xyz);
            let dist = length(local - cp.point);
            if (dist < r && dist > 0.0) {
                t_tri[n_t] = tri;
                t_feature[n_t] = cp.feature;
                t_ids[n_t] = vec3<u32>(u32(a.w), u32(b.w), u32(c.w));
                t_normal[n_t] = (local - cp.point) / dist;
                t_dist[n_t] = dist;
                n_t = n_t + 1u;
            }
        }
        // Twin of Rust `physics::mesh::claims`.
        for (var k = 0u; k < n_t; k = k + 1u) {
            var claimed = true;
            if (t_feature[k] != 0u) {
                let rank = feature_rank(t_feature[k]);
                for (var j = 0u; j < n_t; j = j + 1u) {
                    let better = feature_rank(t_feature[j]) < rank || (feature_rank(t_feature[j]) == rank && t_tri[j] < t_tri[k]);
                    if (j != k && better && holds(t_ids[k], t_feature[k], t_ids[j])) {
                        claimed = false;
                    }
                }
            }
            if (claimed && n_kept < MESH_SLOTS) {
                kept_tri[n_kept] = t_tri[k] + 1u;
                kept_mesh[n_kept] = m;
                kept_normal[n_kept] = rotate(t_normal[k], pose.spin, turned);
                kept_overlap[n_kept] = r - t_dist[k];
                n_kept = n_kept + 1u;
            }
        }
    }
    // History: the same triangle first, then a neighbour (a shared corner, same mesh) no kept contact continues.
    var source: array<u32, MESH_SLOTS>;
    for (var s = 0u; s < MESH_SLOTS; s = s + 1u) {
        source[s] = MESH_SLOTS;
    }
    if (FRICTION) {
        for (var s = 0u; s < n_kept; s = s + 1u) {
            for (var o = 0u; o < MESH_SLOTS; o = o + 1u) {
                if (source[s] == MESH_SLOTS && !used[o] && old_tri[o] == kept_tri[s]) {
                    source[s] = o;
                    used[o] = true;
                }
            }
        }
        for (var s = 0u; s < n_kept; s = s + 1u) {
            if (source[s] != MESH_SLOTS) {
                continue;
            }
            let range = tables[mesh_header(kept_mesh[s]) + 6u];
            let mine = triangle_ids(kept_tri[s] - 1u);
            for (var o = 0u; o < MESH_SLOTS; o = o + 1u) {
                let t = old_tri[o];
                let same_mesh = t > 0u && real(t - 1u) >= range.x && real(t - 1u) < range.x + range.y;
                if (source[s] != MESH_SLOTS || used[o] || !same_mesh) {
                    continue;
                }
                let theirs = triangle_ids(t - 1u);
                if (any(theirs == mine.xxx) || any(theirs == mine.yyy) || any(theirs == mine.zzz)) {
                    source[s] = o;
                    used[o] = true;
                }
            }
        }
    }
    var out = MeshOut(vec3<real>(0.0), vec3<real>(0.0), vec4<real>(0.0));
    let mat = material_of(me) & MATERIAL_BITS;
    let records = wall_record_base() + params.n * params.wall_slots;
    for (var s = 0u; s < MESH_SLOTS; s = s + 1u) {
        let row = history_row(mesh_slot(me, s));
        let rec = records + 2u * (me * MESH_SLOTS + s);
        if (s >= n_kept) {
            if (FRICTION) {
                wall_history[row] = vec4<real>(0.0);
            }
            if (RECORD_WALLS) {
                record[rec] = vec4<real>(0.0);
            }
            continue;
        }
        let m = kept_mesh[s];
        let pose = mesh_pose(mesh_body(m), time);
        let law = law_at(nm * nm + nm * params.n_walls + mat * params.n_meshes + m);
        var before = vec3<real>(0.0);
        var rolled = vec3<real>(0.0);
        if (source[s] != MESH_SLOTS) {
            before = old_shear[source[s]];
            rolled = old_roll[source[s]];
        }
        let c = plane_contact(me, kept_normal[s], kept_overlap[s], pose, law, before, rolled, dt);
        if (FRICTION) {
            wall_history[row] = vec4<real>(c.shear, real(kept_tri[s]));
        }
        if (ROLLING) {
            wall_history[row + 1u] = vec4<real>(c.moment, 0.0);
        }
        if (RECORD_WALLS) {
            record[rec] = vec4<real>(c.force, real(1u + select(0u, 1u, c.sliding) + 2u * m));
            record[rec + 1u] = vec4<real>(kept_normal[s], kept_overlap[s]);
        }
        out.force = out.force + c.force;
        out.torque = out.torque + c.torque;
        out.diag = vec4<real>(out.diag.x + 1.0, max(out.diag.y, kept_overlap[s]), max(out.diag.z, c.normal_force), out.diag.w + c.energy);
    }
    return out;
}
