//! Clumps: rigid groups of spheres (PFC's clumps). A template's mass properties — mass the sum of the members',
//! inertia tensor the members' own plus their parallel-axis terms about the centre of mass, principal axes — and
//! the rigid-body leapfrog of one clump with velocities and angular momentum at half steps (Fincham's scheme).
//! WGSL twin: `shaders/clumps.wgsl` (`rigid_spin`, `rigid_velocities`).
use crate::Vec3;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};

/// One member of a template: centre (template frame), radius, mass and own moment of inertia.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Member {
    pub centre: Vec3,
    pub radius: f64,
    pub mass: f64,
    pub inertia: f64,
}

/// A template's mass properties.
#[derive(Clone, Debug, PartialEq)]
pub struct MassProperties {
    pub mass: f64,
    /// Centre of mass in the template frame.
    pub centre: Vec3,
    /// Principal moments of inertia about the centre of mass.
    pub principal: Vec3,
    /// From the principal frame to the template frame (a proper rotation).
    pub axes: UnitQuaternion<f64>,
    /// Member centres in the principal frame (relative to the centre of mass).
    pub offsets: Vec<Vec3>,
}

/// Mass = sum of member masses (overlaps counted twice, as the issue states PFC's rule); inertia tensor about the
/// centre of mass I = sum (I_k 1 + m_k (|d_k|^2 1 - d_k d_k^T)); principal axes from its eigenvectors (a
/// right-handed frame). `planar`: 2D discs, z stays a principal axis and only the x-y block is diagonalised.
pub fn mass_properties(members: &[Member], planar: bool) -> MassProperties {
    let mass: f64 = members.iter().map(|m| m.mass).sum();
    let centre = members
        .iter()
        .fold(Vec3::zeros(), |a, m| a + m.centre * m.mass)
        / mass;
    let mut tensor = Matrix3::zeros();
    for m in members {
        let d = m.centre - centre;
        tensor += Matrix3::identity() * (m.inertia + m.mass * d.norm_squared())
            - d * d.transpose() * m.mass;
    }
    let (principal, rotation) = if planar {
        // The x-y block's principal angle; I_zz is the sum of the members' own and m d^2 terms.
        let angle = 0.5 * (2.0 * tensor[(0, 1)]).atan2(tensor[(0, 0)] - tensor[(1, 1)]);
        let r = Rotation3::from_axis_angle(&Vec3::z_axis(), angle);
        let d = r.matrix().transpose() * tensor * r.matrix();
        (Vec3::new(d[(0, 0)], d[(1, 1)], d[(2, 2)]), r)
    } else {
        let e = nalgebra::SymmetricEigen::new(tensor);
        let mut v = e.eigenvectors;
        if v.determinant() < 0.0 {
            v.column_mut(2).neg_mut();
        }
        (e.eigenvalues, Rotation3::from_matrix_unchecked(v))
    };
    let axes = UnitQuaternion::from_rotation_matrix(&rotation);
    let offsets = members
        .iter()
        .map(|m| axes.inverse_transform_vector(&(m.centre - centre)))
        .collect();
    MassProperties {
        mass,
        centre,
        principal,
        axes,
        offsets,
    }
}

/// The spin of a rigid body with angular momentum `l` (world frame), principal moments `principal` and orientation
/// `q` (principal frame to world): w = R diag(1 / I) R^T l.
pub fn rigid_spin(q: &UnitQuaternion<f64>, principal: Vec3, l: Vec3) -> Vec3 {
    let body = q.inverse_transform_vector(&l);
    q.transform_vector(&body.component_div(&principal))
}

/// The half-step velocity update of a clump (Fincham 1992): V(t + dt/2) = V(t - dt/2) + F dt / M and
/// L(t + dt/2) = L(t - dt/2) + T dt exactly (so a torque-free clump keeps its angular momentum to rounding); the
/// spin at t + dt/2 is L(t + dt/2) seen through the orientation at t + dt/2, predicted by turning q(t) for dt/2 at
/// the spin that L(t) = L(t - dt/2) + T dt/2 gives. Returns (V, L, w) at t + dt/2.
#[allow(
    clippy::too_many_arguments,
    reason = "a pure rigid-body step with the same arguments as its WGSL twin"
)]
pub fn rigid_velocities(
    q: &UnitQuaternion<f64>,
    principal: Vec3,
    inv_mass: f64,
    velocity: Vec3,
    angular_momentum: Vec3,
    force: Vec3,
    torque: Vec3,
    dt: f64,
) -> (Vec3, Vec3, Vec3) {
    let v1 = velocity + force * (inv_mass * dt);
    let l1 = angular_momentum + torque * dt;
    let w_now = rigid_spin(q, principal, angular_momentum + torque * (0.5 * dt));
    let q_half = UnitQuaternion::from_scaled_axis(w_now * (0.5 * dt)) * q;
    (v1, l1, rigid_spin(&q_half, principal, l1))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(centre: Vec3, r: f64) -> Member {
        let m = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        Member {
            centre,
            radius: r,
            mass: m,
            inertia: 0.4 * m * r * r,
        }
    }

    #[test]
    fn a_dumbbell_has_the_parallel_axis_inertia() {
        let (r, a) = (1.0, 1.5);
        let p = mass_properties(
            &[
                sphere(Vec3::new(1.0, 2.0, 3.0 - a), r),
                sphere(Vec3::new(1.0, 2.0, 3.0 + a), r),
            ],
            false,
        );
        let m = 4.0 / 3.0 * std::f64::consts::PI;
        assert!((p.mass - 2.0 * m).abs() < 1e-12);
        assert!((p.centre - Vec3::new(1.0, 2.0, 3.0)).norm() < 1e-12);
        let mut moments: Vec<f64> = p.principal.iter().copied().collect();
        moments.sort_by(f64::total_cmp);
        let axial = 2.0 * 0.4 * m;
        let transverse = axial + 2.0 * m * a * a;
        assert!((moments[0] - axial).abs() < 1e-12 * transverse);
        assert!((moments[1] - transverse).abs() < 1e-12 * transverse);
        assert!((moments[2] - transverse).abs() < 1e-12 * transverse);
        // The offsets are the members' centres in the principal frame, back in the template frame exactly.
        for (o, k) in p.offsets.iter().zip([-a, a]) {
            let back = p.axes.transform_vector(o) + p.centre;
            assert!((back - Vec3::new(1.0, 2.0, 3.0 + k)).norm() < 1e-12);
        }
    }

    #[test]
    fn a_planar_clump_keeps_z_as_a_principal_axis() {
        let disc = |x: f64, y: f64, r: f64| {
            let m = std::f64::consts::PI * r * r;
            Member {
                centre: Vec3::new(x, y, 0.0),
                radius: r,
                mass: m,
                inertia: 0.5 * m * r * r,
            }
        };
        let p = mass_properties(&[disc(0.0, 0.0, 1.0), disc(1.0, 1.0, 0.5)], true);
        let izz: f64 = [(0.0, 0.0, 1.0), (1.0, 1.0, 0.5)]
            .iter()
            .map(|&(x, y, r)| {
                let m = std::f64::consts::PI * r * r;
                let d2 = (x - p.centre.x).powi(2) + (y - p.centre.y).powi(2);
                0.5 * m * r * r + m * d2
            })
            .sum();
        assert!((p.principal.z - izz).abs() < 1e-12 * izz);
        assert!(p.offsets.iter().all(|o| o.z == 0.0));
        assert!((p.axes.transform_vector(&Vec3::z()) - Vec3::z()).norm() < 1e-15);
    }

    #[test]
    fn free_rotation_keeps_angular_momentum_and_energy() {
        let principal = Vec3::new(1.0, 2.0, 3.0);
        let mut q = UnitQuaternion::identity();
        let l0 = Vec3::new(0.3, 1.0, 0.2);
        let (mut v, mut l) = (Vec3::zeros(), l0);
        let energy = |q: &UnitQuaternion<f64>, l: Vec3| 0.5 * rigid_spin(q, principal, l).dot(&l);
        let e0 = energy(&q, l0);
        let dt = 1e-3;
        for _ in 0..20_000 {
            let (v1, l1, w1) =
                rigid_velocities(&q, principal, 1.0, v, l, Vec3::zeros(), Vec3::zeros(), dt);
            (v, l) = (v1, l1);
            q = UnitQuaternion::from_scaled_axis(w1 * dt) * q;
        }
        assert_eq!(l, l0, "torque-free: L is untouched");
        let e = energy(&q, l);
        assert!((e / e0 - 1.0).abs() < 1e-5, "energy drift {}", e / e0 - 1.0);
    }
}
