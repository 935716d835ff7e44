//! The reference engine with its spheres stored in another order (`cpu::renumber`) against the engine in the
//! scene's order: a settling bed with friction, rolling resistance, dashpots, a load and bonds made during the
//! run, clumps, and a periodic bed. Stored reversed (every pair's bodies change order) or along the Morton
//! curve remade every few steps, it reports the same spheres, contacts (same rows in the same order), energies and
//! checkpoints to rounding (1e-9 of each quantity's scale); a checkpoint it writes resumes bit for bit, one either
//! engine writes resumes on the other; an error names the sphere in the scene's numbering; and the run loop
//! renumbers only from `RENUMBER_FROM` spheres on.
use crate::common;
use common::scene_text;
use wgdem::cpu::CpuEngine;
use wgdem::cpu::renumber::Renumbered;
use wgdem::engine::{ContactRow, Engine, Observation};
use wgdem::engine::{CpuState, EngineState};
use wgdem::scene::Scene;

/// 8 x 8 x 6 spheres settling onto the floor of a box, 20 clumps of two falling onto them; bonds between near
/// pairs at step 150.
const BED: &str = r#"
[simulation]
steps = 400
dt = 2.0e-5
gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "glass"
density = 2500.0
model = "linear"
kn = 100.0
ks = 40.0
friction = 0.5
rolling_friction = 0.1
damping_ratio_normal = 0.2
damping_ratio_shear = 0.2

[[clumps]]
name = "pair"
material = "glass"
spheres = [[0.0, 0.0, 0.0, 0.4e-3], [0.5e-3, 0.0, 0.0, 0.4e-3]]

[[particles.lattice]]
origin = [0.6e-3, 0.6e-3, 0.52e-3]
counts = [8, 8, 6]
spacing = 1.05e-3
radius = 0.5e-3
jitter = 0.02e-3
seed = 5
material = "glass"

[[particles.clump_random]]
template = "pair"
box_min = [0.001, 0.001, 0.0065]
box_max = [0.0086, 0.0086, 0.009]
count = 20
seed = 3

[[walls.box]]
min = [0.0, 0.0, 0.0]
max = [0.0096, 0.0096, 0.02]
open = ["+z"]
material = "glass"

[[loads]]
spheres = [7]
force = [0.0, 1.0e-4, 0.0]

[[bonds]]
step = 150
gap = 0.06e-3
normal_stiffness = 1.0e8
shear_stiffness = 4.0e7
tensile_strength = 1.0e3
shear_strength = 1.0e3

[output]
every = 100000
formats = []
"#;

/// A bed periodic in x and y on a floor, drifting across the cell.
const PERIODIC: &str = r#"
[simulation]
steps = 800
dt = 2.0e-5
gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "glass"
density = 2500.0
model = "linear"
kn = 100.0
ks = 40.0
friction = 0.4
restitution = 0.5

[[particles.lattice]]
origin = [0.5e-3, 0.5e-3, 0.52e-3]
counts = [8, 8, 4]
spacing = 1.041e-3
radius = 0.5e-3
jitter = 0.02e-3
seed = 9
velocity = [0.2, 0.1, 0.0]
material = "glass"

[[walls.plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "glass"

[periodic]
axes = ["x", "y"]
min = [0.0, 0.0, -0.01]
max = [0.0084, 0.0084, 0.03]

[output]
every = 100000
formats = []
"#;

fn reversed(s: &Scene) -> Vec<u32> {
    let free = s
        .clumps
        .iter()
        .map(|c| c.first)
        .min()
        .unwrap_or(s.spheres.len());
    (0..free as u32)
        .rev()
        .chain(free as u32..s.spheres.len() as u32)
        .collect()
}

/// |a - b| over the scale of the quantity.
fn close(a: f64, b: f64, scale: f64, what: &str) {
    assert!(
        (a - b).abs() <= 1e-9 * scale,
        "{what}: {a:e} against {b:e} (scale {scale:e})"
    );
}

fn close3(a: &wgdem::Vec3, b: &wgdem::Vec3, scale: f64, what: &str) {
    for k in 0..3 {
        close(a[k], b[k], scale, what);
    }
}

fn largest(v: impl Iterator<Item = wgdem::Vec3>) -> f64 {
    v.map(|x| x.norm()).fold(1e-300, f64::max)
}

fn same_observation(a: &Observation, b: &Observation, what: &str) {
    assert_eq!(a.spheres.len(), b.spheres.len());
    assert_eq!(a.stats.contacts, b.stats.contacts, "{what}: contacts");
    assert_eq!(
        a.stats.sphere_contacts, b.stats.sphere_contacts,
        "{what}: sphere contacts"
    );
    assert_eq!(a.stats.bonds, b.stats.bonds, "{what}: bonds");
    assert_eq!(
        a.stats.broken_bonds, b.stats.broken_bonds,
        "{what}: broken bonds"
    );
    let e = |o: &Observation| o.energies.kinetic + o.energies.potential.abs() + o.energies.strain;
    let scale = e(a);
    for (x, y, name) in [
        (a.energies.kinetic, b.energies.kinetic, "kinetic"),
        (a.energies.rotational, b.energies.rotational, "rotational"),
        (a.energies.strain, b.energies.strain, "strain"),
        (a.energies.viscous, b.energies.viscous, "viscous"),
        (a.energies.friction, b.energies.friction, "friction"),
    ] {
        close(x, y, scale, &format!("{what}: {name} energy"));
    }
    let pos = largest(a.spheres.iter().map(|r| r.position));
    let vel = largest(a.spheres.iter().map(|r| r.velocity));
    let spin = largest(a.spheres.iter().map(|r| r.spin));
    let force = largest(a.spheres.iter().map(|r| r.force));
    for (i, (x, y)) in a.spheres.iter().zip(&b.spheres).enumerate() {
        close3(
            &x.position,
            &y.position,
            pos,
            &format!("{what}: sphere {i} position"),
        );
        close3(
            &x.velocity,
            &y.velocity,
            vel,
            &format!("{what}: sphere {i} velocity"),
        );
        close3(&x.spin, &y.spin, spin, &format!("{what}: sphere {i} spin"));
        close3(
            &x.force,
            &y.force,
            force,
            &format!("{what}: sphere {i} force"),
        );
        assert_eq!(
            x.coordination, y.coordination,
            "{what}: sphere {i} coordination"
        );
    }
}

fn same_contacts(a: &[ContactRow], b: &[ContactRow], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: contact rows");
    let force = largest(a.iter().map(|r| r.force));
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert_eq!((x.i, x.partner), (y.i, y.partner), "{what}: row {k}");
        assert_eq!(x.sliding, y.sliding, "{what}: row {k} sliding");
        close3(
            &x.normal,
            &y.normal,
            1.0,
            &format!("{what}: row {k} normal"),
        );
        close3(&x.force, &y.force, force, &format!("{what}: row {k} force"));
        close3(&x.point, &y.point, 1.0, &format!("{what}: row {k} point"));
    }
}

fn cpu_state(e: &mut dyn Engine) -> CpuState {
    match e.save_state().expect("save") {
        EngineState::Cpu(s) => *s,
        _ => panic!("not a CPU state"),
    }
}

fn same_state(a: &CpuState, b: &CpuState, what: &str) {
    assert_eq!(a.step, b.step);
    let keys = |s: &CpuState| s.contacts.iter().map(|c| (c.i, c.j)).collect::<Vec<_>>();
    assert_eq!(keys(a), keys(b), "{what}: contact keys");
    let walls = |s: &CpuState| {
        s.wall_contacts
            .iter()
            .map(|c| (c.sphere, c.wall))
            .collect::<Vec<_>>()
    };
    assert_eq!(walls(a), walls(b), "{what}: wall contact keys");
    let v = |x: [f64; 3]| wgdem::Vec3::from(x);
    let shear = largest(a.contacts.iter().map(|c| v(c.shear)));
    for (x, y) in a.contacts.iter().zip(&b.contacts) {
        close3(
            &v(x.shear),
            &v(y.shear),
            shear,
            &format!("{what}: shear of ({}, {})", x.i, x.j),
        );
    }
    assert_eq!(a.rolling.len(), b.rolling.len(), "{what}: rolling moments");
    let roll = largest(a.rolling.iter().map(|m| v(*m)));
    for (k, (x, y)) in a.rolling.iter().zip(&b.rolling).enumerate() {
        close3(&v(*x), &v(*y), roll, &format!("{what}: rolling moment {k}"));
    }
    assert_eq!(a.bonds.len(), b.bonds.len(), "{what}: bonds");
    // A bond's numbers: normal force, shear force, moment, intact, kind, then its law's six.
    let numbers = |r: &wgdem::engine::BondRecord| {
        let [s, m] = [r.shear, r.moment];
        [
            r.normal,
            s[0],
            s[1],
            s[2],
            m[0],
            m[1],
            m[2],
            f64::from(u8::from(r.intact)),
            f64::from(u8::from(r.kind == wgdem::engine::BondKindRecord::Contact)),
            r.kn,
            r.ks,
            r.tensile_strength,
            r.shear_strength,
            r.radius_multiplier,
            r.thickness,
        ]
    };
    let bond = a
        .bonds
        .iter()
        .flat_map(|r| numbers(r)[..7].to_vec())
        .fold(1e-300, |m: f64, x| m.max(x.abs()));
    for (x, y) in a.bonds.iter().zip(&b.bonds) {
        assert_eq!((x.i, x.j), (y.i, y.j), "{what}: bond pair");
        let (nx, ny) = (numbers(x), numbers(y));
        for k in 0..nx.len() {
            close(
                nx[k],
                ny[k],
                bond.max(nx[k].abs()),
                &format!("{what}: bond ({}, {}) field {}", x.i, x.j, k + 2),
            );
        }
    }
    assert_eq!(a.image, b.image, "{what}: periodic images");
    assert_eq!(a.clumps.len(), b.clumps.len());
}

/// Steps `from..to` on both engines, comparing every 50th step's observation and contact rows.
fn run_both(a: &mut dyn Engine, b: &mut dyn Engine, from: u64, to: u64, what: &str) {
    for k in from..to {
        a.record_next_step();
        b.record_next_step();
        a.step_one().expect("step one");
        b.step_one().expect("step one");
        if k % 50 == 49 {
            let (oa, ob) = (
                a.observe(true).expect("observe"),
                b.observe(true).expect("observe"),
            );
            same_observation(&oa, &ob, &format!("{what}, step {k}"));
            let (ca, cb) = (
                a.contacts().expect("contacts"),
                b.contacts().expect("contacts"),
            );
            same_contacts(&ca, &cb, &format!("{what}, step {k}"));
        }
        a.step_two();
        b.step_two();
    }
}

#[test]
fn a_renumbered_engine_reports_what_the_scene_ordered_one_does() {
    for (name, text) in [("bed", BED), ("periodic bed", PERIODIC)] {
        let (_dir, s) = scene_text(text);
        let orders = [
            (
                "reversed",
                Renumbered::with_order(&s, CpuEngine::new, reversed(&s), 0).expect("an order"),
            ),
            (
                "Morton, remade every 37 steps",
                Renumbered::new(&s, CpuEngine::new, 37),
            ),
        ];
        for (how, mut renumbered) in orders {
            let what = format!("{name}, {how}");
            let mut plain = CpuEngine::new(&s);
            assert_ne!(
                renumbered.order(),
                (0..s.spheres.len() as u32).collect::<Vec<_>>()
            );
            run_both(&mut plain, &mut renumbered, 0, s.steps, &what);
            let (a, b) = (cpu_state(&mut plain), cpu_state(&mut renumbered));
            same_state(&a, &b, &what);
            assert!(!a.contacts.is_empty(), "{what}: the bed has contacts");
            if name == "bed" {
                assert!(
                    !a.bonds.is_empty() && !a.rolling.is_empty(),
                    "{what}: bonds and rolling"
                );
            } else {
                assert!(
                    a.image.iter().any(|m| *m != [0; 3]),
                    "{what}: spheres crossed the cell"
                );
            }
            assert_eq!(
                b.numbering,
                renumbered.order(),
                "{what}: the checkpoint keeps the order"
            );
        }
    }
}

#[test]
fn checkpoints_move_between_the_orders() {
    let (_dir, s) = scene_text(BED);
    let half = 200;
    let mut first = Renumbered::new(&s, CpuEngine::new, 37);
    let mut plain = CpuEngine::new(&s);
    run_both(&mut plain, &mut first, 0, half, "first half");
    let mine = first.save_state().expect("save");
    let theirs = Engine::save_state(&mut plain).expect("save");

    // Resumed from its own checkpoint, in the order it had: bit for bit.
    let mut resumed = Renumbered::new(&s, CpuEngine::new, 37);
    resumed.restore_state(&mine).expect("restore");
    for _ in half..s.steps {
        for e in [&mut first as &mut dyn Engine, &mut resumed] {
            e.step_one().expect("step one");
            e.step_two();
        }
    }
    assert_eq!(
        cpu_state(&mut first),
        cpu_state(&mut resumed),
        "resumed bit for bit"
    );

    // Across: the plain engine's checkpoint on a renumbered engine, and the other way round.
    let mut renumbered = Renumbered::new(&s, CpuEngine::new, 0);
    renumbered.restore_state(&theirs).expect("restore");
    let mut other = CpuEngine::new(&s);
    Engine::restore_state(&mut other, &mine).expect("restore");
    run_both(&mut other, &mut renumbered, half, s.steps, "across");
    same_state(
        &cpu_state(&mut other),
        &cpu_state(&mut renumbered),
        "across",
    );
    same_state(
        &cpu_state(&mut plain_after(&s, &theirs)),
        &cpu_state(&mut renumbered),
        "plain",
    );

    // A numbering that is not an order of the spheres is refused.
    let EngineState::Cpu(mut bad) = mine else {
        panic!()
    };
    bad.numbering[1] = bad.numbering[0];
    let e = Renumbered::new(&s, CpuEngine::new, 0)
        .restore_state(&EngineState::Cpu(bad))
        .expect_err("a repeated sphere");
    assert!(e.contains("numbering"), "{e}");
    // Nor may a clump member move, or a sphere be named twice.
    let mut moved = reversed(&s);
    let last = moved.len() - 1;
    moved.swap(0, last);
    let mut twice = reversed(&s);
    twice[1] = twice[0];
    for order in [moved, twice] {
        assert!(Renumbered::with_order(&s, CpuEngine::new, order, 0).is_err());
    }
}

/// The plain engine continued from `state` to the scene's end.
fn plain_after(s: &Scene, state: &EngineState) -> CpuEngine {
    let mut e = CpuEngine::new(s);
    Engine::restore_state(&mut e, state).expect("restore");
    while e.step < s.steps {
        e.step_one().expect("step one");
        e.step_two();
    }
    e
}

#[test]
fn an_error_names_the_sphere_in_the_scene_numbering() {
    // A sphere above the bed is thrown upwards at 1 km/s (stored elsewhere when reversed).
    let text = BED.replace(
        "[[loads]]",
        "[[particles.sphere]]\nposition = [0.005, 0.005, 0.015]\nradius = 0.5e-3\nmaterial = \"glass\"\nvelocity = [0.0, 0.0, 1.0e3]\n\n[[loads]]",
    );
    let (_dir, s) = scene_text(&text);
    let thrown = s
        .spheres
        .iter()
        .position(|b| b.velocity.z > 1.0)
        .expect("the thrown sphere");
    let mut plain = CpuEngine::new(&s);
    let mut renumbered =
        Renumbered::with_order(&s, CpuEngine::new, reversed(&s), 0).expect("an order");
    assert_ne!(renumbered.order()[thrown] as usize, thrown);
    for e in [&mut plain as &mut dyn Engine, &mut renumbered] {
        e.step_one().expect("step one");
        let err = e.observe(false).expect_err("too fast").to_string();
        assert!(err.contains(&format!("sphere {thrown} moves")), "{err}");
    }
}

/// The run loop's engine (`engine_for`) renumbers from `RENUMBER_FROM` spheres on (its order costs 8 B a sphere)
/// and not below; either way a step's per-sphere rows are those of the scene-ordered engine, bit for bit, for
/// spheres that touch nothing (each sphere's arithmetic is its own).
#[test]
fn the_run_loop_renumbers_large_scenes_only() {
    use wgdem::cpu::renumber::{RENUMBER_FROM, engine_for};
    let bed = |nz: usize| {
        let clumps = BED.find("[[particles.clump_random]]").expect("clumps");
        let walls = BED.find("[[walls.box]]").expect("walls");
        let bed = format!("{}{}", &BED[..clumps], &BED[walls..]);
        bed.replace("counts = [8, 8, 6]", &format!("counts = [60, 60, {nz}]"))
            .replace("spacing = 1.05e-3", "spacing = 1.1e-3")
            .replace("max = [0.0096, 0.0096, 0.02]", "max = [0.07, 0.07, 0.1]")
    };
    for (nz, renumbered) in [(56, true), (20, false)] {
        let (_dir, s) = scene_text(&bed(nz));
        let n = s.spheres.len();
        assert_eq!(n >= RENUMBER_FROM, renumbered, "{n} spheres");
        let mut plain = CpuEngine::new(&s);
        let mut chosen = engine_for(&s, CpuEngine::new);
        let extra = chosen.memory_bytes() as i64 - Engine::memory_bytes(&plain) as i64;
        assert_eq!(
            extra,
            if renumbered { 8 * n as i64 } else { 0 },
            "{n} spheres"
        );
        let (a, b) = (
            common::observe_after(&mut plain, 2),
            common::observe_after(chosen.as_mut(), 2),
        );
        assert_eq!(a.stats.contacts, 0);
        assert_eq!(a.spheres, b.spheres, "{n} spheres");
    }
}
