//! Degenerate scenes and a far-away origin, on every engine: no spheres, one sphere, all spheres fixed, spheres
//! exactly touching at the start, and validation case A 100 m and 10 km from the origin.
use crate::common;
use common::{kinds, load, rel, run_on};
use toml::Value;
use wgdem::scene;

fn scene_from(text: &str) -> (tempfile::TempDir, scene::Scene) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.toml");
    std::fs::write(&path, text).unwrap();
    let s = scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    (dir, s)
}

const MATERIAL: &str = r#"
[[materials]]
name = "m"
density = 2500.0
model = "linear"
kn = 1.0e5
friction = 0.3
"#;

/// A soft material (dt_crit about 3 ms for millimetre spheres), for long free flights in few steps.
const SOFT: &str = r#"
[[materials]]
name = "m"
density = 2500.0
model = "linear"
kn = 1.0
"#;

#[test]
fn no_spheres_runs_and_auto_dt_is_refused() {
    let (_d, s) = scene_from(&format!(
        "[simulation]\nsteps = 20\ndt = 1.0e-5\ngravity = [0.0, 0.0, -9.81]\n{MATERIAL}"
    ));
    for kind in kinds() {
        let r = run_on(&s, kind);
        assert_eq!(r.max("contacts"), 0.0, "{}", r.label);
        assert_eq!(r.max("kinetic_energy"), 0.0, "{}", r.label);
        assert_eq!(r.final_snapshot().rows.len(), 0);
    }
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.toml");
    std::fs::write(&p, format!("[simulation]\nsteps = 20\n{MATERIAL}")).unwrap();
    assert_eq!(scene::load(&p).unwrap_err().field(), "simulation.dt");
}

/// One sphere in free fall: leapfrog is exact for a constant force, so the CPU matches the closed form to round-off;
/// the GPU's f32 velocity accumulates rounding of the same sign every step (1.2e-5 after 1000 steps), hence 1e-4.
#[test]
fn one_sphere_falls_freely() {
    let text = format!(
        "[simulation]\nsteps = 1000\ndt = 1.0e-4\ngravity = [0.0, 0.0, -9.81]\n{SOFT}\n[[particles.sphere]]\nposition = [0.0, 0.0, 1.0]\nradius = 0.001\nmaterial = \"m\"\n"
    );
    let (_d, s) = scene_from(&text);
    for kind in kinds() {
        let r = run_on(&s, kind);
        let snap = r.final_snapshot();
        let (vz, z) = (snap.col("vz")[0], snap.col("z")[0]);
        // At t = 0.1 s, with the given velocity taken at t = -dt/2: v(t) = -g (t + dt/2), x(t) = 1 - g t^2/2 - g t dt/2.
        let tol = if matches!(kind, common::Kind::Cpu) {
            1e-9
        } else {
            1e-4
        };
        assert!(
            rel(vz, -9.81 * (0.1 + 0.5e-4)) < tol,
            "{}: vz {vz}",
            r.label
        );
        let zt = 1.0 - 0.5 * 9.81 * 0.01 - 0.5 * 9.81 * 0.1 * 1e-4;
        assert!((z - zt).abs() < tol * (1.0 - zt), "{}: z {z}", r.label);
    }
}

/// All spheres fixed (one with a prescribed velocity): nothing responds to the overlap; positions follow the
/// prescribed motion only.
#[test]
fn all_fixed_spheres_do_not_move() {
    let text = format!(
        "[simulation]\nsteps = 100\ndt = 1.0e-4\ngravity = [0.0, 0.0, -9.81]\nmax_initial_overlap = 0.5\n{SOFT}\n\
         [[particles.sphere]]\nposition = [0.0, 0.0, 0.0]\nradius = 0.001\nmaterial = \"m\"\nfixed = true\n\
         [[particles.sphere]]\nposition = [0.0015, 0.0, 0.0]\nradius = 0.001\nmaterial = \"m\"\nfixed = true\nvelocity = [0.01, 0.0, 0.0]\n"
    );
    let (_d, s) = scene_from(&text);
    for kind in kinds() {
        let r = run_on(&s, kind);
        let snap = r.final_snapshot();
        let x = snap.col("x");
        assert_eq!(x[0], 0.0, "{}", r.label);
        assert!(
            (x[1] - (0.0015 + 0.01 * 100.0 * 1e-4)).abs() < 1e-12,
            "{}: {}",
            r.label,
            x[1]
        );
        assert!(r.max("contacts") >= 1.0, "{}: they overlap", r.label);
    }
}

/// Two spheres exactly touching at rest: zero overlap is no contact, nothing moves.
#[test]
fn exactly_touching_spheres_stay_at_rest() {
    let text = format!(
        "[simulation]\nsteps = 100\ndt = \"auto\"\n{MATERIAL}\n\
         [[particles.sphere]]\nposition = [0.0, 0.0, 0.0]\nradius = 0.001\nmaterial = \"m\"\n\
         [[particles.sphere]]\nposition = [0.002, 0.0, 0.0]\nradius = 0.001\nmaterial = \"m\"\n"
    );
    let (_d, s) = scene_from(&text);
    for kind in kinds() {
        let r = run_on(&s, kind);
        assert_eq!(r.max("contacts"), 0.0, "{}", r.label);
        let snap = r.final_snapshot();
        let x = snap.col("x");
        assert!(
            x[0].abs() < 1e-15 && (x[1] - 0.002).abs() < 1e-15,
            "{}: {x:?}",
            r.label
        );
    }
}

/// Validation case A (glass) 100 m and 10 km from the origin passes with the case's tolerances on every engine:
/// the GPU keeps positions as two f32, so the overlap is as accurate there as at the origin.
#[test]
fn case_a_far_from_the_origin() {
    let tmp = tempfile::tempdir().unwrap();
    for offset in [1.0e2, 1.0e4] {
        let at = |x: f64| {
            Value::Array(vec![
                Value::Float(offset + x),
                Value::Float(offset),
                Value::Float(offset),
            ])
        };
        let scene = load(
            tmp.path(),
            "scenes/validation/case_a.toml",
            &[
                ("particles.sphere[0].position", at(-0.010)),
                ("particles.sphere[1].position", at(0.010)),
            ],
        );
        for kind in kinds() {
            let r = run_on(&scene, kind);
            common::assert_impact(
                &r,
                &format!("case A at {offset} m"),
                274.11e-6,
                10.697e3,
                40.34e-6,
            );
            let vx = r.final_snapshot().col("vx");
            assert!(
                rel(-vx[0], 10.0) < 1e-4 && rel(vx[1], 10.0) < 1e-4,
                "{} at {offset} m: rebound {vx:?}",
                r.label
            );
        }
    }
}
