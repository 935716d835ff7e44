//! Interruption (SIGINT/SIGTERM route to `request_stop`): the run writes a checkpoint at the next step boundary,
//! stops with a message saying how to resume, and the resumed run ends bitwise identical to an uninterrupted one.
//! (Its own test binary: the stop request is process-wide.)
mod common;
use common::load;
use wgdem::cli::run::{RunError, RunOptions, request_stop, resume, run_scene};
use wgdem::scene::Backend;

#[test]
fn interrupted_run_checkpoints_and_resumes_identically() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = load(
        tmp.path(),
        "scenes/checks/box_damped.toml",
        &[
            ("simulation.duration", toml::Value::Float(0.05)),
            ("output.every", toml::Value::Integer(1000)),
        ],
    );
    let opts = |out: &std::path::Path| RunOptions {
        out: Some(out.to_path_buf()),
        backend: Some(Backend::Cpu),
        ..Default::default()
    };
    let whole = tmp.path().join("whole");
    run_scene(&scene, &opts(&whole)).unwrap();

    let cut = tmp.path().join("cut");
    let (s2, o2) = (scene.clone(), opts(&cut));
    let worker = std::thread::spawn(move || run_scene(&s2, &o2));
    std::thread::sleep(std::time::Duration::from_millis(300));
    request_stop();
    match worker.join().unwrap() {
        Err(RunError::Interrupted { step, dir }) => {
            assert!(step > 0 && step < scene.steps, "stopped at {step}");
            let msg = RunError::Interrupted {
                step,
                dir: dir.clone(),
            }
            .to_string();
            assert!(msg.contains("wgdem resume"), "{msg}");
            let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
            assert!(summary.contains("interrupted at step"), "{summary}");
        }
        other => panic!("expected an interruption, got {other:?}"),
    }
    resume(&cut, &opts(&cut)).unwrap();
    for name in ["series.csv", &format!("particles_{:06}.csv", scene.steps)] {
        let a = std::fs::read_to_string(whole.join(name)).unwrap();
        let b = std::fs::read_to_string(cut.join(name)).unwrap();
        assert!(a == b, "{name} differs after the resume");
    }
}
