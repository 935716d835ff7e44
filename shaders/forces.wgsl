// Stage `forces`: each sphere gathers the forces and torques of its own contacts (spheres and walls) without
// float atomics. Every pair is computed in the canonical orientation (lower id = body i), so both partners get
// exactly opposite forces and identical histories. With FUSED each sphere then does its own step one (the
// velocity update of `integrate_velocities`). Rust: `gpu::forces` (CPU twin: `cpu::contacts`, `cpu::integrate`).
//! include shared/params.wgsl
//! include shared/status.wgsl
//! include shared/contact.wgsl
//! include shared/wall.wgsl
//! include shared/velocity.wgsl

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> pos: array<vec4<real>>;
@group(0) @binding(2) var<storage, read> vel: array<vec4<real>>;
@group(0) @binding(3) var<storage, read> spin: array<vec4<real>>;
@group(0) @binding(4) var<storage, read> props: array<vec4<real>>;
@group(0) @binding(5) var<storage, read> material: array<u32>;
// The scene's tables as vec4 rows (one buffer, so that the stage fits 16 storage bindings): n_materials^2 sphere
// laws then n_materials * n_walls wall laws (2 rows each, Rust `GpuLaw`), then the walls (`shared/wall.wgsl`).
@group(0) @binding(6) var<storage, read> tables: array<vec4<real>>;
// The first rows of the tables (the laws and the walls of most scenes), which every thread reads, loaded once per
// workgroup.
const TILE_ROWS: u32 = 128u;
var<workgroup> table_tile: array<vec4<real>, TILE_ROWS>;

// Row k of the tables (`shared/wall.wgsl`): from the workgroup's copy where it holds it.
fn table_row(k: u32) -> vec4<real> {
    if (k < TILE_ROWS) {
        return table_tile[k];
    }
    return tables[k];
}
// Per-contact forces, kept by the recording variant (Rust `GpuEngine::contacts`): with RECORD_PAIRS, one row per
// list entry (xyz = force on the partner with the higher id, w = 1 when sliding, -1 when the entry does not touch);
// with RECORD_WALLS, after them,
// one row per sphere and wall slot (xyz = force on the sphere, w = 0 empty, else 1 + sliding + 2 wall).
@group(0) @binding(7) var<storage, read_write> record: array<vec4<real>>;
// Each sphere's list: its range (first entry, length) into the entries below (`contacts.wgsl`).
@group(0) @binding(8) var<storage, read> ranges: array<vec2<u32>>;
// The partner of each entry, with its HELD flag (`shared/params.wgsl`), which `forces` sets and clears.
@group(0) @binding(9) var<storage, read_write> partners: array<u32>;
// Per list entry its shear history (three words; six with ROLLING: shear, then rolling moment). Rust
// `Features::pair_history_bytes`.
@group(0) @binding(10) var<storage, read_write> history: array<real>;
// Per sphere `params.wall_slots` plane-wall slots (xyz = shear history, w = wall + 1, 0: free), then the mesh
// slots (`shared/mesh.wgsl`); a second row each with ROLLING.
@group(0) @binding(11) var<storage, read_write> wall_history: array<vec4<real>>;
// Step one's per-sphere results. Unfused: the contact force and torque on each sphere (which
// `integrate_velocities`, the bonds and the clumps read). FUSED: the velocity and spin at t + dt/2, in the other
// buffer of each pair (`vel` and `spin` hold those at t - dt/2; the two swap every step, Rust
// `GpuEngine::parity`; the spins only with FRICTION, else they never change and this binding is a stand-in).
@group(0) @binding(12) var<storage, read_write> force_or_vel: array<vec4<real>>;
@group(0) @binding(13) var<storage, read_write> torque_or_spin: array<vec4<real>>;
// Row i: x = contacts (each wall or mesh contact counted 1 + 1/256, so that the fraction counts them: Rust
// `GpuEngine::observe`), y = largest overlap, z = largest normal force, w = strain energy share. With FUSED the
// buffer is the lists' being built (free between a commit and the next build, Rust `gpu::Lists`) and row n + i
// holds the contact force on sphere i; its torque goes to `record` (RECORD_TORQUE, at `params.torque_row` + i).
@group(0) @binding(14) var<storage, read_write> diag: array<vec4<real>>;
// Read-write only for `wall_slots_lost`.
@group(0) @binding(15) var<storage, read_write> status: Status;
// Low parts of the positions (see `separation`).
@group(0) @binding(16) var<storage, read> pos_lo: array<vec4<real>>;

// Keep per-contact forces in `record` for the contact network, the measurements and the wall forces; compiled out
// of the variant that runs on the steps nobody observes.
override RECORD_PAIRS: bool = false;
override RECORD_WALLS: bool = false;
// The record buffer holds pair rows before the wall rows (Rust `forces::Record::pairs`).
override PAIR_ROWS: bool = false;
// Rolling resistance (Rust `gpu::Features::rolling`): each history entry holds the shear, then the rolling moment
// (six words of `history`, two rows of `wall_history`).
override ROLLING: bool = false;
// Step one done here (Rust `Features::fused`: scenes without clumps, bonds or applied loads): no force and torque
// buffers, no `integrate_velocities`. RECORD_TORQUE (its recording variant) keeps the torques for the host.
override FUSED: bool = false;
override RECORD_TORQUE: bool = false;
// The host observes this step: the diagnostics (and, fused, the forces) are written. Cleared only in the variant
// for the steps nobody observes, where the host announces its observations (Rust `Engine::observe_next_step`).
override OBSERVE: bool = true;
// Every sphere of material 0, none fixed and none a clump member (Rust `Features::one_material`): the material
// words are not read.
override ONE_MATERIAL: bool = false;
// A sphere's position at the step before is x - v dt and the walls' poses then can be computed (Rust
// `Features::fresh_slots`: no servo walls, whose tables hold only their poses now, no periodic cell, where a wrap
// moves x by a period, no clumps, whose members turn with their clump).
override FRESH_SLOTS: bool = false;

// Whether this sphere touched no plane wall at the step before: at hi + (lo - v dt), v its velocity at t - dt/2,
// each wall nearer by what its surface at the sphere moved in dt (the walls' poses now, `share_wall_poses`), none
// within 2^-10 of its radius (far more than the rounding of that position and the second-order terms of the
// walls' motion). Its wall slots are then all free (that step cleared every slot whose wall it did not touch), so
// they are not read.
fn touched_no_wall_before(p: vec4<real>, lo: vec3<real>, v: vec3<real>, time: real, dt: real) -> bool {
    if (!FRESH_SLOTS) {
        return false;
    }
    let before = lo - v * dt;
    let margin = p.w * real(0.0009765625);
    for (var w = 0u; w < params.n_walls; w = w + 1u) {
        let pose = pose_of(w, time);
        let surface = pose.velocity + cross(pose.spin, (p.xyz - pose.centre) + lo);
        let moved = abs(dot(surface, pose.normal)) * dt;
        if (plane_overlap(p, before, pose) > -(margin + moved)) {
            return false;
        }
    }
    return true;
}

// Sphere i's local damping alpha: one material's from the parameters (hi + lo, `GpuParams::alpha`).
fn local_alpha(i: u32) -> real {
    if (ONE_MATERIAL) {
        return real(params.alpha) + real(params.alpha_lo);
    }
    return props[i].y;
}

// Sphere i's material word (its index and the FIXED and MEMBER flags).
fn material_of(i: u32) -> u32 {
    if (ONE_MATERIAL) {
        return 0u;
    }
    return material[i];
}

// A wall (or mesh) slot's first row of `wall_history`.
fn history_row(k: u32) -> u32 {
    return select(k, 2u * k, ROLLING);
}

// Plane-wall slots a sphere may have (Rust `gpu::MAX_WALL_SLOTS`), and slot s of sphere `me`.
const MAX_WALL_SLOTS: u32 = 8u;
fn wall_slot(me: u32, s: u32) -> u32 {
    return me * params.wall_slots + s;
}

// List entry k's first word of `history`; the rolling moment follows the shear at word + 3.
fn pair_word(k: u32) -> u32 {
    return select(3u * k, 6u * k, ROLLING);
}

fn load_pair(w: u32) -> vec3<real> {
    return vec3<real>(history[w], history[w + 1u], history[w + 2u]);
}

fn store_pair(w: u32, v: vec3<real>) {
    history[w] = v.x;
    history[w + 1u] = v.y;
    history[w + 2u] = v.z;
}

// Where the wall rows of `record` begin: after a row per list entry when the buffer has them (the scene's
// outputs record pairs), whichever variant runs.
fn wall_record_base() -> u32 {
    return select(0u, params.capacity, PAIR_ROWS);
}

const FIXED: u32 = 0x80000000u;
// What a wall or mesh contact adds to `diag.x` (exact in f32 up to 65,535 contacts of a sphere).
const BOUNDARY_CONTACT = 1.00390625;
// The material index bits (the top two flag fixed spheres and clump members).
const MATERIAL_BITS: u32 = 0x3fffffffu;

fn relative_velocity(vi: vec3<real>, wi: vec3<real>, vj: vec3<real>, wj: vec3<real>, n: vec3<real>, arm_i: real, arm_j: real) -> vec3<real> {
    return (vj + cross(wj, -n * arm_j)) - (vi + cross(wi, n * arm_i));
}

// Of two bodies of inverse inertial masses ai, aj (`vel.w`, so that a partner's props are not read) and material
// words (with their FIXED flags) ci, cj: m* = 1 / (1/m_i + 1/m_j); a fixed body counts as infinitely heavy.
fn effective_mass(ai: real, aj: real, ci: u32, cj: u32) -> real {
    let fi = (ci & FIXED) != 0u;
    let fj = (cj & FIXED) != 0u;
    if (fi && fj) {
        return 0.5 * (1.0 / ai + 1.0 / aj);
    }
    if (fi) {
        return 1.0 / aj;
    }
    if (fj) {
        return 1.0 / ai;
    }
    return 1.0 / (ai + aj);
}

// A sphere's contact with a plane through the wall's (or mesh triangle's) point along `n` (towards the sphere),
// the wall moving as `pose` says; the wall is body i. Twin of Rust `cpu::contacts::wall_contact`.
struct PlaneOut {
    // On the sphere.
    force: vec3<real>,
    torque: vec3<real>,
    // The new shear and rolling histories.
    shear: vec3<real>,
    moment: vec3<real>,
    sliding: bool,
    normal_force: real,
    // Energy in the springs.
    energy: real,
}

fn plane_contact(me: u32, n: vec3<real>, overlap: real, pose: WallPose, law: Law, shear_before: vec3<real>, rolled_before: vec3<real>, dt: real) -> PlaneOut {
    // The sphere's state, each read once.
    let p = pos[me];
    let w = spin[me].xyz;
    let arm = p.w - 0.5 * overlap;
    // The wall's velocity at the contact point (translation and spin about its moving centre).
    let contact_point = (p.xyz - pose.centre) + pos_lo[me].xyz - n * arm;
    let wall_velocity = pose.velocity + cross(pose.spin, contact_point);
    let u = relative_velocity(wall_velocity, vec3<real>(0.0), vel[me].xyz, w, n, 0.0, arm);
    let geo = ContactGeometry(n, overlap, u, 0.5 * dot(w + pose.spin, n) * dt, p.w, props[me].z);
    let out = contact_force(law, geo, shear_before, dt);
    var moment = vec3<real>(0.0);
    var rolling_energy: real = 0.0;
    if (ROLLING && law.rolling_friction > 0.0) {
        let r = rolling_resistance(rolled_before, n, geo.twist, (w - pose.spin) * dt, out.shear_stiffness, geo.r_star, law.rolling_friction, out.elastic_force);
        moment = r.moment;
        rolling_energy = r.strain_energy;
    }
    var torque = vec3<real>(0.0);
    if (FRICTION) {
        torque = cross(-n * arm, out.force_on_j) + moment;
    }
    return PlaneOut(out.force_on_j, torque, out.shear, moment, out.sliding, out.normal_force, out.strain_energy + rolling_energy);
}

//! include shared/mesh.wgsl

@compute @workgroup_size(64)
fn forces(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let tile = min(arrayLength(&tables), TILE_ROWS);
    for (var r = lid; r < tile; r = r + 64u) {
        table_tile[r] = tables[r];
    }
    workgroupBarrier();
    let dt = time_step();
    let time = real(atomicLoad(&status.step)) * dt;
    // The plane walls where they are now, once per workgroup (`shared/wall.wgsl`; their rows are in the tile).
    share_wall_poses(lid, time, true);
    let me = thread_index(gid);
    if (me >= params.n || atomicLoad(&status.overflow) != 0u) {
        return;
    }
    let nm = params.n_materials;
    var f = vec3<real>(0.0);
    var t = vec3<real>(0.0);
    var d = vec4<real>(0.0);
    // The sphere's own state, read once; the partner's per entry.
    let own_p = pos[me];
    let own_lo = pos_lo[me].xyz;
    let own_vel = vel[me];
    let own_v = own_vel.xyz;
    let own_spin = spin[me];
    let own_w = own_spin.xyz;
    let own_c = material_of(me);
    // The list's range (first entry, length; `contacts.wgsl`).
    let range = ranges[me];
    let list_end = range.x + range.y;
    for (var k = range.x; k < list_end; k = k + 1u) {
        let entry = partners[k];
        let other = entry & PARTNER_BITS;
        let held = (entry & HELD) != 0u;
        let other_p = pos[other];
        // Body i is the lower id (`low`: this sphere), j the higher.
        let low = me < other;
        let pi = select(other_p, own_p, low);
        let pj = select(own_p, other_p, low);
        let reach = pi.w + pj.w;
        let word = pair_word(k);
        // A list entry within the skin but not touching (`contacts.wgsl` lists the same test with the skin added):
        // no force, and a history that starts again from zero should they touch (HELD cleared when they part,
        // `shared/params.wgsl`). The partner's low part is read only where the high parts alone cannot tell
        // (`apart`).
        var touching = !apart(pi.xyz, pj.xyz, reach);
        var dv = vec3<real>(0.0);
        if (touching) {
            let other_lo = pos_lo[other].xyz;
            dv = separation(pi.xyz, select(other_lo, own_lo, low), pj.xyz, select(own_lo, other_lo, low));
            touching = dot(dv, dv) < reach * reach;
        }
        if (!touching) {
            if (FRICTION && held) {
                partners[k] = other;
            }
            if (RECORD_PAIRS) {
                record[k] = vec4<real>(0.0, 0.0, 0.0, -1.0);
            }
            continue;
        }
        let other_vel = vel[other];
        let other_v = other_vel.xyz;
        let other_w = spin[other].xyz;
        let other_c = material_of(other);
        let vi = select(other_v, own_v, low);
        let vj = select(own_v, other_v, low);
        let wi = select(other_w, own_w, low);
        let wj = select(own_w, other_w, low);
        let ci = select(other_c, own_c, low);
        let cj = select(own_c, other_c, low);
        let dist = length(dv);
        let n = dv / dist;
        let overlap = reach - dist;
        let arm_i = pi.w - 0.5 * overlap;
        let arm_j = pj.w - 0.5 * overlap;
        var u = relative_velocity(vi, wi, vj, wj, n, arm_i, arm_j);
        if (DEFORM) {
            // A deforming cell's flow moves j relative to i (Rust `Periodic::flow`).
            u = u + vec3<real>(params.strain_rate.xyz) * dv;
        }
        let mass = effective_mass(select(other_vel.w, own_vel.w, low), select(own_vel.w, other_vel.w, low), ci, cj);
        let geo = ContactGeometry(n, overlap, u, 0.5 * dot(wi + wj, n) * dt, pi.w * pj.w / (pi.w + pj.w), mass);
        let law = law_at((ci & MATERIAL_BITS) * nm + (cj & MATERIAL_BITS));
        // A contact begun at this step (HELD clear) starts from zero history.
        var before = vec3<real>(0.0);
        if (FRICTION && held) {
            before = load_pair(word);
        }
        let out = contact_force(law, geo, before, dt);
        if (FRICTION) {
            store_pair(word, out.shear);
            if (!held) {
                partners[k] = entry | HELD;
            }
        }
        var moment = vec3<real>(0.0);
        var rolling_energy: real = 0.0;
        if (ROLLING && law.rolling_friction > 0.0) {
            var rolled = vec3<real>(0.0);
            if (held) {
                rolled = load_pair(word + 3u);
            }
            let r = rolling_resistance(rolled, n, geo.twist, (wj - wi) * dt, out.shear_stiffness, geo.r_star, law.rolling_friction, out.elastic_force);
            store_pair(word + 3u, r.moment);
            moment = r.moment;
            rolling_energy = r.strain_energy;
        }
        if (RECORD_PAIRS) {
            record[k] = vec4<real>(out.force_on_j, select(real(0.0), real(1.0), out.sliding));
        }
        if (!low) {
            f = f + out.force_on_j;
            if (FRICTION) {
                t = t + cross(-n * arm_j, out.force_on_j) + moment;
            }
        } else {
            f = f - out.force_on_j;
            if (FRICTION) {
                t = t + cross(n * arm_i, -out.force_on_j) - moment;
            }
        }
        d = vec4<real>(d.x + 1.0, max(d.y, overlap), max(d.z, out.normal_force), d.w + 0.5 * (out.strain_energy + rolling_energy));
    }
    let p = own_p;
    let mat = own_c & MATERIAL_BITS;
    // The plane walls in slots: a wall keeps its slot while it touches, a new contact takes the first free one
    // (step two's guard grows the slots before a sphere can run out). Forces are summed in wall order.
    let slots = params.wall_slots;
    var held: array<u32, MAX_WALL_SLOTS>;
    let fresh = FRICTION && touched_no_wall_before(p, own_lo, own_v, time, dt);
    for (var s = 0u; s < slots; s = s + 1u) {
        held[s] = 0u;
        if (FRICTION && !fresh) {
            let row = history_row(wall_slot(me, s));
            let w = u32(wall_history[row].w);
            if (w > 0u && plane_overlap(p, own_lo, pose_of(w - 1u, time)) > 0.0) {
                held[s] = w;
            } else if (w > 0u) {
                wall_history[row] = vec4<real>(0.0);
                if (ROLLING) {
                    wall_history[row + 1u] = vec4<real>(0.0);
                }
            }
        }
    }
    for (var w = 0u; w < params.n_walls; w = w + 1u) {
        let pose = pose_of(w, time);
        let n = pose.normal;
        let overlap = plane_overlap(p, own_lo, pose);
        if (overlap <= 0.0) {
            continue;
        }
        var slot = slots;
        var free = slots;
        for (var s = 0u; s < slots; s = s + 1u) {
            if (held[s] == w + 1u) {
                slot = s;
            }
            if (held[s] == 0u && free == slots) {
                free = s;
            }
        }
        let touching = slot < slots;
        if (!touching) {
            slot = free;
        }
        if (slot == slots) {
            // No slot left (only if the guard failed): the contact is lost, and the host says so.
            atomicMax(&status.wall_slots_lost, 1u);
            continue;
        }
        held[slot] = w + 1u;
        let row = history_row(wall_slot(me, slot));
        let law = law_at(nm * nm + mat * params.n_walls + w);
        var before = vec3<real>(0.0);
        var rolled = vec3<real>(0.0);
        if (FRICTION && touching) {
            before = wall_history[row].xyz;
            if (ROLLING) {
                rolled = wall_history[row + 1u].xyz;
            }
        }
        let out = plane_contact(me, n, overlap, pose, law, before, rolled, dt);
        if (FRICTION) {
            wall_history[row] = vec4<real>(out.shear, real(w + 1u));
        }
        if (ROLLING) {
            wall_history[row + 1u] = vec4<real>(out.moment, 0.0);
        }
        if (RECORD_WALLS) {
            record[wall_record_base() + wall_slot(me, slot)] = vec4<real>(out.force, real(1u + select(0u, 1u, out.sliding) + 2u * w));
        }
        f = f + out.force;
        t = t + out.torque;
        d = vec4<real>(d.x + BOUNDARY_CONTACT, max(d.y, overlap), max(d.z, out.normal_force), d.w + out.energy);
    }
    if (RECORD_WALLS) {
        for (var s = 0u; s < slots; s = s + 1u) {
            if (held[s] == 0u) {
                record[wall_record_base() + wall_slot(me, s)] = vec4<real>(0.0);
            }
        }
    }
    if (MESHES) {
        let m = mesh_contacts(me, time, dt);
        f = f + m.force;
        t = t + m.torque;
        d = vec4<real>(d.x + m.diag.x * BOUNDARY_CONTACT, max(d.y, m.diag.y), max(d.z, m.diag.z), d.w + m.diag.w);
    }
    if (OBSERVE) {
        diag[me] = d;
    }
    if (!FUSED) {
        force_or_vel[me] = vec4<real>(f, 0.0);
        torque_or_spin[me] = vec4<real>(t, 0.0);
        return;
    }
    // Step one (`integrate_velocities`' update, fixed spheres keeping their velocities), into the other buffers.
    if (OBSERVE) {
        diag[params.n + me] = vec4<real>(f, 0.0);
        if (RECORD_TORQUE) {
            record[params.torque_row + me] = vec4<real>(t, 0.0);
        }
    }
    var v1 = own_v;
    var w1 = own_w;
    if ((own_c & FIXED) == 0u) {
        let alpha = local_alpha(me);
        v1 = velocity_after(own_vel, f + gravity() * props[me].x, alpha, own_p.w, dt);
        if (FRICTION) {
            w1 = spin_after(own_spin, t, alpha, dt);
        }
    }
    force_or_vel[me] = vec4<real>(v1, own_vel.w);
    if (FRICTION) {
        torque_or_spin[me] = vec4<real>(w1, own_spin.w);
    }
}
