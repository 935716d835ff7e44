// Stage `bonds`: PFC's linear parallel bonds and contact bonds, after `forces` and before `integrate`: each sphere gathers its own
// bonds (a fixed per-sphere list made at the start) and adds their forces and moments; every bond is computed in the
// canonical orientation (lower id = body i) from the state both of its entries hold, so both partners agree on it
// and on when it breaks. Rust: `gpu::bonds` (CPU twin: `cpu::contacts::bond_forces`, laws `physics::bond`).
//! include shared/params.wgsl
//! include shared/status.wgsl

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> pos: array<vec4<real>>;
@group(0) @binding(2) var<storage, read> pos_lo: array<vec4<real>>;
@group(0) @binding(3) var<storage, read> vel: array<vec4<real>>;
@group(0) @binding(4) var<storage, read> spin: array<vec4<real>>;
// n + 1 offsets into the bond entries (each bond twice, once from each sphere), partners sorted.
@group(0) @binding(5) var<storage, read> bond_offsets: array<u32>;
@group(0) @binding(6) var<storage, read> bond_partners: array<u32>;
// Per entry two rows (Rust `gpu::layout::bond_law_rows`): kn, ks, tensile strength, shear strength; lambda,
// 2D thickness (0 in 3D).
@group(0) @binding(7) var<storage, read> bond_laws: array<vec4<real>>;
// Per entry two rows: shear force xyz and normal force w; moment xyz and w = 1 while intact.
@group(0) @binding(8) var<storage, read_write> bond_state: array<vec4<real>>;
@group(0) @binding(9) var<storage, read_write> force: array<vec4<real>>;
@group(0) @binding(10) var<storage, read_write> torque: array<vec4<real>>;
// Per sphere: x = intact entries, y = broken entries, z = half the energy of its intact bonds.
@group(0) @binding(11) var<storage, read_write> bond_diag: array<vec4<real>>;
// A contact bond that breaks asks for the lists to be rebuilt next step (its pair may be a contact from then on).
@group(0) @binding(12) var<storage, read_write> status: Status;

// Twin of the Rust `carry` in `physics::bond`: into the plane normal to n, magnitude kept.
fn bond_carry(v: vec3<real>, n: vec3<real>) -> vec3<real> {
    let m = length(v);
    let p = v - n * dot(n, v);
    let pn = length(p);
    if (pn <= 0.0 || m <= 0.0) {
        return vec3<real>(0.0);
    }
    return p * (m / pn);
}

// Set on a partner id: a contact bond (Rust `gpu::bonds::CONTACT_BOND`).
const CONTACT_BOND: u32 = 0x80000000u;

struct BondOutcome {
    shear: vec3<real>,
    normal: real,
    moment: vec3<real>,
    broken: bool,
    strain_energy: real,
}

// Twin of Rust `physics::bond::parallel_bond` (law row a = kn, ks, tensile, shear strength; b.x = lambda, b.y = 2D thickness or 0).
fn parallel_bond(a: vec4<real>, b: vec4<real>, shear_before: vec3<real>, normal_before: real, moment_before: vec3<real>, ri: real, rj: real, n: vec3<real>, velocity: vec3<real>, rel_spin: vec3<real>, dt: real) -> BondOutcome {
    let pi = real(3.141592653589793);
    let r = b.x * min(ri, rj);
    // A round patch, or in 2D (b.y = thickness t) the 2r x t rectangle of PFC2D (twin of `bond_section`).
    var area = pi * r * r;
    var inertia = 0.25 * pi * r * r * r * r;
    var polar = 2.0 * inertia;
    if (b.y > 0.0) {
        area = 2.0 * r * b.y;
        inertia = real(2.0 / 3.0) * r * r * r * b.y;
        polar = inertia;
    }
    let un = dot(velocity, n);
    let ut = velocity - n * un;
    let twist_rate = dot(rel_spin, n);
    let bend_rate = rel_spin - n * twist_rate;
    let fn_ = normal_before - a.x * area * un * dt;
    let fs = bond_carry(shear_before, n) - ut * (a.y * area * dt);
    let mt_before = dot(moment_before, n);
    let mb = bond_carry(moment_before - n * mt_before, n) - bend_rate * (a.x * inertia * dt);
    let mt = mt_before - twist_rate * a.y * polar * dt;
    let sigma = -fn_ / area + length(mb) * r / inertia;
    let tau = length(fs) / area + abs(mt) * r / polar;
    let energy = fn_ * fn_ / (2.0 * a.x * area) + dot(fs, fs) / (2.0 * a.y * area) + dot(mb, mb) / (2.0 * a.x * inertia) + mt * mt / (2.0 * a.y * polar);
    let broken = sigma > a.z || tau > a.w;
    return BondOutcome(fs, fn_, mb + n * mt, broken, energy);
}

// Twin of Rust `physics::bond::contact_bond` (law row a = kn, ks, tensile, shear force): the contact glued,
// incremental normal and shear forces without slip.
fn contact_bond(a: vec4<real>, shear_before: vec3<real>, normal_before: real, n: vec3<real>, velocity: vec3<real>, dt: real) -> BondOutcome {
    let un = dot(velocity, n);
    let fn_ = normal_before - a.x * un * dt;
    let fs = bond_carry(shear_before, n) - (velocity - n * un) * (a.y * dt);
    var energy = fn_ * fn_ / (2.0 * a.x);
    if (a.y > 0.0) {
        energy = energy + dot(fs, fs) / (2.0 * a.y);
    }
    let broken = -fn_ > a.z || length(fs) > a.w;
    return BondOutcome(fs, fn_, vec3<real>(0.0), broken, energy);
}

@compute @workgroup_size(64)
fn bonds(@builtin(global_invocation_id) gid: vec3<u32>) {
    let me = thread_index(gid);
    if (me >= params.n || atomicLoad(&status.overflow) != 0u) {
        return;
    }
    let dt = time_step();
    var f = vec3<real>(0.0);
    var t = vec3<real>(0.0);
    var d = vec4<real>(0.0);
    let list_end = bond_offsets[me + 1u];
    for (var k = bond_offsets[me]; k < list_end; k = k + 1u) {
        let s0 = bond_state[2u * k];
        let s1 = bond_state[2u * k + 1u];
        if (s1.w < 0.5) {
            d.y = d.y + 1.0;
            continue;
        }
        let entry = bond_partners[k];
        let other = entry & ~CONTACT_BOND;
        let i = min(me, other);
        let j = max(me, other);
        let pi_ = pos[i];
        let pj = pos[j];
        let dv = separation(pi_.xyz, pos_lo[i].xyz, pj.xyz, pos_lo[j].xyz);
        let dist = length(dv);
        let n = dv / dist;
        let gap = dist - pi_.w - pj.w;
        let arm_i = pi_.w + 0.5 * gap;
        let arm_j = pj.w + 0.5 * gap;
        let u = (vel[j].xyz + cross(spin[j].xyz, -n * arm_j)) - (vel[i].xyz + cross(spin[i].xyz, n * arm_i));
        var o: BondOutcome;
        if ((entry & CONTACT_BOND) != 0u) {
            o = contact_bond(bond_laws[2u * k], s0.xyz, s0.w, n, u, dt);
        } else {
            o = parallel_bond(bond_laws[2u * k], bond_laws[2u * k + 1u], s0.xyz, s0.w, s1.xyz, pi_.w, pj.w, n, u, spin[j].xyz - spin[i].xyz, dt);
        }
        if (o.broken) {
            if ((entry & CONTACT_BOND) != 0u) {
                atomicStore(&status.rebuild_at, atomicLoad(&status.step) + 1u);
            }
            bond_state[2u * k] = vec4<real>(0.0);
            bond_state[2u * k + 1u] = vec4<real>(0.0);
            d.y = d.y + 1.0;
            continue;
        }
        bond_state[2u * k] = vec4<real>(o.shear, o.normal);
        bond_state[2u * k + 1u] = vec4<real>(o.moment, 1.0);
        let fj = n * o.normal + o.shear;
        if (me == j) {
            f = f + fj;
            t = t + cross(-n * arm_j, fj) + o.moment;
        } else {
            f = f - fj;
            t = t + cross(n * arm_i, -fj) - o.moment;
        }
        d = vec4<real>(d.x + 1.0, d.y, d.z + 0.5 * o.strain_energy, 0.0);
    }
    force[me] = force[me] + vec4<real>(f, 0.0);
    torque[me] = torque[me] + vec4<real>(t, 0.0);
    bond_diag[me] = d;
}
