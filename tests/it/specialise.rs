//! A scene pays only for the physics it uses: a frictionless scene runs on kernels without shear history, moments
//! or spin updates, and allocates no history buffers — with the same results as the general engines (to rounding).
use crate::common;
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

/// A bed with every feature the CPU's velocity update branches on: friction, rolling resistance, dashpots, local
/// damping, clumps, a load and a fixed sphere pushed at its prescribed velocity into the bed's side.
const EVERYTHING: &str = r#"
[simulation]
steps = 60
dt = 2.0e-5
gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "glass"
density = 2500.0
model = "linear"
kn = 100.0
ks = 40.0
friction = 0.5
rolling_friction = 0.1
damping_ratio_normal = 0.2
damping_ratio_shear = 0.2
local_damping = 0.3

[[clumps]]
name = "pair"
material = "glass"
spheres = [[0.0, 0.0, 0.0, 0.4e-3], [0.5e-3, 0.0, 0.0, 0.4e-3]]

[[particles.lattice]]
origin = [0.6e-3, 0.6e-3, 0.52e-3]
counts = [6, 6, 4]
spacing = 1.05e-3
radius = 0.5e-3
jitter = 0.02e-3
seed = 5
velocity = [0.0, 0.0, -0.3]
material = "glass"

[[particles.sphere]]
position = [7.425e-3, 1.125e-3, 1.045e-3]
radius = 0.5e-3
material = "glass"
fixed = true
velocity = [-0.4, 0.0, 0.0]

[[particles.clump_random]]
template = "pair"
box_min = [0.001, 0.001, 0.0052]
box_max = [0.0055, 0.0055, 0.0068]
count = 6
seed = 3

[[walls.box]]
min = [0.0, 0.0, 0.0]
max = [0.0085, 0.0072, 0.02]
open = ["+z"]
material = "glass"

[[loads]]
spheres = [7]
force = [0.0, 1.0e-4, 0.0]
"#;

/// `every` keeps what an observation reads at every step, `quiet` was told that the caller announces the steps it
/// observes: 40 steps of both, every 20th announced to `quiet` and observed on both (the same bits: per-sphere
/// rows, energies, contact count and largest overlap), and step 25 (not announced) refused by `quiet`.
fn assert_announced_observations(mut every: Box<dyn Engine>, mut quiet: Box<dyn Engine>) {
    quiet.observe_only_announced().unwrap();
    let label = quiet.label();
    let same = |a: f64, b: f64, what: &str| assert_eq!(a.to_bits(), b.to_bits(), "{label}: {what}");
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
            same(a.stats.max_overlap, b.stats.max_overlap, "overlap");
            let (x, y) = (&a.energies, &b.energies);
            same(x.strain, y.strain, "strain energy");
            same(x.kinetic, y.kinetic, "kinetic energy");
            same(x.rotational, y.rotational, "rotational energy");
            same(x.viscous, y.viscous, "viscous dissipation");
            same(x.local_damping, y.local_damping, "local damping");
            same(x.boundary_work, y.boundary_work, "boundary work");
            assert!(
                a.spheres.iter().any(|r| r.velocity.norm() > 0.0),
                "{label}: at rest"
            );
            for (x, y) in a.spheres.iter().zip(&b.spheres) {
                assert_eq!(x.force, y.force, "{label}: forces");
                assert_eq!(x.position, y.position, "{label}: positions");
                assert_eq!(x.velocity, y.velocity, "{label}: velocities at the step");
                assert_eq!(x.spin, y.spin, "{label}: spins at the step");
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

/// Where the host announces its observations (as `wgdem run` and `bench` do), the steps nobody observes keep
/// nothing only an observation reads (the GPU's diagnostics, the CPU's velocities before the update): an
/// announced step observes exactly what an engine that keeps them every step observes, and an unannounced one is
/// refused rather than read stale. The CPU also on a scene with every branch of its velocity update.
#[test]
fn announced_observations_are_exact_and_unannounced_ones_refused() {
    let (_d, scene) = frictionless();
    for kind in kinds() {
        let every = common::engine(&scene, kind);
        assert_announced_observations(every, common::engine(&scene, kind));
    }
    let (_d, scene) = common::scene_text(EVERYTHING);
    assert!(scene.has_friction() && scene.has_viscous_damping() && scene.has_local_damping());
    let cpu = || -> Box<dyn Engine> { Box::new(wgdem::cpu::CpuEngine::new(&scene)) };
    assert_announced_observations(cpu(), cpu());
}
