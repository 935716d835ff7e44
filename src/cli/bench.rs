//! `wgdem bench`: the standard benchmark scene of ../shared/bench (the same input LAMMPS runs), settled, then timed.
use crate::cpu::CpuEngine;
use crate::engine::Engine;
use crate::engine::EngineState;
use crate::gpu::{GpuContext, GpuEngine};
use crate::io::checkpoint;
use crate::scene::{self, Scene};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What one benchmark size measured.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BenchResult {
    pub backend: String,
    /// "full" (the standard scene), "frictionless" (the same with friction 0: the engines carry no shear history
    /// and sum no moments), "frictionless-unspecialised" (that scene on engines built with every feature on), or
    /// "discs" (the 2D analogue of the standard scene).
    pub model: String,
    pub n: usize,
    pub threads: usize,
    pub settle_steps: u64,
    /// The engine the bed was settled on, "cpu" or "gpu" (`--settle-on`; absent in older output: the case's own).
    #[serde(default)]
    pub settled_on: String,
    pub timed_steps: u64,
    pub repeats: usize,
    /// The Verlet skin of the neighbour lists [m] (the scene's 0.1 d unless `--skin` says otherwise).
    pub skin: f64,
    /// Median over the repeats, and every repeat.
    pub particle_steps_per_s: f64,
    pub repeat_rates: Vec<f64>,
    /// Sphere–sphere plus sphere–wall contacts per sphere, counted twice per sphere pair (coordination).
    pub contacts_per_sphere: f64,
    /// Neighbour-list rebuilds during the timed steps (all repeats).
    pub neighbour_rebuilds: u64,
    pub memory_bytes_per_sphere: f64,
    /// Linux: the process's peak resident set during this case (from before its scene was built to the end) per
    /// sphere: what the counted memory leaves out (the scene, transient copies, the allocator's slack).
    pub peak_resident_bytes_per_sphere: Option<f64>,
    /// GPU only: compute dispatches per step.
    pub dispatches_per_step: Option<u32>,
    /// GPU only: bytes moved per particle-step, counted from every kernel's buffer accesses (`gpu::traffic`),
    /// and the floor (state read and written once, list entries and histories once).
    pub bytes_per_particle_step: Option<f64>,
    pub traffic_floor_per_particle_step: Option<f64>,
    /// GPU only: the counted bytes of each kernel per particle-step.
    pub traffic_by_kernel: Vec<(String, f64)>,
    /// GPU adapters with timestamp queries: each kernel's time [ns per step], stamped over `profiled_steps` steps
    /// after the timed ones, each kernel in a compute pass of its own.
    pub kernel_ns_per_step: Vec<(String, f64)>,
    pub profiled_steps: u32,
}

/// The lattice of the standard scene for N spheres: 25 layers, nx x ny columns (10k = 20 x 20, 100k = 50 x 80,
/// 1M = 200 x 200; other sizes square).
pub fn lattice_for(n: usize) -> [usize; 3] {
    match n {
        10_000 => [20, 20, 25],
        100_000 => [50, 80, 25],
        1_000_000 => [200, 200, 25],
        _ => {
            let side = ((n as f64 / 25.0).sqrt().round() as usize).max(1);
            [side, side, 25]
        }
    }
}

/// The standard scene's material (../shared/bench/README.md: LAMMPS gran/hooke/history's parameters).
const GLASS: &str = r#"[[materials]]
name = "glass"
density = 2500.0
model = "linear"
kn = 100.0
ks = 28.571428571428573
friction = 0.5
damping_ratio_normal = 0.215454
damping_ratio_shear = 0.201532
"#;

/// The standard benchmark scene (../shared/bench/README.md) as scene-file text.
pub fn scene_text(counts: [usize; 3], steps: u64) -> String {
    let a = 1.2e-3;
    let [nx, ny, nz] = counts;
    format!(
        r#"# The standard benchmark scene of ../shared/bench/README.md, {n} spheres.
[simulation]
steps = {steps}
dt = 4.576456e-5
gravity = [0.0, 0.0, -9.81]

{GLASS}
[[particles.lattice]]
origin = [0.0, 0.0, 0.0]
counts = [{nx}, {ny}, {nz}]
spacing = {a:e}
radius = 0.5e-3
jitter = 0.05e-3
seed = 12345
material = "glass"

[[walls.box]]
min = [0.0, 0.0, 0.0]
max = [{x:e}, {y:e}, {z:e}]
material = "glass"

[output]
formats = []
"#,
        n = nx * ny * nz,
        x = nx as f64 * a,
        y = ny as f64 * a,
        z = 2.0 * nz as f64 * a,
    )
}

/// The standard scene's 2D analogue for about `n` discs (`--model discs`): the same material, lattice spacing,
/// jitter, step and protocol; discs of thickness d in the x-y plane, 25 layers of n / 25 columns, gravity along
/// -y, the rectangle [0, nx a] x [0, 50 a].
pub fn disc_scene_text(n: usize, steps: u64) -> String {
    let a = 1.2e-3;
    let nx = (n / 25).max(1);
    format!(
        r#"# The 2D analogue of the standard benchmark scene, {count} discs.
[simulation]
dimension = 2
thickness = 1.0e-3
steps = {steps}
dt = 4.576456e-5
gravity = [0.0, -9.81, 0.0]

{GLASS}
[[particles.lattice]]
origin = [0.0, 0.0, 0.0]
counts = [{nx}, 25, 1]
spacing = {a:e}
radius = 0.5e-3
jitter = 0.05e-3
seed = 12345
material = "glass"

[[walls.box]]
min = [0.0, 0.0, -1.0]
max = [{x:e}, {y:e}, 1.0]
material = "glass"

[output]
formats = []
"#,
        count = nx * 25,
        x = nx as f64 * a,
        y = 50.0 * a,
    )
}

/// The standard scene for about `n` spheres.
pub fn scene(n: usize) -> Result<Scene, String> {
    case_scene(n, Model::Full, None)
}

/// Which physics a benchmark runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Model {
    /// The standard scene.
    Full,
    /// Friction 0: specialised engines (no shear history, no moments).
    Frictionless,
    /// Friction 0 on engines built with every feature on.
    FrictionlessUnspecialised,
    /// The standard scene's 2D analogue (`disc_scene_text`): cost per disc against cost per sphere.
    Discs,
}

impl Model {
    pub fn name(&self) -> &'static str {
        match self {
            Model::Full => "full",
            Model::Frictionless => "frictionless",
            Model::FrictionlessUnspecialised => "frictionless-unspecialised",
            Model::Discs => "discs",
        }
    }
}

/// The standard scene without friction: the engines then carry no shear history and sum no moments.
pub fn frictionless_scene(n: usize) -> Result<Scene, String> {
    case_scene(n, Model::Frictionless, None)
}

/// The protocol's timed steps: 2000 (10k), 1000 (100k), 200 (1M); in between by N.
pub fn default_steps(n: usize) -> u64 {
    if n <= 10_000 {
        2000
    } else if n <= 100_000 {
        1000
    } else {
        200
    }
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() { 0.0 } else { s[s.len() / 2] }
}

/// How a size is measured: settled for `settle` steps from the lattice, warmed up, then `repeats` runs of `steps`
/// timed steps; `skin` replaces the scene's Verlet skin.
#[derive(Clone, Debug)]
pub struct Protocol {
    pub settle: u64,
    pub steps: u64,
    pub repeats: usize,
    pub skin: Option<f64>,
    /// A folder that keeps the settled beds (`--settled`): each case's bed in a checkpoint of its own
    /// (`settled_dir`), reused where it is there, continued where it is part-settled, written where it is not.
    pub settled: Option<PathBuf>,
    /// Settle a GPU case's bed on the CPU reference (its bed kept as the CPU case's), then time the GPU engine
    /// resumed from it (`--settle-on cpu`): both backends timed on the same bed, and a large bed settled at the
    /// CPU's speed.
    pub settle_on_cpu: bool,
}

/// The folder under `root` that keeps the settled bed of one case (model, N as asked for, backend).
pub fn settled_dir(root: &Path, model: Model, n: usize, gpu: bool) -> PathBuf {
    root.join(format!(
        "{}-{n}-{}",
        model.name(),
        if gpu { "gpu" } else { "cpu" }
    ))
}

/// The scene file text of a case, with the skin where `--skin` replaces the scene's, and the file name it goes by.
fn case_text(n: usize, model: Model, skin: Option<f64>) -> (String, &'static str) {
    let (mut text, file) = match model {
        Model::Full => (scene_text(lattice_for(n), 1), "bench.toml"),
        Model::Discs => (disc_scene_text(n, 1), "bench_discs.toml"),
        Model::Frictionless | Model::FrictionlessUnspecialised => (
            scene_text(lattice_for(n), 1).replace("friction = 0.5", "friction = 0.0"),
            "bench_frictionless.toml",
        ),
    };
    if let Some(k) = skin {
        text = text.replacen(
            "[simulation]\n",
            &format!("[simulation]\nneighbour_skin = {k:e}\n"),
            1,
        );
    }
    (text, file)
}

/// The scene of a case.
fn case_scene(n: usize, model: Model, skin: Option<f64>) -> Result<Scene, String> {
    let (text, file) = case_text(n, model, skin);
    scene::parse(&text, Path::new(file)).map_err(|e| e.to_string())
}

/// What `--settled` found for a case: the step its bed had reached (0 where there was none).
fn restore_settled(
    dir: &Path,
    text: &str,
    gpu: bool,
    settle: u64,
    engine: &mut Box<dyn Engine>,
) -> Result<u64, String> {
    if !checkpoint::path_in(dir).exists() {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("--settled: cannot create {}: {e}", dir.display()))?;
        return Ok(0);
    }
    let cp = checkpoint::read(dir).map_err(|e| e.to_string())?;
    let path = checkpoint::path_in(dir);
    if cp.scene_text != text {
        return Err(format!(
            "{}: the bed there is of another scene than this case's (its N, model or skin differ); remove it or \
             name another --settled folder",
            path.display()
        ));
    }
    if matches!(cp.state, EngineState::Gpu(_)) != gpu {
        return Err(format!(
            "{}: the bed there was written by the {} engine, this case runs on the {}",
            path.display(),
            if gpu { "cpu" } else { "gpu" },
            if gpu { "gpu" } else { "cpu" }
        ));
    }
    let step = cp.state.step();
    if step > settle {
        return Err(format!(
            "{}: the bed there has settled {step} steps, more than --settle {settle}",
            path.display()
        ));
    }
    engine
        .restore_state(&cp.state)
        .map_err(|m| format!("{}: {m}", path.display()))?;
    Ok(step)
}

/// Keep a case's bed at the engine's step in its `--settled` folder.
fn keep_settled(
    dir: &Path,
    text: &str,
    file: &str,
    engine: &mut Box<dyn Engine>,
) -> Result<(), String> {
    let state = engine.save_state().map_err(|e| e.to_string())?;
    let cp = checkpoint::Checkpoint {
        format_version: checkpoint::FORMAT_VERSION,
        scene_file: PathBuf::from(file),
        scene_text: text.to_string(),
        engine: engine.label(),
        state,
    };
    checkpoint::write(dir, &cp).map_err(|e| e.to_string())
}

/// Linux: start the peak resident set (`VmHWM`) again from the present one (`/proc/self/clear_refs`, 5).
fn reset_peak_resident() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// Linux: the peak resident set since the last reset [B] (`VmHWM` of `/proc/self/status`); None elsewhere.
fn peak_resident_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))?
        .trim()
        .strip_suffix("kB")?
        .trim()
        .parse::<u64>()
        .ok()?;
    Some(kb * 1024)
}

/// While settling with `--settled`, the bed is written again after this much wall time (and at the end).
const KEEP_EVERY_S: f64 = 600.0;

/// Settle a case's bed for `settle` steps on `engine`: from the lattice, or on from the bed kept in `kept`
/// (`--settled`), which is written at the end, every KEEP_EVERY_S and when interrupted.
fn settle_bed(
    engine: &mut Box<dyn Engine>,
    kept: Option<&Path>,
    text: &str,
    file: &str,
    gpu: bool,
    settle: u64,
    n: usize,
) -> Result<(), String> {
    let from = match kept {
        Some(dir) => restore_settled(dir, text, gpu, settle, engine)?,
        None => 0,
    };
    eprintln!(
        "N = {n}: settling {} steps{}",
        settle - from,
        if from > 0 {
            format!(" from the bed kept at step {from}")
        } else {
            String::new()
        }
    );
    // Where the beds are kept, an interrupted settling keeps its bed, and a long one keeps it every KEEP_EVERY_S.
    let mut last = Instant::now();
    for k in from..settle {
        if crate::cli::run::take_stop_request() {
            let Some(dir) = kept else {
                return Err(format!("interrupted while benchmarking N = {n}"));
            };
            keep_settled(dir, text, file, engine)?;
            return Err(format!(
                "interrupted while settling N = {n}: the bed at step {k} is in {}; the same command continues \
                 from it",
                dir.display()
            ));
        }
        engine.step_one().map_err(|e| e.to_string())?;
        engine.step_two();
        if let Some(dir) = kept
            && last.elapsed().as_secs_f64() > KEEP_EVERY_S
        {
            keep_settled(dir, text, file, engine)?;
            last = Instant::now();
        }
    }
    if let Some(dir) = kept
        && from < settle
    {
        keep_settled(dir, text, file, engine)?;
    }
    Ok(())
}

/// Settle, warm up, then time one case.
pub fn run(n: usize, gpu: bool, model: Model, protocol: &Protocol) -> Result<BenchResult, String> {
    let Protocol {
        settle,
        steps,
        repeats,
        skin,
        ref settled,
        settle_on_cpu,
    } = *protocol;
    if let Some(k) = skin
        && !(k.is_finite() && k >= 0.0)
    {
        return Err(format!("--skin {k}: must be a length of at least 0 m"));
    }
    let asked = n;
    reset_peak_resident();
    let (text, file) = case_text(n, model, skin);
    let scene = scene::parse(&text, Path::new(file)).map_err(|e| e.to_string())?;
    let general = model == Model::FrictionlessUnspecialised;
    let n = scene.spheres.len();
    let threads = rayon::current_num_threads();
    let reference = || {
        crate::cpu::renumber::engine_for(
            &scene,
            if general {
                CpuEngine::unspecialised
            } else {
                CpuEngine::new
            },
        )
    };
    let (mut engine, backend, dispatches): (Box<dyn Engine>, String, Option<u32>) = if gpu {
        let ctx = GpuContext::new().map_err(|e| e.to_string())?;
        let features = if general {
            crate::gpu::shader::Features::ALL
        } else {
            crate::gpu::shader::Features::of(&scene)
        };
        let e = GpuEngine::with_options(&scene, ctx, None, features).map_err(|e| e.to_string())?;
        let d = e.dispatches_per_step();
        let label = e.label();
        (Box::new(e), label, Some(d))
    } else {
        (reference(), format!("cpu ({threads} threads)"), None)
    };
    // A GPU case settled on the CPU: the reference engine that settles its bed.
    let on_cpu = gpu && settle_on_cpu;
    let settler = on_cpu.then(reference);
    // The engines hold what they need: the scene goes before the bed's contact lists grow.
    let scene_skin = scene.skin;
    drop(scene);
    let full = |e: &mut Box<dyn Engine>, k: u64| -> Result<(), String> {
        for _ in 0..k {
            if crate::cli::run::take_stop_request() {
                return Err(format!("interrupted while benchmarking N = {n}"));
            }
            e.step_one().map_err(|e| e.to_string())?;
            e.step_two();
        }
        Ok(())
    };
    // Observations announced: the steps keep only what a run keeps between its outputs.
    engine.observe_only_announced().map_err(|e| e.to_string())?;
    let started = Instant::now();
    match settler {
        Some(mut cpu) => {
            cpu.observe_only_announced().map_err(|e| e.to_string())?;
            let kept = settled
                .as_ref()
                .map(|r| settled_dir(r, model, asked, false));
            settle_bed(&mut cpu, kept.as_deref(), &text, file, false, settle, n)?;
            let state = cpu.save_state().map_err(|e| e.to_string())?;
            // The reference engine's memory goes before the GPU engine takes the state.
            drop(cpu);
            engine
                .restore_state(&state)
                .map_err(|m| format!("N = {n}: the GPU engine cannot resume the CPU's bed: {m}"))?;
        }
        None => {
            let kept = settled.as_ref().map(|r| settled_dir(r, model, asked, gpu));
            settle_bed(&mut engine, kept.as_deref(), &text, file, gpu, settle, n)?;
        }
    }
    eprintln!(
        "N = {n}: settled in {:.0} s; warming up {} steps, then timing {} x {steps}",
        started.elapsed().as_secs_f64(),
        (steps / 10).max(1),
        repeats.max(1)
    );
    full(&mut engine, (steps / 10).max(1))?;
    engine.observe_next_step();
    engine.step_one().map_err(|e| e.to_string())?;
    // The mean coordination from the contact counts, without the rows (104 B a sphere).
    let stats = engine.observe(false).map_err(|e| e.to_string())?.stats;
    let coordination = (stats.contacts + stats.sphere_contacts) as f64 / n as f64;
    engine.step_two();
    let rebuilds_before = engine.neighbour_builds();
    let mut rates = Vec::new();
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        full(&mut engine, steps)?;
        // Wait for the device: an observation reads back.
        engine.observe_next_step();
        engine.step_one().map_err(|e| e.to_string())?;
        engine.observe(false).map_err(|e| e.to_string())?;
        engine.step_two();
        rates.push(n as f64 * (steps + 1) as f64 / t.elapsed().as_secs_f64());
    }
    let rebuilds = engine.neighbour_builds() - rebuilds_before;
    let builds_per_step = rebuilds as f64 / (repeats.max(1) as u64 * (steps + 1)) as f64;
    // After the run, so that grown contact lists count.
    let memory = engine.memory_bytes() as f64 / n as f64;
    let peak_resident = peak_resident_bytes().map(|b| b as f64 / n as f64);
    let profiled_steps = steps.clamp(1, 100) as u32;
    let kernel_ns_per_step = if gpu {
        engine
            .stage_times(profiled_steps)
            .map_err(|e| e.to_string())?
            .unwrap_or_default()
    } else {
        Vec::new()
    };
    let mut traffic = (None, None, Vec::new());
    if gpu {
        // The traffic of an unobserved step, counted from an observed one (its diagnostics).
        engine.observe_next_step();
        engine.step_one().map_err(|e| e.to_string())?;
        if let Some((kernels, floor)) = engine.traffic(builds_per_step) {
            let per = |b: u64| b as f64 / n as f64;
            let total: u64 = kernels.iter().map(|k| k.read + k.write).sum();
            traffic = (
                Some(per(total)),
                Some(per(floor)),
                kernels
                    .iter()
                    .map(|k| (k.kernel.to_string(), per(k.read + k.write)))
                    .collect(),
            );
        }
    }
    Ok(BenchResult {
        backend,
        model: model.name().into(),
        n,
        threads,
        settle_steps: settle,
        settled_on: if gpu && !on_cpu { "gpu" } else { "cpu" }.into(),
        timed_steps: steps,
        repeats: repeats.max(1),
        skin: scene_skin,
        particle_steps_per_s: median(&rates),
        repeat_rates: rates,
        contacts_per_sphere: coordination,
        neighbour_rebuilds: rebuilds,
        memory_bytes_per_sphere: memory,
        peak_resident_bytes_per_sphere: peak_resident,
        dispatches_per_step: dispatches,
        bytes_per_particle_step: traffic.0,
        traffic_floor_per_particle_step: traffic.1,
        traffic_by_kernel: traffic.2,
        profiled_steps: if kernel_ns_per_step.is_empty() {
            0
        } else {
            profiled_steps
        },
        kernel_ns_per_step,
    })
}

/// The table `wgdem bench` prints.
pub fn table(results: &[BenchResult]) -> String {
    let mut out = format!(
        "{:<44} {:<12} {:>9} {:>7} {:>14} {:>10} {:>9} {:>10} {:>10} {:>10} {:>10} {:>10}\n",
        "backend",
        "model",
        "N",
        "steps",
        "particle-st/s",
        "contacts",
        "rebuilds",
        "B/sphere",
        "peak RSS/s",
        "dispatch",
        "B/p-step",
        "floor"
    );
    let opt = |x: Option<f64>| x.map(|v| format!("{v:.0}")).unwrap_or_else(|| "-".into());
    for r in results {
        out += &format!(
            "{:<44} {:<12} {:>9} {:>7} {:>14.4e} {:>10.3} {:>9} {:>10.0} {:>10} {:>10} {:>10} {:>10}\n",
            r.backend,
            r.model,
            r.n,
            r.timed_steps,
            r.particle_steps_per_s,
            r.contacts_per_sphere,
            r.neighbour_rebuilds,
            r.memory_bytes_per_sphere,
            opt(r.peak_resident_bytes_per_sphere),
            r.dispatches_per_step
                .map(|d| d.to_string())
                .unwrap_or_else(|| "-".into()),
            opt(r.bytes_per_particle_step),
            opt(r.traffic_floor_per_particle_step)
        );
    }
    for r in results.iter().filter(|r| !r.kernel_ns_per_step.is_empty()) {
        let total: f64 = r.kernel_ns_per_step.iter().map(|k| k.1).sum();
        out += &format!(
            "\nGPU time per kernel, {} {} N = {} (timestamps over {} steps; {:.1} us per step in kernels):\n",
            r.backend,
            r.model,
            r.n,
            r.profiled_steps,
            total / 1e3
        );
        for (name, ns) in &r.kernel_ns_per_step {
            out += &format!(
                "  {name:<22} {:>10.1} us  {:>5.1} %  {:>8.2} ns per sphere\n",
                ns / 1e3,
                100.0 * ns / total.max(f64::MIN_POSITIVE),
                ns / r.n as f64
            );
        }
    }
    out
}

/// The CSV `wgdem bench` writes.
pub fn csv(results: &[BenchResult]) -> String {
    let mut out = String::from(
        "backend,model,n,threads,settle_steps,timed_steps,repeats,skin,particle_steps_per_s,contacts_per_sphere,neighbour_rebuilds,memory_bytes_per_sphere,dispatches_per_step,bytes_per_particle_step,traffic_floor_per_particle_step,kernel_ns_per_step,peak_resident_bytes_per_sphere,settled_on\n",
    );
    for r in results {
        out += &format!(
            "\"{}\",{},{},{},{},{},{},{:e},{:e},{},{},{},{},{},{},\"{}\",{},{}\n",
            r.backend,
            r.model,
            r.n,
            r.threads,
            r.settle_steps,
            r.timed_steps,
            r.repeats,
            r.skin,
            r.particle_steps_per_s,
            r.contacts_per_sphere,
            r.neighbour_rebuilds,
            r.memory_bytes_per_sphere,
            r.dispatches_per_step
                .map(|d| d.to_string())
                .unwrap_or_default(),
            r.bytes_per_particle_step
                .map(|d| format!("{d:.1}"))
                .unwrap_or_default(),
            r.traffic_floor_per_particle_step
                .map(|d| format!("{d:.1}"))
                .unwrap_or_default(),
            r.kernel_ns_per_step
                .iter()
                .map(|(k, ns)| format!("{k}={ns:.0}"))
                .collect::<Vec<_>>()
                .join(";"),
            r.peak_resident_bytes_per_sphere
                .map(|d| format!("{d:.0}"))
                .unwrap_or_default(),
            r.settled_on
        );
    }
    out
}

/// One point of a scaling plot: a measured case, as a `BenchResult` or a row of the bench CSV holds it.
#[derive(Clone, Debug, PartialEq)]
pub struct ScalingPoint {
    pub backend: String,
    pub model: String,
    pub n: usize,
    pub particle_steps_per_s: f64,
}

impl From<&BenchResult> for ScalingPoint {
    fn from(r: &BenchResult) -> Self {
        ScalingPoint {
            backend: r.backend.clone(),
            model: r.model.clone(),
            n: r.n,
            particle_steps_per_s: r.particle_steps_per_s,
        }
    }
}

/// The cases of a CSV that `wgdem bench` wrote, or of the JSON `bench --json` printed (a `.json` file), as scaling
/// points (`wgdem plot-scaling`: sizes measured in runs of their own drawn together). A missing column, or a value
/// that is not a measurement, is named with its line (CSV) or case (JSON).
pub fn read_scaling_points(path: &Path) -> Result<Vec<ScalingPoint>, String> {
    let file = path.display();
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    {
        let reader = std::fs::File::open(path)
            .map(std::io::BufReader::new)
            .map_err(|e| format!("{file}: cannot read the bench JSON: {e}"))?;
        let cases: Vec<BenchResult> = serde_json::from_reader(reader)
            .map_err(|e| format!("{file}: not the JSON `wgdem bench --json` prints: {e}"))?;
        if cases.is_empty() {
            return Err(format!("{file}: no measured cases"));
        }
        return cases
            .iter()
            .enumerate()
            .map(|(k, r)| {
                if r.n == 0 || r.threads == 0 {
                    Err(format!(
                        "{file}: case {k}: n = {}, threads = {}: not a case `bench` measures",
                        r.n, r.threads
                    ))
                } else if !(r.particle_steps_per_s.is_finite() && r.particle_steps_per_s > 0.0) {
                    Err(format!(
                        "{file}: case {k}: particle_steps_per_s = {}: not a positive number",
                        r.particle_steps_per_s
                    ))
                } else {
                    Ok(ScalingPoint::from(r))
                }
            })
            .collect();
    }
    let mut reader = csv::Reader::from_path(path)
        .map_err(|e| format!("{file}: cannot read the bench CSV: {e}"))?;
    let headers = reader
        .headers()
        .map_err(|e| format!("{file}: cannot read the bench CSV's header: {e}"))?
        .clone();
    let column = |name: &str| {
        headers.iter().position(|h| h == name).ok_or_else(|| {
            format!("{file}: no column \"{name}\": not a CSV written by `wgdem bench`")
        })
    };
    let [backend, model, n, rate] = ["backend", "model", "n", "particle_steps_per_s"].map(column);
    let (backend, model, n, rate) = (backend?, model?, n?, rate?);
    let mut points = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| format!("{file}: {e}"))?;
        let line = record.position().map_or(0, |p| p.line());
        let field = |k: usize, name: &str| {
            record
                .get(k)
                .ok_or_else(|| format!("{file}: line {line}: no value in column \"{name}\""))
        };
        let whole = |k: usize, name: &str| {
            let v = field(k, name)?;
            match v.trim().parse::<usize>() {
                Ok(x) if x > 0 => Ok(x),
                _ => Err(format!(
                    "{file}: line {line}: {name} = \"{v}\": not a positive whole number"
                )),
            }
        };
        let r = field(rate, "particle_steps_per_s")?;
        let particle_steps_per_s = match r.trim().parse::<f64>() {
            Ok(x) if x.is_finite() && x > 0.0 => x,
            _ => {
                return Err(format!(
                    "{file}: line {line}: particle_steps_per_s = \"{r}\": not a positive number"
                ));
            }
        };
        points.push(ScalingPoint {
            backend: field(backend, "backend")?.to_string(),
            model: field(model, "model")?.to_string(),
            n: whole(n, "n")?,
            particle_steps_per_s,
        });
    }
    if points.is_empty() {
        return Err(format!("{file}: no measured rows"));
    }
    Ok(points)
}

/// The scaling plot (`wgdem bench --plot FILE`, `wgdem plot-scaling`): wall-clock time per particle-step against N,
/// log-log, one line per backend (the CPU's label names its threads) and model, with a ±30 % band about each line's
/// median (the issue's flatness target).
pub fn plot_scaling(points: &[ScalingPoint], path: &std::path::Path) -> Result<(), String> {
    use plotters::prelude::*;
    let colours = [BLUE, RED, GREEN, MAGENTA, BLACK, CYAN];
    let mut lines: Vec<crate::io::plot::LogLine> = Vec::new();
    for r in points.iter().filter(|r| r.particle_steps_per_s > 0.0) {
        let label = format!("{} {}", r.backend, r.model);
        let point = (r.n as f64, 1e9 / r.particle_steps_per_s);
        match lines.iter_mut().find(|l| l.label == label) {
            Some(l) => l.points.push(point),
            None => lines.push(crate::io::plot::LogLine {
                label,
                colour: colours[lines.len() % colours.len()],
                points: vec![point],
                tags: Vec::new(),
                band: None,
            }),
        }
    }
    for l in &mut lines {
        l.points.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mid = median(&l.points.iter().map(|p| p.1).collect::<Vec<_>>());
        l.band = Some((0.7 * mid, 1.3 * mid));
    }
    crate::io::plot::log_log(
        path,
        "time per particle-step against N (band: median ±30 %)",
        ("spheres N", "ns per particle-step"),
        (|v| format!("{v:.0e}"), |v| format!("{v:.0}")),
        ((2.0, 2.0, 2.0), SeriesLabelPosition::UpperRight),
        &lines,
    )
}
