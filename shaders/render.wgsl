// Stage `render`: spheres drawn headless for `wgdem render`. Each sphere is a camera-facing square covering its
// silhouette; each pixel casts a ray at the sphere, misses are discarded, hits are shaded and write their true
// depth. Rust: `gpu::render`; CPU twin: `cpu::render::render_cpu` (same camera, shading and hit test).

// Twin of Rust `gpu::layout::GpuCamera`.
struct Camera {
    view_proj: mat4x4<f32>,
    eye: vec4<f32>,
    right: vec4<f32>,
    up: vec4<f32>,
    light: vec4<f32>,
}

@group(0) @binding(0) var<uniform> camera: Camera;

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) @interpolate(flat) centre_radius: vec4<f32>,
    @location(2) @interpolate(flat) colour: vec4<f32>,
}

struct FragmentOut {
    @location(0) colour: vec4<f32>,
    @builtin(frag_depth) depth: f32,
}

// Twin of Rust `cpu::render::silhouette_half_size`.
fn silhouette_half_size(eye: vec3<f32>, centre: vec3<f32>, radius: f32) -> f32 {
    let d2 = dot(centre - eye, centre - eye);
    let r2 = radius * radius;
    if (d2 <= r2 * 1.0001) {
        return 0.0;
    }
    return radius * sqrt(d2 / (d2 - r2));
}

// Twin of Rust `cpu::render::shade`.
fn shade(colour: vec3<f32>, normal: vec3<f32>, light: vec3<f32>) -> vec3<f32> {
    let k = 0.3 + 0.7 * max(dot(normal, light), 0.0);
    return clamp(colour * k, vec3<f32>(0.0), vec3<f32>(1.0));
}

@vertex
fn vertex(
    @builtin(vertex_index) corner: u32,
    @location(0) centre_radius: vec4<f32>,
    @location(1) colour: vec4<f32>,
) -> VertexOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    let c = centre_radius.xyz;
    let eye = camera.eye.xyz;
    let toward = normalize(eye - c);
    var u = cross(camera.up.xyz, toward);
    if (length(u) < 1e-6) {
        u = camera.right.xyz;
    }
    u = normalize(u);
    let v = cross(toward, u);
    let half = silhouette_half_size(eye, c, centre_radius.w);
    let k = corners[corner];
    let world = c + (u * k.x + v * k.y) * half;
    var out: VertexOut;
    out.clip = camera.view_proj * vec4<f32>(world, 1.0);
    out.world = world;
    out.centre_radius = centre_radius;
    out.colour = colour;
    return out;
}

@fragment
fn fragment(in: VertexOut) -> FragmentOut {
    let eye = camera.eye.xyz;
    let dir = normalize(in.world - eye);
    let c = in.centre_radius.xyz;
    let r = in.centre_radius.w;
    // Twin of Rust `cpu::render::hit`.
    let oc = eye - c;
    let b = dot(oc, dir);
    // r^2 - (distance of the centre from the ray)^2, without the cancellation of b^2 - |oc|^2.
    let q = oc - dir * b;
    let disc = r * r - dot(q, q);
    if (disc < 0.0) {
        discard;
    }
    let t = -b - sqrt(disc);
    if (t <= 0.0) {
        discard;
    }
    let p = eye + dir * t;
    let clip = camera.view_proj * vec4<f32>(p, 1.0);
    var out: FragmentOut;
    out.colour = vec4<f32>(shade(in.colour.rgb, (p - c) / r, camera.light.xyz), 1.0);
    out.depth = clamp(clip.z / clip.w, 0.0, 1.0);
    return out;
}
