// Stage `hash`: a cell per sphere and a counting sort by cell, ascending id inside a cell (deterministic). Runs
// only at the steps that rebuild the contact lists (`shared/status.wgsl`); between them its outputs stay those of
// the last build. Rust: `gpu::hash` (dispatch and CPU twin `gpu::hash::twin`).
//! include shared/params.wgsl
//! include shared/status.wgsl
//! include shared/grid.wgsl

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> pos: array<vec4<real>>;
@group(0) @binding(2) var<storage, read_write> cell_of: array<u32>;
// ncells + 1 counters, zero between builds: first the counts (copied into cell_start and cleared by
// `hash_copy`), then the fill counters (cleared again by `hash_sort_cells`).
@group(0) @binding(3) var<storage, read_write> cell_count: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> cell_start: array<u32>;
@group(0) @binding(5) var<storage, read_write> sorted: array<u32>;
@group(0) @binding(6) var<storage, read> status: StatusView;

@compute @workgroup_size(64)
fn hash_count(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = thread_index(gid);
    if (i >= params.n || !builds(status)) {
        return;
    }
    let c = cell_linear(cell_coords(pos[i].xyz));
    cell_of[i] = c;
    atomicAdd(&cell_count[c], 1u);
}

@compute @workgroup_size(64)
fn hash_scatter(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = thread_index(gid);
    if (i >= params.n || !builds(status)) {
        return;
    }
    let c = cell_of[i];
    let slot = atomicAdd(&cell_count[c], 1u);
    sorted[cell_start[c] + slot] = i;
}

// The counts into `cell_start` (to be scanned into the cells' starts), the counters cleared for the scatter.
@compute @workgroup_size(64)
fn hash_copy(@builtin(global_invocation_id) gid: vec3<u32>) {
    let c = thread_index(gid);
    if (c > params.grid_dims.w || !builds(status)) {
        return;
    }
    cell_start[c] = atomicLoad(&cell_count[c]);
    atomicStore(&cell_count[c], 0u);
}

// The scatter's order inside a cell depends on scheduling; sorting each cell by id makes it deterministic. The
// cell's fill counter is cleared for the next build.
@compute @workgroup_size(64)
fn hash_sort_cells(@builtin(global_invocation_id) gid: vec3<u32>) {
    let c = thread_index(gid);
    if (c >= params.grid_dims.w || !builds(status)) {
        return;
    }
    atomicStore(&cell_count[c], 0u);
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
}
