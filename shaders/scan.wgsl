// Stage `scan`: exclusive prefix sum of u32 counts in blocks of 256, with block sums scanned level by level; the
// first level reads the counts from `counts` (the cells' counters, which stay as they are) and writes the sums to
// `data`, a higher level scans its block sums in place (`counts` and `data` the same buffer). Rust: `gpu::scan`
// (dispatch and CPU twin `gpu::scan::twin`).
//! include shared/status.wgsl

// Twin of Rust `gpu::layout::GpuScanParams`.
struct ScanParams {
    count: u32,
    // 1: the cells' scan of the list build, which runs only at the steps that rebuild the lists and not on a frozen
    // device (`shared/status.wgsl`).
    gated: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> sp: ScanParams;
@group(0) @binding(1) var<storage, read_write> data: array<u32>;
@group(0) @binding(2) var<storage, read_write> block_sums: array<u32>;
@group(0) @binding(3) var<storage, read> status: StatusView;
// The values scanned: read by the thread that writes their sums to `data` at the same index.
@group(0) @binding(4) var<storage, read_write> counts: array<u32>;

var<workgroup> tile: array<u32, 256>;
// Whether the workgroup scans at all, made uniform across it (`workgroupUniformLoad`).
var<workgroup> open_here: u32;

@compute @workgroup_size(256)
fn scan_blocks(
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let block = wid.x + wid.y * groups.x;
    let i = block * 256u + lid.x;
    // A gated scan at a step that does not build returns before its barriers, the whole workgroup at once.
    if (lid.x == 0u) {
        open_here = select(0u, 1u, sp.gated == 0u || builds(status));
    }
    if (workgroupUniformLoad(&open_here) == 0u) {
        return;
    }
    let live = i < sp.count;
    var v = 0u;
    if (live) {
        v = counts[i];
    }
    tile[lid.x] = v;
    workgroupBarrier();
    for (var offset = 1u; offset < 256u; offset = offset * 2u) {
        var t = 0u;
        if (lid.x >= offset) {
            t = tile[lid.x - offset];
        }
        workgroupBarrier();
        tile[lid.x] = tile[lid.x] + t;
        workgroupBarrier();
    }
    if (live) {
        data[i] = tile[lid.x] - v;
    }
    if (lid.x == 255u && block * 256u < sp.count) {
        block_sums[block] = tile[255u];
    }
}

@compute @workgroup_size(256)
fn scan_add(
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let block = wid.x + wid.y * groups.x;
    let i = block * 256u + lid.x;
    if (i < sp.count && (sp.gated == 0u || builds(status))) {
        data[i] = data[i] + block_sums[block];
    }
}
