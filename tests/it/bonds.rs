//! PFC's linear parallel bond on a bonded pair of 1 mm spheres, both fixed (prescribed motion), on the CPU
//! reference and every GPU backend: pulled apart, sheared and bent at constant rates, the bond breaks when the
//! hand-calculated stress reaches its strength — tension at t = sigma_c / (kn v), shear at t = tau_c / (ks v),
//! bending at t = sigma_c / (kn w R) — within 1 %; the broken bond carries nothing and is counted.
use crate::common;
use common::{engine, kinds, scene_text};

fn pair(velocity: [f64; 3], spin: [f64; 3]) -> String {
    format!(
        r#"
[simulation]
duration = 2.0e-3
dt = 2.0e-7
gravity = [0.0, 0.0, 0.0]

[[materials]]
name = "rock"
density = 2600.0
model = "linear"
kn = 1.0e3
ks = 1.0e3

[[particles.sphere]]
position = [0.0, 0.0, 0.0]
radius = 1.0e-3
material = "rock"
fixed = true

[[particles.sphere]]
position = [2.0e-3, 0.0, 0.0]
radius = 1.0e-3
material = "rock"
fixed = true
velocity = {velocity:?}
spin = {spin:?}

[[bonds]]
gap = 1.0e-6
normal_stiffness = 1.0e12
shear_stiffness = 4.0e11
tensile_strength = 1.0e6
shear_strength = 2.0e6

[output]
every = 100000
formats = []
"#
    )
}

/// The time at which the bond broke (the first observed step with it broken).
fn break_time(text: &str, kind: common::Kind) -> f64 {
    let (_dir, s) = scene_text(text);
    assert_eq!(s.bonds.len(), 1);
    let mut e = engine(&s, kind);
    for k in 0..s.steps {
        e.step_one().unwrap();
        // Every 10 steps (0.2 % of the break time).
        if k % 10 == 0 {
            let o = e.observe(false).unwrap();
            if o.stats.broken_bonds == 1 {
                assert_eq!(o.stats.bonds, 0);
                return k as f64 * s.dt;
            }
        }
        e.step_two();
    }
    panic!("{kind:?}: the bond never broke");
}

#[test]
fn a_bonded_pair_breaks_at_its_strength_in_tension_shear_and_bending() {
    let (kn, ks, sigma, tau, r) = (1.0e12, 4.0e11, 1.0e6, 2.0e6, 1.0e-3);
    let v = 1.0e-3;
    let w = 1.0;
    let cases = [
        ("tension", pair([v, 0.0, 0.0], [0.0; 3]), sigma / (kn * v)),
        (
            "shear",
            pair([0.0, 3.0 * v, 0.0], [0.0; 3]),
            tau / (ks * 3.0 * v),
        ),
        (
            "bending",
            pair([0.0; 3], [0.0, 0.0, w]),
            sigma / (kn * w * r),
        ),
    ];
    for kind in kinds() {
        for (name, text, expected) in &cases {
            let t = break_time(text, kind);
            eprintln!("{kind:?} {name}: broke at {t:.5e} s, hand calculation {expected:.5e} s");
            assert!(
                (t / expected - 1.0).abs() < 0.01,
                "{kind:?} {name}: {t} against {expected}"
            );
        }
    }
}

/// A bonded 6 x 6 x 6 lattice (each sphere bonded to its 6 neighbours) shaken by random velocities: the GPU's
/// forces and torques after 50 steps match the reference within 1e-3 of the largest, with the same bonds intact;
/// and `series.csv` reports the bonds.
#[test]
fn a_bonded_lattice_matches_the_reference_and_reports_its_bonds() {
    bonded_lattice(
        "normal_stiffness = 1.0e12\nshear_stiffness = 4.0e11\ntensile_strength = 1.0e5\nshear_strength = 2.0e5",
    );
}

/// The same with contact bonds (strengths 3 mN: 191 of 540 break within the 50 steps): the same bonds break on the
/// GPU, forces and torques within 1e-3 of the largest (measured 2.1e-4; the glued pairs are left out of both
/// engines' contact lists).
#[test]
fn a_contact_bonded_lattice_matches_the_reference() {
    bonded_lattice("kind = \"contact\"\ntensile_strength = 3.0e-3\nshear_strength = 3.0e-3");
}

/// The shaken lattice of parallel bonds (strong enough that none breaks) for 5,000 steps, checked every 1,000: the
/// f64 kernels (adapters with SHADER_F64) follow the reference within 1e-9 of the largest force and torque
/// (measured 3.9e-11, growing linearly); the f32 kernels part from it linearly too, within 1e-2 (measured 1.6e-3
/// after 5,000 steps).
#[test]
fn both_gpu_precisions_follow_a_bonded_lattice() {
    let text = common::BONDED_LATTICE
        .replace("steps = 50", "steps = 5000")
        .replace(
            "LAW",
            "normal_stiffness = 1.0e12\nshear_stiffness = 4.0e11\ntensile_strength = 3.0e5\nshear_strength = 6.0e5",
        );
    let (_dir, scene) = shaken(&text);
    use wgdem::gpu::shader::Precision;
    for (kind, precision) in common::kinds_and_precisions() {
        let common::Kind::Gpu(b) = kind else { continue };
        let ctx = wgdem::gpu::GpuContext::with_backends(b).unwrap();
        let mut gpu = wgdem::gpu::GpuEngine::with_precision(&scene, ctx, precision).unwrap();
        let mut cpu = wgdem::cpu::CpuEngine::new(&scene);
        let tol = match precision {
            Precision::F64 => 1e-9,
            Precision::F32 => 1e-2,
        };
        for k in 1..=5 {
            let (f, t) = common::forces_after(&mut cpu, &mut gpu, 999);
            eprintln!(
                "{b:?} {precision:?}, step {}: forces {f:.2e}, torques {t:.2e}",
                1000 * k
            );
            assert!(
                f < tol && t < tol,
                "{precision:?} step {}: forces {f}, torques {t}",
                1000 * k
            );
            assert_eq!(cpu.stats().bonds, 540, "no bond breaks");
            cpu.step_two();
            wgdem::engine::Engine::step_two(&mut gpu);
        }
    }
}

/// `text` with every sphere given a random velocity of up to 0.05 m/s per axis.
fn shaken(text: &str) -> (tempfile::TempDir, wgdem::scene::Scene) {
    let (dir, mut scene) = scene_text(text);
    let mut rng = wgdem::scene::generate::Stream::new(5);
    for s in &mut scene.spheres {
        s.velocity = wgdem::Vec3::from_fn(|_, _| 0.05 * (2.0 * rng.next_f64() - 1.0));
    }
    (dir, scene)
}

fn bonded_lattice(law: &str) {
    use wgdem::engine::Engine;
    let (_dir, scene) = shaken(&common::BONDED_LATTICE.replace("LAW", law));
    assert_eq!(scene.bonds.len(), 3 * 6 * 6 * 5);
    let mut cpu = wgdem::cpu::CpuEngine::new(&scene);
    for _ in 0..50 {
        cpu.advance().unwrap();
    }
    cpu.step_one().unwrap();
    let cpu_obs = cpu.observe(false).unwrap();
    eprintln!(
        "cpu: {} bonds intact, {} broken",
        cpu_obs.stats.bonds, cpu_obs.stats.broken_bonds
    );
    assert!(
        cpu_obs.stats.broken_bonds > 0 && cpu_obs.stats.bonds > 0,
        "some bonds break, most hold"
    );
    for kind in common::gpu_kinds() {
        let common::Kind::Gpu(b) = kind else { continue };
        let ctx = wgdem::gpu::GpuContext::with_backends(b).unwrap();
        let mut gpu = wgdem::gpu::GpuEngine::new(&scene, ctx).unwrap();
        // The GPU from the start, against a fresh CPU run of the same 50 steps.
        let mut reference = wgdem::cpu::CpuEngine::new(&scene);
        let (ferr, terr) = common::forces_after(&mut reference, &mut gpu, 50);
        let obs = Engine::observe(&mut gpu, false).unwrap();
        eprintln!(
            "{kind:?}: {} intact, {} broken; force error {ferr:.2e}, torque {terr:.2e} of the largest",
            obs.stats.bonds, obs.stats.broken_bonds
        );
        assert_eq!(
            (obs.stats.bonds, obs.stats.broken_bonds),
            (cpu_obs.stats.bonds, cpu_obs.stats.broken_bonds)
        );
        assert!(
            ferr < 1e-3 && terr < 1e-3,
            "force {ferr:e}, torque {terr:e}"
        );
    }
    let run = common::run(&scene);
    let bonds = run.series.col("bonds");
    let broken = run.series.col("broken_bonds");
    assert_eq!(bonds[0] + broken[0], scene.bonds.len() as f64);
    assert_eq!(*broken.last().unwrap(), cpu_obs.stats.broken_bonds as f64);
}

/// A cantilever of 11 bonded spheres (the first fixed, so clamped), a transverse load on the last, settled with
/// PFC's local damping: the tip deflects by the Euler–Bernoulli P L^3 / (3 EI) with EI = kn I L_b of the bonds
/// (L_b the sphere spacing) within 0.3 % (measured -0.067 %) — the discrete chain gives P L_b^2 (N^3/3 - N/12) /
/// (kn I), 0.25 % less for N = 10 bonds, and the bonds' shear compliance N P / (ks A) adds 0.19 %. On every engine.
#[test]
fn a_bonded_cantilever_deflects_like_euler_bernoulli() {
    cantilever(None);
}

/// The same in 2D (discs of thickness t = 1 mm, load in the plane): PFC2D's rectangular bond section, I = 2/3 R^3 t
/// and A = 2 R t; the shear compliance now adds 0.25 %, so the chain is predicted within 0.01 % of Euler–Bernoulli.
#[test]
fn a_bonded_cantilever_of_discs_deflects_like_euler_bernoulli() {
    cantilever(Some(1.0e-3));
}

fn cantilever(planar: Option<f64>) {
    let (r, kn, ks, p) = (1.0e-3f64, 1.0e12, 1.0e12, 1.0e-3);
    let n = 10.0f64;
    let mut spheres = String::new();
    for k in 0..=10 {
        spheres += &format!(
            "[[particles.sphere]]\nposition = [{}, 0.0, 0.0]\nradius = 1.0e-3\nmaterial = \"m\"\nfixed = {}\n\n",
            2.0e-3 * k as f64,
            k == 0
        );
    }
    // 3D: loaded along z; 2D: along y, in the plane.
    let (dimension, load, axis) = match planar {
        None => (String::new(), format!("[0.0, 0.0, {p:e}]"), 2),
        Some(t) => (
            format!("dimension = 2\nthickness = {t:e}"),
            format!("[0.0, {p:e}, 0.0]"),
            1,
        ),
    };
    let text = format!(
        r#"
[simulation]
{dimension}
duration = 0.008
dt = 2.0e-7
gravity = [0.0, 0.0, 0.0]

[[materials]]
name = "m"
density = 2600.0
model = "linear"
kn = 1.0
ks = 1.0
local_damping = 0.7

{spheres}
[[bonds]]
gap = 1.0e-6
normal_stiffness = {kn:e}
shear_stiffness = {ks:e}
tensile_strength = 1.0e9
shear_strength = 1.0e9

[[loads]]
spheres = [10]
force = {load}

[output]
every = 100000
formats = []
"#
    );
    let (_dir, scene) = scene_text(&text);
    assert_eq!(scene.bonds.len(), 10);
    let inertia = match planar {
        None => std::f64::consts::PI * r.powi(4) / 4.0,
        Some(t) => 2.0 / 3.0 * r.powi(3) * t,
    };
    let (lb, l) = (2.0 * r, 2.0e-3 * n);
    let euler_bernoulli = p * l.powi(3) / (3.0 * kn * inertia * lb);
    for kind in kinds() {
        let mut e = engine(&scene, kind);
        let mut tip = 0.0;
        for k in 0..=scene.steps {
            e.step_one().unwrap();
            if k == scene.steps {
                tip = e.observe(true).unwrap().spheres[10].position[axis];
            }
            e.step_two();
        }
        eprintln!(
            "{kind:?} {planar:?}: tip deflection {tip:.6e} m, Euler–Bernoulli {euler_bernoulli:.6e} m ({:+.3} %)",
            100.0 * (tip / euler_bernoulli - 1.0)
        );
        // Predicted: -0.25 % + 0.19 % = -0.06 % (2D: -0.25 % + 0.25 %); settled to 0.01 % after 0.008 s.
        assert!(
            (tip / euler_bernoulli - 1.0).abs() < 0.003,
            "{kind:?}: {tip} against {euler_bernoulli}"
        );
    }
}

/// Bonds by material: in a row a–b–a of touching spheres, bonding only "a" makes no bond (no a–a pair touches),
/// "a" and "b" make both; an unknown material is refused naming the field.
#[test]
fn bonds_are_made_between_the_materials_named() {
    let scene = |materials: &str| {
        format!(
            r#"
[simulation]
steps = 1
dt = 1.0e-7
[[materials]]
name = "a"
density = 2600.0
model = "linear"
kn = 1.0e3
[[materials]]
name = "b"
density = 2600.0
model = "linear"
kn = 1.0e3
[[particles.sphere]]
position = [0.0, 0.0, 0.0]
radius = 1.0e-3
material = "a"
[[particles.sphere]]
position = [2.0e-3, 0.0, 0.0]
radius = 1.0e-3
material = "b"
[[particles.sphere]]
position = [4.0e-3, 0.0, 0.0]
radius = 1.0e-3
material = "a"
[[bonds]]
gap = 1.0e-6
materials = {materials}
normal_stiffness = 1.0e12
shear_stiffness = 4.0e11
tensile_strength = 1.0e6
shear_strength = 2.0e6
"#
        )
    };
    assert_eq!(scene_text(&scene("[\"a\"]")).1.bonds.len(), 0);
    assert_eq!(scene_text(&scene("[\"a\", \"b\"]")).1.bonds.len(), 2);
    assert_eq!(scene_text(&scene("[]")).1.bonds.len(), 2);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.toml");
    std::fs::write(&path, scene("[\"c\"]")).unwrap();
    let err = wgdem::scene::load(&path).unwrap_err().to_string();
    assert!(
        err.contains("bonds[0].materials") && err.contains("\"c\""),
        "{err}"
    );
}

/// PFC's contact bond (`kind = "contact"`): the contact glued with the materials' kn = ks = 1e3 N/m, strengths in
/// newtons. The same pair pulled apart breaks when the tension kn v t reaches N_c, sheared when ks (3v) t reaches
/// S_c (no slip before: touching at zero overlap, an ordinary contact could carry no shear at all); within 1 % on
/// every engine.
#[test]
fn a_contact_bonded_pair_breaks_at_its_force_strengths() {
    let (k, n_c, s_c, v) = (1.0e3, 1.0e-3, 2.0e-3, 1.0e-3);
    let contact = |text: String| {
        text.replace(
            "normal_stiffness = 1.0e12\nshear_stiffness = 4.0e11\ntensile_strength = 1.0e6\nshear_strength = 2.0e6",
            &format!("kind = \"contact\"\ntensile_strength = {n_c:e}\nshear_strength = {s_c:e}"),
        )
        .replace("ks = 1.0e3", "ks = 1.0e3\nfriction = 0.5")
    };
    let cases = [
        (
            "tension",
            contact(pair([v, 0.0, 0.0], [0.0; 3])),
            n_c / (k * v),
        ),
        (
            "shear",
            contact(pair([0.0, 3.0 * v, 0.0], [0.0; 3])),
            s_c / (k * 3.0 * v),
        ),
    ];
    assert!(cases[0].1.contains("kind = \"contact\""));
    for kind in kinds() {
        for (name, text, expected) in &cases {
            let t = break_time(text, kind);
            eprintln!(
                "{kind:?} contact bond {name}: broke at {t:.5e} s, hand calculation {expected:.5e} s"
            );
            assert!(
                (t / expected - 1.0).abs() < 0.01,
                "{kind:?} {name}: {t} against {expected}"
            );
        }
    }
}

/// Bonds made later (`step`): a sphere thrown at a fixed one bounces off (restitution 1), unless a contact bond
/// made at a step during the impact glues it — it then stays within its largest overlap of touching. No bond
/// exists before that step, one after; on every engine.
#[test]
fn a_contact_bond_made_during_an_impact_keeps_the_pair_together() {
    let text = |bond_step: Option<u64>| {
        let bonds = bond_step.map_or(String::new(), |n| {
            format!(
                "[[bonds]]\nkind = \"contact\"\nstep = {n}\ngap = 0.0\ntensile_strength = 1.0\nshear_strength = 1.0\n"
            )
        });
        format!(
            r#"
[simulation]
duration = 3.0e-3
dt = 2.0e-7

[[materials]]
name = "rock"
density = 2600.0
model = "linear"
kn = 1.0e3
ks = 1.0e3

[[particles.sphere]]
position = [0.0, 0.0, 0.0]
radius = 1.0e-3
material = "rock"
fixed = true

[[particles.sphere]]
position = [2.1e-3, 0.0, 0.0]
radius = 1.0e-3
material = "rock"
velocity = [-0.1, 0.0, 0.0]

{bonds}
[output]
every = 100000
formats = []
"#
        )
    };
    // Contact from 1.0 ms for about 0.33 ms; the bond is made at 1.15 ms.
    let step = 5750;
    for kind in kinds() {
        for bonded in [false, true] {
            let (_dir, s) = scene_text(&text(bonded.then_some(step)));
            let mut e = engine(&s, kind);
            let mut distance = 0.0;
            for k in 0..=s.steps {
                e.step_one().unwrap();
                if bonded && (k == step - 1 || k == step) {
                    let o = e.observe(false).unwrap();
                    assert_eq!(o.stats.bonds, usize::from(k == step), "{kind:?} step {k}");
                }
                if k == s.steps {
                    let o = e.observe(true).unwrap();
                    distance = (o.spheres[1].position - o.spheres[0].position).norm();
                }
                e.step_two();
            }
            eprintln!("{kind:?} bonded {bonded}: final distance {distance:.6e} m");
            if bonded {
                assert!((distance - 2.0e-3).abs() < 1.2e-5, "{kind:?}: {distance}");
            } else {
                assert!(distance > 2.1e-3, "{kind:?}: {distance}");
            }
        }
    }
}
