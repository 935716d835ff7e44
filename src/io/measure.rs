//! Measurement regions (PFC's measurement spheres, and boxes): porosity, coordination number, sliding fraction and
//! the average stress tensor from contact forces and branch vectors; the angle of repose of a heap; columns of
//! `series.csv`. Tested against closed
//! forms in `tests/it/measure.rs`.
use crate::Vec3;
use crate::engine::{ContactRow, Partner};
use crate::scene::{Region, Shape};

/// What one region measures at one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    /// 1 - (solid volume inside the region) / (region volume); sphere volumes cut exactly at the region's boundary.
    pub porosity: f64,
    /// Mean number of contacts (spheres and walls) of the spheres whose centres are inside; NaN when none is.
    pub coordination: f64,
    /// Sliding contacts / contacts, of the contacts whose contact points are inside; NaN when there are none.
    pub sliding_fraction: f64,
    /// sigma = (1/V) sum over spheres p with centres inside, over their contacts c, of sym((x_c - x_p) (x) F_c,p),
    /// with F_c,p the force on p; tension positive (a compressed packing has negative diagonal terms).
    /// Order: xx, yy, zz, xy, xz, yz [Pa].
    pub stress: [f64; 6],
}

impl Measurement {
    pub fn values(&self) -> [f64; 9] {
        let s = self.stress;
        [
            self.porosity,
            self.coordination,
            self.sliding_fraction,
            s[0],
            s[1],
            s[2],
            s[3],
            s[4],
            s[5],
        ]
    }
}

impl Shape {
    pub fn volume(&self) -> f64 {
        match *self {
            Shape::Sphere { radius, .. } => 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3),
            Shape::Box { min, max } => (max - min).product(),
        }
    }

    pub fn contains(&self, p: &Vec3) -> bool {
        match *self {
            Shape::Sphere { centre, radius } => (p - centre).norm_squared() <= radius * radius,
            Shape::Box { min, max } => (0..3).all(|c| p[c] >= min[c] && p[c] <= max[c]),
        }
    }

    /// The volume of the sphere (centre c, radius r) inside the region, exact for a spherical region (the lens)
    /// and to about 1e-9 relative for a box (Gauss–Legendre over slices between the heights where the slices'
    /// shape changes, each slice's disc-rectangle area exact).
    pub fn sphere_volume_inside(&self, c: &Vec3, r: f64) -> f64 {
        let full = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        match *self {
            Shape::Sphere { centre, radius } => {
                let d = (c - centre).norm();
                if d >= radius + r {
                    0.0
                } else if d + r <= radius {
                    full
                } else if d + radius <= r {
                    self.volume()
                } else {
                    lens_volume(radius, r, d)
                }
            }
            Shape::Box { min, max } => {
                if (0..3).all(|k| c[k] - r >= min[k] && c[k] + r <= max[k]) {
                    return full;
                }
                if (0..3).any(|k| c[k] + r <= min[k] || c[k] - r >= max[k]) {
                    return 0.0;
                }
                let (x0, x1, y0, y1) = (min.x - c.x, max.x - c.x, min.y - c.y, max.y - c.y);
                let (z0, z1) = ((min.z - c.z).max(-r), (max.z - c.z).min(r));
                let slice = |z: f64| {
                    let rho2 = r * r - z * z;
                    if rho2 <= 0.0 {
                        0.0
                    } else {
                        disc_rectangle_area(rho2.sqrt(), x0, x1, y0, y1)
                    }
                };
                // The slice area is smooth between the heights where the slice's disc starts to touch an edge
                // line (|x| or |y| = rho) or a corner (x^2 + y^2 = rho^2): integrate piecewise between them.
                let mut cuts = vec![z0, z1];
                let mut reach = |t2: f64| {
                    if t2 < r * r {
                        let z = (r * r - t2).sqrt();
                        cuts.extend([-z, z]);
                    }
                };
                for x in [x0, x1] {
                    reach(x * x);
                    for y in [y0, y1] {
                        reach(x * x + y * y);
                    }
                }
                for y in [y0, y1] {
                    reach(y * y);
                }
                cuts.retain(|z| *z >= z0 && *z <= z1);
                cuts.sort_by(|a, b| a.total_cmp(b));
                // Between cuts the slice area can start like (z - cut)^(3/2) (a disc growing past an edge): the
                // substitution z = a + (b - a)(3u^2 - 2u^3) smooths both ends before the quadrature.
                cuts.windows(2)
                    .map(|w| {
                        let (a, b) = (w[0], w[1]);
                        let smoothed = |u: f64| {
                            slice(a + (b - a) * u * u * (3.0 - 2.0 * u))
                                * (b - a)
                                * 6.0
                                * u
                                * (1.0 - u)
                        };
                        gauss_legendre(&smoothed, 0.0, 1.0, 16)
                    })
                    .sum()
            }
        }
    }
}

/// 2D (discs of thickness t in the plane z = 0): the region is its cross-section with that plane, its volume the
/// cross-section's area times t, each disc's solid volume the area of the disc inside times t.
impl Shape {
    /// The cross-section's area (a circle of the region sphere's radius: its centre lies in the plane).
    pub fn planar_area(&self) -> f64 {
        match *self {
            Shape::Sphere { radius, .. } => std::f64::consts::PI * radius * radius,
            Shape::Box { min, max } => (max.x - min.x) * (max.y - min.y),
        }
    }

    pub fn contains_planar(&self, p: &Vec3) -> bool {
        match *self {
            Shape::Sphere { centre, radius } => {
                (p.x - centre.x).powi(2) + (p.y - centre.y).powi(2) <= radius * radius
            }
            Shape::Box { min, max } => (0..2).all(|c| p[c] >= min[c] && p[c] <= max[c]),
        }
    }

    /// The area of the disc (centre c, radius r) inside the cross-section, exact.
    pub fn disc_area_inside(&self, c: &Vec3, r: f64) -> f64 {
        match *self {
            Shape::Sphere { centre, radius } => {
                circle_intersection_area(radius, r, (c.xy() - centre.xy()).norm())
            }
            Shape::Box { min, max } => {
                disc_rectangle_area(r, min.x - c.x, max.x - c.x, min.y - c.y, max.y - c.y)
            }
        }
    }
}

/// Area common to two circles of radii a and b whose centres are d apart.
pub fn circle_intersection_area(a: f64, b: f64, d: f64) -> f64 {
    let pi = std::f64::consts::PI;
    if d >= a + b {
        return 0.0;
    }
    if d <= (a - b).abs() {
        return pi * a.min(b).powi(2);
    }
    let alpha = ((d * d + a * a - b * b) / (2.0 * d * a))
        .clamp(-1.0, 1.0)
        .acos();
    let beta = ((d * d + b * b - a * a) / (2.0 * d * b))
        .clamp(-1.0, 1.0)
        .acos();
    let kite = ((-d + a + b) * (d + a - b) * (d - a + b) * (d + a + b))
        .max(0.0)
        .sqrt();
    a * a * alpha + b * b * beta - 0.5 * kite
}

/// The angle of repose of a heap [degrees]: along `up` (against gravity) from `foot`, each sphere's top h and its
/// distance d from the axis; the surface is the highest top in each ring (band in 2D) of width one largest
/// diameter, and the angle is atan of the least-squares slope of those tops over the middle of the heap's reach
/// (from 20 % to 80 % of it, where the heap is neither its rounded top nor its toe). The reach ends at the toe: the
/// first ring, from the axis out, whose top is below one and a half diameters (one layer or none), so that spheres
/// that bounced or rolled away over the floor do not stretch it. NaN with fewer than three such rings or no slope
/// down.
pub fn heap_angle(positions: &[Vec3], radii: &[f64], foot: Vec3, up: Vec3) -> f64 {
    let Some(up) = up.try_normalize(0.0) else {
        return f64::NAN;
    };
    let width = 2.0 * radii.iter().copied().fold(0.0, f64::max);
    let points: Vec<(f64, f64)> = positions
        .iter()
        .zip(radii)
        .map(|(p, r)| {
            let x = p - foot;
            let h = x.dot(&up);
            ((x - up * h).norm(), h + r)
        })
        .collect();
    let farthest = points.iter().map(|p| p.0).fold(0.0, f64::max);
    if width <= 0.0 || farthest <= 0.0 {
        return f64::NAN;
    }
    let bins = (farthest / width).ceil() as usize + 1;
    let mut top = vec![f64::NEG_INFINITY; bins];
    for &(d, h) in &points {
        let b = ((d / width) as usize).min(bins - 1);
        top[b] = top[b].max(h);
    }
    let toe = top.iter().position(|&h| h < 1.5 * width).unwrap_or(bins);
    let reach = toe as f64 * width;
    let (mut n, mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (b, &h) in top.iter().enumerate() {
        let d = (b as f64 + 0.5) * width;
        if h.is_finite() && d >= 0.2 * reach && d <= 0.8 * reach {
            n += 1.0;
            sx += d;
            sy += h;
            sxx += d * d;
            sxy += d * h;
        }
    }
    let denominator = n * sxx - sx * sx;
    if n < 3.0 || denominator <= 0.0 {
        return f64::NAN;
    }
    let slope = (n * sxy - sx * sy) / denominator;
    if slope >= 0.0 {
        return f64::NAN;
    }
    (-slope).atan().to_degrees()
}

/// Composite 8-point Gauss–Legendre quadrature over `pieces` equal parts of [a, b].
fn gauss_legendre(f: &dyn Fn(f64) -> f64, a: f64, b: f64, pieces: usize) -> f64 {
    const X: [f64; 4] = [
        0.183_434_642_495_649_8,
        0.525_532_409_916_329,
        0.796_666_477_413_626_7,
        0.960_289_856_497_536_3,
    ];
    const W: [f64; 4] = [
        0.362_683_783_378_362,
        0.313_706_645_877_887_3,
        0.222_381_034_453_374_5,
        0.101_228_536_290_376_3,
    ];
    if b <= a {
        return 0.0;
    }
    let h = (b - a) / pieces as f64;
    let mut total = 0.0;
    for k in 0..pieces {
        let mid = a + (k as f64 + 0.5) * h;
        for (x, w) in X.iter().zip(W) {
            total += w * (f(mid - 0.5 * h * x) + f(mid + 0.5 * h * x));
        }
    }
    0.5 * h * total
}

/// Volume of the intersection of two spheres of radii `a` and `b` whose centres are `d` apart (partial overlap).
fn lens_volume(a: f64, b: f64, d: f64) -> f64 {
    std::f64::consts::PI
        * (a + b - d).powi(2)
        * (d * d + 2.0 * d * b - 3.0 * b * b + 2.0 * d * a + 6.0 * a * b - 3.0 * a * a)
        / (12.0 * d)
}

/// Area of the disc of radius r at the origin inside the rectangle [x0, x1] x [y0, y1], exact: the integrand
/// (height of the disc's chord clipped to [y0, y1]) is piecewise one closed form between the breakpoints.
pub fn disc_rectangle_area(r: f64, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
    let (a, b) = (x0.max(-r), x1.min(r));
    if a >= b || y0 >= r || y1 <= -r || y0 >= y1 {
        return 0.0;
    }
    let chord = |x: f64| (r * r - x * x).max(0.0).sqrt();
    // Antiderivative of chord(x).
    let big_s = |x: f64| {
        let x = x.clamp(-r, r);
        0.5 * (x * chord(x) + r * r * (x / r).asin())
    };
    let mut cuts = vec![a, b];
    for y in [y0, y1] {
        if y.abs() < r {
            let x = chord(y);
            cuts.extend([-x, x]);
        }
    }
    cuts.retain(|x| *x >= a && *x <= b);
    cuts.sort_by(|p, q| p.total_cmp(q));
    let mut area = 0.0;
    for w in cuts.windows(2) {
        let (u, v) = (w[0], w[1]);
        if v <= u {
            continue;
        }
        let s = chord(0.5 * (u + v));
        let top_const = y1 < s;
        let bottom_const = y0 > -s;
        if (if top_const { y1 } else { s }) <= (if bottom_const { y0 } else { -s }) {
            continue;
        }
        let integral_s = big_s(v) - big_s(u);
        let top = if top_const { y1 * (v - u) } else { integral_s };
        let bottom = if bottom_const {
            y0 * (v - u)
        } else {
            -integral_s
        };
        area += top - bottom;
    }
    area
}

/// Measure a region from sphere positions and radii and the contacts of the same step; `planar`: 2D discs of
/// this thickness (porosity an area fraction, stress per the cross-section's area times the thickness, as PFC2D).
pub fn measure(
    region: &Region,
    positions: &[Vec3],
    radii: &[f64],
    contacts: &[ContactRow],
    planar: Option<f64>,
) -> Measurement {
    let shape = &region.shape;
    let (volume, solid) = match planar {
        None => (
            shape.volume(),
            positions
                .iter()
                .zip(radii)
                .map(|(p, r)| shape.sphere_volume_inside(p, *r))
                .sum::<f64>(),
        ),
        Some(t) => (
            shape.planar_area() * t,
            positions
                .iter()
                .zip(radii)
                .map(|(p, r)| shape.disc_area_inside(p, *r) * t)
                .sum(),
        ),
    };
    let contains = |p: &Vec3| match planar {
        None => shape.contains(p),
        Some(_) => shape.contains_planar(p),
    };
    let inside: Vec<bool> = positions.iter().map(contains).collect();
    let mut z = vec![0u32; positions.len()];
    let (mut in_region, mut sliding) = (0usize, 0usize);
    let mut sigma = nalgebra::Matrix3::<f64>::zeros();
    let add = |p: usize, point: &Vec3, force_on_p: Vec3, sigma: &mut nalgebra::Matrix3<f64>| {
        if inside[p] {
            *sigma += (point - positions[p]) * force_on_p.transpose();
        }
    };
    for c in contacts {
        let i = c.i as usize;
        z[i] += 1;
        match c.partner {
            Partner::Sphere(j) => {
                z[j as usize] += 1;
                add(i, &c.point, -c.force, &mut sigma);
                add(j as usize, &c.point, c.force, &mut sigma);
            }
            // The wall is body i, the sphere body j.
            Partner::Wall(_) | Partner::Mesh(_) => add(i, &c.point, c.force, &mut sigma),
        }
        if contains(&c.point) {
            in_region += 1;
            sliding += c.sliding as usize;
        }
    }
    let members = inside.iter().filter(|&&b| b).count();
    let total_z: u64 = z
        .iter()
        .zip(&inside)
        .filter(|(_, b)| **b)
        .map(|(z, _)| *z as u64)
        .sum();
    let s = (sigma + sigma.transpose()) * (0.5 / volume);
    Measurement {
        porosity: 1.0 - solid / volume,
        coordination: if members > 0 {
            total_z as f64 / members as f64
        } else {
            f64::NAN
        },
        sliding_fraction: if in_region > 0 {
            sliding as f64 / in_region as f64
        } else {
            f64::NAN
        },
        stress: [
            s[(0, 0)],
            s[(1, 1)],
            s[(2, 2)],
            s[(0, 1)],
            s[(0, 2)],
            s[(1, 2)],
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn disc_in_rectangles() {
        let r = 1.0;
        assert!((disc_rectangle_area(r, -2.0, 2.0, -2.0, 2.0) - PI).abs() < 1e-14);
        assert!((disc_rectangle_area(r, 0.0, 2.0, -2.0, 2.0) - PI / 2.0).abs() < 1e-14);
        assert!((disc_rectangle_area(r, 0.0, 2.0, 0.0, 2.0) - PI / 4.0).abs() < 1e-14);
        // A strip |y| < 0.5: 2 * (0.5 sqrt(0.75) + asin(0.5)).
        let strip = 2.0 * (0.5 * 0.75f64.sqrt() + 0.5f64.asin());
        assert!((disc_rectangle_area(r, -2.0, 2.0, -0.5, 0.5) - strip).abs() < 1e-14);
        assert_eq!(disc_rectangle_area(r, 1.5, 2.0, -1.0, 1.0), 0.0);
        // A square inside the disc.
        assert!((disc_rectangle_area(r, -0.5, 0.5, -0.5, 0.5) - 1.0).abs() < 1e-14);
    }

    #[test]
    fn sphere_cut_by_boxes() {
        let full = 4.0 / 3.0 * PI;
        let c = Vec3::zeros();
        let b = |lo: [f64; 3], hi: [f64; 3]| Shape::Box {
            min: Vec3::from(lo),
            max: Vec3::from(hi),
        };
        let cases = [
            (b([-2.0; 3], [2.0; 3]), full),
            (b([0.0, -2.0, -2.0], [2.0; 3]), full / 2.0),
            (b([0.0; 3], [2.0; 3]), full / 8.0),
            // A cap of height 0.5: pi h^2 (3r - h) / 3.
            (
                b([0.5, -2.0, -2.0], [2.0; 3]),
                PI * 0.25 * (3.0 - 0.5) / 3.0,
            ),
        ];
        for (shape, want) in cases {
            let got = shape.sphere_volume_inside(&c, 1.0);
            assert!((got - want).abs() < 1e-9 * full, "{got} vs {want}");
        }
        // The lens: two unit spheres one radius apart share 5 pi / 12.
        let s = Shape::Sphere {
            centre: Vec3::new(1.0, 0.0, 0.0),
            radius: 1.0,
        };
        assert!((s.sphere_volume_inside(&c, 1.0) - 5.0 * PI / 12.0).abs() < 1e-14);
    }
}
