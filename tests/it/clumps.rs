//! Clumps (rigid groups of spheres): a clump of one sphere is that sphere, a free dumbbell keeps its angular
//! momentum and energy, an impact on a dumbbell's end transfers the impulse computed by hand, members never
//! touch each other, and the GPU engine follows the reference; the input rules name the field.
use crate::common;
use common::{engine, kinds, scene_text};
use wgdem::Vec3;

const MATERIAL: &str = r#"
[[materials]]
name = "rock"
density = 2650.0
model = "linear"
kn = 1.0e5
ks = 4.0e4
friction = 0.5
restitution = 0.6
local_damping = 0.0
"#;

/// A sphere dropped with spin onto a frictional floor, free or as a one-sphere clump.
fn drop(as_clump: bool) -> String {
    let body = if as_clump {
        r#"
[[clumps]]
name = "one"
material = "rock"
spheres = [[0.3, -0.2, 0.1, 0.01]]

[[particles.clump]]
template = "one"
position = [0.0, 0.0, 0.012]
velocity = [0.2, -0.1, -0.3]
spin = [5.0, 3.0, -2.0]
"#
    } else {
        r#"
[[particles.sphere]]
position = [0.0, 0.0, 0.012]
radius = 0.01
material = "rock"
velocity = [0.2, -0.1, -0.3]
spin = [5.0, 3.0, -2.0]
"#
    };
    format!(
        r#"
[simulation]
duration = 0.05
dt = 1.0e-5
gravity = [0.0, 0.0, -9.81]
{MATERIAL}
{body}
[[walls.plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "rock"

[output]
every = 100000
formats = []
"#
    )
}

/// The sphere's position, velocity and spin after the scene's steps.
fn final_state(text: &str, kind: common::Kind) -> [Vec3; 3] {
    let (_dir, scene) = scene_text(text);
    let mut e = engine(&scene, kind);
    let mut out = [Vec3::zeros(); 3];
    for k in 0..=scene.steps {
        e.step_one().unwrap();
        if k == scene.steps {
            let s = e.observe(true).unwrap().spheres[0];
            out = [s.position, s.velocity, s.spin];
        }
        e.step_two();
    }
    out
}

/// Bounce, slide and roll: the clump of one sphere follows the sphere to 1e-12 of each quantity's scale on the CPU
/// (the rigid-body step reduces to the sphere's: L / I = w), and within f32 rounding on the GPU.
#[test]
fn a_clump_of_one_sphere_moves_exactly_like_that_sphere() {
    for kind in kinds() {
        let a = final_state(&drop(false), kind);
        let b = final_state(&drop(true), kind);
        let tol = if matches!(kind, common::Kind::Cpu) {
            1e-12
        } else {
            1e-5
        };
        for (what, (x, y)) in ["position", "velocity", "spin"]
            .iter()
            .zip(a.iter().zip(&b))
        {
            let err = (x - y).norm() / x.norm();
            eprintln!("{kind:?} {what}: sphere {x:?} clump {y:?} ({err:.1e})");
            assert!(err < tol, "{kind:?} {what}: {x} vs {y}");
        }
    }
}

/// Two spheres of radius r at +-a along x (transverse moment I_t = 2 (2/5 m r^2 + m a^2)).
const DUMBBELL: &str = r#"
[[clumps]]
name = "dumbbell"
material = "rock"
spheres = [[-0.015, 0.0, 0.0, 0.01], [0.015, 0.0, 0.0, 0.01]]
"#;

/// A dumbbell spinning about an axis that is not principal tumbles freely: its angular momentum stays exactly
/// what it was (CPU: the update adds no torque) and its kinetic energy within 1e-6 over 0.1 s (10 rad at 100 rad/s); the
/// GPU's angular momentum, measured from the members' rows, stays within 1e-5 of the same measure on the CPU
/// (the rows' half-step means are not exactly rigid, so the measure itself moves by about 1e-4), its energy
/// within 1e-5.
#[test]
fn a_free_dumbbell_keeps_its_angular_momentum_and_energy() {
    let text = format!(
        r#"
[simulation]
duration = 0.1
dt = 2.0e-5
{MATERIAL}
{DUMBBELL}
[[particles.clump]]
template = "dumbbell"
position = [0.0, 0.0, 0.0]
rotation = [0.3, 0.2, 0.0]
spin = [20.0, 100.0, 30.0]

[output]
every = 100000
formats = []
"#
    );
    let (_dir, scene) = scene_text(&text);
    let c = &scene.clumps[0];
    let l0 = c.angular_momentum();
    let mut cpu = wgdem::cpu::CpuEngine::new(&scene);
    let e0 = {
        cpu.step_one().unwrap();
        let e = cpu.energies();
        cpu.step_two();
        e.kinetic + e.rotational
    };
    for _ in 0..scene.steps {
        cpu.advance().unwrap();
    }
    assert_eq!(cpu.clumps[0].angular_momentum, l0, "no torque: L unchanged");
    cpu.step_one().unwrap();
    let e1 = cpu.energies();
    let drift = (e1.kinetic + e1.rotational) / e0 - 1.0;
    eprintln!(
        "cpu: energy drift {drift:.2e}, turned {:.2} rad",
        cpu.clumps[0].orientation.angle()
    );
    assert!(drift.abs() < 1e-6, "energy drift {drift}");
    // From the members' rows (L = sum m (x - X) x v + I w at the step), on every engine.
    let mut reference = None;
    for kind in kinds() {
        let mut e = engine(&scene, kind);
        let mut rows = Vec::new();
        let mut energy = Vec::new();
        for k in 0..=scene.steps {
            e.step_one().unwrap();
            if k == 0 || k == scene.steps {
                let o = e.observe(true).unwrap();
                energy.push(o.energies.kinetic + o.energies.rotational);
                rows.push(o.spheres);
            }
            e.step_two();
        }
        let l = |r: &[wgdem::engine::SphereRow]| {
            let centre = (r[0].position + r[1].position) / 2.0;
            r.iter().enumerate().fold(Vec3::zeros(), |acc, (k, s)| {
                let m = scene.spheres[k].mass;
                acc + (s.position - centre).cross(&s.velocity) * m
                    + s.spin * scene.spheres[k].inertia
            })
        };
        let (la, lb) = (l(&rows[0]), l(&rows[1]));
        let de = energy[1] / energy[0] - 1.0;
        let (ra, rb) = *reference.get_or_insert((la, lb));
        let off = ((la - ra).norm().max((lb - rb).norm())) / ra.norm();
        eprintln!(
            "{kind:?}: measured |dL|/|L| {:.2e}, against the CPU's measure {off:.2e}, energy drift {de:.2e}",
            (lb - la).norm() / la.norm()
        );
        assert!(
            (la - l0).norm() / l0.norm() < 1e-3,
            "{kind:?}: {la} vs {l0}"
        );
        assert!(
            off < 1e-5 && de.abs() < 1e-5,
            "{kind:?}: L off by {off}, dE {de}"
        );
    }
}

/// A frictionless sphere falls at speed v onto the end of a resting dumbbell (gravity off, elastic contact):
/// with the arm (a, 0, r) from the centre, 1/m* = 1/m + 1/M + a^2/I_t and the impulse J = 2 v m*, the sphere
/// leaves at -v + J/m, the dumbbell at -J/M with spin a J / I_t about y; within 0.5 % on every engine (measured
/// 2.7e-4, 1e-5, 1e-5: the dumbbell turns a little during the contact, which the hand calculation ignores).
#[test]
fn an_impact_on_a_dumbbell_transfers_the_impulse_computed_by_hand() {
    let (r, a, v) = (0.01f64, 0.015f64, 0.5f64);
    let text = format!(
        r#"
[simulation]
duration = 0.0004
dt = 5.0e-7

[[materials]]
name = "rock"
density = 2650.0
model = "linear"
kn = 1.0e7
ks = 4.0e6

{DUMBBELL}
[[particles.clump]]
template = "dumbbell"
position = [0.0, 0.0, 0.0]

[[particles.sphere]]
position = [{a}, 0.0, 0.0201]
radius = 0.01
material = "rock"
velocity = [0.0, 0.0, -{v}]

[output]
every = 100000
formats = []
"#
    );
    let (_dir, scene) = scene_text(&text);
    let m = 2650.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let big_m = 2.0 * m;
    let i_t = 2.0 * (0.4 * m * r * r + m * a * a);
    let m_star = 1.0 / (1.0 / m + 1.0 / big_m + a * a / i_t);
    let j = 2.0 * v * m_star;
    let (sphere_after, clump_after, spin_after) = (-v + j / m, -j / big_m, a * j / i_t);
    for kind in kinds() {
        let mut e = engine(&scene, kind);
        let mut rows = Vec::new();
        for k in 0..=scene.steps {
            e.step_one().unwrap();
            if k == scene.steps {
                rows = e.observe(true).unwrap().spheres;
            }
            e.step_two();
        }
        // Spheres 0 (the free one), then the dumbbell's members 1 and 2.
        let (s, d0, d1) = (rows[0], rows[1], rows[2]);
        let centre_v = 0.5 * (d0.velocity + d1.velocity);
        let measured = [s.velocity.z, centre_v.z, d0.spin.y];
        let expected = [sphere_after, clump_after, spin_after];
        for (what, (x, y)) in ["sphere v_z", "dumbbell V_z", "dumbbell w_y"]
            .iter()
            .zip(measured.iter().zip(&expected))
        {
            eprintln!(
                "{kind:?} {what}: {x:.6} against {y:.6} ({:+.2e})",
                x / y - 1.0
            );
            assert!((x / y - 1.0).abs() < 5e-3, "{kind:?} {what}: {x} vs {y}");
        }
    }
}

/// A box pour of 100 randomly turned three-sphere clumps (friction, rolling resistance, dashpots) beside 100 free
/// spheres, thrown onto the floor at 1 m/s: the f32 kernels' forces and moments within 1e-4 of the reference's
/// after 300 steps (the first bodies on the floor); through the collisions that follow f32 trajectories part
/// from the reference as for spheres (the same scene with one-sphere clumps parts by 1e-5 m in 1000 steps), so the
/// f64 kernels are compared there: within 1e-8 after 2500 steps (measured 4.5e-10, torques 9.4e-10). Members of one clump are never in contact, and
/// after 3000 steps every clump is still rigid (member distances kept to 1e-14 m on the CPU, 2e-9 m on the GPU:
/// its members' f32 offsets). Local damping is left out: its sign switch turns rounding into jumps of the force.
#[test]
fn a_pour_of_clumps_matches_the_reference_and_stays_rigid() {
    let text = format!(
        r#"
[simulation]
duration = 0.02
dt = "auto"
gravity = [0.0, 0.0, -9.81]
{MATERIAL}
[[clumps]]
name = "tri"
material = "rock"
spheres = [[0.0, 0.0, 0.0, 0.002], [0.0025, 0.0, 0.0, 0.0015], [0.0, 0.0025, 0.001, 0.0012]]

[[particles.clump_random]]
template = "tri"
box_min = [0.0, 0.0, 0.0]
box_max = [0.06, 0.06, 0.025]
count = 100
seed = 7

[[particles.random]]
box_min = [0.0, 0.0, 0.025]
box_max = [0.06, 0.06, 0.04]
count = 100
radius = 0.0015
material = "rock"

[walls]
box = [{{ min = [0.0, 0.0, 0.0], max = [0.06, 0.06, 0.1], material = "rock" }}]

[output]
every = 100000
formats = []
"#
    );
    // Thrown down, so that the bed forms within a few thousand steps.
    let text = text
        .replace("kn = 1.0e5\nks = 4.0e4", "kn = 1.0e4\nks = 4.0e3")
        .replace(
            "local_damping = 0.0",
            "local_damping = 0.0\nrolling_friction = 0.05",
        )
        .replace("seed = 7\n", "seed = 7\nvelocity = [0.0, 0.0, -1.0]\n")
        .replace(
            "radius = 0.0015\n",
            "radius = 0.0015\nvelocity = [0.0, 0.0, -1.0]\n",
        );
    let (_dir, scene) = scene_text(&text);
    assert_eq!(scene.clumps.len(), 100);
    assert_eq!(scene.spheres.len(), 100 + 300);
    eprintln!("dt {:.3e} s, dt_crit {:.3e} s", scene.dt, scene.dt_crit);
    let distances = |p: &[Vec3]| -> Vec<f64> {
        scene
            .clumps
            .iter()
            .flat_map(|c| {
                (c.first..c.first + c.count)
                    .flat_map(move |a| (a + 1..c.first + c.count).map(move |b| (a, b)))
            })
            .map(|(a, b)| (p[a] - p[b]).norm())
            .collect()
    };
    let initial = distances(&scene.spheres.iter().map(|s| s.position).collect::<Vec<_>>());
    let clump_of = wgdem::scene::Clump::membership(&scene.clumps, scene.spheres.len());
    for kind in common::gpu_kinds() {
        let common::Kind::Gpu(b) = kind else { continue };
        let context = || wgdem::gpu::GpuContext::with_backends(b).unwrap();
        // f32 kernels, early: a few bodies on the floor.
        let mut cpu = wgdem::cpu::CpuEngine::new(&scene);
        let mut gpu = wgdem::gpu::GpuEngine::new(&scene, context()).unwrap();
        let (f, t) = common::forces_after(&mut cpu, &mut gpu, 300);
        eprintln!("{b:?} f32, 300 steps: forces {f:.2e}, torques {t:.2e} of the largest");
        assert!(f < 1e-4 && t < 1e-4, "{b:?}: forces {f}, torques {t}");
        // f64 kernels (where the adapter has them), through the collisions.
        if !context().has_f64() {
            eprintln!("{b:?}: no SHADER_F64, the f64 comparison is skipped");
            continue;
        }
        let mut cpu = wgdem::cpu::CpuEngine::new(&scene);
        let mut gpu = wgdem::gpu::GpuEngine::with_precision(
            &scene,
            context(),
            wgdem::gpu::shader::Precision::F64,
        )
        .unwrap();
        let (f, t) = common::forces_after(&mut cpu, &mut gpu, 2500);
        let (pairs, all) = (cpu.contact_pairs().count(), cpu.stats().contacts);
        eprintln!(
            "{b:?} f64, 2500 steps ({pairs} pairs, {} wall contacts): forces {f:.2e}, torques {t:.2e}",
            all - pairs
        );
        assert!(
            pairs >= 3 && f < 1e-8 && t < 1e-8,
            "{b:?}: {pairs} pairs, forces {f}, torques {t}"
        );
        assert!(
            cpu.contact_pairs()
                .all(|(i, j, ..)| clump_of[i as usize] == u32::MAX
                    || clump_of[i as usize] != clump_of[j as usize]),
            "a contact within a clump"
        );
    }
    for kind in kinds() {
        let mut e = engine(&scene, kind);
        let o = common::observe_after(e.as_mut(), 3000);
        let now = distances(&o.spheres.iter().map(|s| s.position).collect::<Vec<_>>());
        let worst = now
            .iter()
            .zip(&initial)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let tol = if matches!(kind, common::Kind::Cpu) {
            1e-14
        } else {
            2e-9
        };
        eprintln!(
            "{kind:?}: member distances within {worst:.1e} m, {} contacts",
            o.stats.contacts
        );
        assert!(worst < tol, "{kind:?}: a clump deformed by {worst} m");
        assert!(
            o.stats.contacts >= 3,
            "{kind:?}: {} contacts",
            o.stats.contacts
        );
    }
}

/// A fixed clump is a body of prescribed motion: a dumbbell held still is hit by a frictionless sphere, which
/// rebounds elastically at its own speed (within 0.5 %) while the dumbbell's members keep zero velocity exactly;
/// its energy is not counted (as for fixed spheres). On every engine.
#[test]
fn a_fixed_clump_keeps_its_motion_and_reflects_a_sphere() {
    let v = 0.5f64;
    let text = format!(
        r#"
[simulation]
duration = 0.0004
dt = 5.0e-7

[[materials]]
name = "rock"
density = 2650.0
model = "linear"
kn = 1.0e7
ks = 4.0e6

{DUMBBELL}
[[particles.clump]]
template = "dumbbell"
position = [0.0, 0.0, 0.0]
fixed = true

[[particles.sphere]]
position = [0.015, 0.0, 0.0201]
radius = 0.01
material = "rock"
velocity = [0.0, 0.0, -{v}]

[output]
every = 100000
formats = []
"#
    );
    let (_dir, scene) = scene_text(&text);
    assert!(scene.spheres[1].fixed && scene.spheres[2].fixed);
    for kind in kinds() {
        let mut e = engine(&scene, kind);
        let mut o = None;
        for k in 0..=scene.steps {
            e.step_one().unwrap();
            if k == scene.steps {
                o = Some(e.observe(true).unwrap());
            }
            e.step_two();
        }
        let o = o.unwrap();
        let (s, d0, d1) = (o.spheres[0], o.spheres[1], o.spheres[2]);
        eprintln!("{kind:?}: sphere leaves at {:.6} (+{v})", s.velocity.z);
        assert!(
            (s.velocity.z / v - 1.0).abs() < 5e-3,
            "{kind:?}: {}",
            s.velocity.z
        );
        assert_eq!(
            [d0.velocity, d1.velocity, d0.spin],
            [Vec3::zeros(); 3],
            "{kind:?}"
        );
        let ke = 0.5 * scene.spheres[0].mass * s.velocity.norm_squared();
        assert!(
            (o.energies.kinetic / ke - 1.0).abs() < 1e-6,
            "{kind:?}: {} vs {ke}",
            o.energies.kinetic
        );
    }
}

/// What clumps refuse, each naming the field and the value (counts too large to multiply out included).
#[test]
fn bad_clump_input_is_refused_with_the_field_named() {
    let base = format!(
        r#"
[simulation]
steps = 10
{MATERIAL}
{DUMBBELL}
[[particles.clump]]
template = "dumbbell"
position = [0.0, 0.0, 0.0]
"#
    );
    let cases: [(&str, &str, &str); 7] = [
        (
            "[[particles.clump]]",
            "[[particles.clump_random]]\ntemplate = \"dumbbell\"\nbox_min = [0.0, 0.0, 1.0]\nbox_max = [1.0, 1.0, 2.0]\ncount = 9000000000000000000\n\n[[particles.clump]]",
            "particles.clump_random[0].count",
        ),
        (
            "[[particles.clump]]",
            "[[particles.clump_lattice]]\ntemplate = \"dumbbell\"\norigin = [0.0, 0.0, 1.0]\ncounts = [4000000000, 4000000000, 4000000000]\nspacing = 0.1\n\n[[particles.clump]]",
            "particles.clump_lattice[0].counts",
        ),
        (
            "template = \"dumbbell\"",
            "template = \"cube\"",
            "particles.clump[0].template",
        ),
        ("0.01]]", "-0.01]]", "clumps[0].spheres"),
        (
            "material = \"rock\"\nspheres",
            "material = \"sand\"\nspheres",
            "clumps[0].material",
        ),
        (
            "steps = 10",
            "steps = 10\ndensity_scaling = true\ndt = 1e-6",
            "simulation.density_scaling",
        ),
        (
            "[[particles.clump]]",
            "[[particles.clump_lattice]]\ntemplate = \"dumbbell\"\norigin = [0.0, 0.0, 1.0]\ncounts = [2, 2, 2]\nspacing = 0.03\n\n[[particles.clump]]",
            "particles.clump_lattice[0].spacing",
        ),
    ];
    for (from, to, field) in cases {
        assert!(base.contains(from), "{from}");
        let text = base.replacen(from, to, 1);
        let e = wgdem::scene::parse(&text, std::path::Path::new("clumps.toml"))
            .expect_err(to)
            .to_string();
        assert!(e.contains(field) && e.contains("clumps.toml"), "{to}: {e}");
    }
}

/// A scene without clumps or bonds pays for neither: no `clumps` or `bonds` stage, the clump-id buffer a one-row
/// stand-in, no clump or bond state on the CPU; one with them builds both.
#[test]
fn scenes_without_clumps_or_bonds_allocate_none_of_their_buffers() {
    let dir = tempfile::tempdir().unwrap();
    let plain = common::load(dir.path(), "scenes/checks/box_damped.toml", &[]);
    let cpu = wgdem::cpu::CpuEngine::new(&plain);
    assert!(cpu.clumps.is_empty() && cpu.bonds.is_empty());
    let (_d, clumped) =
        scene_text(&std::fs::read_to_string(common::repo("scenes/clumps_pour.toml")).unwrap());
    for kind in common::gpu_kinds() {
        let common::Kind::Gpu(b) = kind else { continue };
        let ctx = || wgdem::gpu::GpuContext::with_backends(b).unwrap();
        let g = wgdem::gpu::GpuEngine::new(&plain, ctx()).unwrap();
        let (stages, ids) = g.optional_stages();
        assert!(
            stages.is_empty() && ids <= 32,
            "{b:?}: {stages:?}, {ids} B of clump ids"
        );
        let g = wgdem::gpu::GpuEngine::new(&clumped, ctx()).unwrap();
        let (stages, ids) = g.optional_stages();
        assert_eq!(stages, ["clumps"], "{b:?}");
        assert_eq!(ids, 4 * clumped.spheres.len() as u64);
    }
}
