//! The run loop shared by `wgdem run` and the tests: engine steps, outputs at intervals, progress, faults.
use crate::cpu::CpuEngine;
use crate::engine::{Engine, EngineError};
use crate::gpu::shader::Precision;
use crate::gpu::{GpuContext, GpuEngine, GpuError};
use crate::io::output::{self, OutputError, Series, Summary};
use crate::scene::{Backend, Scene};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Set by SIGINT/SIGTERM (see `install_signal_handler`) or `request_stop`: the run loop writes a checkpoint at the
/// next step boundary and stops.
static STOP: AtomicBool = AtomicBool::new(false);

/// Ask a running loop to checkpoint and stop at the next step boundary.
pub fn request_stop() {
    STOP.store(true, Ordering::SeqCst);
}

/// Whether a stop was requested since the last call (which takes the request): `bench` and `tradeoff` poll it
/// at each step, the run loop at each step boundary.
pub fn take_stop_request() -> bool {
    STOP.swap(false, Ordering::SeqCst)
}

/// Route SIGINT and SIGTERM to `request_stop` (the `wgdem` command does this once).
pub fn install_signal_handler() {
    let _ = ctrlc::set_handler(request_stop);
}

#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// Output directory (overrides the scene's `output.dir`).
    pub out: Option<PathBuf>,
    /// Write into an existing non-empty directory.
    pub force: bool,
    /// Show a progress bar (only drawn when stderr is a terminal).
    pub progress: bool,
    /// Engine (overrides the scene's `simulation.backend`).
    pub backend: Option<Backend>,
    /// Write `checkpoint.json` every this many steps (CPU engine).
    pub checkpoint_every: Option<u64>,
    /// Float type of the GPU kernels.
    pub precision: Precision,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error(transparent)]
    Gpu(#[from] GpuError),
    #[error("{error}\nthe run stopped; what it wrote up to then is in {dir}{checkpoint}")]
    Engine {
        error: Box<EngineError>,
        dir: PathBuf,
        /// Empty, or where the last good checkpoint is.
        checkpoint: String,
    },
    #[error(transparent)]
    Checkpoint(#[from] crate::io::checkpoint::CheckpointError),
    #[error("{0}; use a smaller scene or a machine with more memory")]
    Memory(String),
    #[error(
        "interrupted at step {step}: a checkpoint is in {dir}; continue with `wgdem resume {dir}`"
    )]
    Interrupted { step: u64, dir: PathBuf },
}

/// What a finished run leaves behind.
#[derive(Debug)]
pub struct RunReport {
    pub dir: PathBuf,
    pub summary: Summary,
    /// A line about the engine choice worth telling the user (software adapter, no adapter).
    pub note: Option<String>,
}

/// The engine for a scene: `gpu` needs an adapter; `auto` takes the GPU only on a hardware adapter. `precision`
/// is the GPU kernels' float type.
pub fn make_engine(
    scene: &Scene,
    backend: Backend,
    precision: Precision,
) -> Result<(Box<dyn Engine>, Option<String>), RunError> {
    let gpu = |ctx| GpuEngine::with_precision(scene, ctx, precision);
    // A CPU run larger than the machine's memory is refused before its state is allocated.
    let cpu = || -> Result<Box<dyn Engine>, RunError> {
        if let Some(available) = crate::cpu::memory_available() {
            crate::cpu::check_memory(scene, available).map_err(RunError::Memory)?;
        }
        Ok(crate::cpu::renumber::engine_for(scene, CpuEngine::new))
    };
    match backend {
        Backend::Cpu => Ok((cpu()?, None)),
        Backend::Gpu => Ok((Box::new(gpu(GpuContext::new()?)?), None)),
        Backend::Auto => match GpuContext::new() {
            Ok(ctx) if !ctx.is_software() => Ok((Box::new(gpu(ctx)?), None)),
            Ok(ctx) => Ok((
                cpu()?,
                Some(format!(
                    "only a software GPU adapter ({}) is present: running on the cpu engine; --backend gpu forces it",
                    ctx.info.name
                )),
            )),
            Err(e) => Ok((
                cpu()?,
                Some(format!("no GPU adapter: running on the cpu engine ({e})")),
            )),
        },
    }
}

/// Run a scene to the end, writing `series.csv`, snapshots and `summary.json` into the output directory.
pub fn run_scene(scene: &Scene, opts: &RunOptions) -> Result<RunReport, RunError> {
    let dir = opts.out.clone().unwrap_or_else(|| scene.output.dir.clone());
    output::prepare_dir(&dir, opts.force)?;
    let (engine, note) = make_engine(scene, opts.backend.unwrap_or(scene.backend), opts.precision)?;
    run_with(scene, opts, engine, note)
}

/// `run_scene` with a given engine (tests pick the GPU adapter this way).
pub fn run_with(
    scene: &Scene,
    opts: &RunOptions,
    engine: Box<dyn Engine>,
    note: Option<String>,
) -> Result<RunReport, RunError> {
    let dir = opts.out.clone().unwrap_or_else(|| scene.output.dir.clone());
    output::prepare_dir(&dir, opts.force)?;
    let series = Series::new(&dir, scene);
    run_loop(scene, &dir, opts, engine, note, 0, series)
}

/// Continue the run whose output directory holds `checkpoint.json`, to the end of its scene, on the kind of engine
/// that wrote it (the GPU from `WGPU_BACKEND`'s choice of adapter).
pub fn resume(dir: &std::path::Path, opts: &RunOptions) -> Result<RunReport, RunError> {
    let cp = crate::io::checkpoint::read(dir)?;
    let scene = checkpoint_scene(dir, &cp)?;
    let engine: Box<dyn Engine> = match &cp.state {
        crate::engine::EngineState::Cpu(_) => {
            crate::cpu::renumber::engine_for(&scene, CpuEngine::new)
        }
        crate::engine::EngineState::Gpu(st) => {
            let precision = match st.precision.as_deref() {
                Some("f64") => Precision::F64,
                _ => Precision::F32,
            };
            Box::new(GpuEngine::with_precision(
                &scene,
                GpuContext::new()?,
                precision,
            )?)
        }
    };
    resume_with(dir, opts, &scene, &cp, engine)
}

/// The scene a checkpoint came from.
pub fn checkpoint_scene(
    dir: &std::path::Path,
    cp: &crate::io::checkpoint::Checkpoint,
) -> Result<Scene, RunError> {
    crate::scene::parse(&cp.scene_text, &cp.scene_file).map_err(|e| {
        crate::io::checkpoint::CheckpointError::Mismatch {
            path: crate::io::checkpoint::path_in(dir),
            message: format!("its scene no longer loads: {e}"),
        }
        .into()
    })
}

/// `resume` with a fresh engine for the checkpoint's scene (tests pick the GPU adapter this way).
pub fn resume_with(
    dir: &std::path::Path,
    opts: &RunOptions,
    scene: &Scene,
    cp: &crate::io::checkpoint::Checkpoint,
    mut engine: Box<dyn Engine>,
) -> Result<RunReport, RunError> {
    engine.restore_state(&cp.state).map_err(|message| {
        crate::io::checkpoint::CheckpointError::Mismatch {
            path: crate::io::checkpoint::path_in(dir),
            message,
        }
    })?;
    let step = cp.state.step();
    let series = Series::resume(dir, scene, step)?;
    run_loop(scene, dir, opts, engine, None, step, series)
}

fn run_loop(
    scene: &Scene,
    dir: &std::path::Path,
    opts: &RunOptions,
    mut engine: Box<dyn Engine>,
    note: Option<String>,
    first: u64,
    mut series: Series,
) -> Result<RunReport, RunError> {
    let dir = dir.to_path_buf();
    let bar = progress_bar(scene.steps, opts.progress);
    let start = Instant::now();
    let mut last_flush = Instant::now();
    let n = scene.spheres.len() as f64;
    let every = scene.output.every;
    let mut failure = None;
    let mut last = None;
    let mut done = first;
    let mut interrupted = None;
    let mut last_checkpoint = (first > 0).then_some(first);
    let wants_contacts =
        !scene.walls.is_empty() || !scene.meshes.is_empty() || scene.output.needs_pair_contacts();
    // This loop announces every step it observes (an output, or a checkpoint's checks), so that an engine may skip
    // what only an observation reads at the others.
    if let Err(e) = engine.observe_only_announced() {
        failure = Some(e);
    }
    for k in first..=scene.steps {
        if failure.is_some() {
            break;
        }
        let stop = take_stop_request() && k < scene.steps;
        if stop {
            interrupted = Some(k);
        }
        let due = opts
            .checkpoint_every
            .is_some_and(|e| e > 0 && k > first && k % e == 0)
            && k < scene.steps;
        // The state at this step boundary, written as a checkpoint once it has passed this step's checks (an
        // interrupt writes it at once: the step before passed them).
        let pending = if due || stop {
            match engine.save_state() {
                Ok(state) => Some(state),
                Err(e) => {
                    failure = Some(e);
                    break;
                }
            }
        } else {
            None
        };
        if stop {
            if let Some(state) = pending {
                write_checkpoint(scene, &dir, engine.as_ref(), state, &series)?;
            }
            break;
        }
        let observed = k % every == 0 || k == scene.steps;
        if observed && wants_contacts {
            engine.record_next_step();
        } else if observed || pending.is_some() {
            engine.observe_next_step();
        }
        if let Err(e) = engine.step_one() {
            failure = Some(e);
            break;
        }
        if observed {
            match observe(scene, &dir, engine.as_mut(), k, &mut series) {
                Ok(e) => last = Some(e),
                Err(Fault::Engine(e)) => {
                    failure = Some(e);
                    break;
                }
                Err(Fault::Output(e)) => return Err(e.into()),
            }
            if last_flush.elapsed() > Duration::from_secs(2) {
                series.flush()?;
                last_flush = Instant::now();
            }
        }
        if let Some(state) = pending {
            if !observed && let Err(e) = engine.observe(false) {
                failure = Some(e);
                break;
            }
            write_checkpoint(scene, &dir, engine.as_ref(), state, &series)?;
            last_checkpoint = Some(k);
        }
        if k < scene.steps {
            engine.step_two();
            done = k + 1;
        }
        if k % 256 == 0 {
            let rate = n * (k - first) as f64 / start.elapsed().as_secs_f64().max(1e-9);
            bar.set_position(k);
            bar.set_message(format!(
                "t = {:.4e} s, {:.3e} particle-steps/s",
                k as f64 * scene.dt,
                rate
            ));
        }
    }
    bar.finish_and_clear();
    series.flush()?;
    crate::io::plot::write_plots(&dir, scene, &series)?;
    let wall = start.elapsed().as_secs_f64();
    let energies = last.unwrap_or_default();
    let summary = Summary {
        scene: scene.file.display().to_string(),
        backend: engine.label(),
        spheres: scene.spheres.len(),
        steps: scene.steps,
        steps_done: done,
        dt: scene.dt,
        dt_crit: scene.dt_crit,
        simulated_time: done as f64 * scene.dt,
        wall_time_s: wall,
        particle_steps_per_s: n * (done - first) as f64 / wall.max(1e-9),
        status: match (&failure, interrupted) {
            (Some(e), _) => format!("failed: {e}"),
            (None, Some(step)) => format!(
                "interrupted at step {step}; resume with `wgdem resume {}`",
                dir.display()
            ),
            (None, None) => "completed".into(),
        },
        final_energies: energies,
        final_total_energy: energies.total(),
        walls: scene.walls.iter().map(|w| w.name.clone()).collect(),
    };
    output::write_summary(&dir, &summary)?;
    match (failure, interrupted) {
        (Some(error), _) => Err(RunError::Engine {
            error: Box::new(error),
            checkpoint: last_checkpoint
                .map(|s| {
                    format!(
                        "; the last good checkpoint (step {s}) is kept in {}",
                        crate::io::checkpoint::path_in(&dir).display()
                    )
                })
                .unwrap_or_default(),
            dir,
        }),
        (None, Some(step)) => Err(RunError::Interrupted { step, dir }),
        (None, None) => Ok(RunReport { dir, summary, note }),
    }
}

/// Write `checkpoint.json` (after flushing `series.csv`, so that a resumed run finds every row before it).
fn write_checkpoint(
    scene: &Scene,
    dir: &std::path::Path,
    engine: &dyn Engine,
    state: crate::engine::EngineState,
    series: &Series,
) -> Result<(), RunError> {
    let cp = crate::io::checkpoint::Checkpoint {
        format_version: crate::io::checkpoint::FORMAT_VERSION,
        scene_file: scene.file.clone(),
        scene_text: scene.text.clone(),
        engine: engine.label(),
        state,
    };
    series.flush()?;
    crate::io::checkpoint::write(dir, &cp)?;
    Ok(())
}

/// Why an observation stopped the run.
enum Fault {
    Engine(EngineError),
    Output(OutputError),
}

/// One output step: a `series.csv` row, and the snapshots the scene asks for. Returns the energies.
fn observe(
    scene: &Scene,
    dir: &std::path::Path,
    engine: &mut dyn Engine,
    k: u64,
    series: &mut Series,
) -> Result<crate::engine::Energies, Fault> {
    let o = &scene.output;
    let snapshot = o.snapshots || k == scene.steps;
    let rows =
        snapshot || o.vtk || o.lammps || !o.regions.is_empty() || o.contacts || o.heap.is_some();
    let obs = engine.observe(rows).map_err(Fault::Engine)?;
    let contacts = if !scene.walls.is_empty() || !scene.meshes.is_empty() || o.needs_pair_contacts()
    {
        engine.contacts().map_err(Fault::Engine)?
    } else {
        Vec::new()
    };
    let extras = output::series_extras(scene, &obs, &contacts, series);
    series.push(obs.time, obs.step, &obs.energies, &obs.stats, &extras);
    let out = |r: Result<PathBuf, OutputError>| r.map(|_| ()).map_err(Fault::Output);
    if snapshot {
        out(output::write_snapshot(dir, scene, &obs))?;
    }
    if o.lammps {
        out(output::write_lammps_dump(dir, scene, &obs))?;
    }
    if o.contacts {
        out(output::write_contacts(dir, obs.step, &contacts))?;
    }
    if o.vtk {
        out(crate::io::vtk::write_snapshot(dir, scene, &obs))?;
        if !scene.walls.is_empty() {
            let forces: Vec<crate::Vec3> = extras[..3 * scene.walls.len()]
                .chunks(3)
                .map(|f| crate::Vec3::new(f[0], f[1], f[2]))
                .collect();
            out(crate::io::vtk::write_walls(
                dir, scene, obs.step, &obs.walls, &forces,
            ))?;
        }
        if !scene.meshes.is_empty() {
            // The mesh forces follow the walls' in series.csv: 6 values a mesh (force, displacement).
            let base = 3 * scene.walls.len();
            let forces: Vec<crate::Vec3> = (0..scene.meshes.len())
                .map(|m| {
                    let f = &extras[base + 6 * m..base + 6 * m + 3];
                    crate::Vec3::new(f[0], f[1], f[2])
                })
                .collect();
            out(crate::io::vtk::write_meshes(dir, scene, &obs, &forces))?;
        }
        if o.contacts {
            out(crate::io::vtk::write_contacts(dir, &obs, &contacts))?;
        }
    }
    Ok(obs.energies)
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
