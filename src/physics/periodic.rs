//! A periodic cell: its period along each periodic axis, nearest images, wrapping, and a deforming cell's flow.
use crate::Vec3;

/// A periodic cell along some axes: positions are kept in [min, max) along them, contacts are between nearest
/// images, and each sphere counts its crossings (its image) so that unwrapped positions stay known.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Periodic {
    pub axes: [bool; 3],
    pub min: Vec3,
    pub max: Vec3,
    /// A deforming cell: its true strain rate along each periodic axis [1/s] (negative: shrinking), about its
    /// centre, so that L(t) = L(0) exp(rate t); the spheres are carried by the homogeneous flow (positions remapped
    /// each step, the flow's velocity in every contact's relative velocity). Zero: a fixed cell.
    pub strain_rate: Vec3,
}

impl Periodic {
    /// Whether the cell deforms.
    pub fn deforms(&self) -> bool {
        self.strain_rate != Vec3::zeros()
    }

    /// The cell at time t, this one being the cell at t = 0.
    pub fn at(&self, t: f64) -> Periodic {
        let c = 0.5 * (self.min + self.max);
        let half = Vec3::from_fn(|a, _| {
            0.5 * (self.max[a] - self.min[a]) * (self.strain_rate[a] * t).exp()
        });
        Periodic {
            min: c - half,
            max: c + half,
            ..*self
        }
    }

    /// The velocity of the cell's homogeneous flow at separation d (j relative to i): rate (x) d.
    pub fn flow(&self, d: Vec3) -> Vec3 {
        self.strain_rate.component_mul(&d)
    }

    /// The period along axis a (0 where the axis is not periodic).
    pub fn length(&self, a: usize) -> f64 {
        if self.axes[a] {
            self.max[a] - self.min[a]
        } else {
            0.0
        }
    }

    /// The periods (0 on non-periodic axes).
    pub fn lengths(&self) -> Vec3 {
        Vec3::from_fn(|a, _| self.length(a))
    }

    /// The nearest image of a separation.
    pub fn min_image(&self, mut d: Vec3) -> Vec3 {
        for a in 0..3 {
            if self.axes[a] {
                let l = self.length(a);
                d[a] -= l * (d[a] / l).round();
            }
        }
        d
    }

    /// Bring a position into the cell: the position and how many periods were added along each axis.
    pub fn wrap(&self, mut p: Vec3) -> (Vec3, [i32; 3]) {
        let mut image = [0; 3];
        for a in 0..3 {
            if self.axes[a] {
                let l = self.length(a);
                let k = ((p[a] - self.min[a]) / l).floor();
                if k != 0.0 {
                    p[a] -= k * l;
                    // Rounding can leave p exactly at max: that is min.
                    if p[a] >= self.max[a] {
                        p[a] = self.min[a];
                    }
                    image[a] = k as i32;
                }
            }
        }
        (p, image)
    }
}
