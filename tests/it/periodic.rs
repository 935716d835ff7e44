//! Periodic cells (`[periodic]`) on the CPU reference and every GPU backend: contact lists across faces, edges
//! and corners equal the brute-force nearest-image search; a sphere rolling across a periodic face follows the
//! same trajectory as in an unbounded domain (its contact history survives the wrap); a dense periodic cloud of
//! elastic spheres conserves momentum to rounding and energy within the leapfrog's bound; its one-step forces on
//! the GPU match the reference; and a shrinking cell squeezes a ring of spheres as its flow says (closed form).
use crate::common;
use common::{engine, kinds, scene_text};
use wgdem::Vec3;
use wgdem::cpu::CpuEngine;
use wgdem::engine::Engine;
use wgdem::physics::cell_grid::{CellGrid, brute_force_pairs_in};
use wgdem::scene::generate::Stream;

/// A periodic packing of frictional spheres in a cube of side 10 mm, periodic along `axes`, with random velocities.
fn cloud(axes: &str) -> (tempfile::TempDir, wgdem::scene::Scene) {
    let text = format!(
        r#"
[simulation]
steps = 2000
dt = "auto"
dt_safety = 0.02
gravity = [0.0, 0.0, 0.0]
max_initial_overlap = 0.3

[[materials]]
name = "m"
density = 2500.0
model = "linear"
kn = 1.0e4
ks = 8.0e3
friction = 0.4

[[particles.sphere]]
position = [0.005, 0.005, 0.005]
radius = 1.0e-3
material = "m"

[periodic]
axes = {axes}
min = [0.0, 0.0, 0.0]
max = [0.01, 0.01, 0.01]

[output]
every = 100000
formats = []
"#
    );
    let (dir, mut scene) = scene_text(&text);
    let mut rng = Stream::new(11);
    let template = scene.spheres[0].clone();
    // A jittered 5 x 5 x 5 lattice of spacing 2 mm that tiles the cell: the first layer straddles the faces, the
    // radii (0.95-1.1 mm) make about half the neighbours overlap (by up to 10 %), and 0.5 m/s velocities carry spheres across faces.
    let side = 5;
    scene.spheres = (0..side * side * side)
        .map(|k| {
            let r = 1.0e-3 * (0.95 + 0.15 * rng.next_f64());
            let m = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
            let ijk = Vec3::new(
                (k % side) as f64,
                (k / side % side) as f64,
                (k / (side * side)) as f64,
            );
            wgdem::scene::SphereInit {
                position: ijk * 2.0e-3
                    + Vec3::from_fn(|_, _| 2.0e-5 * (2.0 * rng.next_f64() - 1.0)),
                velocity: Vec3::from_fn(|_, _| rng.next_f64() - 0.5),
                spin: Vec3::zeros(),
                radius: r,
                mass: m,
                inertial_mass: m,
                inertia: 0.4 * m * r * r,
                ..template.clone()
            }
        })
        .collect();
    let cell = scene.periodic.expect("periodic");
    for s in &mut scene.spheres {
        s.position = cell.wrap(s.position).0;
    }
    (dir, scene)
}

#[test]
fn contact_lists_across_faces_equal_brute_force() {
    for axes in ["[\"x\"]", "[\"x\", \"z\"]", "[\"x\", \"y\", \"z\"]"] {
        let (_dir, scene) = cloud(axes);
        let cell = scene.periodic.unwrap();
        let p: Vec<Vec3> = scene.spheres.iter().map(|s| s.position).collect();
        let r: Vec<f64> = scene.spheres.iter().map(|s| s.radius).collect();
        let mut grid = CellGrid::periodic(Some(cell));
        grid.rebuild(&p, &r, 0.0);
        let pairs = grid.pairs(&p, &r);
        let brute = brute_force_pairs_in(&p, &r, Some(&cell));
        let across = brute
            .iter()
            .filter(|&&(i, j)| {
                (p[j as usize] - p[i as usize]).norm() > r[i as usize] + r[j as usize]
            })
            .count();
        eprintln!(
            "periodic {axes}: {} pairs, {across} of them across a face",
            brute.len()
        );
        assert!(across > 20, "pairs across faces: {across}");
        assert_eq!(pairs, brute, "periodic {axes}");
        // The GPU's lists (hash, sort, search with wrapped cells) as sets: the pairs within the skin too.
        let inflated: Vec<f64> = r.iter().map(|x| x + 0.5 * scene.skin).collect();
        let brute_skin = brute_force_pairs_in(&p, &inflated, Some(&cell));
        assert!(scene.skin > 0.0 && brute_skin.len() > brute.len());
        for kind in common::gpu_kinds() {
            let common::Kind::Gpu(b) = kind else { continue };
            let ctx = wgdem::gpu::GpuContext::with_backends(b).unwrap();
            let mut gpu = wgdem::gpu::GpuEngine::new(&scene, ctx).unwrap();
            Engine::step_one(&mut gpu).unwrap();
            let out = gpu.read_lists().unwrap();
            let mut got = Vec::new();
            for i in 0..p.len() {
                for &j in &out.partners[out.offsets[i] as usize..out.offsets[i + 1] as usize] {
                    if (j as usize) > i {
                        got.push((i as u32, j));
                    }
                }
            }
            got.sort_unstable();
            assert_eq!(got, brute_skin, "{kind:?} periodic {axes}");
        }
    }
}

#[test]
fn a_periodic_cloud_conserves_momentum_and_energy() {
    let (_dir, scene) = cloud("[\"x\", \"y\", \"z\"]");
    for kind in kinds() {
        let mut e = engine(&scene, kind);
        let momentum = |o: &wgdem::engine::Observation| {
            o.spheres
                .iter()
                .zip(&scene.spheres)
                .fold(Vec3::zeros(), |acc, (r, s)| {
                    acc + r.velocity * s.inertial_mass
                })
        };
        let scale: f64 = scene
            .spheres
            .iter()
            .map(|s| s.inertial_mass * s.velocity.norm())
            .sum();
        e.step_one().unwrap();
        let first = e.observe(true).unwrap();
        let (p0, e0) = (
            momentum(&first),
            first.energies.kinetic + first.energies.strain,
        );
        e.step_two();
        let mut crossings = 0;
        let mut last = first.spheres.iter().map(|r| r.position).collect::<Vec<_>>();
        for _ in 0..scene.steps {
            e.step_one().unwrap();
            let o = e.observe(true).unwrap();
            crossings += o
                .spheres
                .iter()
                .zip(&last)
                .filter(|(r, q)| (r.position - **q).norm() > 0.005)
                .count();
            last = o.spheres.iter().map(|r| r.position).collect();
            e.step_two();
        }
        e.step_one().unwrap();
        let end = e.observe(true).unwrap();
        let dp = (momentum(&end) - p0).norm() / scale;
        // The energy balance (kinetic, rotational, strain, friction; NaN on the GPU, which books no dissipation).
        let de = (end.energies.total() - first.energies.total()).abs() / e0;

        eprintln!(
            "{kind:?}: {crossings} face crossings; momentum change {dp:.2e} of sum |m v|, energy change {de:.2e}"
        );
        assert!(crossings > 10, "spheres cross faces: {crossings}");
        let tol = if matches!(kind, common::Kind::Gpu(_)) {
            1e-5
        } else {
            1e-12
        };
        assert!(dp < tol, "{kind:?}: momentum {dp:e}");
        if !de.is_nan() {
            // The same packing without the periodic cell (offset into open space) has the same kind of
            // residual: it is the leapfrog's, second order in dt (2.4e-3 at dt = 0.1 dt_crit).
            assert!(de < 2e-4, "{kind:?}: energy {de:e}");
        }
    }
}

/// The incline-rolling scene with the floor periodic along x and the sphere started just before the face: it
/// rolls across it several times, exactly as the same sphere on an unbounded floor (positions compared modulo
/// the period), because its contact history (shear and rolling moment) is keyed by the pair, not the image.
#[test]
fn a_sphere_rolling_across_a_periodic_face_keeps_its_history() {
    let tmp = tempfile::tempdir().unwrap();
    let open = common::load(
        tmp.path(),
        "scenes/checks/incline_rolling.toml",
        &[
            ("materials[0].rolling_friction", toml::Value::Float(0.05)),
            (
                "particles.sphere[0].position",
                toml::Value::Array(
                    vec![0.058, 0.0, 0.0099969303]
                        .into_iter()
                        .map(toml::Value::Float)
                        .collect(),
                ),
            ),
        ],
    );
    let period = 0.06;
    let mut wrapped = open.clone();
    wrapped.periodic = Some(wgdem::physics::periodic::Periodic {
        axes: [true, false, false],
        min: Vec3::zeros(),
        max: Vec3::new(period, 0.0, 0.0),
        strain_rate: Vec3::zeros(),
    });
    wrapped.domain.min.x = f64::NEG_INFINITY;
    wrapped.domain.max.x = f64::INFINITY;
    for kind in kinds() {
        let mut a = engine(&open, kind);
        let mut b = engine(&wrapped, kind);
        let mut worst: f64 = 0.0;
        let mut travelled = 0.0;
        for k in 0..open.steps {
            a.step_one().unwrap();
            b.step_one().unwrap();
            if k % 500 == 0 || k + 1 == open.steps {
                let (ra, rb) = (
                    a.observe(true).unwrap().spheres[0],
                    b.observe(true).unwrap().spheres[0],
                );
                let mut dx = (ra.position.x - rb.position.x) % period;
                if dx > 0.5 * period {
                    dx -= period;
                }
                if dx < -0.5 * period {
                    dx += period;
                }
                let dv = (ra.velocity - rb.velocity).norm() + (ra.spin - rb.spin).norm() * 0.01;
                worst = worst.max(dx.abs()).max(dv);
                travelled = ra.position.x - 0.058;
                assert!(
                    rb.position.x >= 0.0 && rb.position.x < period,
                    "{kind:?}: wrapped x {}",
                    rb.position.x
                );
            }
            a.step_two();
            b.step_two();
        }
        eprintln!(
            "{kind:?}: rolled {travelled:.4} m ({:.1} periods): largest difference {worst:.2e}",
            travelled / period
        );
        // From 2 mm before the face: more than one period crosses it twice.
        assert!(
            travelled > period,
            "{kind:?}: it crosses the face: {travelled}"
        );
        let tol = if matches!(kind, common::Kind::Gpu(_)) {
            1e-6
        } else {
            1e-9
        };
        assert!(worst < tol, "{kind:?}: {worst:e}");
    }
}

/// Forces of the GPU on the periodic cloud after 20 steps against the reference (many contacts across faces).
#[test]
fn periodic_forces_match_the_reference() {
    let (_dir, scene) = cloud("[\"x\", \"y\", \"z\"]");
    for kind in common::gpu_kinds() {
        let common::Kind::Gpu(b) = kind else { continue };
        let mut cpu = CpuEngine::new(&scene);
        let ctx = wgdem::gpu::GpuContext::with_backends(b).unwrap();
        let mut gpu = wgdem::gpu::GpuEngine::new(&scene, ctx).unwrap();
        let (ferr, terr) = common::forces_after(&mut cpu, &mut gpu, 20);
        eprintln!("{kind:?} periodic: force error {ferr:.2e}, torque {terr:.2e} of the largest");
        assert!(
            ferr < 1e-3 && terr < 1e-3,
            "force {ferr:e}, torque {terr:e}"
        );
    }
}

/// A ring of 4 touching spheres (r = 10 mm) along a periodic x of 80 mm, the cell shrinking at a true strain rate
/// of -1 /s: the homogeneous flow keeps them on the ring, each contact's overlap 2r - L(t)/4 with
/// L = 80 mm exp(-t), and its dashpot sees the flow's approach speed L/4 per second.
const SHRINK: &str = r#"
[simulation]
duration = 0.01
dt = 2.0e-6
gravity = [0.0, 0.0, 0.0]

[[materials]]
name = "m"
density = 2500.0
model = "linear"
kn = 1.0e5
ks = 8.0e4
friction = 0.3
restitution = 0.5

[[particles.lattice]]
origin = [0.0, -0.01, -0.01]
spacing = 0.02
counts = [4, 1, 1]
radius = 0.01
material = "m"

[periodic]
axes = ["x"]
min = [0.0, -0.5, -0.5]
max = [0.08, 0.5, 0.5]
strain_rate = [-1.0, 0.0, 0.0]

[output]
every = 1000000
formats = []

[[output.measure]]           # so that the GPU keeps per-contact forces at output steps
name = "all"
min = [0.0, -0.5, -0.5]
max = [0.08, 0.5, 0.5]
"#;

#[test]
fn a_shrinking_cell_squeezes_a_ring_of_spheres_as_its_flow_says() {
    let (_dir, scene) = scene_text(SHRINK);
    let law = scene.pair_law(0, 0);
    let kn = match law.model {
        wgdem::physics::ContactModel::Linear { kn, .. } => kn,
        _ => unreachable!(),
    };
    let m = scene.spheres[0].mass;
    let c = 2.0 * law.damping_ratio_normal * (kn * 0.5 * m).sqrt();
    for kind in kinds() {
        let mut e = engine(&scene, kind);
        let first = {
            e.step_one().unwrap();
            let total = e.observe(false).unwrap().energies.total();
            e.step_two();
            total
        };
        for _ in 1..scene.steps {
            e.step_one().unwrap();
            e.step_two();
        }
        e.record_next_step();
        e.step_one().unwrap();
        let obs = e.observe(true).unwrap();
        let t = scene.steps as f64 * scene.dt;
        let l = 0.08 * (-t).exp();
        let expected = kn * (0.02 - l / 4.0) + c * l / 4.0;
        let forces: Vec<f64> = e
            .contacts()
            .unwrap()
            .iter()
            .map(|k| k.force.dot(&k.normal))
            .collect();
        let worst = forces
            .iter()
            .map(|f| (f / expected - 1.0).abs())
            .fold(0.0, f64::max);
        let xs: Vec<f64> = obs.spheres.iter().map(|s| s.position.x).collect();
        let spacing = (1..4)
            .map(|k| (xs[k] - xs[k - 1] - l / 4.0).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{kind:?}: {} contacts, normal force {:.6} N against kn (2r - L/4) + c L/4 = {expected:.6} N (worst {worst:.2e}); spacing off L/4 by {spacing:.2e} m; energy balance {:.2e} J of {:.2e} J boundary work",
            forces.len(),
            forces[0],
            obs.energies.total() - first,
            obs.energies.boundary_work
        );
        assert_eq!(forces.len(), 4, "{kind:?}: the ring closes across the face");
        let tol = match kind {
            common::Kind::Cpu => 1e-6,
            common::Kind::Gpu(_) => 1e-4,
        };
        assert!(
            worst < tol && spacing < 1e-9,
            "{kind:?}: forces {forces:?}, spacing {spacing}"
        );
        if let common::Kind::Cpu = kind {
            let balance = (obs.energies.total() - first).abs();
            assert!(
                balance < 1e-3 * obs.energies.boundary_work.abs(),
                "energy balance {balance}"
            );
        }
    }
}
