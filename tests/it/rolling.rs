//! PFC's rolling-resistance linear model on an incline (`scenes/checks/incline_rolling.toml`), on the CPU reference
//! and every GPU backend: a sphere stays at rest while tan(theta) < mu_r and rolls above it with the closed-form
//! acceleration a = g (sin(theta) - mu_r cos(theta)) / (1 + I / (m R^2)) = g (sin - mu_r cos) / 1.4 (no slip:
//! friction 1 is far above what rolling needs); without rolling resistance it rolls with g sin(theta) / 1.4.
use crate::common;
use common::{engine, kinds, load};
use toml::Value;

/// The sphere's displacement along the incline and its speed halfway through the scene's duration and at its
/// end, and that duration, with gravity tilted so that tan(theta) = `slope` and the resting overlap set for it.
fn roll(kind: common::Kind, slope: f64, mu_r: f64) -> ([f64; 2], [f64; 2], f64) {
    let tmp = tempfile::tempdir().unwrap();
    let theta = slope.atan();
    let g = 9.81;
    let (r, kn) = (0.01, 1.0e5);
    let mass = 7800.0 * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    let z = r - mass * g * theta.cos() / kn;
    let scene = load(
        tmp.path(),
        "scenes/checks/incline_rolling.toml",
        &[
            (
                "simulation.gravity",
                Value::Array(vec![
                    Value::Float(g * theta.sin()),
                    Value::Float(0.0),
                    Value::Float(-g * theta.cos()),
                ]),
            ),
            ("materials[0].rolling_friction", Value::Float(mu_r)),
            (
                "particles.sphere[0].position",
                Value::Array(vec![Value::Float(0.0), Value::Float(0.0), Value::Float(z)]),
            ),
        ],
    );
    let mut e = engine(&scene, kind);
    let half = scene.steps / 2;
    let (mut x, mut v) = ([0.0; 2], [0.0; 2]);
    for k in 0..=scene.steps {
        e.step_one().unwrap();
        if k == half || k == scene.steps {
            let s = e.observe(true).unwrap().spheres[0];
            let at = usize::from(k == scene.steps);
            (x[at], v[at]) = (s.position.x, s.velocity.x);
        }
        e.step_two();
    }
    (x, v, 2.0 * half as f64 * scene.dt)
}

#[test]
fn a_sphere_on_an_incline_rolls_only_above_its_rolling_resistance() {
    let g = 9.81f64;
    for kind in kinds() {
        for (slope, mu_r) in [(0.3f64, 0.2), (0.1, 0.0)] {
            let theta = slope.atan();
            let a = g * (theta.sin() - mu_r * theta.cos()) / 1.4;
            let (x, v, t) = roll(kind, slope, mu_r);
            // From the second half (the start's transient, while the rolling spring winds up to its limit, is
            // over): the speed gained, and the distance against the speed it started with.
            let a_v = (v[1] - v[0]) / (0.5 * t);
            let a_x = (x[1] - x[0] - v[0] * 0.5 * t) / (0.125 * t * t);
            eprintln!(
                "{kind:?} tan = {slope}, mu_r = {mu_r}: a from x {a_x:.5}, from v {a_v:.5}, closed form {a:.5} m/s^2"
            );
            assert!(
                (a_x / a - 1.0).abs() < 0.002,
                "{kind:?}: a = {a_x} from x against {a}"
            );
            assert!(
                (a_v / a - 1.0).abs() < 0.002,
                "{kind:?}: a = {a_v} from v against {a}"
            );
        }
        // Below the angle mu_r allows: the rolling spring holds it (micrometres against 4 cm of rolling).
        let (x, v, _) = roll(kind, 0.1, 0.2);
        eprintln!(
            "{kind:?} tan = 0.1, mu_r = 0.2: x = {:.3e} m, v = {:.3e} m/s",
            x[1], v[1]
        );
        assert!(
            x[1].abs() < 2e-6 && v[1].abs() < 1e-4,
            "{kind:?}: moved {} m at {} m/s",
            x[1],
            v[1]
        );
    }
}
