//! A scene pays only for the physics it uses: a frictionless scene runs on kernels without shear history, moments
//! or spin updates, and allocates no history buffers — with the same results as the general engines (to rounding).
mod common;
use common::{Kind, kinds};
use wgdem::engine::Engine;
use wgdem::gpu::GpuEngine;
use wgdem::gpu::shader::Features;

/// A compressed 10 x 10 x 10 lattice in a box (every sphere in contact from the start), friction 0, dashpots.
fn frictionless() -> (tempfile::TempDir, wgdem::scene::Scene) {
    let text = r#"
[simulation]
steps = 60
gravity = [0.0, 0.0, -9.81]
max_initial_overlap = 0.05

[[materials]]
name = "glass"
density = 2500.0
model = "linear"
kn = 100.0
ks = 28.0
friction = 0.0
damping_ratio_normal = 0.2

[[particles.lattice]]
origin = [0.0, 0.0, 0.0]
counts = [10, 10, 10]
spacing = 0.99e-3
radius = 0.5e-3
jitter = 0.002e-3
material = "glass"

[[walls.box]]
min = [0.0, 0.0, 0.0]
max = [9.9e-3, 9.9e-3, 0.02]
material = "glass"
"#;
    common::scene_text(text)
}

fn engines(scene: &wgdem::scene::Scene, kind: Kind) -> (Box<dyn Engine>, Box<dyn Engine>) {
    match kind {
        Kind::Cpu => (
            Box::new(wgdem::cpu::CpuEngine::new(scene)),
            Box::new(wgdem::cpu::CpuEngine::unspecialised(scene)),
        ),
        Kind::Gpu(b) => {
            let ctx = || wgdem::gpu::GpuContext::with_backends(b).unwrap();
            let special = GpuEngine::new(scene, ctx()).unwrap();
            assert!(!special.features.friction && special.features.viscous);
            let general = GpuEngine::with_options(scene, ctx(), None, Features::ALL).unwrap();
            (Box::new(special), Box::new(general))
        }
    }
}

#[test]
fn frictionless_kernels_match_the_general_ones_and_use_less_memory() {
    let (_d, scene) = frictionless();
    assert!(!scene.has_friction() && scene.has_viscous_damping() && !scene.has_local_damping());
    for kind in kinds() {
        let (mut special, mut general) = engines(&scene, kind);
        let label = special.label();
        let mut worst = 0.0f64;
        let mut scale = 0.0f64;
        // A settling bed: the two engines differ by rounding, which the dynamics amplify; compared early.
        for step in 0..60 {
            special.step_one().unwrap();
            general.step_one().unwrap();
            if step % 20 == 19 {
                let (a, b) = (
                    special.observe(true).unwrap(),
                    general.observe(true).unwrap(),
                );
                for (x, y) in a.spheres.iter().zip(&b.spheres) {
                    worst = worst.max((x.force - y.force).norm());
                    scale = scale.max(y.force.norm());
                    // The scene starts without spin; without moments it never gets any (the general code
                    // picks up rounding-level spins).
                    assert_eq!(
                        x.spin,
                        wgdem::Vec3::zeros(),
                        "{label}: spins stay as they were"
                    );
                }
            }
            special.step_two();
            general.step_two();
        }
        // The general code's moments of normal forces are zero only to rounding; the difference stays there.
        let tol = match kind {
            Kind::Cpu => 1e-9,
            Kind::Gpu(_) => 1e-4,
        };
        assert!(scale > 0.0, "{label}: no contact force");
        assert!(
            worst <= tol * scale,
            "{label}: forces differ by {worst:e} of {scale:e}"
        );
        let (ms, mg) = (special.memory_bytes(), general.memory_bytes());
        let n = scene.spheres.len() as f64;
        if let Kind::Gpu(_) = kind {
            assert!(
                ms * 2 < mg,
                "{label}: {ms} B specialised against {mg} B general"
            );
        }
        println!(
            "{label}: forces within {:.1e} of the largest; memory {:.0} B/sphere specialised, {:.0} general",
            worst / scale,
            ms as f64 / n,
            mg as f64 / n
        );
    }
}
