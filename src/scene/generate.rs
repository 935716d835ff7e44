//! Particle generators: jittered lattices and random non-overlapping fills with a size distribution.
//! Random numbers come from splitmix64, the generator the standard benchmark scene (../shared/bench) is defined with.
use crate::Vec3;
use std::collections::HashMap;

/// splitmix64 as ../shared/bench/README.md defines it (all arithmetic mod 2^64).
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Uniform in [0, 1) from a 64-bit value: (x >> 11) / 2^53.
pub fn unit_f64(x: u64) -> f64 {
    (x >> 11) as f64 / (1u64 << 53) as f64
}

/// A counter-based stream: the k-th draw is splitmix64(seed + k).
#[derive(Clone, Debug)]
pub struct Stream {
    seed: u64,
    counter: u64,
}

impl Stream {
    pub fn new(seed: u64) -> Self {
        Stream { seed, counter: 0 }
    }
    pub fn next_f64(&mut self) -> f64 {
        let u = unit_f64(splitmix64(self.seed.wrapping_add(self.counter)));
        self.counter = self.counter.wrapping_add(1);
        u
    }
}

/// A size distribution (already validated).
#[derive(Clone, Debug, PartialEq)]
pub enum SizeDistribution {
    Fixed(f64),
    /// Uniform in [min, max].
    Uniform(f64, f64),
    /// Discrete radii with number fractions (normalised).
    Mix(Vec<(f64, f64)>),
}

impl SizeDistribution {
    pub fn max_radius(&self) -> f64 {
        match self {
            SizeDistribution::Fixed(r) => *r,
            SizeDistribution::Uniform(_, b) => *b,
            SizeDistribution::Mix(m) => m.iter().map(|p| p.0).fold(0.0, f64::max),
        }
    }

    pub fn draw(&self, rng: &mut Stream) -> f64 {
        match self {
            SizeDistribution::Fixed(r) => *r,
            SizeDistribution::Uniform(a, b) => a + (b - a) * rng.next_f64(),
            SizeDistribution::Mix(m) => {
                let total: f64 = m.iter().map(|p| p.1).sum();
                let mut u = rng.next_f64() * total;
                for &(r, w) in m {
                    if u < w {
                        return r;
                    }
                    u -= w;
                }
                m.last().map(|p| p.0).unwrap_or(0.0)
            }
        }
    }
}

/// Cubic lattice of nx*ny*nz sites, id = i + nx (j + ny k), centre = origin + (index + 0.5) spacing + jitter (2u - 1)
/// per axis with u = unit(splitmix64(seed + 3 id + c)), c = 0, 1, 2 — exactly the benchmark scene's definition.
/// Radii of non-fixed distributions are drawn in id order from the stream seeded `seed ^ 0x5EED`.
pub fn lattice(
    origin: Vec3,
    counts: [usize; 3],
    spacing: f64,
    jitter: f64,
    seed: u64,
    sizes: &SizeDistribution,
) -> Vec<(Vec3, f64)> {
    let [nx, ny, nz] = counts;
    let mut radii = Stream::new(seed ^ 0x5EED);
    let mut out = Vec::with_capacity(nx * ny * nz);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let id = (i + nx * (j + ny * k)) as u64;
                let idx = [i, j, k];
                let p = Vec3::from_fn(|c, _| {
                    let u = unit_f64(splitmix64(seed.wrapping_add(3 * id + c as u64)));
                    origin[c] + (idx[c] as f64 + 0.5) * spacing + jitter * (2.0 * u - 1.0)
                });
                out.push((p, sizes.draw(&mut radii)));
            }
        }
    }
    out
}

/// A uniformly random orientation (Shoemake's method from three uniforms), or in 2D a uniform turn about z.
pub fn random_orientation(rng: &mut Stream, planar: bool) -> nalgebra::UnitQuaternion<f64> {
    use std::f64::consts::TAU;
    if planar {
        return nalgebra::UnitQuaternion::from_axis_angle(&Vec3::z_axis(), TAU * rng.next_f64());
    }
    let (u1, u2, u3) = (rng.next_f64(), rng.next_f64(), rng.next_f64());
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        b * (TAU * u3).cos(),
        a * (TAU * u2).sin(),
        a * (TAU * u2).cos(),
        b * (TAU * u3).sin(),
    ))
}

/// Why a random fill stopped early.
#[derive(Clone, Debug, PartialEq)]
pub struct FillShortfall {
    pub placed: usize,
    pub requested: usize,
    pub packing_fraction: f64,
}

/// Random sequential addition of `count` non-overlapping spheres inside [lo, hi] (each sphere fully inside),
/// largest radii first, at most `max_attempts` tries per sphere. `planar`: discs in the plane z = 0 inside the
/// x-y rectangle (the packing fraction is then an area fraction).
pub fn random_fill(
    lo: Vec3,
    hi: Vec3,
    count: usize,
    sizes: &SizeDistribution,
    seed: u64,
    max_attempts: usize,
    planar: bool,
) -> Result<Vec<(Vec3, f64)>, FillShortfall> {
    let mut rng = Stream::new(seed);
    let mut radii: Vec<f64> = (0..count).map(|_| sizes.draw(&mut rng)).collect();
    radii.sort_by(|a, b| b.total_cmp(a));
    let cell = 2.0 * sizes.max_radius();
    let key = |p: &Vec3| -> [i64; 3] { [0, 1, 2].map(|c| ((p[c] - lo[c]) / cell).floor() as i64) };
    let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    let mut placed: Vec<(Vec3, f64)> = Vec::with_capacity(count);
    let axes = if planar { 2 } else { 3 };
    let box_volume = (hi - lo).iter().take(axes).product::<f64>();
    for &r in &radii {
        let mut ok = false;
        for _ in 0..max_attempts {
            let p = Vec3::from_fn(|c, _| {
                if c < axes {
                    lo[c] + r + (hi[c] - lo[c] - 2.0 * r) * rng.next_f64()
                } else {
                    0.0
                }
            });
            let k = key(&p);
            let mut free = true;
            'search: for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        if let Some(ids) = grid.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) {
                            for &id in ids {
                                let (q, rq) = placed[id as usize];
                                if (p - q).norm_squared() < (r + rq) * (r + rq) {
                                    free = false;
                                    break 'search;
                                }
                            }
                        }
                    }
                }
            }
            if free {
                grid.entry(k).or_default().push(placed.len() as u32);
                placed.push((p, r));
                ok = true;
                break;
            }
        }
        if !ok {
            let solid: f64 = placed
                .iter()
                .map(|s| super::body_mass(1.0, s.1, planar.then_some(1.0)).0)
                .sum();
            return Err(FillShortfall {
                placed: placed.len(),
                requested: count,
                packing_fraction: solid / box_volume,
            });
        }
    }
    Ok(placed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_known_value() {
        // Reference value of splitmix64 seeded with 0 (first output of the published generator).
        assert_eq!(splitmix64(0), 0xE220_A839_7B1D_CDAF);
    }

    #[test]
    fn random_fill_never_overlaps_and_stays_inside() {
        let sizes = SizeDistribution::Mix(vec![(0.5, 1.0), (1.0, 1.0)]);
        let lo = Vec3::zeros();
        let hi = Vec3::new(20.0, 20.0, 20.0);
        let s = random_fill(lo, hi, 300, &sizes, 7, 5000, false).expect("fits");
        for (a, &(p, r)) in s.iter().enumerate() {
            for c in 0..3 {
                assert!(p[c] - r >= lo[c] && p[c] + r <= hi[c]);
            }
            for &(q, rq) in &s[a + 1..] {
                assert!((p - q).norm() >= r + rq);
            }
        }
        let small = s.iter().filter(|x| x.1 == 0.5).count();
        assert!(
            (100..200).contains(&small),
            "number fractions are 1:1, got {small} small of 300"
        );
    }

    #[test]
    fn planar_random_fill_places_discs_in_the_plane() {
        let sizes = SizeDistribution::Fixed(0.5);
        let (lo, hi) = (Vec3::new(0.0, 0.0, -3.0), Vec3::new(10.0, 10.0, 5.0));
        let s = random_fill(lo, hi, 60, &sizes, 3, 5000, true).expect("fits");
        for (a, &(p, r)) in s.iter().enumerate() {
            assert_eq!(p.z, 0.0);
            assert!(p.x - r >= 0.0 && p.x + r <= 10.0 && p.y - r >= 0.0 && p.y + r <= 10.0);
            for &(q, rq) in &s[a + 1..] {
                assert!((p - q).norm() >= r + rq);
            }
        }
        // 9 discs of radius 0.5 cannot fit a 2 x 2 square: the shortfall is an area fraction.
        let e = random_fill(lo, Vec3::new(2.0, 2.0, 5.0), 9, &sizes, 3, 200, true)
            .expect_err("cannot fit 9");
        let expect = e.placed as f64 * std::f64::consts::PI * 0.25 / 4.0;
        assert!((e.packing_fraction - expect).abs() < 1e-12);
    }

    #[test]
    fn random_fill_reports_a_box_too_small() {
        let e = random_fill(
            Vec3::zeros(),
            Vec3::new(2.0, 2.0, 2.0),
            50,
            &SizeDistribution::Fixed(0.5),
            1,
            100,
            false,
        );
        let e = e.expect_err("cannot fit 50");
        assert!(e.placed < 50 && e.placed >= 1);
    }
}
