//! Measurement regions and wall forces against closed forms, on the CPU reference and every GPU backend, through
//! the user's path (`series.csv` columns): a compressed simple-cubic lattice (stress -k delta / d^2 on each axis,
//! porosity 1 - 4 pi R^3 / (3 d^3), coordination 6) and a block at rest on a floor (the floor carries its weight).
use crate::common;
use common::{Kind, kinds, run_on, scene_text};

const R: f64 = 1.0e-3;
const DELTA: f64 = 1.0e-5;
const KN: f64 = 1.0e4;

fn lattice_scene() -> String {
    let d = 2.0 * R - DELTA;
    format!(
        r#"
[simulation]
steps = 2
max_initial_overlap = 0.05

[[materials]]
name = "m"
density = 2500.0
model = "linear"
kn = {KN}
ks = {KN}

[[particles.lattice]]
origin = [0.0, 0.0, 0.0]
counts = [6, 6, 6]
spacing = {d}
radius = {R}
material = "m"

[output]
every = 1
formats = ["contacts"]

[[output.measure]]
name = "core"
min = [{lo}, {lo}, {lo}]
max = [{hi}, {hi}, {hi}]

[[output.measure]]
name = "ball"
centre = [{c}, {c}, {c}]
radius = {rb}
"#,
        lo = d,
        hi = 5.0 * d,
        c = 3.0 * d,
        rb = 1.2 * d,
    )
}

#[test]
fn compressed_lattice_stress_porosity_and_coordination() {
    let (_dir, scene) = scene_text(&lattice_scene());
    let d = 2.0 * R - DELTA;
    let stress = -KN * DELTA / (d * d);
    let porosity = 1.0 - 4.0 * std::f64::consts::PI * R.powi(3) / (3.0 * d.powi(3));
    for kind in kinds() {
        let r = run_on(&scene, kind);
        // Step 0 (lattice centres at d/2 + k d): every interior sphere is pressed by its six neighbours with kn * delta.
        let at0 = |c: &str| r.series(c)[0];
        let tol = match kind {
            Kind::Cpu => 1e-9,
            Kind::Gpu(_) => 1e-4,
        };
        for c in ["core_sxx", "core_syy", "core_szz"] {
            let got = at0(c);
            assert!(
                (got - stress).abs() <= tol * stress.abs(),
                "{}: {c} = {got:e}, closed form {stress:e}",
                r.label
            );
        }
        for c in ["core_sxy", "core_sxz", "core_syz"] {
            assert!(
                at0(c).abs() <= tol * stress.abs(),
                "{}: {c} = {:e}",
                r.label,
                at0(c)
            );
        }
        assert!(
            (at0("core_porosity") - porosity).abs() < 1e-8,
            "{}: porosity {} vs {porosity}",
            r.label,
            at0("core_porosity")
        );
        assert_eq!(at0("core_coordination"), 6.0, "{}", r.label);
        assert_eq!(at0("core_sliding_fraction"), 0.0, "{}", r.label);
        // The ball region holds the 8 central spheres' neighbourhood: coordination 6, compressive, isotropic.
        let b = at0("ball_sxx");
        assert!(b < 0.0 && (at0("ball_syy") - b).abs() < 1e-3 * b.abs());
        assert_eq!(at0("ball_coordination"), 6.0, "{}", r.label);
        println!(
            "{}: sxx {:.6e} (closed form {stress:.6e}), porosity {:.9} ({porosity:.9})",
            r.label,
            at0("core_sxx"),
            at0("core_porosity")
        );
    }
}

/// A 3 x 3 x 3 block settles on a floor with local damping: the floor's force is minus the block's weight, the
/// other walls carry nothing.
#[test]
fn floor_carries_the_weight_of_a_block_at_rest() {
    let text = format!(
        r#"
[simulation]
steps = 4000
gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "m"
density = 2500.0
model = "linear"
kn = {KN}
ks = {KN}
friction = 0.5
local_damping = 0.7

[[particles.lattice]]
origin = [{o}, {o}, 0.0]
counts = [3, 3, 3]
spacing = {s}
radius = {R}
material = "m"

[[walls.box]]
min = [0.0, 0.0, 0.0]
max = [{w}, {w}, 0.02]
material = "m"
open = ["+z"]

[output]
every = 500
formats = []
"#,
        s = 2.0 * R,
        o = 5e-5,
        w = 6.0 * R + 1e-4,
    );
    let (_dir, scene) = scene_text(&text);
    let weight = 27.0 * scene.spheres[0].mass * 9.81;
    // The box faces in order: -x, +x, -y, +y, -z (floor).
    assert_eq!(scene.walls.len(), 5);
    for kind in kinds() {
        let r = run_on(&scene, kind);
        let last = |c: &str| *r.series(c).last().expect("rows");
        let floor = last("wall4_fz");
        // f32 resolves a sphere-sphere overlap to ulp(r_i + r_j) (the centre distance is an f32): here the
        // overlaps are 1.5e-5 of the radius, so the nine columns' forces are each known to kn ulp(2R) only.
        let ulp = ((2.0 * R) as f32).next_up() as f64 - (2.0 * R) as f32 as f64;
        let tol = match kind {
            Kind::Cpu => 1e-6,
            Kind::Gpu(_) => 9.0 * KN * ulp / weight,
        };
        assert!(
            (floor + weight).abs() < tol * weight,
            "{}: floor fz {floor:e}, weight {weight:e}",
            r.label
        );
        for w in 0..4 {
            for a in ["fx", "fy", "fz"] {
                let f = last(&format!("wall{w}_{a}"));
                assert!(f == 0.0, "{}: wall{w}_{a} = {f:e}", r.label);
            }
        }
        let names = r.summary()["walls"].clone();
        assert_eq!(names[4], "walls.box[0] -z", "{}", r.label);
        println!(
            "{}: floor {floor:.9e} N, weight {weight:.9e} N (rel {:.2e}, bound {tol:.2e})",
            r.label,
            (floor + weight).abs() / weight
        );
    }
}

/// The angle of repose of synthetic heaps: discs of radius r packed in rows under the surface h = H - d tan(theta)
/// (2D, both sides of the axis), and spheres filling a cone (3D); `heap_angle` recovers theta within 1 degree for
/// 25, 30 and 35 degrees, and the cone's is unchanged by beads lying alone on the floor three reaches out. A flat
/// bed gives no angle (NaN).
#[test]
fn the_heap_angle_of_synthetic_heaps() {
    let r = 1.0e-3f64;
    for theta in [25.0f64, 30.0, 35.0] {
        let t = theta.to_radians().tan();
        let height = 0.05;
        let mut planar = Vec::new();
        let mut cone = Vec::new();
        let mut y = r;
        while y < height {
            let reach = (height - y) / t;
            let mut x = -reach;
            while x <= reach {
                planar.push(wgdem::Vec3::new(x, y, 0.0));
                let mut z = -reach;
                while z <= reach {
                    if (x * x + z * z).sqrt() <= reach {
                        cone.push(wgdem::Vec3::new(x, z, y));
                    }
                    z += 4.0 * r;
                }
                x += 2.0 * r;
            }
            y += 2.0 * r;
        }
        let a2 = wgdem::io::measure::heap_angle(
            &planar,
            &vec![r; planar.len()],
            wgdem::Vec3::zeros(),
            wgdem::Vec3::y(),
        );
        let a3 = wgdem::io::measure::heap_angle(
            &cone,
            &vec![r; cone.len()],
            wgdem::Vec3::zeros(),
            wgdem::Vec3::z(),
        );
        // Beads that bounced away and rest alone on the floor far out (a poured heap's apron) end no reach.
        let far = 3.0 * height / t;
        for k in 0..6 {
            let a = k as f64;
            cone.push(wgdem::Vec3::new(far * a.cos(), far * a.sin(), r));
        }
        let a3_apron = wgdem::io::measure::heap_angle(
            &cone,
            &vec![r; cone.len()],
            wgdem::Vec3::zeros(),
            wgdem::Vec3::z(),
        );
        eprintln!("theta {theta}: 2D {a2:.2}, 3D {a3:.2}, 3D with an apron {a3_apron:.2} degrees");
        assert!(
            (a2 - theta).abs() < 1.0 && (a3 - theta).abs() < 1.0 && (a3_apron - a3).abs() < 1e-9,
            "{theta}: {a2} {a3} {a3_apron}"
        );
    }
    let flat: Vec<wgdem::Vec3> = (0..50)
        .map(|k| wgdem::Vec3::new(k as f64 * 2e-3, 1e-3, 0.0))
        .collect();
    let a = wgdem::io::measure::heap_angle(&flat, &[r; 50], wgdem::Vec3::zeros(), wgdem::Vec3::y());
    assert!(a.is_nan() || a < 0.5, "{a}");
}
