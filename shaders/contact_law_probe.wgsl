// Probe kernel: evaluates the WGSL contact law on a batch of inputs so that `tests/it/gpu.rs`
// (`wgsl_contact_law_matches_rust`) can compare it with the Rust copy in `physics::contact`. Twins: Rust `gpu::layout::GpuProbeInput` / `GpuProbeOutput`.
//! include shared/contact.wgsl

struct ProbeInput {
    // xyz = unit normal, w = overlap.
    normal_overlap: vec4<f32>,
    // xyz = relative velocity, w = twist.
    velocity_twist: vec4<f32>,
    // xyz = shear history before the step.
    shear: vec4<f32>,
    // x = R*, y = m*, z = dt, w = law index.
    misc: vec4<f32>,
}

struct ProbeOutput {
    // xyz = force on j, w = normal force.
    force: vec4<f32>,
    // xyz = viscous force, w = strain energy.
    viscous: vec4<f32>,
    // xyz = new shear history, w = slip energy.
    shear: vec4<f32>,
    // x = shear strain energy, y = 1 if sliding.
    extra: vec4<f32>,
}

@group(0) @binding(0) var<storage, read> laws: array<Law>;
@group(0) @binding(1) var<storage, read> inputs: array<ProbeInput>;
@group(0) @binding(2) var<storage, read_write> outputs: array<ProbeOutput>;

@compute @workgroup_size(64)
fn contact_law_probe(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= arrayLength(&inputs)) {
        return;
    }
    let c = inputs[i];
    let geo = ContactGeometry(c.normal_overlap.xyz, c.normal_overlap.w, c.velocity_twist.xyz, c.velocity_twist.w, c.misc.x, c.misc.y);
    let out = contact_force(laws[u32(c.misc.w)], geo, c.shear.xyz, c.misc.z);
    outputs[i] = ProbeOutput(
        vec4<f32>(out.force_on_j, out.normal_force),
        vec4<f32>(out.viscous_force, out.strain_energy),
        vec4<f32>(out.shear, out.slip_energy),
        vec4<f32>(out.shear_strain_energy, select(0.0, 1.0, out.sliding), 0.0, 0.0),
    );
}
