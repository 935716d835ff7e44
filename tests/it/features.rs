//! Closed-form checks of friction with rotation, fixed spheres, moving walls and density scaling, and the
//! determinism of the reference engine (threads, neighbour skin).
use crate::common;
use common::rel;
use wgdem::cpu::CpuEngine;
use wgdem::engine::{Engine, Partner};
use wgdem::scene::{self, Scene};

fn scene_from(text: &str) -> (tempfile::TempDir, Scene) {
    common::scene_text(text)
}

fn run_engine(s: &Scene) -> CpuEngine {
    let mut e = CpuEngine::new(s);
    for _ in 0..s.steps {
        e.advance().unwrap_or_else(|err| panic!("{err}"));
    }
    e.step_one().unwrap();
    e
}

/// `f` run on a pool of `threads` threads (the engine's parallel stages use it).
fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

const SLIDING: &str = r#"
[simulation]
duration = 0.25
dt_safety = 0.1
gravity = [0.0, 0.0, -9.81]
[[materials]]
name = "m"
density = 2500.0
friction = 0.3
restitution = 0.3
MODEL
[[particles.sphere]]
position = [0.0, 0.0, 0.01]
radius = 0.01
material = "m"
velocity = [1.0, 0.0, 0.0]
[[walls.plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "m"
"#;

/// A sphere launched sliding on a plane: friction slows it and spins it up until it rolls, at 5/7 of the launch
/// speed whatever mu (solid sphere, I = 2/5 m r^2); it then rolls without slip, w r = v. Within 0.5 %.
#[test]
fn sliding_sphere_ends_rolling_at_five_sevenths() {
    for model in [
        "model = \"linear\"\nkn = 1.0e5\nks = 4.0e4",
        "model = \"hertz-mindlin\"\nyoungs_modulus = 1.0e8\npoisson_ratio = 0.3",
    ] {
        let (_d, s) = scene_from(&SLIDING.replace("MODEL", model));
        let e = run_engine(&s);
        let v = e.spheres.velocity_at_step(0);
        let w = e.spheres.spin_at_step(0);
        assert!(rel(v.x, 5.0 / 7.0) < 5e-3, "{model}: v = {v}");
        assert!(
            rel(w.y * 0.01, v.x) < 5e-3,
            "{model}: rolling w r = {} vs v = {}",
            w.y * 0.01,
            v.x
        );
    }
}

/// A fixed sphere does not move when hit, and one with a prescribed velocity keeps it; the work the fixed spheres
/// do enters the balance, which still closes.
#[test]
fn fixed_spheres_keep_their_motion() {
    let text = r#"
[simulation]
duration = 0.01
dt_safety = 0.05
[[materials]]
name = "m"
density = 2500.0
model = "linear"
kn = 1.0e5
friction = 0.2
[[particles.sphere]]
position = [0.0, 0.0, 0.0]
radius = 0.001
material = "m"
fixed = true
[[particles.sphere]]
position = [0.0030, 0.0003, 0.0]
radius = 0.001
material = "m"
velocity = [-1.0, 0.0, 0.0]
[[particles.sphere]]
position = [0.0, 0.004, 0.0]
radius = 0.001
material = "m"
fixed = true
velocity = [0.0, -0.2, 0.0]
"#;
    let (_d, s) = scene_from(text);
    let mut e = CpuEngine::new(&s);
    let mut hit = false;
    let mut worst: f64 = 0.0;
    e.step_one().unwrap();
    let e0 = e.energies();
    e.step_two();
    for _ in 0..s.steps {
        e.step_one().unwrap();
        hit |= e.stats().contacts > 0;
        worst = worst.max((e.energies().total() - e0.total()).abs() / e0.total());
        e.step_two();
    }
    assert!(hit);
    assert_eq!(e.spheres.position[0], wgdem::Vec3::zeros());
    assert!((e.spheres.position[2].y - (0.004 - 0.2 * e.time)).abs() < 1e-12);
    assert!(
        e.spheres.velocity[1].x > 0.0,
        "the free sphere bounced back"
    );
    assert!(worst < 1e-3, "energy balance with fixed spheres: {worst:e}");
}

/// A wall moving at constant speed pushes a sphere ahead of it; the wall's work is booked, so the balance closes,
/// and the sphere leaves at twice the wall speed (elastic, wall infinitely heavy).
#[test]
fn moving_wall_does_work() {
    let text = r#"
[simulation]
duration = 0.01
dt_safety = 0.02
[[materials]]
name = "m"
density = 2500.0
model = "linear"
kn = 1.0e5
[[particles.sphere]]
position = [0.0, 0.0, 0.0015]
radius = 0.001
material = "m"
[[walls.plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "m"
velocity = [0.0, 0.0, 0.5]
"#;
    let (_d, s) = scene_from(text);
    let e = run_engine(&s);
    let en = e.energies();
    assert!(
        rel(e.spheres.velocity[0].z, 1.0) < 1e-3,
        "v = {}",
        e.spheres.velocity[0].z
    );
    assert!(
        rel(en.boundary_work, en.kinetic) < 1e-3,
        "work {} vs kinetic {}",
        en.boundary_work,
        en.kinetic
    );
}

/// Density scaling (quasi-static only): with a time step 20x the critical one the scaled run is stable and a
/// sphere resting on a plane settles at the static overlap m g / kn of its real mass.
#[test]
fn density_scaling_keeps_the_static_answer() {
    let text = r#"
[simulation]
duration = 0.5
dt = 2.0e-4
density_scaling = true
gravity = [0.0, 0.0, -9.81]
[[materials]]
name = "m"
density = 2500.0
model = "linear"
kn = 1.0e5
local_damping = 0.7
[[particles.sphere]]
position = [0.0, 0.0, 0.001]
radius = 0.001
material = "m"
[[walls.plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "m"
"#;
    let (_d, s) = scene_from(text);
    let real = s.spheres[0].mass;
    assert!(
        s.spheres[0].inertial_mass > 20.0 * real,
        "inertia must have been scaled"
    );
    assert!(s.dt <= s.dt_safety * s.dt_crit * 1.000001);
    let e = run_engine(&s);
    let overlap = 0.001 - e.spheres.position[0].z;
    assert!(
        rel(overlap, real * 9.81 / 1.0e5) < 1e-3,
        "overlap {overlap}"
    );
    // Without scaling the same dt is refused.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.toml");
    std::fs::write(&p, text.replace("density_scaling = true", "")).unwrap();
    assert_eq!(scene::load(&p).unwrap_err().field(), "simulation.dt");
}

/// The same scene gives a bitwise-identical final state on 1, 2 and 3 threads (the forces are summed in as
/// many parts), and with the Verlet skin or with the neighbour list rebuilt every step.
#[test]
fn results_do_not_depend_on_threads_or_skin() {
    let tmp = tempfile::tempdir().unwrap();
    let s = common::load(
        tmp.path(),
        "scenes/checks/box_damped.toml",
        &[("simulation.duration", toml::Value::Float(0.05))],
    );
    let run_on = |threads: usize, skin: Option<f64>| {
        let mut s = s.clone();
        if let Some(k) = skin {
            s.skin = k;
        }
        on_threads(threads, || {
            let e = run_engine(&s);
            (
                e.spheres.position.clone(),
                e.spheres.velocity.clone(),
                e.spheres.spin.clone(),
                e.neighbour_builds,
            )
        })
    };
    let one = run_on(1, None);
    let two = run_on(2, None);
    let three = run_on(3, None);
    let every = run_on(2, Some(0.0));
    assert!(
        one.3 < s.steps / 5,
        "the skin should spare most rebuilds ({} of {})",
        one.3,
        s.steps
    );
    assert_eq!(every.3, s.steps + 1);
    for (a, b) in [(&one, &two), (&one, &three), (&one, &every)] {
        assert!(a.0 == b.0 && a.1 == b.1 && a.2 == b.2, "states differ");
    }
}

/// A block of 1,728 spheres pressed together at the start (the benchmark lattice drawn in to 0.8 of its spacing,
/// about 0.96 d): its thousands of contacts span several of pass two's chunks, so the parts of the per-sphere sum
/// on 3 threads skip the chunks below their ranges of spheres. The final state is the same bits on 1 and 3
/// threads.
#[test]
fn the_sum_in_parts_reads_every_chunk_it_needs() {
    let (_d, s) = scene_from(&wgdem::cli::bench::scene_text([12, 12, 12], 300));
    let run_on = |threads: usize| {
        on_threads(threads, || {
            let mut e = CpuEngine::new(&s);
            for p in e.spheres.position.iter_mut() {
                *p *= 0.8;
            }
            e.step_one().unwrap();
            let first = e
                .contacts()
                .unwrap()
                .iter()
                .filter(|c| matches!(c.partner, Partner::Sphere(_)))
                .count();
            for _ in 0..s.steps {
                e.step_one().unwrap();
            }
            (
                first,
                e.spheres.position.clone(),
                e.spheres.velocity.clone(),
                e.spheres.spin.clone(),
            )
        })
    };
    let (one, three) = (run_on(1), run_on(3));
    assert!(
        one.0 > 2 * wgdem::cpu::CHUNK,
        "{} contacts: fewer than three chunks' worth",
        one.0
    );
    assert!(
        one.1 == three.1 && one.2 == three.2 && one.3 == three.3,
        "states differ"
    );
}

/// A run that blows up (here: dt forced past the stability limit behind the validation's back) stops within a
/// bounded number of steps with an error naming the step and dt, and keeps series.csv and a summary saying why.
#[test]
fn a_blow_up_stops_loudly_and_keeps_its_output() {
    let tmp = tempfile::tempdir().unwrap();
    let mut s = common::load(
        tmp.path(),
        "scenes/checks/box_damped.toml",
        &[("simulation.duration", toml::Value::Float(0.05))],
    );
    s.dt = 4.0 * s.dt_crit;
    s.steps = 20_000;
    let out = tmp.path().join("out");
    let opts = wgdem::cli::run::RunOptions {
        out: Some(out.clone()),
        force: false,
        progress: false,
        backend: Some(wgdem::scene::Backend::Cpu),
        ..Default::default()
    };
    let err = wgdem::cli::run::run_scene(&s, &opts)
        .expect_err("must blow up")
        .to_string();
    assert!(
        err.contains("step ") && err.contains("dt = ") && err.contains("dt_crit"),
        "{err}"
    );
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(summary.contains("\"status\": \"failed"), "{summary}");
    let series = common::Table::read(&out.join("series.csv"));
    assert!(!series.rows.is_empty());
    assert!(
        series.col("total_energy").iter().all(|e| e.is_finite()),
        "no NaN in the output"
    );
    let done: u64 = serde_json::from_str::<serde_json::Value>(&summary).unwrap()["steps_done"]
        .as_u64()
        .unwrap();
    assert!(done < 2_000, "detected after {done} steps");
}
