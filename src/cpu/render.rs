//! Stage `render` of the CPU: the twin of the GPU renderer (`gpu::render` with `shaders/render.wgsl`). Each
//! sphere's camera-facing square is rasterised, every pixel centre casts a ray at the sphere, and the nearest hit
//! is shaded.
use crate::Vec3;
use crate::engine::picture::{BACKGROUND, Camera, Frame, Sphere};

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
