//! The run loop shared by `wgdem run` and the tests: engine steps, outputs at intervals, progress, faults.
use crate::cpu::{CpuEngine, EngineError};
use crate::io::output::{self, OutputError, Series, Summary};
use crate::scene::Scene;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Output directory (overrides the scene's `output.dir`).
    pub out: Option<PathBuf>,
    /// Write into an existing non-empty directory.
    pub force: bool,
    /// Show a progress bar (only drawn when stderr is a terminal).
    pub progress: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("{error}\nthe run stopped; what it wrote up to then is in {dir}")]
    Engine { error: EngineError, dir: PathBuf },
}

/// What a finished run leaves behind.
#[derive(Debug)]
pub struct RunReport {
    pub dir: PathBuf,
    pub summary: Summary,
}

/// Run a scene to the end, writing `series.csv`, snapshots and `summary.json` into the output directory.
pub fn run_scene(scene: &Scene, opts: &RunOptions) -> Result<RunReport, RunError> {
    let dir = opts.out.clone().unwrap_or_else(|| scene.output.dir.clone());
    output::prepare_dir(&dir, opts.force)?;
    let mut engine = CpuEngine::new(scene);
    let mut series = Series::new(&dir);
    let bar = progress_bar(scene.steps, opts.progress);
    let start = Instant::now();
    let mut last_flush = Instant::now();
    let n = scene.spheres.len() as f64;
    let every = scene.output.every;
    let mut failure = None;
    for k in 0..=scene.steps {
        if let Err(e) = engine.step_one() {
            failure = Some(e);
            break;
        }
        if k % every == 0 || k == scene.steps {
            series.push(
                engine.time,
                engine.step,
                &engine.energies(),
                &engine.stats(),
            );
            if scene.output.snapshots || k == scene.steps {
                output::write_snapshot(&dir, scene, &engine)?;
            }
            if last_flush.elapsed() > Duration::from_secs(2) {
                series.flush()?;
                last_flush = Instant::now();
            }
        }
        if k < scene.steps {
            engine.step_two();
        }
        if k % 256 == 0 {
            let rate = n * k as f64 / start.elapsed().as_secs_f64().max(1e-9);
            bar.set_position(k);
            bar.set_message(format!(
                "t = {:.4e} s, {:.3e} particle-steps/s",
                engine.time, rate
            ));
        }
    }
    bar.finish_and_clear();
    series.flush()?;
    let wall = start.elapsed().as_secs_f64();
    let done = engine.step;
    let energies = engine.energies();
    let summary = Summary {
        scene: scene.file.display().to_string(),
        backend: "cpu".into(),
        spheres: scene.spheres.len(),
        steps: scene.steps,
        steps_done: done,
        dt: scene.dt,
        dt_crit: scene.dt_crit,
        simulated_time: engine.time,
        wall_time_s: wall,
        particle_steps_per_s: n * done as f64 / wall.max(1e-9),
        status: match &failure {
            None => "completed".into(),
            Some(e) => format!("failed: {e}"),
        },
        final_energies: energies,
        final_total_energy: energies.total(),
    };
    output::write_summary(&dir, &summary)?;
    match failure {
        None => Ok(RunReport { dir, summary }),
        Some(error) => Err(RunError::Engine { error, dir }),
    }
}

fn progress_bar(steps: u64, show: bool) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(steps), ProgressDrawTarget::stderr());
    if let Ok(style) = ProgressStyle::with_template("{bar:30} {pos}/{len} steps  {msg}  ETA {eta}")
    {
        bar.set_style(style);
    }
    bar
}
