//! Pictures of snapshots: a snapshot read back, the colouring of a field, frames written as PNG (image). The
//! picture's vocabulary is `engine::picture`; the renderers are `cpu::render` and `gpu::render`.
use crate::Vec3;
use crate::engine::picture::{Frame, Sphere};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("{path}: {message}")]
    Input { path: PathBuf, message: String },
    #[error("{field}: {value} {reason}")]
    Option {
        field: String,
        value: String,
        reason: String,
    },
    #[error("{path}: cannot write the picture: {message}")]
    Write { path: PathBuf, message: String },
    #[error(transparent)]
    Gpu(#[from] crate::gpu::GpuError),
}

/// PNG output of a picture (the type is `engine::picture::Frame`).
impl Frame {
    pub fn write_png(&self, path: &Path) -> Result<(), RenderError> {
        let err = |message: String| RenderError::Write {
            path: path.to_path_buf(),
            message,
        };
        let img = image::RgbaImage::from_raw(self.width, self.height, self.rgba.clone())
            .ok_or_else(|| err("the frame has the wrong size".into()))?;
        let mut bytes = std::io::Cursor::new(Vec::new());
        img.write_to(&mut bytes, image::ImageFormat::Png)
            .map_err(|e| err(e.to_string()))?;
        super::atomic_write(path, bytes.get_ref()).map_err(|e| err(e.to_string()))
    }
}

/// What colours the spheres.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    Speed,
    Radius,
    Material,
    Coordination,
    Force,
    Height,
}

impl Field {
    pub const NAMES: &'static str = "speed, radius, material, coordination, force, z";

    pub fn parse(word: &str) -> Option<Field> {
        Some(match word {
            "speed" | "velocity" => Field::Speed,
            "radius" => Field::Radius,
            "material" => Field::Material,
            "coordination" => Field::Coordination,
            "force" => Field::Force,
            "z" | "height" => Field::Height,
            _ => return None,
        })
    }
}

/// A sphere of a snapshot with the fields that can colour it.
#[derive(Clone, Debug, PartialEq)]
pub struct SnapshotSphere {
    pub position: Vec3,
    pub velocity: Vec3,
    pub force: Vec3,
    pub radius: f64,
    pub material: String,
    pub coordination: f64,
}

/// Read `particles_NNNNNN.csv` (the columns `io::output::SNAPSHOT_HEADER` names).
pub fn read_snapshot(path: &Path) -> Result<Vec<SnapshotSphere>, RenderError> {
    let err = |message: String| RenderError::Input {
        path: path.to_path_buf(),
        message,
    };
    let mut reader = csv::Reader::from_path(path).map_err(|e| err(e.to_string()))?;
    let header = reader.headers().map_err(|e| err(e.to_string()))?.clone();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| err(format!("no column `{name}`: not a wgdem particle snapshot")))
    };
    let names = [
        "x",
        "y",
        "z",
        "vx",
        "vy",
        "vz",
        "fx",
        "fy",
        "fz",
        "radius",
        "coordination",
    ];
    let idx: Vec<usize> = names.iter().map(|n| col(n)).collect::<Result<_, _>>()?;
    let material = col("material")?;
    let mut out = Vec::new();
    for (line, rec) in reader.records().enumerate() {
        let rec = rec.map_err(|e| err(e.to_string()))?;
        let mut v = [0.0; 11];
        for (k, &i) in idx.iter().enumerate() {
            let text = rec.get(i).unwrap_or("");
            v[k] = text.parse::<f64>().map_err(|_| {
                err(format!(
                    "row {}: `{}` = \"{text}\" is not a number",
                    line + 2,
                    names[k]
                ))
            })?;
        }
        out.push(SnapshotSphere {
            position: Vec3::new(v[0], v[1], v[2]),
            velocity: Vec3::new(v[3], v[4], v[5]),
            force: Vec3::new(v[6], v[7], v[8]),
            radius: v[9],
            material: rec.get(material).unwrap_or("").to_string(),
            coordination: v[10],
        });
    }
    Ok(out)
}

/// Viridis-like colour map: t in [0, 1] to linear RGB.
pub fn colour_map(t: f64) -> [f64; 3] {
    const STOPS: [[f64; 3]; 5] = [
        [0.267, 0.005, 0.329],
        [0.231, 0.322, 0.545],
        [0.129, 0.569, 0.549],
        [0.369, 0.788, 0.384],
        [0.993, 0.906, 0.144],
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * 4.0;
    let k = (x.floor() as usize).min(3);
    let f = x - k as f64;
    [0, 1, 2].map(|c| STOPS[k][c] * (1.0 - f) + STOPS[k + 1][c] * f)
}

/// Distinct colours for categories (materials).
pub fn category_colour(k: usize) -> [f64; 3] {
    const P: [[f64; 3]; 8] = [
        [0.122, 0.467, 0.706],
        [1.0, 0.498, 0.055],
        [0.173, 0.627, 0.173],
        [0.839, 0.153, 0.157],
        [0.580, 0.404, 0.741],
        [0.549, 0.337, 0.294],
        [0.890, 0.467, 0.761],
        [0.498, 0.498, 0.498],
    ];
    P[k % P.len()]
}

/// Spheres coloured by a field, scaled from its smallest to its largest value in the snapshot.
pub fn colour_spheres(snapshot: &[SnapshotSphere], field: Field) -> Vec<Sphere> {
    let mut materials: Vec<&str> = Vec::new();
    let values: Vec<f64> = snapshot
        .iter()
        .map(|s| match field {
            Field::Speed => s.velocity.norm(),
            Field::Radius => s.radius,
            Field::Coordination => s.coordination,
            Field::Force => s.force.norm(),
            Field::Height => s.position.z,
            Field::Material => {
                let k = materials
                    .iter()
                    .position(|m| *m == s.material)
                    .unwrap_or_else(|| {
                        materials.push(&s.material);
                        materials.len() - 1
                    });
                k as f64
            }
        })
        .collect();
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    snapshot
        .iter()
        .zip(&values)
        .map(|(s, &v)| Sphere {
            centre: s.position,
            radius: s.radius,
            colour: match field {
                Field::Material => category_colour(v as usize),
                _ if hi > lo => colour_map((v - lo) / (hi - lo)),
                _ => colour_map(0.5),
            },
        })
        .collect()
}
