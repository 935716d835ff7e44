// Stage `contacts`: per-sphere Verlet lists of variable length, found in one pass: every pair closer than
// r_i + r_j + skin, each list sorted by partner id, the tangential history carried over from the previous list by
// partner id. A candidate's search key (`shared/grid.wgsl`) is read before its index and position, which are read
// only where the key cannot rule it out (`key_near`). Each thread keeps the first `STAGED` partners it finds in
// registers while it counts them all; the workgroup adds up its counts and takes one block of entries
// (`status.list_fill`, an atomic), so a list is found once and written from registers, each partner at its rank;
// only a list longer than `STAGED` is searched again to write it. Each sphere's list is then its range (first
// entry, length) into the entries: the workgroups' blocks lie in the order they took them. When some sphere has
// moved more than half the skin (less a rounding margin) since the last build (`check_lists` in
// `shaders/integrate.wgsl`, at the end of the step before), this step builds (`status.rebuild_at`) new lists beside
// the lists in use (`old_*`: the ones `forces` reads), carrying their history, and `contacts_commit` copies them
// over; otherwise every kernel of the build returns at once. `forces` skips the entries not touching, so results
// do not depend on when the lists were built. A block past the capacity is not written, and `contacts_commit`
// raises the overflow flag; the device then stays frozen until the host has grown the lists and redone the steps
// from the one that overflowed (`shared/status.wgsl`). Rust: `gpu::contacts` (dispatch; CPU twin:
// `physics::cell_grid`; the keys' test: `gpu::contacts::key_near`).
//! include shared/params.wgsl
//! include shared/status.wgsl
//! include shared/grid.wgsl

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> pos: array<vec4<real>>;
@group(0) @binding(2) var<storage, read> cell_start: array<u32>;
// The sphere ids sorted by cell, then their search keys in the same order (`shaders/hash.wgsl`, `key_at`).
@group(0) @binding(3) var<storage, read> sorted: array<u32>;
// The lists being built: each sphere's range (first entry, length) into `partners` and `history`.
@group(0) @binding(4) var<storage, read_write> ranges: array<vec2<u32>>;
@group(0) @binding(5) var<storage, read_write> partners: array<u32>;
// Three words of shear history per entry, six with ROLLING (Rust `Features::pair_history_bytes`).
@group(0) @binding(6) var<storage, read_write> history: array<real>;
// The lists in use, which a build replaces (`contacts_commit`).
@group(0) @binding(7) var<storage, read_write> old_ranges: array<vec2<u32>>;
@group(0) @binding(8) var<storage, read_write> old_partners: array<u32>;
@group(0) @binding(9) var<storage, read_write> old_history: array<real>;
@group(0) @binding(10) var<storage, read_write> status: Status;
@group(0) @binding(11) var<storage, read> pos_lo: array<vec4<real>>;
// With CLUMPS: each sphere's clump (0xffffffff: none); members of one clump never touch. Else a stand-in.
@group(0) @binding(12) var<storage, read> clump_of: array<u32>;
// With CONTACT_BONDS: the bond lists (`shaders/bonds.wgsl`); a pair glued by an intact contact bond is the bond's,
// not a contact. Else stand-ins.
@group(0) @binding(13) var<storage, read> bond_offsets: array<u32>;
@group(0) @binding(14) var<storage, read> bond_partners: array<u32>;
@group(0) @binding(15) var<storage, read> bond_state: array<vec4<real>>;
// Each sphere's position (hi part) at the last build (written by `contacts_fill`, read by `advance_positions`).
@group(0) @binding(16) var<storage, read_write> built: array<vec4<real>>;

// Without friction no contact has a history: the carry below is compiled out and the history buffers are 16-byte
// stand-ins (Rust `gpu::Features`).
override HISTORY: bool = true;
// With rolling resistance each history entry is six words (shear, rolling moment; Rust `gpu::Features::rolling`).
override ROLLING: bool = false;

// Words of history per list entry.
fn history_words() -> u32 {
    return select(3u, 6u, ROLLING);
}
// Scenes with clumps (Rust `gpu::Features::clumps`).
override CLUMPS: bool = false;
// Scenes with contact bonds (Rust `gpu::Features::contact_bonds`).
override CONTACT_BONDS: bool = false;

fn glued(i: u32, j: u32) -> bool {
    for (var k = bond_offsets[i]; k < bond_offsets[i + 1u]; k = k + 1u) {
        if (bond_partners[k] == (j | 0x80000000u)) {
            return bond_state[2u * k + 1u].w > 0.5;
        }
    }
    return false;
}

// Whether j belongs in the list of i (own position `a`, low part `a_lo`): closer than r_i + r_j + skin, the
// separation taken from the lower id to the higher, as `forces` takes it, so that with no skin a pair is listed
// exactly when `forces` finds it touching. The candidate's low part is read only where the high parts alone
// cannot tell (`apart`, `shared/params.wgsl`), as in `forces`.
fn listed(i: u32, a: vec4<real>, a_lo: vec3<real>, j: u32) -> bool {
    if (CLUMPS && clump_of[i] != 0xffffffffu && clump_of[i] == clump_of[j]) {
        return false;
    }
    let b = pos[j];
    let low = i < j;
    let reach = select(b.w, a.w, low) + select(a.w, b.w, low) + real(params.skin);
    if (apart(select(b.xyz, a.xyz, low), select(a.xyz, b.xyz, low), reach)) {
        return false;
    }
    let b_lo = pos_lo[j].xyz;
    let d = separation(select(b.xyz, a.xyz, low), select(b_lo, a_lo, low), select(a.xyz, b.xyz, low), select(a_lo, b_lo, low));
    return dot(d, d) < reach * reach && !(CONTACT_BONDS && glued(i, j));
}

// Partners a thread keeps in registers while it searches (Rust `gpu::traffic::STAGED`): a list no longer than
// this is written from here, a longer one searched again straight into the entries.
const STAGED: u32 = 16u;
// A thread's staged partners, in the order found: a function variable of `contacts_fill`, passed down.
alias Staged = array<u32, STAGED>;

// What the search of one sphere tests the candidates' keys against (`key_near`): its own key, the slack per axis
// in cells, the cells' edges and the reach bound. Rust `gpu::contacts::Near`.
struct Near {
    key: u32,
    slack: vec3<real>,
    edge: vec3<real>,
    reach: real,
}

// The search key of the sphere `sorted[k]` (`shared/grid.wgsl`).
fn key_at(k: u32) -> u32 {
    return sorted[params.n + k];
}

// `o.x` of a row of three cells visited as one range: each candidate's cell told apart by its key.
const KEY_ROW: i32 = 2;

// The keys' test for the sphere at `own` (hi part, radius) on the grid's `dims` with the periodic axes `wraps`.
// The slack allows for the floors of both keys (a step each), the positions' low parts, which `apart` allows for
// (about 2^-20 of |hi| per sphere), and the rounding of the scaled positions (2^-23 of them); the reach bound is
// r_i + the largest radius + the skin (`params.grid_inv.w`), a thousandth over. A periodic axis of fewer than four
// cells is not tested (a cell's image is not told by its offset there).
fn near_of(own: vec4<real>, dims: vec3<i32>, wraps: vec3<bool>) -> Near {
    let inv = vec3<real>(params.grid_inv.xyz);
    var slack = 2.0 / key_steps() + 4e-6 * (abs(own.xyz) * inv + 2.0) + 5e-7 * (grid_scaled(own.xyz) + 4.0);
    slack = select(slack, vec3<real>(4.0), wraps & (dims < vec3<i32>(4)));
    return Near(search_key(own.xyz), slack, 1.0 / inv, (own.w + real(params.grid_inv.w)) * 1.001);
}

// Whether the candidate with key `key`, in the cell `o` away from the own sphere's, may lie within reach: false
// only where it cannot, so that `listed` decides every pair the keys pass and the lists are those a test of every
// candidate's position gives. Rust `gpu::contacts::key_near`.
fn key_near(near: Near, key: u32, o: vec3<i32>) -> bool {
    if (((near.key | key) & KEY_EXACT) != 0u) {
        return true;
    }
    var cells = o;
    if (o.x == KEY_ROW) {
        cells.x = i32(((key >> 29u) + 5u - (near.key >> 29u)) & 3u) - 1;
    }
    let d = vec3<real>(cells) + vec3<real>(key_fraction(key) - key_fraction(near.key)) / key_steps();
    let least = max(abs(d) - near.slack, vec3<real>(0.0)) * near.edge;
    return dot(least, least) <= near.reach * near.reach;
}

// Appends to the list of i the partners among the spheres `sorted[start..end]` (in the cells `o` away, `key_near`):
// into `partners` from `write_at + count` when `write` is set, else the first `STAGED` into `found`; returns the
// new count. A candidate's key is read first, its index and position only where the key cannot rule it out.
fn visit_range(i: u32, own: vec4<real>, own_lo: vec3<real>, near: Near, o: vec3<i32>, start: u32, end: u32, write: bool, write_at: u32, count_in: u32, found: ptr<function, Staged>) -> u32 {
    var count = count_in;
    for (var k = start; k < end; k = k + 1u) {
        if (!key_near(near, key_at(k), o)) {
            continue;
        }
        let j = sorted[k];
        if (j != i && listed(i, own, own_lo, j)) {
            if (write) {
                partners[write_at + count] = j;
            } else if (count < STAGED) {
                (*found)[count] = j;
            }
            count = count + 1u;
        }
    }
    return count;
}

// The offsets `o` along periodic axes (`wraps`) of only one or two cells that would visit a cell visited already:
// a period of one or two cells is visited once per distinct cell.
fn visited_before(o: vec3<i32>, dims: vec3<i32>, wraps: vec3<bool>) -> vec3<bool> {
    return wraps & ((dims == vec3<i32>(1) & o != vec3<i32>(0)) | (dims == vec3<i32>(2) & o == vec3<i32>(1)));
}

// Visits the partners of sphere i (position `own`) cell by cell, in the order dz, dy, dx (each from -1 to 1);
// writes them from `write_at` when `write` is set, else keeps the first `STAGED` in `found`. The three cells of a
// row along x are adjacent in `sorted` (`cell_linear`), so a row is one range of it, its two ends read from
// `cell_start`, unless x wraps around a period.
fn visit(i: u32, own: vec4<real>, write: bool, write_at: u32, found: ptr<function, Staged>) -> u32 {
    let own_lo = pos_lo[i].xyz;
    let c = vec3<i32>(cell_coords(own.xyz));
    let dims = vec3<i32>(params.grid_dims.xyz);
    var count = 0u;
    // Periodic axes wrap (`visited_before`).
    let wraps = vec3<bool>(params.period.x > 0.0, params.period.y > 0.0, params.period.z > 0.0) & vec3<bool>(PERIODIC);
    let near = near_of(own, dims, wraps);
    for (var dz = -1; dz <= 1; dz = dz + 1) {
        for (var dy = -1; dy <= 1; dy = dy + 1) {
            let o = vec3<i32>(0, dy, dz);
            var q = c + o;
            if (PERIODIC) {
                if (any(visited_before(o, dims, wraps))) {
                    continue;
                }
                q = select(q, (q + dims) % dims, wraps);
            }
            if (any(q < vec3<i32>(0)) || any(q >= dims)) {
                continue;
            }
            if (!wraps.x) {
                let first = cell_linear(vec3<u32>(vec3<i32>(max(c.x - 1, 0), q.y, q.z)));
                let last = cell_linear(vec3<u32>(vec3<i32>(min(c.x + 1, dims.x - 1), q.y, q.z)));
                count = visit_range(i, own, own_lo, near, vec3<i32>(KEY_ROW, dy, dz), cell_start[first], cell_start[last + 1u], write, write_at, count, found);
                continue;
            }
            for (var dx = -1; dx <= 1; dx = dx + 1) {
                if (visited_before(vec3<i32>(dx, 0, 0), dims, wraps).x) {
                    continue;
                }
                let x = (c.x + dx + dims.x) % dims.x;
                let cell = cell_linear(vec3<u32>(vec3<i32>(x, q.y, q.z)));
                count = visit_range(i, own, own_lo, near, vec3<i32>(dx, dy, dz), cell_start[cell], cell_start[cell + 1u], write, write_at, count, found);
            }
        }
    }
    return count;
}

// `shared/status.wgsl`'s `builds`, read atomically.
fn builds_now() -> bool {
    return atomicLoad(&status.overflow) == 0u && atomicLoad(&status.rebuild_at) == atomicLoad(&status.step);
}

// Each workgroup's counts, scanned by its first thread into the threads' places in its block; the block's first
// entry (`NO_BLOCK` where it would not fit); whether this step builds.
var<workgroup> block_counts: array<u32, 64>;
var<workgroup> block_base: u32;
var<workgroup> building: u32;
const NO_BLOCK: u32 = 0xffffffffu;
// No entry in the old list to carry the history from.
const NO_ENTRY: u32 = 0xffffffffu;

@compute @workgroup_size(64)
fn contacts_fill(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    // Whether this step builds, read by one thread: the barriers below need the whole workgroup to agree.
    if (lid == 0u) {
        building = select(0u, 1u, builds_now());
    }
    if (workgroupUniformLoad(&building) == 0u) {
        return;
    }
    let i = thread_index(gid);
    var own = vec4<real>(0.0);
    var count = 0u;
    var found: Staged;
    if (i < params.n) {
        own = pos[i];
        count = visit(i, own, false, 0u, &found);
    }
    block_counts[lid] = count;
    workgroupBarrier();
    if (lid == 0u) {
        var sum = 0u;
        for (var l = 0u; l < 64u; l = l + 1u) {
            let c = block_counts[l];
            block_counts[l] = sum;
            sum = sum + c;
        }
        // The blocks are taken whether or not they fit, so that `list_fill` ends at the entries needed
        // (`contacts_commit`).
        let base = atomicAdd(&status.list_fill, sum);
        block_base = select(base, NO_BLOCK, base + sum > params.capacity);
    }
    let base = workgroupUniformLoad(&block_base);
    if (base == NO_BLOCK || i >= params.n) {
        return;
    }
    let s = base + block_counts[lid];
    ranges[i] = vec2<u32>(s, count);
    built[i] = own;
    let staged = count <= STAGED;
    if (!staged) {
        // Searched again straight into the entries, then sorted there by partner id (insertion sort).
        let e = s + visit(i, own, true, s, &found);
        for (var a = s + 1u; a < e; a = a + 1u) {
            let v = partners[a];
            var b = a;
            loop {
                if (b <= s || partners[b - 1u] <= v) {
                    break;
                }
                partners[b] = partners[b - 1u];
                b = b - 1u;
            }
            partners[b] = v;
        }
    }
    // The old list of i (the lists in use), for the history's carry: read once into registers where it is no
    // longer than `STAGED`, else searched in memory.
    var old = vec2<u32>(0u);
    var old_entries: Staged;
    if (HISTORY) {
        old = old_ranges[i];
        if (old.y <= STAGED) {
            for (var m = 0u; m < old.y; m = m + 1u) {
                old_entries[m] = old_partners[old.x + m];
            }
        }
    }
    for (var k = 0u; k < count; k = k + 1u) {
        // The partner and its entry in the list sorted by partner id: a staged partner goes after the staged
        // ones below it (partners are distinct; placed by rank, as llvmpipe's GL compiler lost entries of an
        // insertion sort in registers).
        var j: u32;
        var at = s + k;
        if (staged) {
            j = found[k];
            var rank = 0u;
            for (var m = 0u; m < count; m = m + 1u) {
                rank = rank + select(0u, 1u, found[m] < j);
            }
            at = s + rank;
        } else {
            j = partners[at];
        }
        var entry = j;
        if (HISTORY) {
            // Carry the history of a surviving contact: its entry in the old list of i (in registers, or by a
            // binary search of a long one). Only a HELD entry has history (`shared/params.wgsl`): the new entry
            // takes it and the flag.
            var carried = NO_ENTRY;
            if (old.y <= STAGED) {
                for (var m = 0u; m < old.y; m = m + 1u) {
                    carried = select(carried, old.x + m, old_entries[m] == (j | HELD));
                }
            } else {
                var lo = old.x;
                var hi = old.x + old.y;
                while (lo < hi) {
                    let mid = (lo + hi) / 2u;
                    if ((old_partners[mid] & PARTNER_BITS) < j) {
                        lo = mid + 1u;
                    } else {
                        hi = mid;
                    }
                }
                if (lo < old.x + old.y && old_partners[lo] == (j | HELD)) {
                    carried = lo;
                }
            }
            if (carried != NO_ENTRY) {
                let hw = history_words();
                for (var w = 0u; w < hw; w = w + 1u) {
                    history[hw * at + w] = old_history[hw * carried + w];
                }
                entry = j | HELD;
            }
        }
        if (staged || entry != j) {
            partners[at] = entry;
        }
    }
}

// The lists built replace the lists in use (after every fill has read the old ones' history), where they fitted;
// where they did not, the device freezes here (`shared/status.wgsl`).
@compute @workgroup_size(64)
fn contacts_commit(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = thread_index(gid);
    if (!builds_now()) {
        return;
    }
    // The entries this build needed, whether or not they fitted (the host grows the lists to the most needed).
    let total = atomicLoad(&status.list_fill);
    if (i == 0u) {
        atomicMax(&status.max_contacts, total);
    }
    if (total > params.capacity) {
        if (i == 0u) {
            atomicStore(&status.overflow, 1u);
        }
        return;
    }
    if (i == 0u) {
        atomicStore(&status.contacts, total);
        atomicAdd(&status.rebuilds, 1u);
    }
    if (i >= params.n) {
        return;
    }
    let range = ranges[i];
    old_ranges[i] = range;
    let list_end = range.x + range.y;
    for (var k = range.x; k < list_end; k = k + 1u) {
        let entry = partners[k];
        old_partners[k] = entry;
        if (HISTORY && (entry & HELD) != 0u) {
            let hw = history_words();
            for (var w = 0u; w < hw; w = w + 1u) {
                old_history[hw * k + w] = history[hw * k + w];
            }
        }
    }
}
