//! Blow-ups on every engine: a step four times the critical one stops the run with the step, the sphere and the
//! cause; the output holds no NaN; the last checkpoint is one that passed its step's checks, and resumes.
use crate::common;
use common::{Kind, Table, kinds, load};
use wgdem::cli::run::{RunOptions, run_with};

#[test]
fn a_blow_up_names_step_sphere_and_cause_and_keeps_a_good_checkpoint() {
    for kind in kinds() {
        let tmp = tempfile::tempdir().unwrap();
        let mut s = load(
            tmp.path(),
            "scenes/checks/box_damped.toml",
            &[
                ("simulation.duration", toml::Value::Float(0.05)),
                ("output.every", toml::Value::Integer(50)),
            ],
        );
        s.dt = 4.0 * s.dt_crit;
        s.steps = 20_000;
        let out = tmp.path().join("out");
        let opts = RunOptions {
            out: Some(out.clone()),
            checkpoint_every: Some(20),
            ..Default::default()
        };
        let engine = common::engine(&s, kind);
        let label = engine.label();
        let err = run_with(&s, &opts, engine, None)
            .expect_err("must blow up")
            .to_string();
        assert!(
            err.contains("step ")
                && err.contains("sphere ")
                && err.contains("dt_crit")
                && err.contains("checkpoint"),
            "{label}: {err}"
        );
        let series = Table::read(&out.join("series.csv"));
        for c in ["kinetic_energy", "potential_energy", "strain_energy"] {
            assert!(
                series.col(c).iter().all(|e| e.is_finite()),
                "{label}: NaN in {c}"
            );
        }
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        let done = summary["steps_done"].as_u64().unwrap();
        assert!(done < 2_000, "{label}: detected after {done} steps");
        // The checkpoint kept is from before the blow-up, and it loads and runs a step.
        let cp = wgdem::io::checkpoint::read(&out).unwrap_or_else(|e| panic!("{label}: {e}"));
        assert!(cp.state.step() <= done, "{label}");
        let mut e = common::engine(&s, kind);
        e.restore_state(&cp.state).unwrap();
        e.step_one().unwrap();
        e.observe(false)
            .unwrap_or_else(|e| panic!("{label}: the kept checkpoint is bad: {e}"));
        println!(
            "{label}: stopped after {done} steps, checkpoint at step {}: {}",
            cp.state.step(),
            err.lines().next().unwrap_or("")
        );
        if let Kind::Cpu = kind {
            assert!(
                err.contains("energy runaway") || err.contains("non-finite"),
                "{err}"
            );
        }
    }
}

/// A sphere far outside `simulation.domain` stops the run at the first observation, naming it.
#[test]
fn leaving_the_domain_is_reported() {
    for kind in kinds() {
        let tmp = tempfile::tempdir().unwrap();
        let s = load(
            tmp.path(),
            "scenes/checks/box_damped.toml",
            &[
                ("simulation.duration", toml::Value::Float(0.01)),
                (
                    "simulation.domain",
                    toml::Value::try_from([[-0.01, -0.01, -0.01], [0.04, 0.04, 0.2]]).unwrap(),
                ),
                ("walls.box[0].open", toml::Value::Array(vec!["+z".into()])),
            ],
        );
        // The spheres fall into the open box; the topmost is thrown out of it, upwards.
        let mut s = s;
        let top = (0..s.spheres.len())
            .max_by(|&a, &b| s.spheres[a].position.z.total_cmp(&s.spheres[b].position.z))
            .unwrap();
        s.spheres[top].velocity = wgdem::Vec3::new(0.0, 0.0, 50.0);
        let opts = RunOptions {
            out: Some(tmp.path().join("out")),
            ..Default::default()
        };
        let engine = common::engine(&s, kind);
        let label = engine.label();
        let err = run_with(&s, &opts, engine, None)
            .expect_err("must stop")
            .to_string();
        assert!(
            err.contains(&format!("sphere {top} left the domain")),
            "{label}: {err}"
        );
    }
}
