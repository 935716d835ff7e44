// Stage `hash`: a cell per sphere, a counting sort by cell, ascending id inside a cell (deterministic), and the
// sorted spheres' search keys. Runs only at the steps that rebuild the contact lists (`shared/status.wgsl`);
// between them its outputs stay those of the last build. Rust: `gpu::hash` (dispatch and CPU twin
// `gpu::hash::twin`).
//! include shared/params.wgsl
//! include shared/status.wgsl
//! include shared/grid.wgsl

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> pos: array<vec4<real>>;
// ncells + 1 counters, zero between builds: the counts (whose exclusive sums the cells' scan writes to
// `cell_start`), which `hash_scatter` counts down to zero again as it places each cell's spheres.
@group(0) @binding(2) var<storage, read_write> cell_count: array<atomic<u32>>;
@group(0) @binding(3) var<storage, read_write> cell_start: array<u32>;
// 2n words: the sphere ids sorted by cell, then (from n on) first each sphere's cell (`hash_count`, for
// `hash_scatter`), then the search keys of the spheres in sorted order (`hash_sort_cells`, for `contacts_fill`;
// `shared/grid.wgsl`): the cells are not needed after the scatter.
@group(0) @binding(4) var<storage, read_write> sorted: array<u32>;
@group(0) @binding(5) var<storage, read> status: StatusView;

@compute @workgroup_size(64)
fn hash_count(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = thread_index(gid);
    if (i >= params.n || !builds(status)) {
        return;
    }
    let c = cell_linear(cell_coords(pos[i].xyz));
    sorted[params.n + i] = c;
    atomicAdd(&cell_count[c], 1u);
}

@compute @workgroup_size(64)
fn hash_scatter(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = thread_index(gid);
    if (i >= params.n || !builds(status)) {
        return;
    }
    let c = sorted[params.n + i];
    let slot = atomicSub(&cell_count[c], 1u) - 1u;
    sorted[cell_start[c] + slot] = i;
}

// The scatter's order inside a cell depends on scheduling; sorting each cell by id makes it deterministic. Then
// the cell's spheres' search keys are written in their order (over the cells, which every scatter has read: this
// is the dispatch after).
@compute @workgroup_size(64)
fn hash_sort_cells(@builtin(global_invocation_id) gid: vec3<u32>) {
    let c = thread_index(gid);
    if (c >= params.grid_dims.w || !builds(status)) {
        return;
    }
    let s = cell_start[c];
    let e = cell_start[c + 1u];
    for (var a = s + 1u; a < e; a = a + 1u) {
        let v = sorted[a];
        var b = a;
        loop {
            if (b <= s || sorted[b - 1u] <= v) {
                break;
            }
            sorted[b] = sorted[b - 1u];
            b = b - 1u;
        }
        sorted[b] = v;
    }
    for (var k = s; k < e; k = k + 1u) {
        sorted[params.n + k] = search_key(pos[sorted[k]].xyz);
    }
}
