//! 2D discs (`dimension = 2`, PFC2D): mass rho pi r^2 t and inertia m r^2 / 2, three degrees of freedom, the
//! plane kept exactly, 2D measurements (area fractions, stresses per area times thickness), GPU against CPU, and
//! the 2D-only input rules.
use crate::common;
use common::{engine, forces_after, kinds, run_on, scene_text};

/// A disc of radius 1 cm on a floor line y = 0, gravity tilted by theta in the plane (tan theta = 0.3), friction
/// high enough to roll without slip.
fn incline(thickness: f64) -> String {
    let (g, theta) = (9.81f64, 0.3f64.atan());
    let (r, kn, rho) = (0.01, 1.0e5, 7800.0);
    let m = rho * std::f64::consts::PI * r * r * thickness;
    let y = r - m * g * theta.cos() / kn;
    format!(
        r#"
[simulation]
dimension = 2
thickness = {thickness:e}
duration = 0.3
dt = "auto"
gravity = [{gx:e}, {gy:e}, 0.0]

[[materials]]
name = "steel"
density = {rho}
model = "linear"
kn = {kn:e}
ks = {kn:e}
friction = 1.0
restitution = 0.5
damping_ratio_shear = 0.5

[[particles.sphere]]
position = [0.0, {y:e}, 0.0]
radius = {r}
material = "steel"

[[walls.plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 1.0, 0.0]
material = "steel"

[output]
every = 100000
formats = []
"#,
        gx = g * theta.sin(),
        gy = -g * theta.cos(),
    )
}

/// A rolling disc accelerates at g sin(theta) / (1 + I / (m r^2)) = 2/3 g sin(theta) (a sphere: 5/7), turns at
/// -v / r about z only, and never leaves the plane; on every engine, within 0.1 % (from the speed gained over the
/// second half of the run, after the start's transient).
#[test]
fn a_disc_rolls_down_an_incline_at_two_thirds_of_g_sin_theta() {
    let (_dir, scene) = scene_text(&incline(0.02));
    assert_eq!(scene.dimension, 2);
    let s = &scene.spheres[0];
    let m = 7800.0 * std::f64::consts::PI * 1e-4 * 0.02;
    assert!((s.mass / m - 1.0).abs() < 1e-14 && (s.inertia / (0.5 * m * 1e-4) - 1.0).abs() < 1e-14);
    let a = 9.81 * 0.3f64.atan().sin() * 2.0 / 3.0;
    for kind in kinds() {
        let mut e = engine(&scene, kind);
        let half = scene.steps / 2;
        let mut rows = Vec::new();
        for k in 0..=scene.steps {
            e.step_one().unwrap();
            if k == half || k == scene.steps {
                rows.push(e.observe(true).unwrap().spheres[0]);
            }
            e.step_two();
        }
        let t = (scene.steps - half) as f64 * scene.dt;
        let measured = (rows[1].velocity.x - rows[0].velocity.x) / t;
        eprintln!(
            "{kind:?}: acceleration {measured:.6} against {a:.6} ({:+.2e})",
            measured / a - 1.0
        );
        assert!(
            (measured / a - 1.0).abs() < 1e-3,
            "{kind:?}: {measured} vs {a}"
        );
        let end = rows[1];
        assert_eq!(
            [end.position.z, end.velocity.z, end.spin.x, end.spin.y],
            [0.0; 4],
            "{kind:?}: left the plane"
        );
        let no_slip = end.spin.z * 0.01 + end.velocity.x;
        assert!(
            no_slip.abs() < 1e-3 * end.velocity.x,
            "{kind:?}: slips by {no_slip}"
        );
    }
}

/// A 2D pour: 400 discs of two sizes dropped into a rectangle (a 2D box: its z faces dropped), friction, damping.
fn pour() -> String {
    r#"
[simulation]
dimension = 2
duration = 0.05
dt = "auto"
gravity = [0.0, -9.81, 0.0]

[[materials]]
name = "glass"
density = 2500.0
model = "linear"
kn = 1.0e4
ks = 3.0e3
friction = 0.4
rolling_friction = 0.05
restitution = 0.5

[[particles.random]]
box_min = [0.0, 0.0, -1.0]
box_max = [0.05, 0.08, 1.0]
count = 400
radius_mix = [[0.0008, 1.0], [0.0012, 1.0]]
material = "glass"

[walls]
box = [{ min = [0.0, 0.0, -1.0], max = [0.05, 0.1, 1.0], material = "glass" }]

[output]
every = 100000
formats = []
"#
    .into()
}

/// GPU forces and moments against the reference on a settling 2D packing (f32 kernels: within 1e-4 of the
/// largest after 300 steps), and after 3000 steps nothing has left the plane on any engine.
#[test]
fn a_pour_of_discs_matches_the_reference_and_stays_in_the_plane() {
    let (_dir, scene) = scene_text(&pour());
    assert_eq!(scene.walls.len(), 4, "a 2D box has four sides");
    assert!(scene.spheres.iter().all(|s| s.position.z == 0.0));
    for kind in common::gpu_kinds() {
        let common::Kind::Gpu(b) = kind else { continue };
        let mut cpu = wgdem::cpu::CpuEngine::new(&scene);
        let ctx = wgdem::gpu::GpuContext::with_backends(b).unwrap();
        let mut gpu = wgdem::gpu::GpuEngine::new(&scene, ctx).unwrap();
        let (f, t) = forces_after(&mut cpu, &mut gpu, 300);
        eprintln!("{b:?}: forces {f:.2e}, torques {t:.2e} of the largest");
        assert!(f < 1e-4 && t < 1e-4, "{b:?}: forces {f}, torques {t}");
    }
    for kind in kinds() {
        let mut e = engine(&scene, kind);
        let o = common::observe_after(e.as_mut(), 3000);
        assert!(
            o.stats.contacts > 400,
            "{kind:?}: {} contacts",
            o.stats.contacts
        );
        for s in &o.spheres {
            assert_eq!(
                [s.position.z, s.velocity.z, s.spin.x, s.spin.y, s.force.z],
                [0.0; 5],
                "{kind:?}"
            );
        }
    }
}

/// A square lattice of fixed discs (spacing a = 2r - delta, thickness t) measured by a region of whole cells:
/// area fraction pi r^2 / a^2 exactly, and each disc's two contacts per axis give sigma_xx = sigma_yy =
/// -kn delta / (a t) (PFC2D's stress: per area times thickness); on every engine through series.csv.
#[test]
fn a_square_lattice_of_discs_measures_its_area_fraction_and_stress() {
    let (r, delta, t, kn) = (1.0e-3f64, 2.0e-6, 0.5e-3, 1.0e4);
    let a = 2.0 * r - delta;
    let text = format!(
        r#"
[simulation]
dimension = 2
thickness = {t:e}
steps = 2
dt = 1.0e-6
max_initial_overlap = 0.01

[[materials]]
name = "m"
density = 2500.0
model = "linear"
kn = {kn:e}
ks = 0.0

[[particles.lattice]]
origin = [0.0, 0.0, 0.0]
counts = [12, 12, 1]
spacing = {a:e}
radius = {r:e}
material = "m"
fixed = true

[output]
every = 1
formats = []
measure = [{{ name = "core", min = [{lo:e}, {lo:e}, -1.0], max = [{hi:e}, {hi:e}, 1.0] }}]
"#,
        lo = 2.0 * a,
        hi = 10.0 * a,
    );
    let (_dir, scene) = scene_text(&text);
    let fraction = std::f64::consts::PI * r * r / (a * a);
    let sigma = -kn * delta / (a * t);
    for kind in kinds() {
        let run = run_on(&scene, kind);
        let porosity = run.series("core_porosity")[0];
        let (sxx, syy, sxy) = (
            run.series("core_sxx")[0],
            run.series("core_syy")[0],
            run.series("core_sxy")[0],
        );
        eprintln!(
            "{kind:?}: porosity {porosity:.9}, sxx {sxx:.6e} syy {syy:.6e} (closed form {sigma:.6e})"
        );
        assert!(
            (1.0 - porosity - fraction).abs() < 1e-12,
            "{kind:?}: {porosity}"
        );
        // The GPU's f32 positions carry the overlap of 2e-6 m to about 1e-4 of itself.
        let tol = if matches!(kind, common::Kind::Cpu) {
            1e-9
        } else {
            2e-3
        };
        assert!(
            (sxx / sigma - 1.0).abs() < tol && (syy / sigma - 1.0).abs() < tol,
            "{kind:?}: {sxx} {syy}"
        );
        assert!(sxy.abs() < 1e-6 * sigma.abs(), "{kind:?}: {sxy}");
        assert_eq!(run.series("core_szz")[0], 0.0);
    }
}

/// What 2D refuses, each naming the field and the value.
#[test]
fn out_of_plane_input_is_refused_with_the_field_named() {
    let base = incline(1.0);
    let cases: [(&str, &str, &str); 7] = [
        (
            "position = [0.0, ",
            "position = [0.0, 0.02, 0.001] #",
            "particles.sphere[0]",
        ),
        (
            "normal = [0.0, 1.0, 0.0]",
            "normal = [0.0, 1.0, 0.5]",
            "walls.plane[0].normal",
        ),
        (
            "thickness = 1e0",
            "thickness = -1.0",
            "simulation.thickness",
        ),
        ("dimension = 2", "dimension = 4", "simulation.dimension"),
        (
            "material = \"steel\"\n\n[[walls",
            "material = \"steel\"\nspin = [1.0, 0.0, 0.0]\n\n[[walls",
            "particles.sphere[0]",
        ),
        (
            "[output]",
            "[fluid]\ndensity = 1000.0\nviscosity = 1e-3\n\n[output]",
            "fluid",
        ),
        (
            "[output]",
            "[[particles.lattice]]\norigin = [0.0, 0.1, 0.0]\ncounts = [2, 2, 2]\nspacing = 0.03\nradius = 0.01\nmaterial = \"steel\"\n\n[output]",
            "particles.lattice[0].counts",
        ),
    ];
    for (from, to, field) in cases {
        assert!(base.contains(from), "{from}");
        let text = base.replacen(from, to, 1);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("disc.toml");
        std::fs::write(&path, &text).unwrap();
        let e = wgdem::scene::load(&path).expect_err(to).to_string();
        assert!(e.contains(field) && e.contains("disc.toml"), "{to}: {e}");
    }
    // Gravity out of the plane, and a thickness in 3D.
    let text = base.replacen("0.0]\n\n[[materials]]", "1.0]\n\n[[materials]]", 1);
    let e = wgdem::scene::parse(&text, std::path::Path::new("g.toml"))
        .expect_err("gravity z")
        .to_string();
    assert!(e.contains("simulation.gravity"), "{e}");
    let text = base.replacen("dimension = 2", "dimension = 3", 1);
    let e = wgdem::scene::parse(&text, std::path::Path::new("t.toml"))
        .expect_err("3D thickness")
        .to_string();
    assert!(e.contains("simulation.thickness"), "{e}");
}

/// Clumps of discs (PFC2D's clumps): a two-disc template poured in 2D turns about z only (its inertia about z is
/// the members' own m r^2 / 2 plus m d^2), stays in the plane exactly on every engine, and the GPU's forces follow
/// the reference's within 1e-4 while the first bodies land (f32), within 1e-8 through the collisions (f64).
#[test]
fn clumps_of_discs_stay_in_the_plane_and_match_the_reference() {
    let text = pour().replace(
        "[[particles.random]]",
        r#"[[clumps]]
name = "pair"
material = "glass"
spheres = [[0.0, 0.0, 0.0, 0.0012], [0.0018, 0.0, 0.0, 0.0009]]

[[particles.clump_random]]
template = "pair"
box_min = [0.0, 0.08, 0.0]
box_max = [0.05, 0.1, 0.0]
count = 25
velocity = [0.0, -0.5, 0.0]

[[particles.random]]"#,
    );
    let (_dir, scene) = scene_text(&text);
    assert_eq!(scene.clumps.len(), 25);
    let c = &scene.clumps[0];
    let m = |r: f64| 2500.0 * std::f64::consts::PI * r * r;
    let (m1, m2) = (m(0.0012), m(0.0009));
    let d = 0.0018;
    let izz =
        0.5 * m1 * 0.0012f64.powi(2) + 0.5 * m2 * 0.0009f64.powi(2) + m1 * m2 / (m1 + m2) * d * d;
    assert!(
        (c.principal.z / izz - 1.0).abs() < 1e-12,
        "{} vs {izz}",
        c.principal.z
    );
    for kind in common::gpu_kinds() {
        let common::Kind::Gpu(b) = kind else { continue };
        let ctx = || wgdem::gpu::GpuContext::with_backends(b).unwrap();
        let mut cpu = wgdem::cpu::CpuEngine::new(&scene);
        let mut gpu = wgdem::gpu::GpuEngine::new(&scene, ctx()).unwrap();
        let (f, t) = forces_after(&mut cpu, &mut gpu, 100);
        eprintln!("{b:?} f32: clumps of discs, forces {f:.2e}, torques {t:.2e} of the largest");
        assert!(f < 1e-4 && t < 1e-4, "{b:?}: forces {f}, torques {t}");
        // Through the collisions f32 parts from the reference (as in 3D): the f64 kernels where there are some.
        if ctx().has_f64() {
            let mut cpu = wgdem::cpu::CpuEngine::new(&scene);
            let p = wgdem::gpu::shader::Precision::F64;
            let mut gpu = wgdem::gpu::GpuEngine::with_precision(&scene, ctx(), p).unwrap();
            let (f, t) = forces_after(&mut cpu, &mut gpu, 1000);
            eprintln!("{b:?} f64: forces {f:.2e}, torques {t:.2e} after 1000 steps");
            assert!(f < 1e-8 && t < 1e-8, "{b:?}: forces {f}, torques {t}");
        }
    }
    for kind in kinds() {
        let mut e = engine(&scene, kind);
        let o = common::observe_after(e.as_mut(), 2000);
        assert!(
            o.stats.contacts > 50,
            "{kind:?}: {} contacts",
            o.stats.contacts
        );
        for s in &o.spheres {
            assert_eq!(
                [s.position.z, s.velocity.z, s.spin.x, s.spin.y],
                [0.0; 4],
                "{kind:?}"
            );
        }
    }
}
