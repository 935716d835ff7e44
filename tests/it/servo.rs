//! Servo-controlled walls (`physics::servo`, `cpu::servo`, `shaders/servo.wgsl`) on the CPU reference and every GPU
//! backend: a servo plate pressing a bed of fixed spheres settles where the springs carry its target force (closed
//! form); a box of loose spheres whose six faces are servo-controlled consolidates to the target stress on every
//! face, then is sheared by its platens (a small triaxial test) with its sides held, strains as the platens'
//! motion says, and the GPU's peak deviator near the CPU's.
use crate::common;
use common::{Kind, engine, kinds, run_on, scene_text};
use wgdem::gpu::shader::Precision;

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
        assert!(
            (force / 2500.0 - 1.0).abs() < tol_f,
            "{kind:?}: force {force}"
        );
        assert!(
            obs.walls[0].velocity.norm() < tol_v,
            "{kind:?}: still moving"
        );
    }
}

/// `dir/plate.stl`: the square [lo, hi]^2 at height z as two triangles facing +z.
fn write_plate(dir: &std::path::Path, (lo, hi): (f64, f64), z: f64) {
    let stl = format!(
        "solid plate\nfacet normal 0 0 1\nouter loop\nvertex {lo} {lo} {z}\nvertex {hi} {lo} {z}\nvertex {hi} {hi} {z}\nendloop\nendfacet\n\
         facet normal 0 0 1\nouter loop\nvertex {lo} {lo} {z}\nvertex {hi} {hi} {z}\nvertex {lo} {hi} {z}\nendloop\nendfacet\nendsolid plate\n"
    );
    std::fs::write(dir.join("plate.stl"), stl).unwrap();
}

/// The bed of `BED` pressed by a square mesh plate (two STL triangles) under force control: 2,500 N, then a
/// cycle of 1,000 N at 25 Hz about it.
fn mesh_bed(dir: &std::path::Path, cyclic: bool) -> wgdem::scene::Scene {
    write_plate(dir, (0.0, 0.1), 0.0105);
    let cycle = if cyclic {
        ", amplitude = 1000.0, frequency = 25.0, from = 0.01"
    } else {
        ""
    };
    let text = BED
        .replace("duration = 1.0e-2", if cyclic { "duration = 5.0e-2" } else { "duration = 1.0e-2" })
        .replace(
            "[[walls.plane]]\npoint = [0.05, 0.05, 0.0105]\nnormal = [0.0, 0.0, -1.0]\nmaterial = \"steel\"\nservo = { stress = 2.5e5, area = 0.01, max_velocity = 1.0 }",
            &format!("[[walls.mesh]]\nfile = \"plate.stl\"\nmaterial = \"steel\"\nservo = {{ force = 2500.0, axis = [0.0, 0.0, -1.0], max_velocity = 1.0{cycle} }}"),
        );
    let path = dir.join("mesh_bed.toml");
    std::fs::write(&path, text).unwrap();
    wgdem::scene::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// The plate's load against its target, every engine and the f64 kernels too (whose servo once took an f64 sine
/// SPIR-V does not have and held the mean: off by 40 %).
#[test]
fn a_force_controlled_mesh_plate_settles_and_follows_a_cyclic_load() {
    let dir = tempfile::tempdir().unwrap();
    for cyclic in [false, true] {
        let scene = mesh_bed(dir.path(), cyclic);
        assert!(scene.walls.is_empty() && scene.meshes[0].servo.is_some());
        for (kind, precision) in common::kinds_and_precisions() {
            let mut e = common::engine_in(&scene, kind, precision);
            let mut worst: f64 = 0.0;
            for k in 0..=scene.steps {
                let t = k as f64 * scene.dt;
                let observed = k == scene.steps || (cyclic && t > 0.02 && k % 25 == 0);
                if observed {
                    e.record_next_step();
                }
                e.step_one().unwrap();
                if observed {
                    let force: f64 = e
                        .contacts()
                        .unwrap()
                        .iter()
                        .map(|c| c.force.dot(&c.normal))
                        .sum();
                    let target = if cyclic {
                        2500.0 + 1000.0 * (2.0 * std::f64::consts::PI * 25.0 * (t - 0.01)).sin()
                    } else {
                        2500.0
                    };
                    worst = worst.max((force - target).abs() / 2500.0);
                }
                e.step_two();
            }
            eprintln!(
                "{kind:?} {precision:?} {}: force off its target by at most {worst:.2e} of 2,500 N",
                if cyclic { "cyclic" } else { "constant" }
            );
            let tol = match (cyclic, kind, precision) {
                (false, Kind::Cpu, _) | (false, _, Precision::F64) => 1e-9,
                (false, Kind::Gpu(_), Precision::F32) => 2e-5,
                // Following a 25 Hz cycle the servo lags by about a step's response.
                (true, ..) => 0.02,
            };
            assert!(
                worst < tol,
                "{kind:?} {precision:?} cyclic {cyclic}: {worst}"
            );
        }
    }
}

/// Four of `scenes/ballast.toml`'s stones (tetrahedral clumps, friction, rolling resistance, dashpots) on the floor
/// of a small box, pressed by a two-triangle mesh plate under a cyclic force servo (2 +- 1.5 N at 10 Hz): the
/// ballast scene's mechanics at a size whose trajectories do not part. The f64 kernels follow the reference's plate
/// (measured: within 7.6e-14 m of its travel through two cycles; their old f64 sine held the load at its mean and
/// parted by 0.33 mm); the f32 kernels' plate stays within 10 um (measured 3 um: its stones settled apart by that).
#[test]
fn stones_under_a_cyclic_mesh_plate_follow_the_reference() {
    let dir = tempfile::tempdir().unwrap();
    write_plate(dir.path(), (-0.005, 0.035), 0.02);
    let text = r#"
[simulation]
duration = 0.3
dt = "auto"
dt_safety = 0.2
gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "rock"
density = 2650.0
model = "linear"
kn = 1.0e4
ks = 4.0e3
friction = 0.6
rolling_friction = 0.05
restitution = 0.3

[[clumps]]
name = "stone"
material = "rock"
spheres = [[0.0, 0.0, 0.0, 0.003], [0.0035, 0.0, 0.0, 0.0025], [0.0015, 0.003, 0.0, 0.0022], [0.0015, 0.001, 0.003, 0.002]]

[[particles.clump_lattice]]
template = "stone"
origin = [0.009, 0.009, 0.008]
counts = [2, 2, 1]
spacing = 0.0098
random_orientation = true
seed = 3

[[walls.box]]
min = [0.0, 0.0, 0.0]
max = [0.03, 0.03, 0.3]
open = ["+z"]
material = "rock"

[[walls.mesh]]
file = "plate.stl"
material = "rock"
servo = { force = 2.0, amplitude = 1.5, frequency = 10.0, axis = [0.0, 0.0, -1.0], max_velocity = 0.1, from = 0.02 }

[output]
every = 100000
formats = []
"#;
    let path = dir.path().join("stones.toml");
    std::fs::write(&path, text).unwrap();
    let scene = wgdem::scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let travel = |kind: Kind, precision: Precision| -> Vec<f64> {
        let mut e = common::engine_in(&scene, kind, precision);
        let mut dz = Vec::new();
        for k in 0..=scene.steps {
            e.step_one().unwrap();
            if k % 50 == 0 {
                dz.push(e.observe(false).unwrap().meshes[0].z);
            }
            e.step_two();
        }
        dz
    };
    let reference = travel(Kind::Cpu, Precision::F64);
    // The plate comes down 7 mm onto the stones and rides the cycle on them.
    let deepest = reference.iter().copied().fold(0.0, f64::min);
    assert!(deepest < -0.011, "the plate reached the stones: {deepest}");
    let swing = reference[reference.len() / 2..]
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    assert!(
        swing.1 - swing.0 > 1e-4,
        "the load cycles the plate: {swing:?}"
    );
    for (kind, precision) in common::kinds_and_precisions() {
        if matches!(kind, Kind::Cpu) {
            continue;
        }
        let dz = travel(kind, precision);
        let worst = dz
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        eprintln!("{kind:?} {precision:?}: the plate within {worst:.1e} m of the reference's");
        let tol = match precision {
            Precision::F64 => 1e-12,
            Precision::F32 => 1e-5,
        };
        assert!(worst < tol, "{kind:?} {precision:?}: {worst} m");
    }
}

/// 280 loose spheres in a 50 mm box whose faces all close in under a servo until each carries 20 kPa.
const CONSOLIDATE: &str = r#"
[simulation]
duration = 0.1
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

/// The consolidated box sheared: from 0.1 s the platens close at 10 mm/s each while the side walls hold 20 kPa
/// (a small triaxial test, as `scenes/triaxial_*.toml` run at full size); strains from the start of shearing.
fn triaxial() -> String {
    CONSOLIDATE
        .replace("duration = 0.1\n", "duration = 0.16\n")
        .replace(
            "faces = [\"-x\", \"+x\", \"-y\", \"+y\", \"-z\", \"+z\"]\nstress = 2.0e4\nmax_velocity = 0.2\n",
            "faces = [\"-x\", \"+x\", \"-y\", \"+y\"]\nstress = 2.0e4\nmax_velocity = 0.2\n\n\
             [[walls.box.servo]]\nfaces = [\"-z\", \"+z\"]\nstress = 2.0e4\nmax_velocity = 0.2\nuntil = 0.1\n\n\
             [[walls.box.move]]\nfaces = [\"-z\", \"+z\"]\nspeed = 0.01\nstart = 0.1\n",
        )
        .replace("material = \"sand\"\n\n[[walls.box.servo]]", "material = \"sand\"\nstrain_from = 0.1\n\n[[walls.box.servo]]")
}

#[test]
fn a_sheared_box_keeps_its_confinement_and_strains_as_its_platens_move() {
    let (_dir, scene) = scene_text(&triaxial());
    assert_eq!(scene.boxes[0].strain_from, 0.1);
    let mut peaks = Vec::new();
    for kind in kinds() {
        let r = run_on(&scene, kind);
        let (t, ez, q) = (
            r.series.col("time"),
            r.series.col("box0_strain_z"),
            r.series.col("box0_deviatoric_stress"),
        );
        let length = r.series.col("box0_length_z");
        // Strain from the first row at or after 0.1 s; the platens close at 2 x 10 mm/s from 0.1 s exactly.
        let k0 = t.iter().position(|&x| x >= 0.1).unwrap();
        assert!(
            ez[..k0].iter().all(|e| e.is_nan()),
            "{}: no strain before strain_from",
            r.label
        );
        let last = t.len() - 1;
        let expected = 2.0 * 0.01 * (t[last] - t[k0]) / length[k0];
        assert!(
            (ez[last] - expected).abs() < 1e-9,
            "{}: ez {} against {expected}",
            r.label,
            ez[last]
        );
        assert!(
            (length[k0] - length[last] - 0.02 * (t[last] - t[k0])).abs() < 1e-9,
            "{}",
            r.label
        );
        // The sides hold their 20 kPa within 5 % on average while the deviator builds up (the servo's lag grows
        // with the speed the walls must follow at: its gain counts the contact dashpots).
        for k in 0..4 {
            let s = r.series.col(&format!("wall{k}_stress"));
            let mean = s[k0 + 5..].iter().sum::<f64>() / (s.len() - k0 - 5) as f64;
            eprintln!("{}: side {k} holds {mean:.0} Pa on average", r.label);
            assert!(
                (mean / 2.0e4 - 1.0).abs() < 0.05,
                "{}: side {k} at {mean} Pa",
                r.label
            );
        }
        // Consolidation: over the 20 ms before shearing every face held its 20 kPa within 4 % (a 280-sphere
        // packing's stress fluctuates by a few per cent; measured 0.2-2.2 %), and the loose
        // packing compacted (the box's volume against its first row's).
        for k in 0..6 {
            let s = r.series.col(&format!("wall{k}_stress"));
            let before = &s[k0 - 10..k0];
            let mean = before.iter().sum::<f64>() / 10.0;
            assert!(
                (mean / 2.0e4 - 1.0).abs() < 0.04,
                "{}: face {k} at {mean} Pa consolidated",
                r.label
            );
        }
        let volume = |k: usize| {
            ["x", "y", "z"]
                .iter()
                .map(|a| r.series.col(&format!("box0_length_{a}"))[k])
                .product::<f64>()
        };
        let compaction = 1.0 - volume(k0) / volume(0);
        let porosity = r.series.col("box0_porosity")[k0];
        assert!(
            compaction > 0.3,
            "{}: the loose packing must compact: {compaction}",
            r.label
        );
        let peak = q[k0..].iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        eprintln!(
            "{}: consolidated by {compaction:.4} of the volume to porosity {porosity:.4}; axial strain {:.4} (closed form {expected:.4}), peak deviator {peak:.0} Pa",
            r.label, ez[last]
        );
        assert!(
            peak > 0.5 * 2.0e4,
            "{}: a frictional packing carries a deviator, peak {peak}",
            r.label
        );
        peaks.push((r.label.clone(), peak));
    }
    // Trajectories part from the reference (even the f64 kernels', after a few thousand steps of this dense
    // collision sequence), so this is one realisation of a 280-sphere packing against another. Measured over the
    // packing's seeds 1-8: the CPU's peaks 13.8-24.7 kPa (mean 19.0, s.d. 3.2: 17 % of one realisation), the GPU
    // f32 kernels' on llvmpipe 17.7-26.8 kPa (mean 20.9, s.d. 3.2; Welch t = 1.2); seed 7 here: 21.8 (CPU), 22.9
    // (lavapipe), 26.8 (llvmpipe). Two realisations differ by 24 % (one s.d.), so the bound is two of those.
    let cpu = peaks[0].1;
    for (label, p) in &peaks[1..] {
        assert!(
            (p / cpu - 1.0).abs() < 0.5,
            "{label}: peak deviator {p} against the CPU's {cpu}"
        );
    }
}

#[test]
fn a_servo_box_runs_the_same_twice_on_the_gpu() {
    // Each servo reads its neighbours' positions for its face's area: they must be this step's, whatever order
    // the workgroups run in (they once were not: the runs parted at 1e-5 after 25,000 steps).
    let text = triaxial().replace("duration = 0.16\n", "duration = 0.03\n");
    let (_dir, scene) = scene_text(&text);
    for kind in common::gpu_kinds() {
        let lengths = |_: ()| {
            let mut e = engine(&scene, kind);
            let obs = common::observe_after(e.as_mut(), scene.steps);
            (
                obs.walls.iter().map(|w| w.point).collect::<Vec<_>>(),
                obs.spheres.iter().map(|s| s.position).collect::<Vec<_>>(),
            )
        };
        let (a, b) = (lengths(()), lengths(()));
        assert!(a == b, "{kind:?}: two runs differ");
    }
}
