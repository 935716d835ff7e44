//! `wgdem tradeoff`: the price of speed in accuracy, measured on a user's scene. Sweeps the time step (as a
//! fraction of critical), the precision (f64 CPU, f32 GPU, f64 GPU where the adapter has SHADER_F64), the
//! neighbour-list skin and the contact model (linear against Hertz–Mindlin for the same material), each run
//! against the f64 CPU run at the smallest step; writes `tradeoff.csv` and `tradeoff.png` (plotters).
use crate::cpu::CpuEngine;
use crate::engine::Engine;
use crate::gpu::shader::Precision;
use crate::gpu::{GpuContext, GpuEngine};
use crate::scene::Scene;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// The time steps swept, as fractions of the critical step.
pub const DT_FRACTIONS: [f64; 6] = [0.02, 0.05, 0.1, 0.2, 0.5, 0.8];
/// The neighbour-list skins swept, in units of the largest diameter (0: rebuilt every step).
pub const SKINS: [f64; 4] = [0.0, 0.05, 0.2, 0.5];
/// Observations per run (at the same simulated times in every run).
const SAMPLES: usize = 20;

/// One setting and what it cost and got wrong.
#[derive(Clone, Debug, Serialize)]
pub struct TradeoffRow {
    /// "dt", "precision", "skin" or "model".
    pub axis: String,
    pub engine: String,
    pub dt_fraction: f64,
    /// Verlet skin over the largest diameter (both engines keep Verlet lists; the sweep runs on the CPU).
    pub skin: f64,
    pub steps: u64,
    pub particle_steps_per_s: f64,
    /// Simulated seconds per wall-clock second.
    pub speed: f64,
    pub memory_bytes_per_sphere: f64,
    /// max_t |KE(t) - KE_ref(t)| / max_t KE_ref(t) over the samples.
    pub kinetic_energy_error: f64,
    /// |z - z_ref| / z_ref of the mean coordination number at the end.
    pub coordination_error: f64,
    /// |phi - phi_ref| / phi_ref of the final packing fraction (in the box of the reference's final sphere
    /// centres shrunk by a diameter on every side, spheres cut exactly at its faces: `io::measure`).
    pub packing_fraction_error: f64,
    /// Largest energy-balance residual over the energy in play (CPU; NaN where the engine does not track it).
    pub energy_residual: f64,
}

struct Trace {
    kinetic: Vec<f64>,
    coordination: f64,
    /// Final sphere centres.
    positions: Vec<crate::Vec3>,
    residual: f64,
    particle_steps_per_s: f64,
    speed: f64,
    memory: f64,
    steps: u64,
}

/// The scene with dt = fraction x dt_crit and the skin given (`None`: the scene's), for the same duration.
fn variant(scene: &Scene, fraction: f64, skin: Option<f64>) -> Scene {
    let duration = scene.steps as f64 * scene.dt;
    let mut s = scene.clone();
    s.dt = fraction * scene.dt_crit;
    s.steps = (duration / s.dt).round().max(1.0) as u64;
    if let Some(k) = skin {
        let d = 2.0 * scene.spheres.iter().map(|b| b.radius).fold(0.0, f64::max);
        s.skin = k * d;
    }
    s
}

/// The characteristic impact speed of a scene: the spread of the initial velocities (componentwise largest minus
/// smallest: exact for a head-on pair along an axis), or the speed of a fall through the height of the initial
/// packing along gravity, whichever is larger.
fn impact_speed(scene: &Scene) -> f64 {
    let (mut lo, mut hi) = (
        crate::Vec3::repeat(f64::INFINITY),
        crate::Vec3::repeat(f64::NEG_INFINITY),
    );
    for b in &scene.spheres {
        lo = lo.inf(&b.velocity);
        hi = hi.sup(&b.velocity);
    }
    let spread = if scene.spheres.is_empty() {
        0.0
    } else {
        (hi - lo).norm()
    };
    let g = scene.gravity.norm();
    let fall = match crate::scene::point_bounds(&scene.spheres, &[]) {
        Some((lo, hi)) if g > 0.0 => (2.0 * g * ((hi - lo).dot(&scene.gravity).abs() / g)).sqrt(),
        _ => 0.0,
    };
    spread.max(fall)
}

/// The same scene with the other contact model (Hertz–Mindlin <-> linear springs) for the same material: the
/// linear stiffness that makes a head-on impact of two median spheres at the scene's impact speed last as long as
/// the Hertz one, t = 2.868 (m*^2 / (R* E*^2 v))^(1/5) = pi sqrt(m* / kn), shear stiffness by Mindlin's ratio
/// ks/kn = 2(1 - nu)/(2 - nu); restitution kept (the damping ratio recomputed for the new law). None (with
/// why) where there is no impact speed or no sphere. Walls take the converted material of their own.
pub fn other_model(scene: &Scene) -> Result<(Scene, &'static str), String> {
    use crate::physics::damping::{
        NormalLaw, damping_ratio_for_restitution, restitution_for_damping_ratio,
    };
    use crate::physics::material::MaterialModel;
    let v = impact_speed(scene);
    if scene.spheres.is_empty() || v <= 0.0 {
        return Err("no sphere moves or falls: no impact speed to match the models at".into());
    }
    let mut radii: Vec<f64> = scene.spheres.iter().map(|b| b.radius).collect();
    radii.sort_by(f64::total_cmp);
    let r = radii[radii.len() / 2];
    let (mut materials, mut label) = (Vec::new(), "");
    for m in &scene.materials {
        let mass = crate::scene::body_mass(m.density, r, scene.thickness).0;
        let (m_star, r_star) = (0.5 * mass, 0.5 * r);
        let mut out = m.clone();
        let (from, to) = match m.model {
            MaterialModel::HertzMindlin {
                youngs_modulus,
                poisson_ratio: nu,
            } => {
                let e_star = youngs_modulus / (2.0 * (1.0 - nu * nu));
                let t = 2.868 * (m_star * m_star / (r_star * e_star * e_star * v)).powf(0.2);
                let kn = m_star * (std::f64::consts::PI / t).powi(2);
                out.model = MaterialModel::Linear {
                    kn,
                    ks: kn * 2.0 * (1.0 - nu) / (2.0 - nu),
                };
                label = "linear";
                (NormalLaw::Hertz, NormalLaw::Linear)
            }
            MaterialModel::Linear { kn, ks } => {
                // nu from the stiffness ratio (Mindlin), kept within what Hertz–Mindlin allows.
                let ratio = if kn > 0.0 { ks / kn } else { 0.0 };
                let nu = ((2.0 - 2.0 * ratio) / (2.0 - ratio)).clamp(0.0, 0.49);
                let t = std::f64::consts::PI * (m_star / kn).sqrt();
                let e_star = (m_star * m_star / (r_star * v)).sqrt() * (2.868 / t).powf(2.5);
                out.model = MaterialModel::HertzMindlin {
                    youngs_modulus: 2.0 * (1.0 - nu * nu) * e_star,
                    poisson_ratio: nu,
                };
                label = "hertz-mindlin";
                (NormalLaw::Linear, NormalLaw::Hertz)
            }
        };
        if m.damping_ratio_normal > 0.0 {
            let e = restitution_for_damping_ratio(from, m.damping_ratio_normal, m.clip_attractive);
            out.damping_ratio_normal = damping_ratio_for_restitution(to, e, m.clip_attractive)?;
        }
        materials.push(out);
    }
    Ok((scene.with_materials(materials), label))
}

fn trace(scene: &Scene, mut engine: Box<dyn Engine>) -> Result<Trace, String> {
    let n = scene.spheres.len().max(1) as f64;
    let marks: Vec<u64> = (0..=SAMPLES)
        .map(|k| (k as f64 / SAMPLES as f64 * scene.steps as f64).round() as u64)
        .collect();
    let mut kinetic = Vec::new();
    let (mut residual, mut coordination, mut first) = (0.0f64, 0.0, None);
    let mut positions = Vec::new();
    let start = Instant::now();
    for k in 0..=scene.steps {
        if crate::cli::run::take_stop_request() {
            return Err(format!("interrupted at step {k} of a sweep run"));
        }
        engine.step_one().map_err(|e| e.to_string())?;
        if marks.contains(&k) {
            let last = k == scene.steps;
            let obs = engine.observe(last).map_err(|e| e.to_string())?;
            let e = obs.energies;
            kinetic.push(e.kinetic + e.rotational);
            let (total0, pot0) = *first.get_or_insert((e.total(), e.potential));
            // NaN (not tracked, as on the GPU) stays NaN.
            let r = (e.total() - total0).abs() / e.scale(pot0).max(1e-300);
            residual = if r.is_nan() {
                f64::NAN
            } else {
                residual.max(r)
            };
            if last {
                positions = obs.spheres.iter().map(|r| r.position).collect();
                coordination = obs
                    .spheres
                    .iter()
                    .map(|r| r.coordination as f64)
                    .sum::<f64>()
                    / n;
            }
        }
        if k < scene.steps {
            engine.step_two();
        }
    }
    let wall = start.elapsed().as_secs_f64().max(1e-9);
    Ok(Trace {
        kinetic,
        coordination,
        positions,
        residual,
        particle_steps_per_s: n * (scene.steps + 1) as f64 / wall,
        speed: scene.steps as f64 * scene.dt / wall,
        memory: engine.memory_bytes() as f64 / n,
        steps: scene.steps,
    })
}

/// The run every other is compared with, and the box its packing fraction is measured in: the box of its final
/// centres shrunk by the largest diameter on every side (the whole box where that leaves nothing).
struct Reference {
    trace: Trace,
    radii: Vec<f64>,
    region: crate::scene::Region,
    /// 2D: the discs' thickness (the packing fraction is then an area fraction).
    planar: Option<f64>,
    packing_fraction: f64,
}

impl Reference {
    fn new(trace: Trace, radii: Vec<f64>, planar: Option<f64>) -> Self {
        let p = &trace.positions;
        let (lo, hi) = p.iter().fold(
            (
                crate::Vec3::repeat(f64::INFINITY),
                crate::Vec3::repeat(f64::NEG_INFINITY),
            ),
            |(a, b), q| (a.inf(q), b.sup(q)),
        );
        let d = 2.0 * radii.iter().copied().fold(0.0, f64::max);
        let (mut min, mut max) = (lo.add_scalar(d), hi.add_scalar(-d));
        for a in 0..3 {
            if max[a] <= min[a] {
                min[a] = lo[a] - 0.5 * d;
                max[a] = hi[a] + 0.5 * d;
            }
        }
        let region = crate::scene::Region {
            name: "tradeoff".into(),
            shape: crate::scene::Shape::Box { min, max },
        };
        let mut r = Reference {
            trace,
            radii,
            region,
            planar,
            packing_fraction: f64::NAN,
        };
        r.packing_fraction = r.packing_fraction_of(&r.trace.positions);
        r
    }

    /// The packing fraction of final centres `positions` in the reference's box (NaN without spheres).
    fn packing_fraction_of(&self, positions: &[crate::Vec3]) -> f64 {
        if positions.is_empty() {
            return f64::NAN;
        }
        1.0 - crate::io::measure::measure(&self.region, positions, &self.radii, &[], self.planar)
            .porosity
    }
}

fn row(
    axis: &str,
    engine: &str,
    fraction: f64,
    skin: f64,
    t: &Trace,
    r: &Reference,
) -> TradeoffRow {
    let reference = &r.trace;
    let peak = reference
        .kinetic
        .iter()
        .copied()
        .fold(0.0, f64::max)
        .max(1e-300);
    let ke = t
        .kinetic
        .iter()
        .zip(&reference.kinetic)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / peak;
    TradeoffRow {
        axis: axis.into(),
        engine: engine.into(),
        dt_fraction: fraction,
        skin,
        steps: t.steps,
        particle_steps_per_s: t.particle_steps_per_s,
        speed: t.speed,
        memory_bytes_per_sphere: t.memory,
        kinetic_energy_error: ke,
        coordination_error: if reference.coordination > 0.0 {
            (t.coordination - reference.coordination).abs() / reference.coordination
        } else {
            (t.coordination - reference.coordination).abs()
        },
        energy_residual: t.residual,
        packing_fraction_error: (r.packing_fraction_of(&t.positions) - r.packing_fraction).abs()
            / r.packing_fraction,
    }
}

/// Run the sweep. `gpu`: also on the GPU engine (f32) when an adapter is present. Returns the rows and notes.
pub fn sweep(scene: &Scene, gpu: bool) -> Result<(Vec<TradeoffRow>, Vec<String>), String> {
    let mut notes = Vec::new();
    let default_skin =
        scene.skin / (2.0 * scene.spheres.iter().map(|b| b.radius).fold(0.0, f64::max)).max(1e-300);
    let radii: Vec<f64> = scene.spheres.iter().map(|b| b.radius).collect();
    let cpu = |s: &Scene| trace(s, Box::new(CpuEngine::new(s)));
    let reference = Reference::new(
        cpu(&variant(scene, DT_FRACTIONS[0], None))?,
        radii,
        scene.thickness,
    );
    // The smallest step's row is the reference run itself.
    let mut rows = vec![row(
        "dt",
        "cpu f64",
        DT_FRACTIONS[0],
        default_skin,
        &reference.trace,
        &reference,
    )];
    for &f in &DT_FRACTIONS[1..] {
        let t = match cpu(&variant(scene, f, None)) {
            Ok(t) => t,
            Err(e) => {
                notes.push(format!("cpu at dt = {f} dt_crit stopped: {e}"));
                continue;
            }
        };
        rows.push(row("dt", "cpu f64", f, default_skin, &t, &reference));
    }
    for &k in &SKINS {
        let t = cpu(&variant(scene, 0.1, Some(k)))?;
        rows.push(row("skin", "cpu f64", 0.1, k, &t, &reference));
    }
    // The contact model: the scene's own and the other at the same fraction of their own critical steps.
    match other_model(scene) {
        Ok((other, label)) => {
            let own = if label == "linear" {
                "hertz-mindlin"
            } else {
                "linear"
            };
            for (s, name) in [(scene, own), (&other, label)] {
                let t = cpu(&variant(s, 0.1, None))?;
                rows.push(row(
                    "model",
                    &format!("cpu f64 {name}"),
                    0.1,
                    default_skin,
                    &t,
                    &reference,
                ));
            }
        }
        Err(why) => notes.push(format!("no contact-model rows: {why}")),
    }
    if gpu {
        match GpuContext::new() {
            Ok(ctx) => {
                if ctx.is_software() {
                    notes.push(format!(
                        "{}: a software adapter; its speed is not GPU speed",
                        ctx.info.name
                    ));
                }
                let mut precisions = vec![Precision::F32];
                if ctx.has_f64() {
                    precisions.push(Precision::F64);
                } else {
                    notes.push(format!(
                        "{} has no SHADER_F64: no f64 GPU rows (lavapipe has it: WGPU_BACKEND=vulkan)",
                        ctx.info.name
                    ));
                }
                let adapter = ctx.info.name.clone();
                drop(ctx);
                for precision in precisions {
                    let name = format!("gpu {} ({adapter})", precision.name());
                    for &f in &DT_FRACTIONS {
                        let s = variant(scene, f, None);
                        let ctx = GpuContext::new().map_err(|e| e.to_string())?;
                        let engine = GpuEngine::with_precision(&s, ctx, precision)
                            .map_err(|e| e.to_string())?;
                        match trace(&s, Box::new(engine)) {
                            Ok(t) => rows.push(row("precision", &name, f, 0.0, &t, &reference)),
                            Err(e) => {
                                notes.push(format!("{name} at dt = {f} dt_crit stopped: {e}"))
                            }
                        }
                    }
                }
            }
            Err(e) => notes.push(format!("no GPU adapter, no GPU rows: {e}")),
        }
    }
    Ok((rows, notes))
}

pub fn csv(rows: &[TradeoffRow]) -> String {
    let mut out = String::from(
        "axis,engine,dt_fraction,skin,steps,particle_steps_per_s,simulated_s_per_s,memory_bytes_per_sphere,kinetic_energy_error,coordination_error,packing_fraction_error,energy_residual\n",
    );
    for r in rows {
        out += &format!(
            "{},\"{}\",{},{},{},{:e},{:e},{:.0},{:e},{:e},{:e},{:e}\n",
            r.axis,
            r.engine,
            r.dt_fraction,
            r.skin,
            r.steps,
            r.particle_steps_per_s,
            r.speed,
            r.memory_bytes_per_sphere,
            r.kinetic_energy_error,
            r.coordination_error,
            r.packing_fraction_error,
            r.energy_residual
        );
    }
    out
}

/// Error against cost, log-log: the time-step sweep (CPU f64 and GPU f32) and the skin sweep; each point is labelled
/// with its dt/dt_crit (or skin/d).
pub fn plot(rows: &[TradeoffRow], path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    // The reference itself (error 0) has no place on a log scale.
    let rows: Vec<&TradeoffRow> = rows
        .iter()
        .filter(|r| r.kinetic_energy_error > 0.0)
        .collect();
    // (label, colour, which rows): each a line through its points.
    type Pick = fn(&TradeoffRow) -> bool;
    let series: [(&str, RGBColor, Pick); 5] = [
        ("cpu f64, dt/dt_crit", BLUE, |r| r.axis == "dt"),
        ("gpu f32, dt/dt_crit", RED, |r| {
            r.axis == "precision" && r.engine.starts_with("gpu f32")
        }),
        ("gpu f64, dt/dt_crit", MAGENTA, |r| {
            r.axis == "precision" && r.engine.starts_with("gpu f64")
        }),
        ("cpu f64, skin/d at dt = 0.1 dt_crit", GREEN, |r| {
            r.axis == "skin"
        }),
        ("cpu f64, contact model at 0.1 dt_crit", BLACK, |r| {
            r.axis == "model"
        }),
    ];
    let lines: Vec<crate::io::plot::LogLine> = series
        .iter()
        .map(|&(label, colour, pick)| {
            let picked: Vec<&&TradeoffRow> = rows.iter().filter(|r| pick(r)).collect();
            crate::io::plot::LogLine {
                label: label.into(),
                colour,
                points: picked
                    .iter()
                    .map(|r| (r.speed.max(1e-300), r.kinetic_energy_error))
                    .collect(),
                tags: picked
                    .iter()
                    .map(|r| match r.axis.as_str() {
                        "skin" => format!("{}", r.skin),
                        "model" => r.engine.trim_start_matches("cpu f64 ").to_string(),
                        _ => format!("{}", r.dt_fraction),
                    })
                    .collect(),
                band: None,
            }
        })
        .collect();
    crate::io::plot::log_log(
        path,
        "kinetic-energy error against speed",
        (
            "simulated seconds per wall-clock second",
            "max |KE - KE_ref| / max KE_ref",
        ),
        (|v| format!("{v:.0e}"), |v| format!("{v:.0e}")),
        ((2.0, 3.0, 3.0), SeriesLabelPosition::LowerRight),
        &lines,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Case A of ../shared/validation (glass, Hertz, 20 m/s head-on, t_c = 40.34 us) and its linear twin from
    /// `other_model`: the twin's contact lasts as long (within 2 %: the 2.868 prefactor and the step), and the
    /// twin of the twin is Hertz with the original modulus (within 1e-9).
    #[test]
    fn the_other_model_keeps_the_impact_duration() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/validation/case_a.toml");
        let scene = crate::scene::load(&path).expect("case A");
        let (linear, label) = other_model(&scene).expect("a linear twin");
        assert_eq!(label, "linear");
        let duration = |s: &Scene| {
            let mut e = CpuEngine::new(s);
            let mut steps = 0u64;
            for _ in 0..s.steps {
                e.advance().expect("step");
                let obs = e.observe(false).expect("observe");
                steps += u64::from(obs.stats.contacts > 0);
            }
            steps as f64 * s.dt
        };
        let t_hertz = duration(&scene);
        let t_linear = duration(&linear);
        eprintln!("case A: Hertz t_c {t_hertz:.4e} s, linear twin {t_linear:.4e} s");
        assert!(
            (t_hertz / 40.34e-6 - 1.0).abs() < 0.02,
            "Hertz t_c {t_hertz:e}"
        );
        assert!(
            (t_linear / t_hertz - 1.0).abs() < 0.02,
            "linear twin t_c {t_linear:e} against {t_hertz:e}"
        );
        let (back, label) = other_model(&linear).expect("a Hertz twin");
        assert_eq!(label, "hertz-mindlin");
        let modulus = |s: &Scene| match s.materials[0].model {
            crate::physics::material::MaterialModel::HertzMindlin { youngs_modulus, .. } => {
                youngs_modulus
            }
            _ => f64::NAN,
        };
        assert!(
            (modulus(&back) / modulus(&scene) - 1.0).abs() < 1e-9,
            "{} against {}",
            modulus(&back),
            modulus(&scene)
        );
    }
}
