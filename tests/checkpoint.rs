//! Checkpoint and resume (CPU engine): a run checkpointed and resumed ends bitwise identical to the same run
//! uninterrupted — series and final snapshot byte for byte; an incompatible checkpoint is refused clearly.
mod common;
use common::load;
use wgdem::cli::run::{RunOptions, resume, run_scene};
use wgdem::scene::Backend;

fn files(dir: &std::path::Path) -> (String, String) {
    let series = std::fs::read_to_string(dir.join("series.csv")).unwrap();
    let mut snaps: Vec<_> = std::fs::read_dir(dir).unwrap().filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.to_string_lossy().contains("particles_")).collect();
    snaps.sort();
    (series, std::fs::read_to_string(snaps.last().unwrap()).unwrap())
}

#[test]
fn resumed_run_is_bitwise_identical() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = load(tmp.path(), "scenes/checks/box_damped.toml", &[("simulation.duration", toml::Value::Float(0.1)), ("output.every", toml::Value::Integer(2000))]);
    let whole = tmp.path().join("whole");
    let opts = |out: &std::path::Path, every: Option<u64>| RunOptions {
        out: Some(out.to_path_buf()),
        backend: Some(Backend::Cpu),
        checkpoint_every: every,
        ..Default::default()
    };
    run_scene(&scene, &opts(&whole, None)).unwrap();
    // A run that checkpoints every 25,000 steps; its last checkpoint is the start of the resumed part, which then
    // recomputes everything after it (rows and snapshots after the checkpoint are rewritten).
    let parted = tmp.path().join("parted");
    run_scene(&scene, &opts(&parted, Some(25_000))).unwrap();
    let cp = wgdem::io::checkpoint::read(&parted).unwrap();
    assert!(cp.state.step > 0 && cp.state.step < scene.steps && !cp.state.contacts.is_empty(), "checkpoint mid-run with contacts");
    // Make sure the resumed part really recomputes: damage what comes after the checkpoint.
    std::fs::write(parted.join(format!("particles_{:06}.csv", scene.steps)), "garbage").unwrap();
    resume(&parted, &opts(&parted, None)).unwrap();
    let (a_series, a_final) = files(&whole);
    let (b_series, b_final) = files(&parted);
    let first_difference = |a: &str, b: &str| a.lines().zip(b.lines()).position(|(x, y)| x != y);
    assert!(a_final == b_final, "final snapshots differ from line {:?}", first_difference(&a_final, &b_final));
    assert!(a_series == b_series, "series differ from line {:?}", first_difference(&a_series, &b_series));
}

#[test]
fn an_incompatible_checkpoint_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("checkpoint.json"), r#"{"format_version": 99}"#).unwrap();
    let err = resume(tmp.path(), &RunOptions::default()).unwrap_err().to_string();
    assert!(err.contains("checkpoint.json") && err.contains("99") && err.contains("version"), "{err}");
    std::fs::write(tmp.path().join("checkpoint.json"), "not json").unwrap();
    let err = resume(tmp.path(), &RunOptions::default()).unwrap_err().to_string();
    assert!(err.contains("not a wgdem checkpoint"), "{err}");
}
