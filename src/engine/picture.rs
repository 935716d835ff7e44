//! What a picture is made of, for both renderers (`cpu::render`, `gpu::render` with `shaders/render.wgsl`): the
//! camera, the spheres to draw with their colours, the background, and the RGBA8 frame they give.
use crate::Vec3;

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
}
