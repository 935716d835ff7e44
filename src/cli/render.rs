//! `wgdem render`: particle snapshots of a run to PNG pictures, headless with wgpu (`gpu::render`), the CPU twin
//! (`cpu::render::render_cpu`) when no adapter is present.
use crate::Vec3;
use crate::engine::picture::{Camera, Sphere};
use crate::io::render::{self, Field, RenderError};
use std::path::{Path, PathBuf};

/// What the user asked for; `None` falls back to the scene's `[render]`, then to a camera framing every sphere.
#[derive(Clone, Debug, Default)]
pub struct RenderOptions {
    pub step: Option<u64>,
    pub every: bool,
    pub out: Option<PathBuf>,
    pub eye: Option<Vec3>,
    pub target: Option<Vec3>,
    pub up: Option<Vec3>,
    pub fov: Option<f64>,
    pub width: Option<u32>,
    pub height: Option<u32>,
    pub colour_by: Option<String>,
    /// The scene whose `[render]` table is used (default: the one the run's summary.json names).
    pub scene: Option<PathBuf>,
    /// Draw on the CPU twin even when an adapter is present.
    pub cpu: bool,
}

/// Parse "x,y,z".
pub fn parse_vec3(flag: &str, text: &str) -> Result<Vec3, RenderError> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad(flag, text, "must be three numbers, x,y,z"))?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        return Err(bad(flag, text, "must be three finite numbers, x,y,z"));
    }
    Ok(Vec3::new(v[0], v[1], v[2]))
}

fn bad(field: &str, value: impl ToString, reason: &str) -> RenderError {
    RenderError::Option {
        field: field.to_string(),
        value: value.to_string(),
        reason: reason.to_string(),
    }
}

/// The snapshots of a run directory by step, or the one file given.
fn snapshots(path: &Path) -> Result<Vec<(u64, PathBuf)>, RenderError> {
    let input = |message: String| RenderError::Input {
        path: path.to_path_buf(),
        message,
    };
    let step_of = |p: &Path| -> Option<u64> {
        p.file_name()?
            .to_str()?
            .strip_prefix("particles_")?
            .strip_suffix(".csv")?
            .parse()
            .ok()
    };
    if path.is_file() {
        return Ok(vec![(step_of(path).unwrap_or(0), path.to_path_buf())]);
    }
    let entries = std::fs::read_dir(path).map_err(|e| input(e.to_string()))?;
    let mut found: Vec<(u64, PathBuf)> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter_map(|p| step_of(&p).map(|s| (s, p)))
        .collect();
    found.sort();
    if found.is_empty() {
        return Err(input(
            "no particles_NNNNNN.csv snapshot here (run the scene with output.formats including \"csv\")".into(),
        ));
    }
    Ok(found)
}

/// The scene's `[render]` table, when the scene can be found and loaded.
fn scene_camera(
    dir: &Path,
    opts: &RenderOptions,
) -> Result<crate::scene::schema::RenderSection, RenderError> {
    let scene = match &opts.scene {
        Some(s) => Some(s.clone()),
        None => std::fs::read_to_string(dir.join("summary.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v["scene"].as_str().map(PathBuf::from))
            .filter(|p| p.exists()),
    };
    match scene {
        Some(path) => crate::scene::load(&path)
            .map(|s| s.render)
            .map_err(|e| RenderError::Input {
                path: path.clone(),
                message: e.to_string(),
            }),
        None => Ok(Default::default()),
    }
}

/// The camera for a snapshot: flags, then the scene's `[render]`, then one framing every sphere.
pub fn camera_for(
    spheres: &[Sphere],
    section: &crate::scene::schema::RenderSection,
    opts: &RenderOptions,
) -> Result<Camera, RenderError> {
    let dim =
        |flag: &str, v: Option<u32>, s: Option<i64>, default: u32| -> Result<u32, RenderError> {
            let v = v.map(|v| v as i64).or(s).unwrap_or(default as i64);
            if (1..=16384).contains(&v) {
                Ok(v as u32)
            } else {
                Err(bad(flag, v, "must be 1 to 16384 pixels"))
            }
        };
    let width = dim("width", opts.width, section.width, 800)?;
    let height = dim("height", opts.height, section.height, 600)?;
    let fov = opts.fov.or(section.fov).unwrap_or(40.0);
    if !(fov > 1.0 && fov < 170.0) {
        return Err(bad("fov", fov, "must be between 1 and 170 degrees"));
    }
    let mut camera = Camera::framing(spheres, width, height, fov);
    let v = |a: Option<Vec3>, b: Option<[f64; 3]>| a.or(b.map(Vec3::from));
    if let Some(t) = v(opts.target, section.target) {
        camera.eye += t - camera.target;
        camera.target = t;
    }
    if let Some(e) = v(opts.eye, section.eye) {
        camera.eye = e;
    }
    if let Some(u) = v(opts.up, section.up) {
        camera.up = u;
    }
    if (camera.eye - camera.target).norm() == 0.0 {
        return Err(bad(
            "eye",
            format!("{:?}", camera.eye.as_slice()),
            "must differ from target",
        ));
    }
    if camera.up.norm() == 0.0 {
        return Err(bad("up", "[0, 0, 0]", "must not be zero"));
    }
    Ok(camera)
}

/// Render the last snapshot (or `step`, or with `every` all of them) of the run directory or file `path`.
/// Returns the pictures written.
pub fn render(
    path: &Path,
    opts: &RenderOptions,
) -> Result<(Vec<PathBuf>, Option<String>), RenderError> {
    let dir = if path.is_file() {
        path.parent().unwrap_or(Path::new(".")).to_path_buf()
    } else {
        path.to_path_buf()
    };
    let section = scene_camera(&dir, opts)?;
    let word = opts
        .colour_by
        .clone()
        .or(section.colour_by.clone())
        .unwrap_or_else(|| "speed".into());
    let field = Field::parse(&word).ok_or_else(|| {
        bad(
            "colour-by",
            &word,
            &format!("must be one of {}", Field::NAMES),
        )
    })?;
    let all = snapshots(path)?;
    let chosen: Vec<(u64, PathBuf)> =
        match (opts.step, opts.every) {
            (_, true) => all,
            (Some(step), false) => {
                vec![all.into_iter().find(|(s, _)| *s == step).ok_or_else(|| {
                    RenderError::Input {
                        path: path.to_path_buf(),
                        message: format!("no snapshot for step {step}"),
                    }
                })?]
            }
            (None, false) => all.into_iter().last().into_iter().collect(),
        };
    let (ctx, note) = if opts.cpu {
        (None, None)
    } else {
        match crate::gpu::GpuContext::new() {
            Ok(ctx) => (Some(ctx), None),
            Err(e) => (
                None,
                Some(format!("no GPU adapter, drawing on the CPU ({e})")),
            ),
        }
    };
    let mut written = Vec::new();
    for (step, file) in &chosen {
        let snapshot = render::read_snapshot(file)?;
        let spheres = render::colour_spheres(&snapshot, field);
        let camera = camera_for(&spheres, &section, opts)?;
        let frame = match &ctx {
            Some(ctx) => crate::gpu::render::render(ctx, &spheres, &camera)?,
            None => crate::cpu::render::render_cpu(&spheres, &camera),
        };
        let target = match (&opts.out, chosen.len()) {
            (Some(out), 1) => out.clone(),
            (Some(out), _) => out.join(format!("particles_{step:06}.png")),
            (None, _) => dir.join(format!("particles_{step:06}.png")),
        };
        if let Some(parent) = target.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|e| RenderError::Write {
                path: parent.to_path_buf(),
                message: e.to_string(),
            })?;
        }
        frame.write_png(&target)?;
        written.push(target);
    }
    Ok((written, note))
}
