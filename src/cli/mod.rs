//! The `wgdem` command: `run` a scene, `check` it without running, `resume` a run, `render` its snapshots, `info`
//! about the GPU, `bench` the standard scene.
pub mod bench;
pub mod render;
pub mod run;
pub mod tradeoff;

use crate::cpu;
use crate::physics::material::MaterialModel;
use crate::scene::{self, Backend, Scene};
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "wgdem",
    version,
    about = "Ball-type discrete element method (PFC-style spheres)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene and write series.csv, particle snapshots and summary.json.
    Run {
        scene: PathBuf,
        /// Engine: auto (the GPU on a hardware adapter, else the CPU), cpu or gpu [default: the scene's backend].
        #[arg(long)]
        backend: Option<String>,
        /// Output directory (default: the scene's output.dir, else out/<scene name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write into an existing, non-empty output directory.
        #[arg(long)]
        force: bool,
        /// Write DIR/checkpoint.json every this many steps (CPU engine); `wgdem resume DIR` continues from it.
        #[arg(long)]
        checkpoint_every: Option<u64>,
        /// Float type of the GPU kernels: f32 (default) or f64 (needs an adapter with SHADER_F64, such as
        /// lavapipe; the CPU engine is always f64).
        #[arg(long, default_value = "f32")]
        precision: String,
    },
    /// Continue a run from the checkpoint.json in its output directory.
    Resume { dir: PathBuf },
    /// Validate a scene and print what a run would do; refuse it, as a run would, where it does not fit the
    /// engine (the GPU adapter's limits with --backend gpu, else the machine's memory).
    Check {
        scene: PathBuf,
        /// The engine to check it against: cpu (default) or gpu.
        #[arg(long)]
        backend: Option<String>,
        /// Float type of the GPU kernels: f32 (default) or f64.
        #[arg(long, default_value = "f32")]
        precision: String,
    },
    /// Print the GPU adapter, its limits and optional features.
    Info,
    /// Measure accuracy against cost on a scene: time step, precision (f64 CPU, f32 GPU, f64 GPU where the
    /// adapter has SHADER_F64), neighbour skin, contact model (linear against Hertz–Mindlin); writes
    /// tradeoff.csv and tradeoff.png.
    Tradeoff {
        scene: PathBuf,
        /// Output directory [default: out/<scene name>-tradeoff].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Skip the GPU rows.
        #[arg(long)]
        no_gpu: bool,
    },
    /// Draw a run's particle snapshots to PNG (headless, wgpu): the last one, --step N, or --every one.
    Render {
        /// A run's output directory, or one particles_NNNNNN.csv.
        path: PathBuf,
        #[arg(long)]
        step: Option<u64>,
        /// Draw every snapshot (a frame sequence, particles_NNNNNN.png).
        #[arg(long)]
        every: bool,
        /// The picture (one snapshot) or the folder of frames [default: beside the snapshots].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Camera position x,y,z [default: the scene's render.eye, else framing every sphere].
        #[arg(long)]
        eye: Option<String>,
        /// Point looked at, x,y,z.
        #[arg(long)]
        target: Option<String>,
        /// Up direction, x,y,z [default: 0,0,1].
        #[arg(long)]
        up: Option<String>,
        /// Vertical field of view in degrees [default: 40].
        #[arg(long)]
        fov: Option<f64>,
        #[arg(long)]
        width: Option<u32>,
        #[arg(long)]
        height: Option<u32>,
        /// speed, radius, material, coordination, force or z [default: speed].
        #[arg(long)]
        colour_by: Option<String>,
        /// The scene whose [render] table to use [default: the one summary.json names].
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Draw on the CPU even when a GPU adapter is present.
        #[arg(long)]
        cpu: bool,
    },
    /// Time the standard benchmark scene of ../shared/bench (settle, warm up, median of repeats).
    Bench {
        /// cpu, gpu, or both.
        #[arg(long, default_value = "cpu")]
        backend: String,
        /// Sphere counts, comma-separated (1e4 style allowed).
        #[arg(long, default_value = "1e4")]
        n: String,
        /// Timed steps per repeat [default: 2000 for 10k, 1000 for 100k, 200 beyond].
        #[arg(long)]
        steps: Option<u64>,
        /// Settling steps before timing.
        #[arg(long, default_value_t = 3000)]
        settle: u64,
        /// CPU threads [default: all cores].
        #[arg(long)]
        threads: Option<usize>,
        #[arg(long, default_value_t = 3)]
        repeats: usize,
        /// Print JSON instead of the table.
        #[arg(long)]
        json: bool,
        /// Where to write the CSV.
        #[arg(long, default_value = "bench.csv")]
        csv: PathBuf,
        /// full (the standard scene), frictionless (the same with friction 0), frictionless-unspecialised (that
        /// scene on engines built with every feature on), discs (the scene's 2D analogue), or all.
        #[arg(long, default_value = "full")]
        model: String,
        /// Also draw the scaling plot (time per particle-step against N, each backend and model) to this PNG.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// The neighbour lists' Verlet skin [m] instead of the scene's (0.1 d = 1e-4 m); 0 builds them every step.
        #[arg(long)]
        skin: Option<f64>,
        /// Keep each size's settled bed in a checkpoint under this folder, and start from it the next time:
        /// reused where it has settled --settle steps, continued where it has settled fewer (an interrupted or
        /// long settling goes on from where it was written: at the end, on Ctrl-C, every 10 minutes).
        #[arg(long)]
        settled: Option<PathBuf>,
        /// Settle each bed on this backend: cpu settles a GPU case's bed on the CPU reference (kept with --settled
        /// as the CPU case's bed) and times the GPU engine resumed from it; own (the default) settles each case on
        /// its own backend.
        #[arg(long, default_value = "own")]
        settle_on: String,
    },
    /// Draw the scaling plot from the CSVs that `wgdem bench` wrote (or the JSON it printed), e.g. sizes measured in
    /// runs of their own.
    PlotScaling {
        /// The bench CSVs (`bench --csv`), or saved `bench --json` output (a `.json` file).
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// The PNG to write.
        #[arg(long, default_value = "scaling.png")]
        out: PathBuf,
    },
}

/// Where `XDG_RUNTIME_DIR` is unset or not a directory (a container, a fresh login over ssh), the GL backend's EGL
/// probe prints "error: XDG_RUNTIME_DIR is invalid or not set in the environment." (once per probe) although
/// nothing is wrong. Point it at a private directory of this user's under the temporary directory instead, so
/// that a user sees only wgdem's own words. Runs first in `main`, before any thread exists (setting the
/// environment is sound only then).
fn runtime_dir_for_the_gl_probe() {
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
        let valid = std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| {
            std::path::Path::new(&d).is_absolute() && std::path::Path::new(&d).is_dir()
        });
        if valid {
            return;
        }
        let Ok(uid) = std::fs::metadata("/proc/self").map(|m| m.uid()) else {
            return;
        };
        let dir = std::env::temp_dir().join(format!("wgdem-runtime-{uid}"));
        let _ = std::fs::DirBuilder::new().mode(0o700).create(&dir);
        // Only a directory of this user's, closed to others, is used.
        let ours = std::fs::symlink_metadata(&dir)
            .is_ok_and(|m| m.is_dir() && m.uid() == uid && m.permissions().mode() & 0o077 == 0);
        if ours {
            // SAFETY: no other thread exists yet (this is the first thing `main` does), so nothing reads the
            // environment while it changes.
            unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
        }
    }
}

pub fn main() -> ExitCode {
    runtime_dir_for_the_gl_probe();
    let cli = Cli::parse();
    // Only the commands that poll for a stop catch Ctrl-C; the others end at once, as a program does.
    if matches!(
        cli.command,
        Command::Run { .. }
            | Command::Resume { .. }
            | Command::Bench { .. }
            | Command::Tradeoff { .. }
    ) {
        run::install_signal_handler();
    }
    let threads = match &cli.command {
        Command::Bench { threads, .. } => *threads,
        _ => None,
    };
    // The engines' parallel loops run on rayon's pool; the command itself runs on one of its workers, so that a
    // loop does not hand its work from this thread to the pool and wait for it (a futex wake and a sleep per loop,
    // a fifth to a quarter of a CPU step on the 2-core machine).
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .stack_size(16 << 20)
        .build_global();
    if let Err(e) = pool {
        let flag = threads.map_or(String::new(), |t| format!("--threads {t}: "));
        eprintln!("error: {flag}{e}");
        return ExitCode::FAILURE;
    }
    match rayon::scope(|_| dispatch(cli.command)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}

fn dispatch(command: Command) -> Result<(), String> {
    match command {
        Command::Render {
            path,
            step,
            every,
            out,
            eye,
            target,
            up,
            fov,
            width,
            height,
            colour_by,
            scene,
            cpu,
        } => {
            let v =
                |flag: &str, t: Option<String>| t.map(|t| render::parse_vec3(flag, &t)).transpose();
            let opts = render::RenderOptions {
                step,
                every,
                out,
                eye: v("--eye", eye).map_err(|e| e.to_string())?,
                target: v("--target", target).map_err(|e| e.to_string())?,
                up: v("--up", up).map_err(|e| e.to_string())?,
                fov,
                width,
                height,
                colour_by,
                scene,
                cpu,
            };
            let (written, note) = render::render(&path, &opts).map_err(|e| e.to_string())?;
            if let Some(note) = note {
                eprintln!("note: {note}");
            }
            for p in &written {
                println!("{}", p.display());
            }
            Ok(())
        }
        Command::Resume { dir } => {
            let opts = run::RunOptions {
                out: Some(dir.clone()),
                progress: true,
                ..Default::default()
            };
            let report = run::resume(&dir, &opts).map_err(|e| e.to_string())?;
            println!(
                "{}: resumed, {} steps done; output in {}",
                dir.display(),
                report.summary.steps_done,
                report.dir.display()
            );
            Ok(())
        }
        Command::Run {
            scene,
            backend,
            out,
            force,
            checkpoint_every,
            precision,
        } => {
            let precision = crate::gpu::shader::Precision::parse(&precision)
                .ok_or_else(|| format!("--precision {precision}: must be f32 or f64"))?;
            let backend = match backend.as_deref() {
                None => None,
                Some(b) => Some(
                    Backend::parse(b)
                        .ok_or_else(|| format!("--backend {b}: must be auto, cpu or gpu"))?,
                ),
            };
            let s = scene::load(&scene).map_err(|e| e.to_string())?;
            let opts = run::RunOptions {
                out,
                force,
                progress: true,
                backend,
                checkpoint_every,
                precision,
            };
            let report = run::run_scene(&s, &opts).map_err(|e| e.to_string())?;
            if let Some(note) = &report.note {
                eprintln!("note: {note}");
            }
            let m = &report.summary;
            println!(
                "{}: {} spheres, {} steps of {:.3e} s on {} in {:.2} s ({:.3e} particle-steps/s); output in {}",
                scene.display(),
                m.spheres,
                m.steps_done,
                m.dt,
                m.backend,
                m.wall_time_s,
                m.particle_steps_per_s,
                report.dir.display()
            );
            Ok(())
        }
        Command::Check {
            scene,
            backend,
            precision,
        } => {
            let precision = crate::gpu::shader::Precision::parse(&precision)
                .ok_or_else(|| format!("--precision {precision}: must be f32 or f64"))?;
            let s = scene::load(&scene).map_err(|e| e.to_string())?;
            print!("{}", describe(&s));
            match backend.as_deref() {
                Some("gpu") => {
                    let ctx = crate::gpu::GpuContext::new().map_err(|e| e.to_string())?;
                    let (buffer, bytes) = crate::gpu::GpuEngine::fits(&s, &ctx.limits, precision)
                        .map_err(|e| format!("{}: {e}", scene.display()))?;
                    println!(
                        "gpu          fits {}: the largest buffer, `{buffer}`, {:.1} MB of {:.1} MB a binding",
                        ctx.info.name,
                        bytes as f64 / 1e6,
                        ctx.limits.max_storage_buffer_binding_size as f64 / 1e6
                    );
                }
                None | Some("cpu") => {
                    if let Some(available) = crate::cpu::memory_available() {
                        crate::cpu::check_memory(&s, available)
                            .map_err(|e| format!("{}: {e}", scene.display()))?;
                        println!(
                            "cpu memory   fits: about {:.1} MB at the peak, of the {:.1} GB available",
                            crate::cpu::memory_needed(&s) as f64 / 1e6,
                            available as f64 / 1e9
                        );
                    }
                }
                Some(other) => return Err(format!("--backend {other}: must be cpu or gpu")),
            }
            Ok(())
        }
        Command::Bench {
            backend,
            n,
            steps,
            settle,
            threads: _, // the pool's workers (`main`)
            repeats,
            json,
            csv,
            model,
            plot,
            skin,
            settled,
            settle_on,
        } => {
            let sizes: Vec<usize> = n
                .split(',')
                .map(|w| {
                    w.trim()
                        .parse::<f64>()
                        .map(|x| x as usize)
                        .map_err(|_| format!("--n: not a number: {w}"))
                })
                .collect::<Result<_, _>>()?;
            let gpus: Vec<bool> = match backend.as_str() {
                "cpu" => vec![false],
                "gpu" => vec![true],
                "both" => vec![false, true],
                other => return Err(format!("--backend {other}: must be cpu, gpu or both")),
            };
            let settle_on_cpu = match settle_on.as_str() {
                "cpu" => true,
                "own" => false,
                other => return Err(format!("--settle-on {other}: must be cpu or own")),
            };
            use bench::Model;
            let models: Vec<Model> = match model.as_str() {
                "full" => vec![Model::Full],
                "frictionless" => vec![Model::Frictionless],
                "frictionless-unspecialised" => vec![Model::FrictionlessUnspecialised],
                "discs" => vec![Model::Discs],
                "all" => vec![
                    Model::Full,
                    Model::Frictionless,
                    Model::FrictionlessUnspecialised,
                    Model::Discs,
                ],
                other => {
                    return Err(format!(
                        "--model {other}: must be full, frictionless, frictionless-unspecialised, discs or all"
                    ));
                }
            };
            let mut results = Vec::new();
            let mut cases = Vec::new();
            for &size in &sizes {
                for &gpu in &gpus {
                    cases.extend(models.iter().map(|&m| (size, gpu, m)));
                }
            }
            let mut failure = None;
            for (size, gpu, m) in cases {
                let protocol = bench::Protocol {
                    settle,
                    steps: steps.unwrap_or_else(|| bench::default_steps(size)),
                    repeats,
                    skin,
                    settled: settled.clone(),
                    settle_on_cpu,
                };
                match bench::run(size, gpu, m, &protocol) {
                    Ok(r) => {
                        eprintln!(
                            "measured: {}, {}, N = {}: {:.4e} particle-steps/s",
                            r.backend, r.model, r.n, r.particle_steps_per_s
                        );
                        results.push(r);
                    }
                    Err(e) if results.is_empty() => return Err(e),
                    Err(e) => {
                        failure = Some(e);
                        break;
                    }
                }
            }
            // What was measured is kept, also when a later size failed or was interrupted.
            let written = crate::io::atomic_write(&csv, bench::csv(&results).as_bytes())
                .map_err(|w| w.to_string());
            if let Some(e) = failure {
                print!("{}", bench::table(&results));
                return Err(match written {
                    Ok(()) => format!(
                        "{e}; the rows measured before it ({}) are in {}",
                        results.len(),
                        csv.display()
                    ),
                    Err(w) => format!("{e}; and {w}"),
                });
            }
            written?;
            if let Some(p) = &plot {
                let points: Vec<_> = results.iter().map(bench::ScalingPoint::from).collect();
                bench::plot_scaling(&points, p)?;
                eprintln!("scaling plot: {}", p.display());
            }
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&results).map_err(|e| e.to_string())?
                );
            } else {
                print!("{}", bench::table(&results));
                eprintln!("CSV: {}", csv.display());
            }
            Ok(())
        }
        Command::PlotScaling { files, out } => {
            let mut points = Vec::new();
            for file in &files {
                points.extend(bench::read_scaling_points(file)?);
            }
            bench::plot_scaling(&points, &out)?;
            eprintln!(
                "scaling plot of {} measured cases: {}",
                points.len(),
                out.display()
            );
            Ok(())
        }
        Command::Tradeoff { scene, out, no_gpu } => {
            let s = scene::load(&scene).map_err(|e| e.to_string())?;
            let stem = scene
                .file_stem()
                .and_then(|x| x.to_str())
                .unwrap_or("scene");
            let dir = out.unwrap_or_else(|| PathBuf::from("out").join(format!("{stem}-tradeoff")));
            std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
            let (rows, notes) = tradeoff::sweep(&s, !no_gpu)?;
            crate::io::atomic_write(&dir.join("tradeoff.csv"), tradeoff::csv(&rows).as_bytes())
                .map_err(|e| e.to_string())?;
            tradeoff::plot(&rows, &dir.join("tradeoff.png"))?;
            println!(
                "{:<10} {:<40} {:>8} {:>6} {:>12} {:>10} {:>10} {:>10} {:>10} {:>10}",
                "axis",
                "engine",
                "dt/crit",
                "skin",
                "sim s/s",
                "B/sphere",
                "KE err",
                "z err",
                "phi err",
                "residual"
            );
            for r in &rows {
                println!(
                    "{:<10} {:<40} {:>8} {:>6} {:>12.3e} {:>10.0} {:>10.2e} {:>10.2e} {:>10.2e} {:>10.2e}",
                    r.axis,
                    r.engine,
                    r.dt_fraction,
                    r.skin,
                    r.speed,
                    r.memory_bytes_per_sphere,
                    r.kinetic_energy_error,
                    r.coordination_error,
                    r.packing_fraction_error,
                    r.energy_residual
                );
            }
            for n in notes {
                eprintln!("note: {n}");
            }
            eprintln!("{}: tradeoff.csv, tradeoff.png", dir.display());
            Ok(())
        }
        Command::Info => {
            let ctx = crate::gpu::GpuContext::new().map_err(|e| e.to_string())?;
            print!("{}", ctx.describe());
            Ok(())
        }
    }
}

/// What `wgdem check` prints.
pub fn describe(s: &Scene) -> String {
    let mut out = String::new();
    let fixed = s.spheres.iter().filter(|b| b.fixed).count();
    let (rmin, rmax) = s.spheres.iter().fold((f64::INFINITY, 0.0f64), |(a, b), x| {
        (a.min(x.radius), b.max(x.radius))
    });
    out += &format!("scene        {}\n", s.file.display());
    out += &format!(
        "backend      {:?} (auto: the GPU on a hardware adapter, else the f64 CPU reference)\n",
        s.backend
    );
    if let Some(t) = s.thickness {
        out += &format!(
            "dimension    2: discs of thickness {t:e} m in the plane z = 0 (m = rho pi r^2 t, I = m r^2 / 2)\n"
        );
    }
    out += &format!(
        "spheres      {} ({} fixed), radius {:.4e} .. {:.4e} m\n",
        s.spheres.len(),
        fixed,
        rmin,
        rmax
    );
    for m in &s.materials {
        let model = match m.model {
            MaterialModel::Linear { kn, ks } => format!("linear kn = {kn:e} N/m, ks = {ks:e} N/m"),
            MaterialModel::HertzMindlin {
                youngs_modulus,
                poisson_ratio,
            } => {
                format!("hertz-mindlin E = {youngs_modulus:e} Pa, nu = {poisson_ratio}")
            }
        };
        out += &format!(
            "material     {}: density {} kg/m^3, {}, friction {}, rolling friction {}, damping ratio normal {:.6} shear {:.6}{}, local damping {}\n",
            m.name,
            m.density,
            model,
            m.friction,
            m.rolling_friction,
            m.damping_ratio_normal,
            m.damping_ratio_shear,
            if m.clip_attractive { " (clipped)" } else { "" },
            m.local_damping
        );
    }
    out += &format!("walls        {}", s.walls.len());
    for w in &s.walls {
        out += &format!(
            "\n             {} (material {})",
            w.name, s.materials[w.material].name
        );
    }
    out += "\n";
    out += &format!("gravity      {:?} m/s^2\n", s.gravity.as_slice());
    if let Some(f) = &s.fluid {
        out += &format!(
            "fluid        density {} kg/m^3, viscosity {} Pa s, velocity {:?} m/s, drag {:?}, buoyancy {}\n",
            f.density,
            f.viscosity,
            f.velocity.as_slice(),
            f.drag,
            f.buoyancy
        );
    }
    if !s.loads.is_empty() {
        out += &format!("loads        on {} spheres\n", s.loads.len());
    }
    if let Some(p) = &s.periodic {
        let axes: Vec<&str> = ["x", "y", "z"]
            .iter()
            .zip(p.axes)
            .filter(|(_, on)| *on)
            .map(|(a, _)| *a)
            .collect();
        out += &format!(
            "periodic     along {} with periods {:?} m\n",
            axes.join(", "),
            p.lengths().as_slice()
        );
    }
    if !s.bonds.is_empty() || !s.bond_rules.is_empty() {
        use crate::physics::bond::BondKind;
        let contact = s
            .bonds
            .iter()
            .filter(|b| b.2.kind == BondKind::Contact)
            .count();
        out += &format!(
            "bonds        {} parallel and {} contact bonds at the start",
            s.bonds.len() - contact,
            contact
        );
        for r in &s.bond_rules {
            out += &format!(", {:?} bonds made at step {}", r.law.kind, r.step);
        }
        out += "\n";
    }
    if !s.clumps.is_empty() {
        let members: usize = s.clumps.iter().map(|c| c.count).sum();
        out += &format!(
            "clumps       {} rigid clumps of {} member spheres (counted among the spheres)\n",
            s.clumps.len(),
            members
        );
    }
    out += &format!(
        "dt_crit      {:.6e} s{}\n",
        s.dt_crit,
        if s.density_scaling {
            " (after density scaling)"
        } else {
            ""
        }
    );
    out += &format!(
        "dt           {:.6e} s ({})\n",
        s.dt,
        if s.dt_auto {
            format!("auto: {} x dt_crit", s.dt_safety)
        } else {
            format!("given: {:.3} x dt_crit", s.dt / s.dt_crit)
        }
    );
    out += &format!(
        "steps        {} (simulated time {:.6e} s)\n",
        s.steps,
        s.steps as f64 * s.dt
    );
    out += &format!(
        "output       {} every {} steps ({} rows){}\n",
        s.output.dir.display(),
        s.output.every,
        s.steps / s.output.every + 1,
        if s.output.snapshots {
            ", particle snapshots"
        } else {
            ""
        }
    );
    let o = &s.output;
    let formats: Vec<&str> = [
        (o.vtk, "vtk"),
        (o.lammps, "lammps"),
        (o.contacts, "contacts"),
    ]
    .iter()
    .filter(|f| f.0)
    .map(|f| f.1)
    .collect();
    if !formats.is_empty() {
        out += &format!(
            "formats      {}
",
            formats.join(", ")
        );
    }
    for r in &o.regions {
        out += &format!("measure      {}: {:?}\n", r.name, r.shape);
    }
    out += &format!(
        "domain       {:?} to {:?} m\n",
        s.domain.min.as_slice(),
        s.domain.max.as_slice()
    );
    out += &format!(
        "physics      friction {}, rolling resistance {}, dashpots {}, local damping {} (what is absent is compiled out)\n",
        s.has_friction(),
        s.has_rolling_resistance(),
        s.has_viscous_damping(),
        s.has_local_damping()
    );
    let renumbered = s.spheres.len() >= cpu::renumber::RENUMBER_FROM;
    out += &if renumbered {
        format!(
            "cpu order    spheres stored along a Morton curve, remade every {} steps (from {} spheres on)\n",
            cpu::renumber::RESORT_EVERY,
            cpu::renumber::RENUMBER_FROM
        )
    } else {
        format!(
            "cpu order    the scene's (spheres are stored along a Morton curve from {} on)\n",
            cpu::renumber::RENUMBER_FROM
        )
    };
    // Contacts per sphere are estimated at 6 (a settled packing has about 4.6 to 6 per sphere).
    let per_sphere = cpu::BYTES_PER_SPHERE
        + if s.has_viscous_damping() {
            cpu::BYTES_PER_DAMPED_SPHERE
        } else {
            0
        }
        + if renumbered {
            cpu::renumber::BYTES_PER_SPHERE
        } else {
            0
        };
    let bytes = s.spheres.len() * (per_sphere + 6 * cpu::BYTES_PER_CONTACT / 2);
    out += &format!(
        "memory       about {:.1} MB ({} B per sphere + {} B per contact, at 6 contacts per sphere)\n",
        bytes as f64 / 1e6,
        per_sphere,
        cpu::BYTES_PER_CONTACT
    );
    out
}
