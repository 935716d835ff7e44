//! `wgdem bench`: the standard benchmark scene of ../shared/bench (the same input LAMMPS runs), settled, then timed.
use crate::cpu::CpuEngine;
use crate::engine::Engine;
use crate::gpu::{GpuContext, GpuEngine};
use crate::scene::{self, Scene};
use serde::Serialize;
use std::time::Instant;

/// What one benchmark size measured.
#[derive(Clone, Debug, Serialize)]
pub struct BenchResult {
    pub backend: String,
    /// "full" (the standard scene), "frictionless" (the same with friction 0: the engines carry no shear history
    /// and sum no moments), "frictionless-unspecialised" (that scene on engines built with every feature on), or
    /// "discs" (the 2D analogue of the standard scene).
    pub model: String,
    pub n: usize,
    pub threads: usize,
    pub settle_steps: u64,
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
    let text = scene_text(lattice_for(n), 1);
    scene::parse(&text, std::path::Path::new("bench.toml")).map_err(|e| e.to_string())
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
    let text = scene_text(lattice_for(n), 1).replace("friction = 0.5", "friction = 0.0");
    scene::parse(&text, std::path::Path::new("bench_frictionless.toml")).map_err(|e| e.to_string())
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

/// Settle, warm up, then time `repeats` runs of `steps` steps; `skin` replaces the scene's Verlet skin.
pub fn run(
    n: usize,
    gpu: bool,
    settle: u64,
    steps: u64,
    repeats: usize,
    model: Model,
    skin: Option<f64>,
) -> Result<BenchResult, String> {
    let mut scene = match model {
        Model::Full => scene(n)?,
        Model::Discs => scene::parse(
            &disc_scene_text(n, 1),
            std::path::Path::new("bench_discs.toml"),
        )
        .map_err(|e| e.to_string())?,
        _ => frictionless_scene(n)?,
    };
    if let Some(k) = skin {
        if !(k.is_finite() && k >= 0.0) {
            return Err(format!("--skin {k}: must be a length of at least 0 m"));
        }
        scene.skin = k;
    }
    let general = model == Model::FrictionlessUnspecialised;
    let n = scene.spheres.len();
    let threads = rayon::current_num_threads();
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
        (
            crate::cpu::renumber::engine_for(
                &scene,
                if general {
                    CpuEngine::unspecialised
                } else {
                    CpuEngine::new
                },
            ),
            format!("cpu ({threads} threads)"),
            None,
        )
    };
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
    // Observations announced: the timed steps keep only what a run keeps between its outputs.
    engine.observe_only_announced().map_err(|e| e.to_string())?;
    full(&mut engine, settle)?;
    full(&mut engine, (steps / 10).max(1))?;
    engine.observe_next_step();
    engine.step_one().map_err(|e| e.to_string())?;
    let before = engine.observe(true).map_err(|e| e.to_string())?;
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
    let coordination = before
        .spheres
        .iter()
        .map(|s| s.coordination as f64)
        .sum::<f64>()
        / n as f64;
    // After the run, so that grown contact lists count.
    let memory = engine.memory_bytes() as f64 / n as f64;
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
        timed_steps: steps,
        repeats: repeats.max(1),
        skin: scene.skin,
        particle_steps_per_s: median(&rates),
        repeat_rates: rates,
        contacts_per_sphere: coordination,
        neighbour_rebuilds: rebuilds,
        memory_bytes_per_sphere: memory,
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
        "{:<44} {:<12} {:>9} {:>7} {:>14} {:>10} {:>9} {:>10} {:>10} {:>10} {:>10}\n",
        "backend",
        "model",
        "N",
        "steps",
        "particle-st/s",
        "contacts",
        "rebuilds",
        "B/sphere",
        "dispatch",
        "B/p-step",
        "floor"
    );
    let opt = |x: Option<f64>| x.map(|v| format!("{v:.0}")).unwrap_or_else(|| "-".into());
    for r in results {
        out += &format!(
            "{:<44} {:<12} {:>9} {:>7} {:>14.4e} {:>10.3} {:>9} {:>10.0} {:>10} {:>10} {:>10}\n",
            r.backend,
            r.model,
            r.n,
            r.timed_steps,
            r.particle_steps_per_s,
            r.contacts_per_sphere,
            r.neighbour_rebuilds,
            r.memory_bytes_per_sphere,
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
        "backend,model,n,threads,settle_steps,timed_steps,repeats,skin,particle_steps_per_s,contacts_per_sphere,neighbour_rebuilds,memory_bytes_per_sphere,dispatches_per_step,bytes_per_particle_step,traffic_floor_per_particle_step,kernel_ns_per_step\n",
    );
    for r in results {
        out += &format!(
            "\"{}\",{},{},{},{},{},{},{:e},{:e},{},{},{},{},{},{},\"{}\"\n",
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
                .join(";")
        );
    }
    out
}

/// The scaling plot (`wgdem bench --plot FILE`): wall-clock time per particle-step against N, log-log, one line
/// per backend and model, with a ±30 % band about each line's median (the issue's flatness target).
pub fn plot_scaling(results: &[BenchResult], path: &std::path::Path) -> Result<(), String> {
    use plotters::prelude::*;
    let colours = [BLUE, RED, GREEN, MAGENTA, BLACK, CYAN];
    let mut lines: Vec<crate::io::plot::LogLine> = Vec::new();
    for r in results.iter().filter(|r| r.particle_steps_per_s > 0.0) {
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
