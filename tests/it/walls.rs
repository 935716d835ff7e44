//! Prescribed wall motion (`physics::motion`) on the CPU reference and every GPU backend, against closed forms: a
//! sphere at rest on a conveyor (a floor moving in its own plane, ramped up) ends rolling at 2/7 of the belt's
//! speed whatever the ramp (angular momentum about the contact point is conserved); a sphere on a floor shaken
//! sinusoidally feels m (g + A w^2) at the top of the stroke (also on the f64 kernels, whose sine is their own:
//! the old one lost the cosine's sign past a half turn and shook the floor by 3.7 N); a spinning plane sweeps a
//! sphere the same way on the GPU as on the CPU.
use crate::common;
use common::{engine, kinds, scene_text};

const BELT: &str = r#"
[simulation]
duration = 0.15
dt = "auto"
gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "steel"
density = 7800.0
model = "linear"
kn = 1.0e5
ks = 1.0e5
friction = 0.3
restitution = 0.5
damping_ratio_shear = 0.5   # damps the shear spring once it sticks; nothing while sliding or rolling steadily

[[particles.sphere]]
position = [0.0, 0.0, 0.0099969303]
radius = 0.01
material = "steel"

[[walls.plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "steel"
velocity = [0.5, 0.0, 0.0]
ramp_time = 0.02

[output]
every = 100000
formats = []
"#;

#[test]
fn a_sphere_on_a_conveyor_ends_rolling_at_two_sevenths_of_its_speed() {
    let (_dir, scene) = scene_text(BELT);
    for kind in kinds() {
        let mut e = engine(&scene, kind);
        let s = common::observe_after(e.as_mut(), scene.steps).spheres[0];
        let (v, w) = (s.velocity.x, s.spin.y);
        let expected = 2.0 / 7.0 * 0.5;
        eprintln!(
            "{kind:?}: v = {v:.6} m/s (2V/7 = {expected:.6}), contact-point velocity v - w R = {:.3e} against the belt's 0.5",
            v - w * 0.01
        );
        assert!((v / expected - 1.0).abs() < 2e-3, "{kind:?}: v = {v}");
        // Rolling on the belt: the contact point moves with it.
        assert!(
            (v - w * 0.01 - 0.5).abs() < 2e-3 * 0.5,
            "{kind:?}: slip {}",
            v - w * 0.01 - 0.5
        );
    }
}

const SHAKER: &str = r#"
[simulation]
duration = 0.2
dt = "auto"
gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "steel"
density = 7800.0
model = "linear"
kn = 1.0e6
ks = 1.0e6
friction = 0.3
restitution = 0.3

[[particles.sphere]]
position = [0.0, 0.0, 0.0099996795]
radius = 0.01
material = "steel"

[[walls.plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "steel"
amplitude = [0.0, 0.0, 1.0e-4]
frequency = 20.0

[output]
every = 100000
formats = []
"#;

#[test]
fn a_shaken_floor_pushes_with_the_stroke() {
    let (_dir, scene) = scene_text(SHAKER);
    let m = scene.spheres[0].mass;
    let w = 2.0 * std::f64::consts::PI * 20.0;
    let (fmax, fmin) = (m * (9.81 + 1e-4 * w * w), m * (9.81 - 1e-4 * w * w));
    for (kind, precision) in common::kinds_and_precisions() {
        let mut e = common::engine_in(&scene, kind, precision);
        let (mut hi, mut lo) = (0.0f64, f64::INFINITY);
        for k in 0..=scene.steps {
            e.step_one().unwrap();
            // After the first period (the start's transient has been damped).
            if k as f64 * scene.dt > 0.05 {
                let f = e.observe(true).unwrap().spheres[0].force.z;
                hi = hi.max(f);
                lo = lo.min(f);
            }
            e.step_two();
        }
        eprintln!(
            "{kind:?} {precision:?}: floor force {lo:.5} .. {hi:.5} N, closed form {fmin:.5} .. {fmax:.5} N"
        );
        assert!(
            (hi / fmax - 1.0).abs() < 0.01,
            "{kind:?} {precision:?}: peak {hi} against {fmax}"
        );
        assert!(
            (lo / fmin - 1.0).abs() < 0.01,
            "{kind:?} {precision:?}: least {lo} against {fmin}"
        );
    }
}

const SWEEP: &str = r#"
[simulation]
duration = 0.05
dt = "auto"
gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "steel"
density = 7800.0
model = "linear"
kn = 1.0e5
ks = 8.0e4
friction = 0.4
rolling_friction = 0.05
restitution = 0.6

[[particles.lattice]]
origin = [0.02, 0.011, 0.01]
counts = [3, 2, 1]
spacing = 0.021
radius = 0.01
material = "steel"

[[walls.plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "steel"

[[walls.plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
material = "steel"
spin = [0.0, 0.0, 6.0]
pivot = [0.0, 0.0, 0.0]

[output]
every = 100000
formats = []
"#;

#[test]
fn a_spinning_plane_sweeps_spheres_alike_on_every_engine() {
    let (_dir, scene) = scene_text(SWEEP);
    let mut reference: Option<Vec<wgdem::Vec3>> = None;
    for kind in kinds() {
        let mut e = engine(&scene, kind);
        let obs = common::observe_after(e.as_mut(), scene.steps);
        let v: Vec<wgdem::Vec3> = obs.spheres.iter().map(|s| s.velocity).collect();
        let vmax = v.iter().map(|x| x.norm()).fold(0.0, f64::max);
        match &reference {
            None => {
                // The plane y = 0 turns towards +y at 6 rad/s: the spheres in front are pushed.
                assert!(vmax > 0.1, "the sweep moves spheres: {vmax}");
                reference = Some(v);
            }
            Some(r) => {
                let err = v
                    .iter()
                    .zip(r)
                    .map(|(a, b)| (a - b).norm())
                    .fold(0.0, f64::max)
                    / vmax;
                eprintln!(
                    "{kind:?}: velocities within {err:.2e} of the largest ({vmax:.3} m/s) of the CPU's"
                );
                assert!(err < 1e-3, "{kind:?}: {err}");
            }
        }
    }
}

/// A sphere wedged in a square tube slightly narrower than itself (touching its four sides from the start) slides
/// down onto the floor. The GPU keeps a contact slot per touching plane wall: it starts with four and, when step
/// one's guard sees the floor coming within reach, freezes, grows them and redoes the step. The sphere's path
/// matches the CPU reference's (which keeps a list of wall contacts) within 1e-6 of its radius (1.6e-10 m
/// measured on lavapipe and llvmpipe).
const TUBE: &str = r#"
[simulation]
duration = 0.06
dt = "auto"
gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "steel"
density = 7800.0
model = "linear"
kn = 1.0e5
ks = 1.0e5
friction = 0.3
restitution = 0.5

[[particles.sphere]]
position = [0.0, 0.0, 0.0106]
radius = 0.01
material = "steel"

[[walls.box]]
min = [-0.009999, -0.009999, 0.0]
max = [0.009999, 0.009999, 1.0]
open = ["+z"]
material = "steel"

[output]
every = 100000
formats = []
"#;

#[test]
fn wall_contact_slots_grow_when_a_sphere_reaches_more_walls() {
    let (_dir, scene) = scene_text(TUBE);
    let mut cpu = engine(&scene, common::Kind::Cpu);
    let reference = common::observe_after(cpu.as_mut(), scene.steps).spheres[0];
    assert!(
        reference.position.z < 0.01,
        "the sphere reaches the floor: z = {}",
        reference.position.z
    );
    for kind in common::gpu_kinds() {
        let common::Kind::Gpu(b) = kind else { continue };
        let ctx = wgdem::gpu::GpuContext::with_backends(b).unwrap();
        let mut gpu = wgdem::gpu::GpuEngine::new(&scene, ctx).unwrap();
        assert_eq!(
            gpu.params().wall_slots,
            4,
            "the four sides touch at the start"
        );
        let s = common::observe_after(&mut gpu, scene.steps).spheres[0];
        let err = (s.position - reference.position).norm();
        eprintln!(
            "{kind:?}: {} wall slots, {} replays; z = {:.9} m against {:.9} (CPU), |dx| = {err:.2e} m",
            gpu.params().wall_slots,
            gpu.replays,
            s.position.z,
            reference.position.z
        );
        assert_eq!(gpu.params().wall_slots, 5, "the floor's slot was added");
        assert!(gpu.replays >= 1, "the growth redid the frozen step");
        assert!(err < 1e-8, "{kind:?}: {err:e} m from the reference");
    }
}
