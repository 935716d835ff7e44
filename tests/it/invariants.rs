//! Invariants of the reference engine: cell-grid contacts equal brute force, and linear and angular momentum are
//! conserved by a wall-free, gravity-free cloud of colliding spheres.
use crate::common;
use common::load;
use wgdem::Vec3;
use wgdem::cpu::CpuEngine;
use wgdem::physics::cell_grid::{CellGrid, brute_force_pairs};
use wgdem::scene::generate::{SizeDistribution, Stream};

/// Random polydisperse packings, dense enough to overlap, size ratios 1:1 to 1:50: the grid finds exactly the pairs
/// the O(N^2) search finds, in the same order.
#[test]
fn cell_grid_equals_brute_force() {
    for (seed, ratio, n) in [
        (1u64, 1.0, 800usize),
        (2, 2.0, 800),
        (3, 10.0, 1500),
        (4, 10.0, 300),
        (5, 50.0, 1500),
    ] {
        let mut rng = Stream::new(seed);
        let sizes = SizeDistribution::Uniform(1.0 / ratio, 1.0);
        let side = (n as f64).cbrt() * 1.1;
        let positions: Vec<Vec3> = (0..n)
            .map(|_| Vec3::from_fn(|_, _| side * rng.next_f64()))
            .collect();
        let radii: Vec<f64> = (0..n).map(|_| sizes.draw(&mut rng)).collect();
        let grid = CellGrid::build(&positions, &radii).pairs(&positions, &radii);
        let brute = brute_force_pairs(&positions, &radii);
        assert!(
            brute.len() > n,
            "the packing must be dense ({} pairs)",
            brute.len()
        );
        assert_eq!(grid, brute, "seed {seed} ratio {ratio}");
    }
    // Bimodal 1:50: eight large spheres in a dense cloud of 4,000 small ones (the cells are sized by the large).
    let mut rng = Stream::new(6);
    let mut positions: Vec<Vec3> = (0..8)
        .map(|k| Vec3::new((k % 2) as f64, (k / 2 % 2) as f64, (k / 4) as f64) * 1.6)
        .collect();
    let mut radii = vec![1.0; 8];
    for _ in 0..4000 {
        positions.push(Vec3::from_fn(|_, _| 0.4 + 0.8 * rng.next_f64()));
        radii.push(0.02);
    }
    let brute = brute_force_pairs(&positions, &radii);
    assert!(brute.len() > 4000, "{} pairs", brute.len());
    assert_eq!(
        CellGrid::build(&positions, &radii).pairs(&positions, &radii),
        brute
    );
    // A dispersed scene: one sphere far away forces coarser cells; still exact.
    positions = (0..200)
        .map(|k| {
            Vec3::new(
                (k % 10) as f64 * 1.5,
                (k / 10 % 10) as f64 * 1.5,
                (k / 100) as f64 * 1.5,
            )
        })
        .collect();
    positions.push(Vec3::new(1e6, 0.0, 0.0));
    let radii = vec![0.8; positions.len()];
    let grid = CellGrid::build(&positions, &radii);
    assert!(grid.cell_count() <= 8 * positions.len() + 64);
    assert_eq!(
        grid.pairs(&positions, &radii),
        brute_force_pairs(&positions, &radii)
    );
}

fn momenta(e: &CpuEngine) -> (Vec3, Vec3) {
    let s = &e.spheres;
    let mut p = Vec3::zeros();
    let mut l = Vec3::zeros();
    for i in 0..s.len() {
        // Positions at t with velocities at t - dt/2 (before step one): the pair the leapfrog conserves exactly.
        let mv = s.velocity[i] * s.inertial_mass[i];
        p += mv;
        l += s.position[i].cross(&mv) + s.spin[i] * s.inertia[i];
    }
    (p, l)
}

/// Friction, sliding, dashpots and spin all on; linear momentum conserved to round-off (1e-12 of the momentum
/// scale), angular momentum likewise.
#[test]
fn momentum_is_conserved() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = load(
        tmp.path(),
        "scenes/checks/cloud_elastic.toml",
        &[
            ("materials[0].restitution", toml::Value::Float(0.6)),
            ("materials[0].damping_ratio_shear", toml::Value::Float(0.2)),
        ],
    );
    let mut e = CpuEngine::new(&scene);
    let (p0, l0) = momenta(&e);
    let s = &e.spheres;
    let p_scale: f64 = (0..s.len())
        .map(|i| s.inertial_mass[i] * s.velocity[i].norm())
        .sum();
    let l_scale: f64 = (0..s.len())
        .map(|i| {
            s.inertial_mass[i] * s.velocity[i].norm() * s.position[i].norm()
                + s.inertia[i] * s.spin[i].norm()
        })
        .sum();
    let mut max_contacts = 0;
    let mut sliding = false;
    for _ in 0..scene.steps {
        e.advance().unwrap();
        max_contacts = max_contacts.max(e.stats().contacts);
        sliding |= e.contact_pairs().any(|c| c.4);
        let (p, l) = momenta(&e);
        assert!(
            (p - p0).norm() < 1e-12 * p_scale,
            "linear momentum drifted by {:e}",
            (p - p0).norm() / p_scale
        );
        assert!(
            (l - l0).norm() < 1e-12 * l_scale,
            "angular momentum drifted by {:e}",
            (l - l0).norm() / l_scale
        );
    }
    assert!(
        max_contacts >= 3 && sliding,
        "the test must exercise colliding, sliding contacts"
    );
}
