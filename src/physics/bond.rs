//! PFC's linear parallel bond: a cement patch of radius R = lambda min(R1, R2) between two bodies, in parallel with
//! their contact, carrying force and moment through normal and shear stiffnesses per unit area; it breaks when the
//! largest normal stress sigma = -Fn/A + |Mb| R/I or shear stress tau = |Fs|/A + |Mt| R/J exceeds its strength.
//! PFC's contact bond glues the contact itself (`contact_bond`). WGSL twins: `parallel_bond`, `contact_bond` in
//! `shaders/bonds.wgsl`.
use crate::Vec3;

/// Which cement a bond is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BondKind {
    /// PFC's linear parallel bond: a cement patch beside the contact (stiffness per area, strengths in Pa).
    #[default]
    Parallel,
    /// PFC's contact bond: the contact itself glued (the contact's kn, ks; no slip, tension allowed; strengths
    /// in N); once broken the pair is an ordinary frictional contact.
    Contact,
}

/// A bond's stiffness and strength.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BondLaw {
    pub kind: BondKind,
    /// Parallel: normal and shear stiffness per unit area [Pa/m]; contact: the contact's springs [N/m].
    pub kn: f64,
    pub ks: f64,
    /// Parallel: tensile and shear strength [Pa]; contact: the largest tension and shear force [N].
    pub tensile_strength: f64,
    pub shear_strength: f64,
    /// Bond radius over the smaller body radius.
    pub radius_multiplier: f64,
    /// 0: a round cement patch (3D); in 2D the disc thickness t, the patch a 2R x t rectangle (PFC2D).
    pub thickness: f64,
}

/// A bond's forces and moment (on body j; body i receives the opposite), carried from step to step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BondState {
    /// Normal force, compression positive [N].
    pub normal: f64,
    /// Shear force [N].
    pub shear: Vec3,
    /// Moment, bending and twisting [N m].
    pub moment: Vec3,
}

/// What a bond did in one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BondOutcome {
    pub state: BondState,
    /// Force on j at the contact point and moment on j.
    pub force_on_j: Vec3,
    pub moment_on_j: Vec3,
    /// Largest normal (tension positive) and shear stress on the cement [Pa].
    pub sigma: f64,
    pub tau: f64,
    /// The bond broke this step (its forces are then zero).
    pub broken: bool,
    /// Elastic energy in the bond after the step (before a break: released) [J].
    pub strain_energy: f64,
}

/// Area, moment of inertia and polar moment of a bond of radius r: a disc (thickness 0), or in 2D the 2r x t
/// rectangle of PFC2D (A = 2 r t, I = 2/3 r^3 t; no twisting in the plane, J = I is never loaded).
pub fn bond_section(r: f64, thickness: f64) -> (f64, f64, f64) {
    let pi = std::f64::consts::PI;
    if thickness > 0.0 {
        let i = 2.0 / 3.0 * r.powi(3) * thickness;
        return (2.0 * r * thickness, i, i);
    }
    (pi * r * r, 0.25 * pi * r.powi(4), 0.5 * pi * r.powi(4))
}

/// Rotate a vector carried from the last step into the plane normal to n (magnitude kept), as the shear history.
fn carry(v: Vec3, n: Vec3) -> Vec3 {
    let m = v.norm();
    let p = v - n * n.dot(&v);
    let pn = p.norm();
    if pn <= 0.0 || m <= 0.0 {
        Vec3::zeros()
    } else {
        p * (m / pn)
    }
}

/// One step of a parallel bond between spheres of radii `ri`, `rj`: `normal` from i to j, `velocity` of j
/// relative to i at the contact point and `spin` of j relative to i, over `dt`. Increments: dFn = -kn A (u.n) dt,
/// dFs = -ks A u_t dt, dMb = -kn I dtheta_b, dMt = -ks J dtheta_t (PFC's incremental update; the bond forms
/// stress-free).
pub fn parallel_bond(
    law: &BondLaw,
    before: &BondState,
    (ri, rj): (f64, f64),
    normal: Vec3,
    velocity: Vec3,
    spin: Vec3,
    dt: f64,
) -> BondOutcome {
    let r = law.radius_multiplier * ri.min(rj);
    let (area, inertia, polar) = bond_section(r, law.thickness);
    let un = velocity.dot(&normal);
    let ut = velocity - normal * un;
    let twist_rate = spin.dot(&normal);
    let bend_rate = spin - normal * twist_rate;
    let fn_ = before.normal - law.kn * area * un * dt;
    let fs = carry(before.shear, normal) - ut * (law.ks * area * dt);
    // The moment's bending part lies in the plane, its twisting part along n.
    let m_before = before.moment;
    let mt_before = m_before.dot(&normal);
    let mb = carry(m_before - normal * mt_before, normal) - bend_rate * (law.kn * inertia * dt);
    let mt = mt_before - twist_rate * law.ks * polar * dt;
    let sigma = -fn_ / area + mb.norm() * r / inertia;
    let tau = fs.norm() / area + mt.abs() * r / polar;
    let strain_energy = fn_ * fn_ / (2.0 * law.kn * area)
        + fs.norm_squared() / (2.0 * law.ks * area)
        + mb.norm_squared() / (2.0 * law.kn * inertia)
        + mt * mt / (2.0 * law.ks * polar);
    let broken = sigma > law.tensile_strength || tau > law.shear_strength;
    let state = BondState {
        normal: fn_,
        shear: fs,
        moment: mb + normal * mt,
    };
    if broken {
        return BondOutcome {
            state: BondState::default(),
            force_on_j: Vec3::zeros(),
            moment_on_j: Vec3::zeros(),
            sigma,
            tau,
            broken,
            strain_energy,
        };
    }
    BondOutcome {
        state,
        force_on_j: normal * fn_ + fs,
        moment_on_j: state.moment,
        sigma,
        tau,
        broken,
        strain_energy,
    }
}

/// One step of a contact bond: the contact glued, with the contact's springs. Normal force (compression
/// positive, tension allowed) and shear force grow incrementally, dFn = -kn u_n dt and dFs = -ks u_t dt (the shear
/// force carried into the new tangent plane), without slip; it breaks when the tension exceeds `tensile_strength`
/// or the shear force `shear_strength` (forces). A bond starts from `bond_start`. `sigma`, `tau` report
/// the tension and the shear force [N]; no moment.
pub fn contact_bond(
    law: &BondLaw,
    before: &BondState,
    normal: Vec3,
    velocity: Vec3,
    dt: f64,
) -> BondOutcome {
    let un = velocity.dot(&normal);
    let fn_ = before.normal - law.kn * un * dt;
    let fs = carry(before.shear, normal) - (velocity - normal * un) * (law.ks * dt);
    let (sigma, tau) = (-fn_, fs.norm());
    let strain_energy = fn_ * fn_ / (2.0 * law.kn)
        + if law.ks > 0.0 {
            fs.norm_squared() / (2.0 * law.ks)
        } else {
            0.0
        };
    let broken = sigma > law.tensile_strength || tau > law.shear_strength;
    let state = if broken {
        BondState::default()
    } else {
        BondState {
            normal: fn_,
            shear: fs,
            moment: Vec3::zeros(),
        }
    };
    BondOutcome {
        state,
        force_on_j: normal * state.normal + state.shear,
        moment_on_j: Vec3::zeros(),
        sigma,
        tau,
        broken,
        strain_energy,
    }
}

/// A bond's state when it is made between spheres overlapping by `overlap` (negative: a gap): a parallel bond
/// forms stress-free; a contact bond takes over the contact's normal force kn * overlap (zero across a gap, so
/// it forms stress-free there).
pub fn bond_start(law: &BondLaw, overlap: f64) -> BondState {
    match law.kind {
        BondKind::Parallel => BondState::default(),
        BondKind::Contact => BondState {
            normal: law.kn * overlap.max(0.0),
            ..BondState::default()
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_contact_bond_holds_tension_without_slip_until_its_strength() {
        let law = BondLaw {
            kind: BondKind::Contact,
            kn: 1e4,
            ks: 4e3,
            tensile_strength: 1.005,
            shear_strength: 2.002,
            radius_multiplier: 1.0,
            thickness: 0.0,
        };
        let n = Vec3::x();
        // Made at an overlap of 10 um: the contact's 0.1 N. Pulled apart at 1 m/s in steps of 1 us: 0.01 N
        // less per step, tension from step 10, broken when it passes 1.005 N (step 110).
        let mut st = bond_start(&law, 10e-6);
        assert_eq!(st.normal, 0.1);
        for k in 0..200 {
            let o = contact_bond(&law, &st, n, Vec3::x(), 1e-6);
            if o.broken {
                assert_eq!(k, 110, "broke at step {k}");
                break;
            }
            assert!((o.force_on_j.x - (0.1 - 0.01 * (k + 1) as f64)).abs() < 1e-12);
            st = o.state;
        }
        // Sheared at 1 m/s: 1.6 N after 400 steps (no Coulomb limit), broken past 2.002 N (step 500).
        let mut st = bond_start(&law, 0.0);
        for k in 0..600 {
            let o = contact_bond(&law, &st, n, Vec3::y(), 1e-6);
            if k == 399 {
                assert!((o.force_on_j.y + 1.6).abs() < 1e-9 && !o.broken);
            }
            if o.broken {
                assert_eq!(k, 500, "broke at step {k}");
                return;
            }
            st = o.state;
        }
        panic!("never broke");
    }

    const LAW: BondLaw = BondLaw {
        kind: BondKind::Parallel,
        kn: 1e12,
        ks: 4e11,
        tensile_strength: 1e6,
        shear_strength: 2e6,
        radius_multiplier: 1.0,
        thickness: 0.0,
    };

    #[test]
    fn pulling_apart_loads_the_bond_in_tension_until_it_breaks() {
        let n = Vec3::new(1.0, 0.0, 0.0);
        let (area, _, _) = bond_section(1e-3, 0.0);
        // Separating at 1 mm/s for one step of 1 us: Fn = -kn A du.
        let out = parallel_bond(
            &LAW,
            &BondState::default(),
            (1e-3, 2e-3),
            n,
            n * 1e-3,
            Vec3::zeros(),
            1e-6,
        );
        assert!((out.state.normal + LAW.kn * area * 1e-9).abs() < 1e-12 * LAW.kn * area);
        assert!((out.sigma - LAW.kn * 1e-9).abs() < 1e-6);
        assert!(!out.broken);
        // Tension beyond the strength breaks it and drops its forces.
        let stretched = BondState {
            normal: -1.01 * LAW.tensile_strength * area,
            ..BondState::default()
        };
        let out = parallel_bond(
            &LAW,
            &stretched,
            (1e-3, 1e-3),
            n,
            Vec3::zeros(),
            Vec3::zeros(),
            1e-6,
        );
        assert!(out.broken && out.force_on_j == Vec3::zeros());
    }

    #[test]
    fn bending_and_twisting_build_moments_and_stresses() {
        let n = Vec3::new(0.0, 0.0, 1.0);
        let r = 1e-3;
        let (_, inertia, polar) = bond_section(r, 0.0);
        let spin = Vec3::new(2.0, 0.0, 3.0);
        let out = parallel_bond(
            &LAW,
            &BondState::default(),
            (r, r),
            n,
            Vec3::zeros(),
            spin,
            1e-6,
        );
        let mb = -LAW.kn * inertia * 2.0 * 1e-6;
        let mt = -LAW.ks * polar * 3.0 * 1e-6;
        assert!((out.moment_on_j - Vec3::new(mb, 0.0, mt)).norm() < 1e-12 * mb.abs());
        assert!((out.sigma - mb.abs() * r / inertia).abs() < 1e-9 * out.sigma);
        assert!((out.tau - mt.abs() * r / polar).abs() < 1e-9 * out.tau);
    }
}
