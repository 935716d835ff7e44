//! Servo-controlled walls (`physics::servo`, `cpu::servo`, `shaders/servo.wgsl`) on the CPU reference and every GPU
//! backend: a servo plate pressing a bed of fixed spheres settles where the springs carry its target force (closed
//! form), and a box of loose spheres whose six faces are servo-controlled consolidates to the target stress on
//! every face, the GPU's strains agreeing with the CPU's.
mod common;
use common::{Kind, engine, kinds, run_on, scene_text};

/// 25 fixed spheres (r = 10 mm, kn = 1e6 N/m) under a plate of 0.1 m x 0.1 m held at 250 kPa: 2500 N, 100 N a
/// sphere, an overlap of 0.1 mm.
const BED: &str = r#"
[simulation]
duration = 1.0e-2
dt = 2.0e-5
gravity = [0.0, 0.0, 0.0]

[[materials]]
name = "steel"
density = 7800.0
model = "linear"
kn = 1.0e6
ks = 1.0e6
friction = 0.3
restitution = 0.5

[[particles.lattice]]
origin = [0.0, 0.0, -0.01]
spacing = 0.02
counts = [5, 5, 1]
radius = 0.01
material = "steel"
fixed = true

[[walls.plane]]
point = [0.05, 0.05, 0.0105]
normal = [0.0, 0.0, -1.0]
material = "steel"
servo = { stress = 2.5e5, area = 0.01, max_velocity = 1.0 }

[output]
every = 100
formats = []
"#;

#[test]
fn a_servo_plate_settles_where_the_springs_carry_its_target_force() {
    let (_dir, scene) = scene_text(BED);
    let expected = 0.01 - 2500.0 / (25.0 * 1.0e6);
    for kind in kinds() {
        let mut e = engine(&scene, kind);
        for _ in 0..scene.steps {
            e.step_one().unwrap();
            e.step_two();
        }
        e.record_next_step();
        e.step_one().unwrap();
        let obs = e.observe(false).unwrap();
        let force: f64 = e
            .contacts()
            .unwrap()
            .iter()
            .map(|c| c.force.dot(&c.normal))
            .sum();
        let z = obs.walls[0].point.z;
        eprintln!(
            "{kind:?}: plate at z = {z:.9} m (closed form {expected:.9}), force {force:.6} N of 2500, speed {:.3e} m/s",
            obs.walls[0].velocity.z
        );
        // f32: the plate's position is quantised by about 1e-9 m (0.02 N of force), and the servo dithers on it.
        let (tol_z, tol_f, tol_v) = match kind {
            Kind::Cpu => (1e-12, 1e-9, 1e-9),
            Kind::Gpu(_) => (2e-9, 2e-5, 1e-4),
        };
        assert!((z - expected).abs() < tol_z, "{kind:?}: z = {z}");
        assert!((force / 2500.0 - 1.0).abs() < tol_f, "{kind:?}: force {force}");
        assert!(obs.walls[0].velocity.norm() < tol_v, "{kind:?}: still moving");
    }
}

/// 280 loose spheres in a 50 mm box whose faces all close in under a servo until each carries 20 kPa.
const CONSOLIDATE: &str = r#"
[simulation]
duration = 0.08
dt = "auto"
dt_safety = 0.2
gravity = [0.0, 0.0, 0.0]

[[materials]]
name = "sand"
density = 2650.0
model = "linear"
kn = 1.0e5
ks = 5.0e4
friction = 0.3
restitution = 0.2
local_damping = 0.7

[[particles.random]]
box_min = [0.0, 0.0, 0.0]
box_max = [0.05, 0.05, 0.05]
count = 280
radius_range = [2.5e-3, 3.5e-3]
seed = 7
material = "sand"

[[walls.box]]
min = [0.0, 0.0, 0.0]
max = [0.05, 0.05, 0.05]
material = "sand"

[[walls.box.servo]]
faces = ["-x", "+x", "-y", "+y", "-z", "+z"]
stress = 2.0e4
max_velocity = 0.2

[output]
interval = 0.002
formats = []
"#;

#[test]
fn a_servo_box_consolidates_to_its_target_stress_on_every_face() {
    let (_dir, scene) = scene_text(CONSOLIDATE);
    let mut strains = Vec::new();
    for kind in kinds() {
        let r = run_on(&scene, kind);
        let last = |c: &str| *r.series.col(c).last().unwrap();
        for k in 0..6 {
            let s = last(&format!("wall{k}_stress"));
            assert!((s / 2.0e4 - 1.0).abs() < 0.02, "{}: face {k} at {s} Pa", r.label);
        }
        let p = last("box0_mean_stress");
        let ev = last("box0_volumetric_strain");
        let e: Vec<f64> = ["x", "y", "z"].iter().map(|a| last(&format!("box0_strain_{a}"))).collect();
        eprintln!(
            "{}: mean stress {p:.1} Pa, deviator {:.1} Pa, strains {e:.4?}, volumetric {ev:.4}",
            r.label,
            last("box0_deviatoric_stress")
        );
        // The volumetric strain is the box's: 1 - (1 - ex)(1 - ey)(1 - ez).
        let from_axes = 1.0 - e.iter().map(|x| 1.0 - x).product::<f64>();
        assert!((ev - from_axes).abs() < 1e-12, "{}", r.label);
        assert!(ev > 0.05, "{}: the loose packing must compact, ev = {ev}", r.label);
        strains.push((r.label.clone(), ev));
    }
    let cpu = strains[0].1;
    for (label, ev) in &strains[1..] {
        assert!((ev / cpu - 1.0).abs() < 0.02, "{label}: ev {ev} against the CPU's {cpu}");
    }
}
