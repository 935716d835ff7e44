// The cell grid shared by the hash and contacts stages, and the search keys. CPU twins: `gpu::hash::cell_of`,
// `gpu::hash::search_key`.

// A position in cells from the grid's lower corner (its cell is the floor, clamped into the grid).
fn grid_scaled(p: vec3<real>) -> vec3<real> {
    return (p - vec3<real>(params.grid_origin.xyz)) * vec3<real>(params.grid_inv.xyz);
}

fn cell_coords(p: vec3<real>) -> vec3<u32> {
    let q = floor(grid_scaled(p));
    let hi = vec3<real>(params.grid_dims.xyz - vec3<u32>(1u));
    return vec3<u32>(clamp(q, vec3<real>(0.0), hi));
}

fn cell_linear(c: vec3<u32>) -> u32 {
    return c.x + params.grid_dims.x * (c.y + params.grid_dims.y * c.z);
}

// A sphere's search key (`hash_sort_cells` writes them in sorted order; `contacts_fill` reads a candidate's key
// before its position): where the sphere lies in its cell, floor(fraction * steps) per axis (`key_steps`: x in
// bits 0-9, y in 10-19, z in 20-28), and its cell's x modulo 4 (bits 29-30), which tells the three cells of a row
// apart. KEY_EXACT (bit 31) alone: the position is outside the grid (`cell_coords` clamps it) or not a number, and
// only the position can tell. Rust `gpu::hash::search_key`.
const KEY_EXACT: u32 = 0x80000000u;

fn key_steps() -> vec3<real> {
    return vec3<real>(1024.0, 1024.0, 512.0);
}

fn search_key(p: vec3<real>) -> u32 {
    let s = grid_scaled(p);
    let q = floor(s);
    let top = vec3<real>(params.grid_dims.xyz - vec3<u32>(1u));
    if (!all((q >= vec3<real>(0.0)) & (q <= top))) {
        return KEY_EXACT;
    }
    let b = min(vec3<u32>((s - q) * key_steps()), vec3<u32>(key_steps()) - vec3<u32>(1u));
    return b.x | (b.y << 10u) | (b.z << 20u) | ((u32(q.x) & 3u) << 29u);
}

// The steps of a key along each axis.
fn key_fraction(key: u32) -> vec3<i32> {
    return vec3<i32>(vec3<u32>(key & 1023u, (key >> 10u) & 1023u, (key >> 20u) & 511u));
}
