//! A scene pays only for the physics it uses: a frictionless scene runs on kernels without shear history, moments
//! or spin updates, and allocates no history buffers — with the same results as the general engines (to rounding).
mod common;
use common::{Kind, kinds};
use wgdem::engine::Engine;
use wgdem::gpu::GpuEngine;
use wgdem::gpu::shader::Features;

/// A compressed 10 x 10 x 10 lattice in a box (every sphere in contact from the start), friction 0, dashpots.
const FRICTIONLESS: &str = r#"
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

fn frictionless() -> (tempfile::TempDir, wgdem::scene::Scene) {
    common::scene_text(FRICTIONLESS)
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

/// A settling bed with friction, local damping and rolling spheres in a box: `forces` doing step one itself
/// (`Features::fused`) gives what `integrate_velocities` gives after it, with one dispatch fewer and no more memory.
#[test]
fn step_one_in_forces_matches_the_separate_kernel() {
    let (_d, scene) = common::scene_text(
        &FRICTIONLESS.replace("friction = 0.0", "friction = 0.5\nlocal_damping = 0.7"),
    );
    for kind in common::gpu_kinds() {
        let Kind::Gpu(b) = kind else { continue };
        let ctx = || wgdem::gpu::GpuContext::with_backends(b).unwrap();
        let fused = GpuEngine::new(&scene, ctx()).unwrap();
        assert!(fused.features.fused && fused.features.friction && fused.features.local_damping);
        let features = Features {
            fused: false,
            ..fused.features
        };
        let apart = GpuEngine::with_options(&scene, ctx(), None, features).unwrap();
        assert!(!apart.features.fused);
        assert_eq!(fused.dispatches_per_step() + 1, apart.dispatches_per_step());
        assert!(fused.memory_bytes() <= apart.memory_bytes());
        let (mut a, mut b): (Box<dyn Engine>, Box<dyn Engine>) = (Box::new(fused), Box::new(apart));
        let label = a.label();
        let (mut worst_x, mut worst_v, mut worst_w, mut worst_f) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let (mut scale_v, mut scale_w, mut scale_f) = (0.0f64, 0.0f64, 0.0f64);
        for step in 0..60 {
            a.step_one().unwrap();
            b.step_one().unwrap();
            if step % 20 == 19 {
                let (oa, ob) = (a.observe(true).unwrap(), b.observe(true).unwrap());
                assert_eq!(oa.stats.contacts, ob.stats.contacts, "{label}: contacts");
                assert!(
                    (oa.energies.kinetic - ob.energies.kinetic).abs() <= 1e-5 * ob.energies.kinetic
                );
                for (x, y) in oa.spheres.iter().zip(&ob.spheres) {
                    worst_x = worst_x.max((x.position - y.position).norm());
                    worst_v = worst_v.max((x.velocity - y.velocity).norm());
                    worst_w = worst_w.max((x.spin - y.spin).norm());
                    worst_f = worst_f.max((x.force - y.force).norm());
                    scale_v = scale_v.max(y.velocity.norm());
                    scale_w = scale_w.max(y.spin.norm());
                    scale_f = scale_f.max(y.force.norm());
                }
            }
            a.step_two();
            b.step_two();
        }
        assert!(
            scale_v > 0.0 && scale_w > 0.0 && scale_f > 0.0,
            "{label}: the bed moves"
        );
        // The same arithmetic in another kernel: equal up to how a compiler contracts it (lavapipe and llvmpipe
        // give the same bits).
        assert!(
            worst_x <= 1e-12,
            "{label}: positions differ by {worst_x:e} m"
        );
        assert!(
            worst_v <= 1e-6 * scale_v,
            "{label}: velocities {worst_v:e} of {scale_v:e}"
        );
        assert!(
            worst_w <= 1e-6 * scale_w,
            "{label}: spins {worst_w:e} of {scale_w:e}"
        );
        assert!(
            worst_f <= 1e-6 * scale_f,
            "{label}: forces {worst_f:e} of {scale_f:e}"
        );
        println!(
            "{label}: fused against separate step one: x within {worst_x:.1e} m, v {:.1e}, spin {:.1e}, force {:.1e} of the largest",
            worst_v / scale_v,
            worst_w / scale_w,
            worst_f / scale_f
        );
    }
}

/// Where the host announces its observations (as `wgdem run` and `bench` do), the steps nobody observes write no
/// diagnostics: an announced step observes exactly what an engine that keeps them every step observes, and an
/// unannounced one is refused rather than read stale.
#[test]
fn announced_observations_are_exact_and_unannounced_ones_refused() {
    let (_d, scene) = frictionless();
    for kind in common::gpu_kinds() {
        let Kind::Gpu(b) = kind else { continue };
        let ctx = || wgdem::gpu::GpuContext::with_backends(b).unwrap();
        let mut every: Box<dyn Engine> = Box::new(GpuEngine::new(&scene, ctx()).unwrap());
        let mut quiet: Box<dyn Engine> = Box::new(GpuEngine::new(&scene, ctx()).unwrap());
        quiet.observe_only_announced().unwrap();
        let label = quiet.label();
        for step in 0..40 {
            let announced = step % 20 == 19;
            if announced {
                quiet.observe_next_step();
            }
            every.step_one().unwrap();
            quiet.step_one().unwrap();
            if announced {
                let (a, b) = (every.observe(true).unwrap(), quiet.observe(true).unwrap());
                assert!(a.stats.contacts > 0, "{label}: contacts");
                assert_eq!(a.stats.contacts, b.stats.contacts, "{label}: contacts");
                assert_eq!(a.stats.max_overlap, b.stats.max_overlap, "{label}: overlap");
                assert_eq!(
                    a.energies.strain, b.energies.strain,
                    "{label}: strain energy"
                );
                assert_eq!(
                    a.energies.kinetic, b.energies.kinetic,
                    "{label}: kinetic energy"
                );
                for (x, y) in a.spheres.iter().zip(&b.spheres) {
                    assert_eq!(x.force, y.force, "{label}: forces");
                    assert_eq!(x.position, y.position, "{label}: positions");
                    assert_eq!(x.coordination, y.coordination, "{label}: coordination");
                }
            } else if step == 25 {
                let Err(e) = quiet.observe(false) else {
                    panic!("{label}: an unannounced step is refused")
                };
                assert!(e.to_string().contains("observe_next_step"), "{label}: {e}");
            }
            every.step_two();
            quiet.step_two();
        }
    }
}
