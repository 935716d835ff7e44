//! Interruption (SIGINT/SIGTERM route to `request_stop`): the run writes a checkpoint at the next step boundary,
//! stops with a message saying how to resume, and the resumed run ends bitwise identical to an uninterrupted one.
//! (Its own test binary: the stop request is process-wide.)
#![allow(
    clippy::unwrap_used,
    reason = "a test fails loudly where a library returns an error"
)]
#[path = "it/common/mod.rs"]
mod common;
use wgdem::cli::run::{RunError, RunOptions, request_stop, resume, run_scene};
use wgdem::scene::Backend;

/// Stopped at whatever step it has reached past its fifth output (between the neighbour list's builds and the
/// outputs), then resumed: every file the uninterrupted run wrote comes out the same.
#[test]
fn interrupted_run_checkpoints_and_resumes_identically() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = common::settling_bed(tmp.path());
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
    // Once the snapshot of step 400 (of about 1,800) is out, stop at whatever step the run has reached.
    while !cut.join("particles_000400.csv").exists() && !worker.is_finished() {
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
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
    for (name, a, b) in common::run_files(&whole, &cut) {
        assert!(a == b, "{name} differs after the resume");
    }
}

/// `wgdem bench` stopped by SIGINT between two sizes: it stops within a few steps, says why, and keeps the row it
/// had measured in the CSV (before, Ctrl-C was caught and ignored, and a failing size lost every row).
#[test]
fn interrupted_bench_keeps_the_rows_it_measured() {
    use std::io::{BufRead, BufReader};
    let tmp = tempfile::tempdir().unwrap();
    let csv = tmp.path().join("bench.csv");
    // 225 spheres take well under a second; 19,600 for 5,551 steps take ten seconds or more.
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_wgdem"))
        .args(["bench", "--backend", "cpu", "--n", "225,20000"])
        .args([
            "--settle",
            "50",
            "--steps",
            "5000",
            "--repeats",
            "1",
            "--csv",
        ])
        .arg(&csv)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    // The phase notes ("N = 225: settling ...") come before the first row.
    let first = lines
        .by_ref()
        .map(|l| l.unwrap())
        .find(|l| !l.starts_with("N = 225: "))
        .unwrap();
    assert!(
        first.starts_with("measured: ") && first.contains("N = 225"),
        "{first}"
    );
    let started = std::time::Instant::now();
    let text = interrupt(&mut child, lines);
    let waited = started.elapsed().as_secs_f64();
    assert!(
        text.contains("interrupted while benchmarking N = ")
            && text.contains("the rows measured before it (1) are in"),
        "{text}"
    );
    // The whole size would take several seconds more than this.
    assert!(waited < 5.0, "stopped {waited:.1} s after the signal");
    let rows = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(
        rows.lines().count(),
        2,
        "header and the 225-sphere row:\n{rows}"
    );
    assert!(rows.lines().nth(1).unwrap().contains(",225,"), "{rows}");
}

/// `wgdem bench --settled` stopped by SIGINT while settling: the bed at that step is kept, the message says so, and
/// the same command with a longer --settle continues from it.
#[test]
fn interrupted_settling_keeps_the_bed_and_goes_on_from_it() {
    use std::io::{BufRead, BufReader};
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("beds");
    let bench = |settle: &str| {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_wgdem"));
        c.args(["bench", "--backend", "cpu", "--n", "20000", "--steps", "1"])
            .args(["--repeats", "1", "--settle", settle, "--settled"])
            .arg(&root)
            .arg("--csv")
            .arg(tmp.path().join("bench.csv"))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped());
        c
    };
    // 19,600 spheres for 100,000 steps take minutes.
    let mut child = bench("100000").spawn().unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let first = lines.next().unwrap().unwrap();
    assert_eq!(first, "N = 19600: settling 100000 steps");
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let text = interrupt(&mut child, lines);
    let dir = wgdem::cli::bench::settled_dir(&root, wgdem::cli::bench::Model::Full, 20000, false);
    assert!(
        text.contains("interrupted while settling N = 19600: the bed at step ")
            && text.contains(&format!(
                "is in {}; the same command continues from it",
                dir.display()
            )),
        "{text}"
    );
    let kept = wgdem::io::checkpoint::read(&dir).unwrap().state.step();
    assert!(
        kept > 0 && text.contains(&format!("the bed at step {kept} is in")),
        "kept at step {kept}: {text}"
    );
    let out = bench(&(kept + 5).to_string()).output().unwrap();
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{said}");
    assert!(
        said.starts_with(&format!(
            "N = 19600: settling 5 steps from the bed kept at step {kept}\n"
        )),
        "{said}"
    );
    assert_eq!(
        wgdem::io::checkpoint::read(&dir).unwrap().state.step(),
        kept + 5
    );
}

/// SIGINT to a running `wgdem`: the rest of its stderr, once it has exited with failure.
fn interrupt(
    child: &mut std::process::Child,
    lines: impl Iterator<Item = std::io::Result<String>>,
) -> String {
    let kill = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let rest: Vec<String> = lines.map(|l| l.unwrap()).collect();
    assert!(
        !child.wait().unwrap().success(),
        "an interrupted bench exits with failure"
    );
    rest.join("\n")
}
