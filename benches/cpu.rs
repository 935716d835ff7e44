//! criterion benches of the CPU reference's hot paths on the standard benchmark scene (10k spheres, settled):
//! the broad phase (cell grid and pair list), one contact-law evaluation, and a whole step.
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use wgdem::cli::bench;
use wgdem::cpu::CpuEngine;
use wgdem::physics::cell_grid::CellGrid;
use wgdem::physics::contact::{ContactGeometry, ContactState, contact_force};

fn settled() -> CpuEngine {
    let scene = bench::scene(10_000).expect("bench scene");
    let mut e = CpuEngine::new(&scene);
    for _ in 0..1500 {
        e.advance().expect("stable");
    }
    e
}

fn hot_paths(c: &mut Criterion) {
    let mut engine = settled();
    let (pos, rad) = (
        engine.spheres.position.clone(),
        engine.spheres.radius.clone(),
    );
    let mut grid = CellGrid::default();
    let mut pairs = Vec::new();
    c.bench_function("broad_phase/10k grid + pairs (skin 0.1 d)", |b| {
        b.iter(|| {
            grid.rebuild(&pos, &rad, 1e-4);
            grid.pairs_into(&pos, &rad, 1e-4, &mut pairs);
            black_box(pairs.len())
        })
    });
    let scene = bench::scene(10_000).expect("bench scene");
    let law = scene.pair_law(0, 0);
    let geo = ContactGeometry {
        normal: wgdem::Vec3::new(0.0, 0.6, 0.8),
        overlap: 1e-5,
        relative_velocity: wgdem::Vec3::new(1e-3, -2e-3, 5e-4),
        twist: 1e-4,
        r_star: 2.5e-4,
        m_star: 6.5e-7,
    };
    c.bench_function("contact_force/linear with history", |b| {
        let mut state = ContactState::default();
        b.iter(|| {
            black_box(contact_force(
                &law,
                black_box(&geo),
                &mut state,
                4.576456e-5,
            ))
        })
    });
    // On one of rayon's workers, as `wgdem bench` runs it: the step's parallel loops then hand no work over to the
    // pool from outside it.
    c.bench_function("step/10k settled bed (forces + integration)", |b| {
        b.iter(|| rayon::scope(|_| engine.advance().expect("stable")))
    });
}

criterion_group! {
    name = benches;
    // No plots: criterion draws them with system fonts, which a headless machine may lack.
    config = Criterion::default().sample_size(20).without_plots();
    targets = hot_paths
}
criterion_main!(benches);
