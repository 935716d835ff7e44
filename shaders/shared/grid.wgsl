// The cell grid shared by the hash and contacts stages. CPU twin: `gpu::hash::cell_of`.
fn cell_coords(p: vec3<real>) -> vec3<u32> {
    let q = floor((p - vec3<real>(params.grid_origin.xyz)) * vec3<real>(params.grid_inv.xyz));
    let hi = vec3<real>(params.grid_dims.xyz - vec3<u32>(1u));
    return vec3<u32>(clamp(q, vec3<real>(0.0), hi));
}

fn cell_linear(c: vec3<u32>) -> u32 {
    return c.x + params.grid_dims.x * (c.y + params.grid_dims.y * c.z);
}
