//! Bad input: every class of mistake is refused with a message naming the file, the line and the field.
use std::path::PathBuf;
use wgdem::scene::{self, SceneError};

const GOOD: &str = r#"[simulation]
steps = 100
dt = "auto"

[[materials]]
name = "grain"
density = 2500.0
model = "linear"
kn = 1.0e6
ks = 4.0e5
friction = 0.5

[[particles.sphere]]
position = [0.0, 0.0, 0.01]
radius = 0.01
material = "grain"

[[particles.sphere]]
position = [0.05, 0.0, 0.01]
radius = 0.01
material = "grain"

[[walls.plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "grain"
"#;

fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Load `text` (GOOD with `from` replaced by `to`) and return the error message.
fn refuse(from: &str, to: &str) -> (SceneError, String) {
    assert!(GOOD.contains(from), "test bug: {from:?} not in the scene");
    let dir = tempfile::tempdir().unwrap();
    let path = write(&dir, "bad.toml", &GOOD.replacen(from, to, 1));
    let err = scene::load(&path).expect_err("must be refused");
    let msg = err.to_string();
    assert!(
        msg.contains("bad.toml"),
        "message must name the file: {msg}"
    );
    (err, msg)
}

fn line_of(msg: &str) -> usize {
    let after = msg
        .split("bad.toml:")
        .nth(1)
        .unwrap_or_else(|| panic!("no line in: {msg}"));
    after
        .split(':')
        .next()
        .unwrap()
        .parse()
        .unwrap_or_else(|_| panic!("no line in: {msg}"))
}

#[test]
fn the_good_scene_loads() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene::load(&write(&dir, "good.toml", GOOD)).unwrap();
    assert_eq!(s.spheres.len(), 2);
    assert!(s.dt < s.dt_crit);
}

#[test]
fn unknown_key() {
    let (_, msg) = refuse("steps = 100", "stepz = 100");
    assert!(msg.contains("stepz"), "{msg}");
    assert_eq!(line_of(&msg), 2, "{msg}");
}

#[test]
fn unknown_key_in_a_sphere() {
    let (_, msg) = refuse(
        "radius = 0.01\nmaterial = \"grain\"\n\n[[particles.sphere]]",
        "radiu = 0.01\nmaterial = \"grain\"\n\n[[particles.sphere]]",
    );
    assert!(msg.contains("radiu"), "{msg}");
    assert_eq!(line_of(&msg), 15, "{msg}");
}

#[test]
fn missing_field() {
    let (_, msg) = refuse("density = 2500.0\n", "");
    assert!(msg.contains("density"), "{msg}");
    assert!(line_of(&msg) >= 5, "{msg}");
}

#[test]
fn missing_steps_and_duration() {
    let (_, msg) = refuse("steps = 100\n", "");
    assert!(msg.contains("steps") && msg.contains("duration"), "{msg}");
}

#[test]
fn negative_radius() {
    let (err, msg) = refuse("radius = 0.01", "radius = -0.01");
    assert_eq!(err.field(), "particles.sphere[0].radius");
    assert!(msg.contains("-0.01"), "{msg}");
    assert_eq!(line_of(&msg), 15, "{msg}");
}

#[test]
fn zero_density() {
    let (err, msg) = refuse("density = 2500.0", "density = 0.0");
    assert_eq!(err.field(), "materials[0].density");
    assert_eq!(line_of(&msg), 7, "{msg}");
}

#[test]
fn material_that_does_not_exist() {
    let (err, msg) = refuse(
        "material = \"grain\"\n\n[[particles.sphere]]",
        "material = \"sand\"\n\n[[particles.sphere]]",
    );
    assert_eq!(err.field(), "particles.sphere[0].material");
    assert!(msg.contains("sand") && msg.contains("grain"), "{msg}");
    assert_eq!(line_of(&msg), 16, "{msg}");
}

#[test]
fn particle_outside_the_walls() {
    let (err, msg) = refuse(
        "position = [0.05, 0.0, 0.01]",
        "position = [0.05, 0.0, -0.02]",
    );
    assert_eq!(err.field(), "particles.sphere[1]");
    assert!(msg.contains("walls.plane[0]"), "{msg}");
    assert_eq!(line_of(&msg), 18, "{msg}");
}

#[test]
fn overlapping_beyond_the_allowed_fraction() {
    let (err, msg) = refuse(
        "position = [0.05, 0.0, 0.01]",
        "position = [0.019, 0.0, 0.01]",
    );
    assert_eq!(err.field(), "particles.sphere[1]");
    assert!(
        msg.contains("particles.sphere[0]") && msg.contains("max_initial_overlap"),
        "{msg}"
    );
    // 0.1 % overlap is within the default 1 %.
    let dir = tempfile::tempdir().unwrap();
    let ok = GOOD.replacen(
        "position = [0.05, 0.0, 0.01]",
        "position = [0.01998, 0.0, 0.01]",
        1,
    );
    scene::load(&write(&dir, "ok.toml", &ok)).unwrap();
}

#[test]
fn time_step_above_critical() {
    // dt_crit = sqrt(I / (ks r^2)) = sqrt(0.4 m / ks) = 1.62e-4 s for these spheres.
    let (err, msg) = refuse("dt = \"auto\"", "dt = 1.0e-3");
    assert_eq!(err.field(), "simulation.dt");
    assert!(msg.contains("dt_crit"), "{msg}");
    assert_eq!(line_of(&msg), 3, "{msg}");
}

#[test]
fn wrong_type() {
    let (_, msg) = refuse("kn = 1.0e6", "kn = \"stiff\"");
    assert!(line_of(&msg) == 9, "{msg}");
}

#[test]
fn model_parameters_that_do_not_belong() {
    let (err, _) = refuse("kn = 1.0e6", "youngs_modulus = 1.0e9");
    assert_eq!(err.field(), "materials[0].youngs_modulus");
}

#[test]
fn csv_errors_name_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    write(
        &dir,
        "p.csv",
        "x,y,z,radius,material\n0,0,0.01,0.01,grain\n0.05,0,0.01,abc,grain\n",
    );
    let scene = GOOD.replacen(
        "[[walls.plane]]",
        "[[particles.csv]]\nfile = \"p.csv\"\n\n[[walls.plane]]",
        1,
    );
    let scene = scene.replacen(
        "position = [0.0, 0.0, 0.01]",
        "position = [0.1, 0.0, 0.01]",
        1,
    );
    let scene = scene.replacen(
        "position = [0.05, 0.0, 0.01]",
        "position = [0.2, 0.0, 0.01]",
        1,
    );
    let err = scene::load(&write(&dir, "s.toml", &scene)).expect_err("bad csv");
    let msg = err.to_string();
    assert!(
        msg.contains("p.csv:3") && msg.contains("radius") && msg.contains("abc"),
        "{msg}"
    );
    // A good file loads, with its material column.
    write(
        &dir,
        "p.csv",
        "x,y,z,radius,material\n0,0,0.01,0.01,grain\n0.05,0,0.01,0.01,grain\n",
    );
    let s = scene::load(&dir.path().join("s.toml")).unwrap();
    assert_eq!(s.spheres.len(), 4);
    // Unknown column.
    write(&dir, "p.csv", "x,y,z,radius,colour\n0,0,0.01,0.01,red\n");
    let msg = scene::load(&dir.path().join("s.toml"))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("p.csv:1") && msg.contains("colour"), "{msg}");
}

#[test]
fn random_fill_that_cannot_fit() {
    let scene = GOOD.replacen(
        "[[walls.plane]]",
        "[[particles.random]]\nbox_min = [1.0, 1.0, 1.0]\nbox_max = [1.05, 1.05, 1.05]\ncount = 500\nradius = 0.01\nmaterial = \"grain\"\nmax_attempts = 100\n\n[[walls.plane]]",
        1,
    );
    let dir = tempfile::tempdir().unwrap();
    let err = scene::load(&write(&dir, "bad.toml", &scene)).unwrap_err();
    assert_eq!(err.field(), "particles.random[0].count");
    assert!(err.to_string().contains("bad.toml:"), "{err}");
}

/// The boundaries and outputs of the seed's applications: each mistake names its field and value.
#[test]
fn boundary_and_output_mistakes_name_their_field() {
    let wall = "[[walls.plane]]\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\nmaterial = \"grain\"\n";
    let cases: &[(&str, &str, &str)] = &[
        // A servo plane without its area; a gain out of range.
        (
            wall,
            &format!("{wall}servo = {{ stress = 1.0e4, max_velocity = 0.1 }}\n"),
            "walls.plane[0].servo.area",
        ),
        (
            wall,
            &format!(
                "{wall}servo = {{ stress = 1.0e4, area = 0.01, max_velocity = 0.1, gain = 1.5 }}\n"
            ),
            "walls.plane[0].servo.gain",
        ),
        // A box servo naming a face twice; a face that is not one.
        (
            wall,
            &format!(
                "{wall}\n[[walls.box]]\nmin = [-1.0, -1.0, -1.0]\nmax = [1.0, 1.0, 1.0]\nmaterial = \"grain\"\n[[walls.box.servo]]\nfaces = [\"-x\", \"-x\"]\nstress = 1.0\nmax_velocity = 1.0\n"
            ),
            "walls.box[0].servo[0].faces",
        ),
        (
            wall,
            &format!(
                "{wall}\n[[walls.box]]\nmin = [-1.0, -1.0, -1.0]\nmax = [1.0, 1.0, 1.0]\nmaterial = \"grain\"\n[[walls.box.move]]\nfaces = [\"top\"]\nspeed = 1.0\n"
            ),
            "walls.box[0].move[0].faces",
        ),
        // A mesh file that is not there.
        (
            wall,
            &format!("{wall}\n[[walls.mesh]]\nfile = \"nowhere.stl\"\nmaterial = \"grain\"\n"),
            "walls.mesh[0].file",
        ),
        // A plot of a column the series does not have; a friction change of an unknown material.
        (
            wall,
            &format!(
                "{wall}\n[[output.plot]]\nfile = \"a.png\"\nx = \"time\"\ny = [\"nonsense\"]\n"
            ),
            "output.plot[0].y",
        ),
        (
            wall,
            &format!("{wall}\n[[changes]]\ntime = 0.1\nmaterial = \"sand\"\nfriction = 0.2\n"),
            "changes[0].material",
        ),
        // A strain rate on an axis that is not periodic.
        (
            wall,
            &format!(
                "{wall}\n[periodic]\naxes = [\"x\"]\nmin = [-1.0, 0.0, 0.0]\nmax = [1.0, 0.0, 0.0]\nstrain_rate = [0.0, -1.0, 0.0]\n"
            ),
            "periodic.strain_rate",
        ),
    ];
    for (from, to, field) in cases {
        let (err, msg) = refuse(from, to);
        assert_eq!(err.field(), *field, "{msg}");
    }
    // A mesh file that is not STL.
    let dir = tempfile::tempdir().unwrap();
    write(&dir, "junk.stl", "solid nothing\nthis is not a facet\n");
    let text = GOOD.replacen(
        wall,
        &format!("{wall}\n[[walls.mesh]]\nfile = \"junk.stl\"\nmaterial = \"grain\"\n"),
        1,
    );
    let err = scene::load(&write(&dir, "bad.toml", &text)).unwrap_err();
    assert_eq!(err.field(), "walls.mesh[0].file", "{err}");
    assert!(err.to_string().contains("junk.stl"), "{err}");
}

/// A scene larger than the machine's memory is refused before the CPU engine allocates it, with the estimate and
/// how many spheres fit (`cpu::check_memory`, which `wgdem run` and `wgdem check` apply against MemAvailable).
#[test]
fn a_scene_larger_than_the_memory_is_refused_with_the_estimate() {
    let text = wgdem::cli::bench::scene_text([10, 10, 10], 10);
    let (_dir, scene) = crate::common::scene_text(&text);
    let needed = wgdem::cpu::memory_needed(&scene);
    assert!(
        needed >= 1000 * wgdem::cpu::PEAK_BYTES_PER_SPHERE,
        "{needed} B for 1,000 spheres"
    );
    assert!(wgdem::cpu::check_memory(&scene, needed).is_ok());
    let message = wgdem::cpu::check_memory(&scene, needed / 4).unwrap_err();
    assert!(
        message.contains("1000 spheres")
            && message.contains("MemAvailable")
            && message.contains("about 250 spheres fit"),
        "{message}"
    );
}
