//! Pictures of snapshots: the camera, the colouring of a field, the shading, and the CPU twin of the GPU renderer
//! (`gpu::render` with `shaders/render.wgsl`): each sphere's camera-facing square is rasterised, every pixel centre
//! casts a ray at the sphere, and the nearest hit is shaded. Frames are written as PNG (image).
use crate::Vec3;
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

/// A pinhole camera; vertical field of view in degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: Vec3,
    pub target: Vec3,
    pub up: Vec3,
    pub fov: f64,
    pub width: u32,
    pub height: u32,
}

impl Camera {
    /// A camera that frames every sphere: looking at the centre of their box from the (1, -1.6, 0.9) side.
    pub fn framing(spheres: &[Sphere], width: u32, height: u32, fov: f64) -> Camera {
        let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
        for s in spheres {
            lo = lo.inf(&(s.centre - Vec3::repeat(s.radius)));
            hi = hi.sup(&(s.centre + Vec3::repeat(s.radius)));
        }
        if spheres.is_empty() {
            (lo, hi) = (-Vec3::repeat(1.0), Vec3::repeat(1.0));
        }
        let target = 0.5 * (lo + hi);
        let radius = (0.5 * (hi - lo).norm()).max(1e-9);
        let half = (0.5 * fov.to_radians())
            .tan()
            .min((0.5 * fov.to_radians()).tan() * width as f64 / height.max(1) as f64);
        let distance = radius / half.atan().sin();
        Camera {
            eye: target + Vec3::new(1.0, -1.6, 0.9).normalize() * distance,
            target,
            up: Vec3::new(0.0, 0.0, 1.0),
            fov,
            width,
            height,
        }
    }

    /// Unit vectors (right, up, forward) of the view.
    pub fn basis(&self) -> (Vec3, Vec3, Vec3) {
        let forward = (self.target - self.eye).normalize();
        let mut right = forward.cross(&self.up);
        if right.norm() < 1e-12 {
            right = forward.cross(&Vec3::new(1.0, 0.0, 0.0));
        }
        let right = right.normalize();
        (right, right.cross(&forward), forward)
    }

    /// The ray direction (unit) through the centre of pixel (x, y), y down from the top row.
    pub fn ray(&self, x: f64, y: f64) -> Vec3 {
        let (right, up, forward) = self.basis();
        let t = (0.5 * self.fov.to_radians()).tan();
        let aspect = self.width as f64 / self.height as f64;
        let px = (2.0 * (x + 0.5) / self.width as f64 - 1.0) * t * aspect;
        let py = (1.0 - 2.0 * (y + 0.5) / self.height as f64) * t;
        (forward + right * px + up * py).normalize()
    }

    /// Pixel coordinates of a point (x right, y down), or None behind the eye.
    pub fn project(&self, p: &Vec3) -> Option<(f64, f64)> {
        let (right, up, forward) = self.basis();
        let d = p - self.eye;
        let z = d.dot(&forward);
        if z <= 0.0 {
            return None;
        }
        let t = (0.5 * self.fov.to_radians()).tan();
        let aspect = self.width as f64 / self.height as f64;
        let u = d.dot(&right) / (z * t * aspect);
        let v = d.dot(&up) / (z * t);
        Some((
            (u + 1.0) * 0.5 * self.width as f64 - 0.5,
            (1.0 - v) * 0.5 * self.height as f64 - 0.5,
        ))
    }

    /// The direction light comes from: over the viewer's left shoulder.
    pub fn light(&self) -> Vec3 {
        let (right, up, forward) = self.basis();
        (-forward - 0.5 * right + 0.8 * up).normalize()
    }
}

/// One sphere to draw with its colour (linear RGB in [0, 1]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    pub centre: Vec3,
    pub radius: f64,
    pub colour: [f64; 3],
}

/// The background colour.
pub const BACKGROUND: [f64; 3] = [1.0, 1.0, 1.0];

/// Lambert shading with an ambient term; the GPU twin is `shade` in `shaders/render.wgsl`.
pub fn shade(colour: [f64; 3], normal: &Vec3, light: &Vec3) -> [f64; 3] {
    let k = 0.3 + 0.7 * normal.dot(light).max(0.0);
    colour.map(|c| (c * k).clamp(0.0, 1.0))
}

/// Distance along a unit ray from `origin` to where it enters the sphere, if it does.
pub fn hit(origin: &Vec3, dir: &Vec3, centre: &Vec3, radius: f64) -> Option<f64> {
    let oc = origin - centre;
    let b = oc.dot(dir);
    // r^2 - (distance of the centre from the ray)^2, without the cancellation of b^2 - |oc|^2.
    let q = oc - dir * b;
    let disc = radius * radius - q.norm_squared();
    if disc < 0.0 {
        return None;
    }
    let t = -b - disc.sqrt();
    (t > 0.0).then_some(t)
}

/// The half-size of the camera-facing square that covers a sphere's silhouette as seen from `eye`:
/// r D / sqrt(D^2 - r^2) at the sphere's centre, D the distance from the eye.
pub fn silhouette_half_size(eye: &Vec3, centre: &Vec3, radius: f64) -> f64 {
    let d2 = (centre - eye).norm_squared();
    let r2 = radius * radius;
    if d2 <= r2 * 1.0001 {
        return 0.0;
    }
    radius * (d2 / (d2 - r2)).sqrt()
}

/// An RGBA8 picture, rows from the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

impl Frame {
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let k = 4 * (y as usize * self.width as usize + x as usize);
        [
            self.rgba[k],
            self.rgba[k + 1],
            self.rgba[k + 2],
            self.rgba[k + 3],
        ]
    }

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

fn to_byte(c: f64) -> u8 {
    (c.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// The CPU twin of the GPU renderer.
pub fn render_cpu(spheres: &[Sphere], camera: &Camera) -> Frame {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let mut depth = vec![f64::INFINITY; w * h];
    let mut colour = vec![BACKGROUND; w * h];
    let (right, up, _) = camera.basis();
    let light = camera.light();
    for s in spheres {
        let half = silhouette_half_size(&camera.eye, &s.centre, s.radius);
        if half == 0.0 {
            continue;
        }
        // The square faces the eye; its projected corners bound the pixels to test.
        let toward = (camera.eye - s.centre).normalize();
        let mut u = up.cross(&toward);
        if u.norm() < 1e-12 {
            u = right;
        }
        let u = u.normalize();
        let v = toward.cross(&u);
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        let mut behind = false;
        for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            match camera.project(&(s.centre + (u * a + v * b) * half)) {
                Some((px, py)) => {
                    x0 = x0.min(px);
                    x1 = x1.max(px);
                    y0 = y0.min(py);
                    y1 = y1.max(py);
                }
                None => behind = true,
            }
        }
        if behind {
            continue;
        }
        let xs =
            (x0.floor().max(0.0) as usize)..((x1.ceil() + 1.0).min(w as f64).max(0.0) as usize);
        let ys =
            (y0.floor().max(0.0) as usize)..((y1.ceil() + 1.0).min(h as f64).max(0.0) as usize);
        for y in ys {
            for x in xs.clone() {
                let dir = camera.ray(x as f64, y as f64);
                if let Some(t) = hit(&camera.eye, &dir, &s.centre, s.radius) {
                    let k = y * w + x;
                    if t < depth[k] {
                        depth[k] = t;
                        let p = camera.eye + dir * t;
                        colour[k] = shade(s.colour, &((p - s.centre) / s.radius), &light);
                    }
                }
            }
        }
    }
    let rgba = colour
        .iter()
        .flat_map(|c| [to_byte(c[0]), to_byte(c[1]), to_byte(c[2]), 255])
        .collect();
    Frame {
        width: camera.width,
        height: camera.height,
        rgba,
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A sphere straight ahead projects to a disc of radius f * r / sqrt(D^2 - r^2) pixels (the pinhole formula).
    #[test]
    fn a_lone_sphere_has_the_pinhole_radius() {
        let camera = Camera {
            eye: Vec3::new(0.0, -10.0, 0.0),
            target: Vec3::zeros(),
            up: Vec3::new(0.0, 0.0, 1.0),
            fov: 30.0,
            width: 201,
            height: 201,
        };
        let s = Sphere {
            centre: Vec3::zeros(),
            radius: 1.0,
            colour: [1.0, 0.0, 0.0],
        };
        let f = render_cpu(&[s], &camera);
        let covered = (0..201)
            .filter(|&x| f.pixel(x, 100) != [255, 255, 255, 255])
            .count() as f64;
        let focal = 100.5 / (15f64).to_radians().tan();
        let expected = 2.0 * focal * 1.0 / (100.0f64 - 1.0).sqrt();
        assert!(
            (covered - expected).abs() <= 2.0,
            "{covered} px vs {expected:.1}"
        );
        assert_eq!(f.pixel(0, 0), [255, 255, 255, 255]);
        let c = f.pixel(100, 100);
        assert!(c[0] > 100 && c[1] == 0 && c[2] == 0, "{c:?}");
    }

    #[test]
    fn the_nearer_sphere_hides_the_farther() {
        let camera = Camera {
            eye: Vec3::new(0.0, -10.0, 0.0),
            target: Vec3::zeros(),
            up: Vec3::new(0.0, 0.0, 1.0),
            fov: 30.0,
            width: 64,
            height: 64,
        };
        let near = Sphere {
            centre: Vec3::new(0.0, -2.0, 0.0),
            radius: 0.5,
            colour: [0.0, 0.0, 1.0],
        };
        let far = Sphere {
            centre: Vec3::new(0.0, 2.0, 0.0),
            radius: 2.0,
            colour: [1.0, 0.0, 0.0],
        };
        for order in [[near, far], [far, near]] {
            let c = render_cpu(&order, &camera).pixel(32, 32);
            assert!(c[2] > 100 && c[0] == 0, "{c:?}");
        }
    }
}
