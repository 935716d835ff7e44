//! The linear contact law on four contacts at once, one per SIMD lane: the CPU reference's path for its commonest
//! case. Scalar twin: `contact.rs` (`contact_force` with `ContactModel::Linear`, `rotate_shear`, `coulomb_limit`,
//! `slip_dissipation`): the same operations in the same order in every lane, branches made selects, so each lane
//! gets the scalar copy's bits (`tests::lanes_match_the_scalar_law_bit_for_bit`).
use super::contact::{ContactState, SMALL_TWIST, small_sin_cos};
use super::material::{ContactModel, PairLaw};
use crate::Vec3;
use wide::f64x4;

/// Four 3-vectors, one per lane.
#[derive(Clone, Copy, Debug)]
pub struct V3x4 {
    pub x: f64x4,
    pub y: f64x4,
    pub z: f64x4,
}

impl V3x4 {
    pub const ZERO: V3x4 = V3x4 {
        x: f64x4::ZERO,
        y: f64x4::ZERO,
        z: f64x4::ZERO,
    };

    /// Lane k holds `v[k]`.
    #[inline(always)]
    pub fn gather(v: [Vec3; 4]) -> Self {
        V3x4 {
            x: f64x4::new([v[0].x, v[1].x, v[2].x, v[3].x]),
            y: f64x4::new([v[0].y, v[1].y, v[2].y, v[3].y]),
            z: f64x4::new([v[0].z, v[1].z, v[2].z, v[3].z]),
        }
    }

    /// `v` in every lane.
    #[inline(always)]
    pub fn splat(v: Vec3) -> Self {
        V3x4 {
            x: f64x4::splat(v.x),
            y: f64x4::splat(v.y),
            z: f64x4::splat(v.z),
        }
    }

    /// The four vectors.
    #[inline(always)]
    pub fn lanes(self) -> [Vec3; 4] {
        let (x, y, z) = (self.x.to_array(), self.y.to_array(), self.z.to_array());
        let v = |k: usize| Vec3::new(x[k], y[k], z[k]);
        [v(0), v(1), v(2), v(3)]
    }

    /// nalgebra's order: (x x' + y y') + z z'.
    #[inline(always)]
    pub fn dot(self, o: V3x4) -> f64x4 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    /// nalgebra's `norm_squared`: 0 + the dot with itself.
    #[inline(always)]
    pub fn norm_squared(self) -> f64x4 {
        f64x4::ZERO + self.dot(self)
    }

    #[inline(always)]
    pub fn cross(self, b: V3x4) -> V3x4 {
        V3x4 {
            x: self.y * b.z - self.z * b.y,
            y: self.z * b.x - self.x * b.z,
            z: self.x * b.y - self.y * b.x,
        }
    }

    #[inline(always)]
    pub fn scale(self, s: f64x4) -> V3x4 {
        V3x4 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }

    /// `if_true` in the lanes where `mask` is set, else `if_false`.
    #[inline(always)]
    pub fn select(mask: f64x4, if_true: V3x4, if_false: V3x4) -> V3x4 {
        V3x4 {
            x: mask.select(if_true.x, if_false.x),
            y: mask.select(if_true.y, if_false.y),
            z: mask.select(if_true.z, if_false.z),
        }
    }
}

impl std::ops::Add for V3x4 {
    type Output = V3x4;
    #[inline(always)]
    fn add(self, o: V3x4) -> V3x4 {
        V3x4 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
}

impl std::ops::Sub for V3x4 {
    type Output = V3x4;
    #[inline(always)]
    fn sub(self, o: V3x4) -> V3x4 {
        V3x4 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
}

impl std::ops::Neg for V3x4 {
    type Output = V3x4;
    #[inline(always)]
    fn neg(self) -> V3x4 {
        V3x4 {
            x: -self.x,
            y: -self.y,
            z: -self.z,
        }
    }
}

/// A linear law's constants, the same in all four lanes (`PairLaw` with `ContactModel::Linear`).
#[derive(Clone, Copy, Debug)]
pub struct LinearLaw {
    pub kn: f64,
    pub ks: f64,
    pub friction: f64,
    pub damping_ratio_normal: f64,
    pub damping_ratio_shear: f64,
    pub clip_attractive: bool,
}

impl LinearLaw {
    /// A linear law's constants; `None` for another model.
    pub fn of(law: &PairLaw) -> Option<Self> {
        match law.model {
            ContactModel::Linear { kn, ks } => Some(LinearLaw {
                kn,
                ks,
                friction: law.friction,
                damping_ratio_normal: law.damping_ratio_normal,
                damping_ratio_shear: law.damping_ratio_shear,
                clip_attractive: law.clip_attractive,
            }),
            ContactModel::HertzMindlin { .. } => None,
        }
    }
}

/// Four contacts' geometry (`ContactGeometry`, lane by lane).
#[derive(Clone, Copy, Debug)]
pub struct GeometryX4 {
    pub normal: V3x4,
    pub overlap: f64x4,
    pub relative_velocity: V3x4,
    pub twist: f64x4,
    pub m_star: f64x4,
}

/// What `contact_force` returns, lane by lane; `ContactOutcome`s by `outcomes`.
#[derive(Clone, Copy, Debug)]
pub struct OutcomeX4 {
    pub force_on_j: V3x4,
    pub normal_force: f64x4,
    pub viscous_force: V3x4,
    pub strain_energy: f64x4,
    pub shear_strain_energy: f64x4,
    pub slip_energy: f64x4,
    /// All ones where the contact slides.
    pub sliding: f64x4,
    pub elastic_force: f64x4,
}

#[cfg(test)]
impl OutcomeX4 {
    /// Lane by lane (the engine reads only the lanes it needs, `cpu::contacts::sphere_contacts_x4`).
    fn outcomes(&self, ks: f64) -> [super::contact::ContactOutcome; 4] {
        let (f, v) = (self.force_on_j.lanes(), self.viscous_force.lanes());
        let [nf, se, sse, sl, sliding, ef] = [
            self.normal_force,
            self.strain_energy,
            self.shear_strain_energy,
            self.slip_energy,
            self.sliding,
            self.elastic_force,
        ]
        .map(|x| x.to_array());
        std::array::from_fn(|k| super::contact::ContactOutcome {
            force_on_j: f[k],
            normal_force: nf[k],
            viscous_force: v[k],
            strain_energy: se[k],
            shear_strain_energy: sse[k],
            slip_energy: sl[k],
            sliding: sliding[k].to_bits() != 0,
            elastic_force: ef[k],
            shear_stiffness: ks,
        })
    }
}

/// `contact_force` for the linear model on four contacts; `shear` is their histories, updated in place.
#[inline(always)]
pub fn linear_contact_force_x4(
    law: &LinearLaw,
    geo: &GeometryX4,
    shear: &mut V3x4,
    dt: f64,
) -> OutcomeX4 {
    let zero = f64x4::ZERO;
    let n = geo.normal;
    let (kn, ks) = (f64x4::splat(law.kn), f64x4::splat(law.ks));
    // linear_normal
    let elastic_force = kn * geo.overlap;
    let elastic_strain = f64x4::splat(0.5) * kn * geo.overlap * geo.overlap;
    let un = geo.relative_velocity.dot(n);
    let ut = geo.relative_velocity - n.scale(un);
    // dashpot_coefficient, linear: 2 zeta sqrt(k m*)
    let cn = f64x4::splat(2.0) * f64x4::splat(law.damping_ratio_normal) * (kn * geo.m_star).sqrt();
    let mut normal_force = elastic_force - cn * un;
    if law.clip_attractive {
        normal_force = normal_force.simd_lt(zero).select(zero, normal_force);
    }
    let normal_viscous = normal_force - elastic_force;

    let carried = rotate_shear_x4(*shear, n, geo.twist);
    let displacement = ut.scale(f64x4::splat(dt));
    let trial = carried - displacement.scale(ks);
    let limit = f64x4::splat(law.friction) * elastic_force;
    // coulomb_limit
    let t2 = trial.norm_squared();
    let sliding = limit.simd_lt(zero) | t2.simd_gt(limit * limit);
    let clamped = limit.simd_lt(zero).select(zero, limit);
    let scaled = V3x4::select(
        t2.simd_gt(zero),
        trial.scale(clamped / t2.sqrt()),
        V3x4::ZERO,
    );
    let new_shear = V3x4::select(sliding, scaled, trial);
    // slip_dissipation where sliding
    let work = f64x4::splat(-0.5) * (carried + new_shear).dot(displacement);
    let stored = if law.ks > 0.0 {
        (new_shear.norm_squared() - carried.norm_squared()) / (f64x4::splat(2.0) * ks)
    } else {
        zero
    };
    let slip_energy = sliding.select(work - stored, zero);
    *shear = new_shear;

    let shear_viscous = if law.damping_ratio_shear == 0.0 {
        V3x4::ZERO
    } else {
        let ct =
            f64x4::splat(2.0) * f64x4::splat(law.damping_ratio_shear) * (ks * geo.m_star).sqrt();
        V3x4::select(sliding, V3x4::ZERO, (-ut).scale(ct))
    };
    let shear_strain = if law.ks > 0.0 {
        new_shear.norm_squared() / (f64x4::splat(2.0) * ks)
    } else {
        zero
    };
    OutcomeX4 {
        force_on_j: n.scale(normal_force) + new_shear + shear_viscous,
        normal_force,
        viscous_force: n.scale(normal_viscous) + shear_viscous,
        strain_energy: elastic_strain + shear_strain,
        shear_strain_energy: shear_strain,
        slip_energy,
        sliding,
        elastic_force,
    }
}

/// `rotate_shear` on four histories: the small-angle and small-tilt series where the scalar copy takes them, the
/// scalar copy's exact forms elsewhere (a lane with a twist past `SMALL_TWIST` gets libm's sine and cosine).
#[inline(always)]
pub fn rotate_shear_x4(shear: V3x4, normal: V3x4, twist: f64x4) -> V3x4 {
    let zero = f64x4::ZERO;
    let m2 = shear.norm_squared();
    let along = normal.dot(shear);
    let projected = shear - normal.scale(along);
    let p2 = projected.norm_squared();
    let none = p2.simd_le(zero) | m2.simd_le(zero);
    let c = along * along * (f64x4::ONE / m2);
    let series = f64x4::ONE + c * (f64x4::splat(0.5) + f64x4::splat(0.375) * c);
    let scale = c
        .simd_lt(f64x4::splat(1e-6))
        .select(series, (m2 / p2).sqrt());
    let v = projected.scale(scale);
    // small_sin_cos
    let a = twist;
    let a2 = a * a;
    let mut sin = a - a * a2 * (f64x4::splat(1.0 / 6.0) - a2 * f64x4::splat(1.0 / 120.0));
    let mut cos = f64x4::ONE - a2 * (f64x4::splat(0.5) - a2 * f64x4::splat(1.0 / 24.0));
    let small = a.abs().simd_lt(f64x4::splat(SMALL_TWIST));
    if !small.all() {
        let (mut s, mut k) = (sin.to_array(), cos.to_array());
        let (aa, ok) = (a.to_array(), small.to_array());
        for l in 0..4 {
            if ok[l] == 0.0 {
                (s[l], k[l]) = small_sin_cos(aa[l]);
            }
        }
        (sin, cos) = (f64x4::new(s), f64x4::new(k));
    }
    let turned = v.scale(cos) + normal.cross(v).scale(sin);
    let out = V3x4::select(twist.simd_eq(zero), v, turned);
    V3x4::select(none, V3x4::ZERO, out)
}

/// The lanes' histories.
#[inline(always)]
pub fn states(shear: V3x4) -> [ContactState; 4] {
    let s = shear.lanes();
    let c = |k: usize| ContactState { shear: s[k] };
    [c(0), c(1), c(2), c(3)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::contact::{ContactGeometry, contact_force};
    use crate::scene::generate::Stream;

    #[test]
    fn lanes_match_the_scalar_law_bit_for_bit() {
        let mut stream = Stream::new(7);
        let mut r = |lo: f64, hi: f64| lo + (hi - lo) * stream.next_f64();
        for (clip, zeta_t, friction) in [(false, 0.1, 0.5), (true, 0.0, 0.3), (false, 0.2, 0.0)] {
            let law = PairLaw {
                model: ContactModel::Linear {
                    kn: 100.0,
                    ks: 28.6,
                },
                friction,
                rolling_friction: 0.0,
                damping_ratio_normal: 0.215,
                damping_ratio_shear: zeta_t,
                clip_attractive: clip,
            };
            let lanes = LinearLaw::of(&law).expect("a linear law");
            for _ in 0..2000 {
                let geos: [ContactGeometry; 4] = std::array::from_fn(|_| {
                    let n = Vec3::new(r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0)).normalize();
                    ContactGeometry {
                        normal: n,
                        overlap: r(0.0, 2e-5),
                        relative_velocity: Vec3::new(r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0))
                            * r(0.0, 0.05),
                        // Mostly small twists, a few past the series (libm there).
                        twist: if r(0.0, 1.0) < 0.1 {
                            r(-0.1, 0.1)
                        } else {
                            r(-1e-4, 1e-4)
                        },
                        r_star: 2.5e-4,
                        m_star: r(5e-7, 8e-7),
                    }
                });
                // Histories: fresh (zero), nearly in the tangent plane, and tilted out of it.
                let shears: [Vec3; 4] = std::array::from_fn(|k| match k {
                    0 => Vec3::zeros(),
                    1 => {
                        let s = Vec3::new(r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0)) * 1e-4;
                        s - geos[k].normal * geos[k].normal.dot(&s) * r(0.9999, 1.0)
                    }
                    _ => Vec3::new(r(-1.0, 1.0), r(-1.0, 1.0), r(-1.0, 1.0)) * r(0.0, 1e-3),
                });
                let dt = 4.576456e-5;
                let g = GeometryX4 {
                    normal: V3x4::gather(geos.map(|g| g.normal)),
                    overlap: f64x4::new(geos.map(|g| g.overlap)),
                    relative_velocity: V3x4::gather(geos.map(|g| g.relative_velocity)),
                    twist: f64x4::new(geos.map(|g| g.twist)),
                    m_star: f64x4::new(geos.map(|g| g.m_star)),
                };
                let mut shear = V3x4::gather(shears);
                let out = linear_contact_force_x4(&lanes, &g, &mut shear, dt).outcomes(28.6);
                let after = states(shear);
                for k in 0..4 {
                    let mut state = ContactState { shear: shears[k] };
                    let want = contact_force(&law, &geos[k], &mut state, dt);
                    let bits = |v: Vec3| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
                    assert_eq!(bits(out[k].force_on_j), bits(want.force_on_j), "lane {k}");
                    assert_eq!(bits(out[k].viscous_force), bits(want.viscous_force));
                    assert_eq!(bits(after[k].shear), bits(state.shear));
                    for (a, b) in [
                        (out[k].normal_force, want.normal_force),
                        (out[k].strain_energy, want.strain_energy),
                        (out[k].shear_strain_energy, want.shear_strain_energy),
                        (out[k].slip_energy, want.slip_energy),
                        (out[k].elastic_force, want.elastic_force),
                    ] {
                        assert_eq!(a.to_bits(), b.to_bits(), "lane {k}: {a} against {b}");
                    }
                    assert_eq!(out[k].sliding, want.sliding);
                }
            }
        }
    }
}
