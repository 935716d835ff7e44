//! Checkpoint and resume, on the CPU and on each GPU backend: a run checkpointed and resumed ends bitwise identical
//! to the same run uninterrupted — series and final snapshot byte for byte; an incompatible checkpoint is refused.
mod common;
use common::{kinds, load};
use wgdem::cli::run::{RunOptions, resume, resume_with, run_with};
use wgdem::io::checkpoint::EngineState;
use wgdem::scene::Backend;

fn files(dir: &std::path::Path) -> (String, String) {
    let series = std::fs::read_to_string(dir.join("series.csv")).unwrap();
    let mut snaps: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.to_string_lossy().contains("particles_") && p.to_string_lossy().ends_with(".csv")
        })
        .collect();
    snaps.sort();
    (
        series,
        std::fs::read_to_string(snaps.last().unwrap()).unwrap(),
    )
}

#[test]
fn resumed_run_is_bitwise_identical() {
    let tmp = tempfile::tempdir().unwrap();
    for kind in kinds() {
        // The two blocks of the elastic cloud are colliding at the checkpoint (contacts with sliding history), and
        // the run is short enough for the software GPU.
        let every = 1800;
        let scene = load(
            tmp.path(),
            "scenes/checks/cloud_elastic.toml",
            &[
                ("simulation.duration", toml::Value::Float(0.0025)),
                ("output.every", toml::Value::Integer(100)),
                ("materials[0].restitution", toml::Value::Float(0.7)),
            ],
        );
        let name = format!("{kind:?}").replace(|c: char| !c.is_alphanumeric(), "");
        let opts = |out: &std::path::Path, every: Option<u64>| RunOptions {
            out: Some(out.to_path_buf()),
            backend: Some(Backend::Cpu),
            checkpoint_every: every,
            ..Default::default()
        };
        let whole = tmp.path().join(format!("whole{name}"));
        run_with(
            &scene,
            &opts(&whole, None),
            common::engine(&scene, kind),
            None,
        )
        .unwrap();
        // A run that checkpoints; its last checkpoint is where the resumed part starts, which then recomputes
        // everything after it (rows and snapshots after the checkpoint are rewritten).
        let parted = tmp.path().join(format!("parted{name}"));
        run_with(
            &scene,
            &opts(&parted, Some(every)),
            common::engine(&scene, kind),
            None,
        )
        .unwrap();
        let cp = wgdem::io::checkpoint::read(&parted).unwrap();
        let step = cp.state.step();
        assert!(step > 0 && step < scene.steps, "checkpoint mid-run");
        if let EngineState::Cpu(s) = &cp.state {
            assert!(
                !s.contacts.is_empty(),
                "contacts with history at the checkpoint"
            );
        }
        // Damage what comes after the checkpoint, so that the resumed part must write it again.
        std::fs::write(
            parted.join(format!("particles_{:06}.csv", scene.steps)),
            "garbage",
        )
        .unwrap();
        let resumed_scene = wgdem::cli::run::checkpoint_scene(&parted, &cp).unwrap();
        resume_with(
            &parted,
            &opts(&parted, None),
            &resumed_scene,
            &cp,
            common::engine(&resumed_scene, kind),
        )
        .unwrap();
        let (a_series, a_final) = files(&whole);
        let (b_series, b_final) = files(&parted);
        let first_difference =
            |a: &str, b: &str| a.lines().zip(b.lines()).position(|(x, y)| x != y);
        assert!(
            a_final == b_final,
            "{kind:?}: final snapshots differ from line {:?}",
            first_difference(&a_final, &b_final)
        );
        assert!(
            a_series == b_series,
            "{kind:?}: series differ from line {:?}",
            first_difference(&a_series, &b_series)
        );
    }
}

/// `wgdem resume` itself (CPU checkpoint) picks the engine from the checkpoint.
#[test]
fn resume_command_path() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = load(
        tmp.path(),
        "scenes/checks/box_damped.toml",
        &[("simulation.duration", toml::Value::Float(0.02))],
    );
    let out = tmp.path().join("out");
    let opts = RunOptions {
        out: Some(out.clone()),
        backend: Some(Backend::Cpu),
        checkpoint_every: Some(4000),
        ..Default::default()
    };
    wgdem::cli::run::run_scene(&scene, &opts).unwrap();
    let report = resume(
        &out,
        &RunOptions {
            out: Some(out.clone()),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(report.summary.steps_done, scene.steps);
}

#[test]
fn an_incompatible_checkpoint_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(
        tmp.path().join("checkpoint.json"),
        r#"{"format_version": 99}"#,
    )
    .unwrap();
    let err = resume(tmp.path(), &RunOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("checkpoint.json") && err.contains("99") && err.contains("version"),
        "{err}"
    );
    std::fs::write(tmp.path().join("checkpoint.json"), "not json").unwrap();
    let err = resume(tmp.path(), &RunOptions::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("not a wgdem checkpoint"), "{err}");
}
