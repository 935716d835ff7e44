//! `[[changes]]` (material friction changed during the run) on the CPU reference and every GPU backend: a ball
//! sliding without friction keeps its speed; from the change on it slows at mu g, as the closed form says, and a
//! checkpoint taken after the change resumes with the new friction.
use crate::common;
use common::{engine, kinds, scene_text};

const SLIDE: &str = r#"
[simulation]
duration = 0.1
dt = 1.0e-5
gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "steel"
density = 7800.0
model = "linear"
kn = 1.0e6
ks = 1.0e6
friction = 0.0
restitution = 0.5

[[particles.sphere]]
position = [0.0, 0.0, 0.0099996943]
velocity = [1.0, 0.0, 0.0]
radius = 0.01
material = "steel"

[[walls.plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "steel"

[[changes]]
time = 0.05
material = "steel"
friction = 0.5

[output]
every = 1000000
formats = []
"#;

#[test]
fn a_ball_slows_at_mu_g_once_its_friction_is_switched_on() {
    let (_dir, scene) = scene_text(SLIDE);
    assert_eq!(scene.changes[0].step, 5000);
    for kind in kinds() {
        let mut e = engine(&scene, kind);
        let at = |e: &mut Box<dyn wgdem::engine::Engine>, steps: u64| {
            let v = common::observe_after(e.as_mut(), steps).spheres[0]
                .velocity
                .x;
            e.step_two();
            v
        };
        let before = at(&mut e, 4990);
        let state = e.save_state().unwrap();
        // Still sliding 0.0498 s after the change (rolling starts after 2/7 v / (mu g) = 0.058 s).
        let after = at(&mut e, 4988);
        // Observed at step 9979, 4979 steps after the change (the shear spring takes ~20 steps to load).
        let expected = 1.0 - 0.5 * 9.81 * 0.04979;
        eprintln!(
            "{kind:?}: {before:.6} m/s before the change, {after:.6} after (mu g t: {expected:.6})"
        );
        assert!((before - 1.0).abs() < 1e-6, "{kind:?}: {before}");
        assert!((after - expected).abs() < 2e-3, "{kind:?}: {after}");
        // Resumed from just before the change, the run does the same.
        let mut resumed = engine(&scene, kind);
        resumed.restore_state(&state).unwrap();
        let again = at(&mut resumed, 4988);
        assert!((again - after).abs() < 1e-9, "{kind:?}: resumed {again}");
    }
}

/// A list overflow before a change is replayed before the change is made: a settling bed with room for 64 list
/// entries (it needs thousands) whose friction changes at step 300, before any capacity check, ends bitwise where
/// the same run with ample lists does (a change made over an overflowed state would have baked the missing
/// contacts into the state replays start from).
#[test]
fn an_overflow_before_a_change_is_replayed_first() {
    let text = wgdem::cli::bench::scene_text(wgdem::cli::bench::lattice_for(2000), 600)
        + "\n[[changes]]\ntime = 0.01373\nmaterial = \"glass\"\nfriction = 0.1\n";
    let (_dir, scene) = scene_text(&text);
    assert_eq!(scene.changes.len(), 1);
    for kind in common::gpu_kinds() {
        let common::Kind::Gpu(b) = kind else { continue };
        let run = |capacity: Option<u32>| {
            let ctx = wgdem::gpu::GpuContext::with_backends(b).unwrap();
            let mut e = wgdem::gpu::GpuEngine::with_capacity(&scene, ctx, capacity).unwrap();
            let o = common::observe_after(&mut e, 600);
            let p: Vec<wgdem::Vec3> = o.spheres.iter().map(|s| s.position).collect();
            (p, o.stats.contacts, e.replays)
        };
        let (ample, contacts, _) = run(None);
        let (small, _, replays) = run(Some(64));
        eprintln!("{b:?}: {contacts} contacts at step 600, {replays} replays");
        assert!(
            contacts > 64 && replays > 0,
            "{contacts} contacts, {replays} replays"
        );
        assert!(ample == small, "{b:?}: the overflowed run differs");
    }
}
