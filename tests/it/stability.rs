//! Stability at the extremes, on the CPU reference and every GPU backend: Hertz impacts with Young's moduli from
//! 1e6 to 1e12 Pa and partner mass ratios up to 1e6 stay within the closed-form tolerances with dt = "auto"; impacts
//! too fast for the step are stopped and named; an elastic packing's energy stays bounded over 1e5 steps.
use crate::common;
use common::{Kind, assert_impact, kinds, rel, run_on, scene_text};

/// Two spheres of radius 10 mm just touching, closing at `v`; sphere 2 is `ratio` times denser.
fn impact(e: f64, ratio: f64, v: f64) -> (tempfile::TempDir, wgdem::scene::Scene, [f64; 5]) {
    let (r, rho, nu) = (0.01, 2500.0, 0.25);
    let m1 = rho * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    let m2 = ratio * m1;
    let m_star = m1 * m2 / (m1 + m2);
    let e_star = e / (2.0 * (1.0 - nu * nu));
    let r_star: f64 = r / 2.0;
    let dmax = (15.0 * m_star * v * v / (16.0 * e_star * r_star.sqrt())).powf(0.4);
    let fmax = 4.0 / 3.0 * e_star * r_star.sqrt() * dmax.powf(1.5);
    let tc = 2.9432 * dmax / v;
    // Elastic rebound of sphere 1 (moving at v toward sphere 2 at rest).
    let v1 = (m1 - m2) / (m1 + m2) * v;
    let text = format!(
        r#"
[simulation]
duration = {duration:e}

[[materials]]
name = "light"
density = {rho}
model = "hertz-mindlin"
youngs_modulus = {e:e}
poisson_ratio = {nu}

[[materials]]
name = "heavy"
density = {rho2:e}
model = "hertz-mindlin"
youngs_modulus = {e:e}
poisson_ratio = {nu}

[[particles.sphere]]
position = [0.0, 0.0, 0.0]
radius = {r}
material = "light"
velocity = [{v}, 0.0, 0.0]

[[particles.sphere]]
position = [{d}, 0.0, 0.0]
radius = {r}
material = "heavy"

[output]
every = 1
formats = []
"#,
        duration = 1.5 * tc,
        rho2 = rho * ratio,
        d = 2.0 * r,
    );
    let (dir, scene) = scene_text(&text);
    (dir, scene, [dmax, fmax, tc, v1, m1 / (m1 + m2)])
}

#[test]
fn stiffness_and_mass_ratio_extremes_stay_within_the_impact_tolerances() {
    for e in [1e6, 1e9, 1e12] {
        for ratio in [1.0, 1e3, 1e6] {
            let (_d, scene, [dmax, fmax, tc, v1, _]) = impact(e, ratio, 1.0);
            for kind in kinds() {
                let r = run_on(&scene, kind);
                let what = format!("E = {e:e} Pa, mass ratio {ratio:e}");
                assert_impact(&r, &what, dmax, fmax, tc);
                // The light sphere's velocity after the contact: the elastic-collision value.
                let snap = r.final_snapshot();
                let vx = snap.col("vx")[0];
                let tol = match kind {
                    Kind::Cpu => 1e-3,
                    Kind::Gpu(_) => 2e-3,
                };
                assert!(
                    (vx - v1).abs() < tol,
                    "{} {what}: rebound {vx} vs {v1}",
                    r.label
                );
            }
        }
    }
}

fn two_spheres(v: f64) -> (tempfile::TempDir, wgdem::scene::Scene) {
    scene_text(&format!(
        r#"
[simulation]
steps = 400

[[materials]]
name = "m"
density = 2500.0
model = "linear"
kn = 1.0e4
ks = 1.0e4

[[particles.sphere]]
position = [0.0, 0.0, 0.0]
radius = 0.001
material = "m"
velocity = [{v}, 0.0, 0.0]

[[particles.sphere]]
position = [0.0025, 0.0, 0.0]
radius = 0.001
material = "m"
velocity = [-{v}, 0.0, 0.0]

[output]
every = 1
formats = []
"#
    ))
}

/// At 1000 m/s each sphere moves more than its radius per step and could jump through the other; at 40 m/s the
/// spring cannot stop them within half a radius. Both are stopped with the sphere and the reason.
#[test]
fn impacts_too_fast_for_the_step_are_reported() {
    for (v, expect) in [
        (1000.0, "pass through a partner"),
        (40.0, "overlaps a partner"),
    ] {
        let (dir, scene) = two_spheres(v);
        for kind in kinds() {
            let opts = wgdem::cli::run::RunOptions {
                out: Some(dir.path().join(format!("out-{v}"))),
                force: true,
                ..Default::default()
            };
            let engine = common::engine(&scene, kind);
            let label = engine.label();
            let err = wgdem::cli::run::run_with(&scene, &opts, engine, None)
                .expect_err("must stop")
                .to_string();
            assert!(
                err.contains(expect) && err.contains("sphere ") && err.contains("dt_crit"),
                "{label} at {v} m/s: {err}"
            );
        }
        // At 4 m/s the same pair collides normally.
        let (_d, slow) = two_spheres(4.0);
        run_on(&slow, Kind::Cpu);
    }
}

/// An elastic, frictionless packing in a box under gravity at dt = 0.1 dt_crit: the total energy stays within
/// 1e-3 of the energy in play over 1e5 steps (CPU) and 5,000 steps (GPU, from the columns it tracks; the
/// software adapters are slow).
#[test]
fn elastic_packing_energy_stays_bounded() {
    let text = |steps: u64| {
        format!(
            r#"
[simulation]
steps = {steps}
gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "m"
density = 2500.0
model = "linear"
kn = 1.0e3
ks = 1.0e3

[[particles.random]]
box_min = [0.0, 0.0, 0.0]
box_max = [0.012, 0.012, 0.03]
count = 200
radius_range = [0.8e-3, 1.0e-3]
seed = 7
material = "m"

[[walls.box]]
min = [0.0, 0.0, 0.0]
max = [0.012, 0.012, 0.04]
material = "m"

[output]
every = 500
formats = []
"#
        )
    };
    for kind in kinds() {
        let steps = match kind {
            Kind::Cpu => 100_000,
            Kind::Gpu(_) => 5_000,
        };
        let (_d, scene) = scene_text(&text(steps));
        let r = run_on(&scene, kind);
        let sum = |k: usize| -> f64 {
            [
                "kinetic_energy",
                "rotational_energy",
                "potential_energy",
                "strain_energy",
            ]
            .iter()
            .map(|c| r.series(c)[k])
            .sum()
        };
        let rows = r.series("step").len();
        let e0 = sum(0);
        // The energy in play: what gravity can release (the potential drop of the whole fall is bounded by the
        // initial potential above the floor).
        let scale = r.series("potential_energy")[0].abs().max(1e-30);
        let worst = (0..rows).map(|k| (sum(k) - e0).abs()).fold(0.0, f64::max) / scale;
        assert!(
            worst < 1e-3,
            "{}: energy drift {worst:e} of the energy in play",
            r.label
        );
        assert!(rel(sum(rows - 1), e0) < 1e-3 || (sum(rows - 1) - e0).abs() / scale < 1e-3);
        println!(
            "{}: {steps} steps, worst |dE| = {worst:.2e} of the energy in play",
            r.label
        );
    }
}
