//! Property tests of the inputs beyond scene files: 10,000 mutated checkpoints (cut short, numbers changed, array
//! elements dropped or doubled, fields removed, the other engine's kind, another scene) and 10,000 mutated STL
//! meshes (ASCII and binary: cut short, vertices made not-a-number or huge, triangles made degenerate, counts
//! changed), plus one of 1e6 triangles. Each is loaded as a user would load it; an accepted checkpoint is resumed and
//! an accepted mesh run a few steps on the CPU engine. Nothing may panic or hang, and every refusal names the file.
use std::panic::{AssertUnwindSafe, catch_unwind};
use wgdem::cli::run::{RunOptions, checkpoint_scene, resume_with, run_scene};
use wgdem::engine::Engine;
use wgdem::scene::Backend;
use wgdem::scene::generate::Stream;

fn below(rng: &mut Stream, n: usize) -> usize {
    (rng.next_f64() * n as f64) as usize % n.max(1)
}

/// A short CPU run of 120 beads dropped on a floor, friction and walls in play, checkpointed at step 60 of 100:
/// the checkpoint's text and the directory (with the run's `series.csv`) a resume writes into.
fn base_checkpoint(dir: &std::path::Path) -> String {
    let scene = crate::common::scene_text_in(
        dir,
        r#"[simulation]
steps = 100
dt = 2e-5
gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "grain"
density = 2500.0
model = "linear"
kn = 2.0e4
ks = 8.0e3
friction = 0.5
restitution = 0.5

[[particles.lattice]]
origin = [0.0, 0.0, 0.0]
counts = [6, 5, 4]
spacing = 2.05e-3
radius_range = [0.95e-3, 1.0e-3]
jitter = 0.02e-3
seed = 3
material = "grain"

[[walls.box]]
min = [-0.5e-3, -0.5e-3, 0.0]
max = [0.0125, 0.0105, 0.02]
open = ["+z"]
material = "grain"

[output]
every = 20
formats = []
"#,
    );
    let opts = RunOptions {
        out: Some(dir.join("run")),
        backend: Some(Backend::Cpu),
        checkpoint_every: Some(60),
        ..Default::default()
    };
    run_scene(&scene, &opts).unwrap();
    std::fs::read_to_string(dir.join("run/checkpoint.json")).unwrap()
}

const NUMBERS: [&str; 12] = [
    "-1",
    "0",
    "1",
    "3",
    "1e308",
    "-1e308",
    "4294967296",
    "18446744073709551615",
    "0.5",
    "-0.0",
    "1e-300",
    "123456789",
];

/// A mutated value somewhere in the checkpoint's tree.
fn mutate_tree(rng: &mut Stream, v: &mut serde_json::Value, depth: usize) {
    use serde_json::Value;
    let descend = depth < 12 && rng.next_f64() < 0.85;
    match v {
        Value::Object(map) if descend && !map.is_empty() => {
            let keys: Vec<String> = map.keys().cloned().collect();
            let key = &keys[below(rng, keys.len())];
            match below(rng, 8) {
                0 => {
                    map.remove(key);
                }
                1 => {
                    // The other engine's state, or one that names no engine.
                    if key == "kind" {
                        let other = ["gpu", "cpu", "mpi"][below(rng, 3)];
                        map.insert(key.clone(), Value::String(other.into()));
                    }
                }
                _ => {
                    if let Some(child) = map.get_mut(key) {
                        mutate_tree(rng, child, depth + 1);
                    }
                }
            }
        }
        Value::Array(items) if descend && !items.is_empty() => {
            let k = below(rng, items.len());
            match below(rng, 6) {
                0 => {
                    items.remove(k);
                }
                1 => {
                    let copy = items[k].clone();
                    items.insert(k, copy);
                }
                2 => {
                    let j = below(rng, items.len());
                    items.swap(k, j);
                }
                _ => mutate_tree(rng, &mut items[k], depth + 1),
            }
        }
        _ => {
            *v = match below(rng, 5) {
                0 => Value::Null,
                1 => Value::String("x".into()),
                2 => Value::Array(Vec::new()),
                _ => serde_json::from_str(NUMBERS[below(rng, NUMBERS.len())]).unwrap(),
            };
        }
    }
}

fn mutate_checkpoint(rng: &mut Stream, base: &str, tree: &serde_json::Value) -> String {
    match below(rng, 10) {
        // Cut short (a crash while it was written by something other than wgdem's atomic write).
        0 => base[..below(rng, base.len())].to_string(),
        // Bytes changed in place.
        1 => {
            let mut bytes = base.as_bytes().to_vec();
            for _ in 0..1 + below(rng, 4) {
                let k = below(rng, bytes.len());
                bytes[k] = b"0123456789-.e,[]{}\":x "[below(rng, 22)];
            }
            String::from_utf8_lossy(&bytes).into_owned()
        }
        // Another scene: the checkpoint's scene text edited.
        2 => {
            let mut t = tree.clone();
            if let Some(s) = t.get_mut("scene_text") {
                let text = s.as_str().unwrap_or("").replace(
                    ["counts = [6, 5, 4]", "steps = 100", "friction = 0.5"][below(rng, 3)],
                    ["counts = [6, 5, 3]", "steps = 70", "friction = 0.0"][below(rng, 3)],
                );
                *s = serde_json::Value::String(text);
            }
            t.to_string()
        }
        _ => {
            let mut t = tree.clone();
            for _ in 0..1 + below(rng, 3) {
                mutate_tree(rng, &mut t, 0);
            }
            t.to_string()
        }
    }
}

#[test]
fn mutated_checkpoints_are_refused_by_name_or_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let base = base_checkpoint(tmp.path());
    let tree: serde_json::Value = serde_json::from_str(&base).unwrap();
    let dir = tmp.path().join("run");
    let path = dir.join("checkpoint.json");
    let opts = RunOptions {
        out: Some(dir.clone()),
        backend: Some(Backend::Cpu),
        ..Default::default()
    };
    let mut rng = Stream::new(41);
    let (mut resumed, mut refused, mut stopped) = (0, 0, 0);
    for k in 0..10_000 {
        let text = mutate_checkpoint(&mut rng, &base, &tree);
        std::fs::write(&path, &text).unwrap();
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            let cp = wgdem::io::checkpoint::read(&dir)?;
            let scene = checkpoint_scene(&dir, &cp)?;
            let engine: Box<dyn Engine> = Box::new(wgdem::cpu::CpuEngine::new(&scene));
            resume_with(&dir, &opts, &scene, &cp, engine)
        }));
        match outcome {
            Ok(Ok(_)) => resumed += 1,
            Ok(Err(e)) => {
                let msg = e.to_string();
                // A refusal names the checkpoint; a resumed run that fails (a state that blows up) names its
                // step and the directory it stopped in.
                if msg.contains("checkpoint.json") {
                    refused += 1;
                } else {
                    assert!(
                        msg.contains("step") && msg.contains(&dir.display().to_string()),
                        "mutation {k}: vague message {msg:?}"
                    );
                    stopped += 1;
                }
            }
            Err(_) => panic!("checkpoint mutation {k} panicked:\n{text}"),
        }
    }
    eprintln!(
        "checkpoint mutations: {resumed} resumed, {refused} refused, {stopped} stopped running"
    );
    assert!(
        refused > 3_000 && resumed > 100,
        "{resumed} resumed, {refused} refused"
    );
}

/// A refusal of a checkpoint that parses as JSON but holds the wrong thing names the field's path.
#[test]
fn a_checkpoint_field_of_the_wrong_type_is_named_by_its_path() {
    let tmp = tempfile::tempdir().unwrap();
    let base = base_checkpoint(tmp.path());
    let mut tree: serde_json::Value = serde_json::from_str(&base).unwrap();
    tree["state"]["state"]["velocity"][3] = serde_json::Value::String("fast".into());
    let dir = tmp.path().join("run");
    std::fs::write(dir.join("checkpoint.json"), tree.to_string()).unwrap();
    let msg = wgdem::io::checkpoint::read(&dir).unwrap_err().to_string();
    assert!(
        msg.contains("checkpoint.json") && msg.contains("state.state.velocity[3]"),
        "{msg}"
    );
}

/// The STL of a closed box of 12 triangles, 40 mm a side, as ASCII text.
fn box_stl_ascii() -> String {
    let v = |i: usize| {
        [
            if i & 1 == 0 { 0.0 } else { 0.04 },
            if i & 2 == 0 { 0.0 } else { 0.04 },
            if i & 4 == 0 { 0.0 } else { 0.04 },
        ]
    };
    let faces = [
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    let mut s = String::from("solid box\n");
    for f in faces {
        s.push_str("facet normal 0 0 0\n outer loop\n");
        for k in f {
            let p = v(k);
            s.push_str(&format!("  vertex {} {} {}\n", p[0], p[1], p[2]));
        }
        s.push_str(" endloop\nendfacet\n");
    }
    s.push_str("endsolid box\n");
    s
}

/// The same mesh as binary STL: 80-byte header, the triangle count, 50 bytes a triangle.
fn binary_stl(triangles: &[[[f32; 3]; 3]]) -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b.extend_from_slice(&(triangles.len() as u32).to_le_bytes());
    for t in triangles {
        b.extend_from_slice(&[0u8; 12]);
        for p in t {
            for x in p {
                b.extend_from_slice(&x.to_le_bytes());
            }
        }
        b.extend_from_slice(&[0u8; 2]);
    }
    b
}

fn box_triangles() -> Vec<[[f32; 3]; 3]> {
    let text = box_stl_ascii();
    let numbers: Vec<f32> = text
        .lines()
        .filter_map(|l| l.trim().strip_prefix("vertex "))
        .flat_map(|l| l.split_whitespace().map(|x| x.parse::<f32>().unwrap()))
        .collect();
    numbers
        .chunks(9)
        .map(|c| [[c[0], c[1], c[2]], [c[3], c[4], c[5]], [c[6], c[7], c[8]]])
        .collect()
}

const MESH_SCENE: &str = r#"[simulation]
steps = 10
dt = 1e-5
gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "grain"
density = 2500.0
model = "linear"
kn = 2.0e4
friction = 0.3
restitution = 0.5

[[particles.lattice]]
origin = [0.01, 0.01, 0.01]
counts = [3, 3, 3]
spacing = 0.005
radius_range = [0.002, 0.002]
material = "grain"

[[walls.mesh]]
file = "m.stl"
material = "grain"

[output]
every = 5
formats = []
"#;

fn mutate_stl(rng: &mut Stream, ascii: &str, triangles: &[[[f32; 3]; 3]]) -> Vec<u8> {
    const ODD: [f32; 7] = [
        f32::NAN,
        f32::INFINITY,
        -f32::INFINITY,
        1e30,
        -1e30,
        0.0,
        1e-30,
    ];
    if rng.next_f64() < 0.5 {
        // ASCII: a line cut, dropped, doubled, or a number replaced.
        let mut lines: Vec<String> = ascii.lines().map(String::from).collect();
        for _ in 0..1 + below(rng, 3) {
            let k = below(rng, lines.len());
            match below(rng, 5) {
                0 => {
                    lines.remove(k);
                }
                1 => {
                    let l = lines[k].clone();
                    lines.insert(k, l);
                }
                2 => {
                    let cut = below(rng, lines[k].len() + 1);
                    lines[k].truncate(cut);
                }
                _ => {
                    if lines[k].trim().starts_with("vertex") {
                        let odd =
                            ["nan", "inf", "-inf", "1e39", "x", "", "0", "1e-45"][below(rng, 8)];
                        lines[k] = format!("  vertex {odd} 0.01 0.02");
                    }
                }
            }
        }
        if rng.next_f64() < 0.2 {
            lines.truncate(below(rng, lines.len()));
        }
        lines.join("\n").into_bytes()
    } else {
        // Binary: a vertex made odd, a triangle collapsed onto a line or a point, the count changed, cut short.
        let mut t = triangles.to_vec();
        for _ in 0..1 + below(rng, 3) {
            let k = below(rng, t.len());
            match below(rng, 4) {
                0 => t[k][below(rng, 3)][below(rng, 3)] = ODD[below(rng, ODD.len())],
                1 => t[k][2] = t[k][1],
                2 => t[k] = [t[k][0]; 3],
                _ => {
                    let (a, b) = (t[k][0], t[k][1]);
                    t[k][2] = [2.0 * b[0] - a[0], 2.0 * b[1] - a[1], 2.0 * b[2] - a[2]];
                }
            }
        }
        let mut bytes = binary_stl(&t);
        match below(rng, 4) {
            0 => bytes.truncate(below(rng, bytes.len())),
            1 => {
                let count = [0u32, 1, 11, 13, 1000, u32::MAX][below(rng, 6)];
                bytes[80..84].copy_from_slice(&count.to_le_bytes());
            }
            _ => {}
        }
        bytes
    }
}

#[test]
fn mutated_meshes_are_refused_by_name_or_run() {
    let tmp = tempfile::tempdir().unwrap();
    let scene_path = tmp.path().join("scene.toml");
    let stl = tmp.path().join("m.stl");
    let (ascii, triangles) = (box_stl_ascii(), box_triangles());
    for good in [ascii.as_bytes().to_vec(), binary_stl(&triangles)] {
        std::fs::write(&stl, good).unwrap();
        let scene = wgdem::scene::parse(MESH_SCENE, &scene_path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(scene.meshes.len(), 1);
        assert_eq!(scene.meshes[0].triangles.len(), 12);
    }
    let mut rng = Stream::new(4141);
    let (mut ran, mut refused) = (0, 0);
    for k in 0..10_000 {
        let bytes = mutate_stl(&mut rng, &ascii, &triangles);
        std::fs::write(&stl, &bytes).unwrap();
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            let scene = wgdem::scene::parse(MESH_SCENE, &scene_path)?;
            let mut engine = wgdem::cpu::CpuEngine::new(&scene);
            for _ in 0..5 {
                if engine.step_one().is_err() {
                    break;
                }
                engine.step_two();
            }
            Ok::<_, wgdem::scene::SceneError>(())
        }));
        match outcome {
            Ok(Ok(())) => ran += 1,
            Ok(Err(e)) => {
                let msg = e.to_string();
                assert!(
                    msg.contains("scene.toml") && msg.contains("walls.mesh[0].file"),
                    "mesh mutation {k}: vague message {msg:?}"
                );
                refused += 1;
            }
            Err(_) => panic!(
                "mesh mutation {k} panicked ({} bytes, {})",
                bytes.len(),
                if bytes.starts_with(b"solid") {
                    "ASCII"
                } else {
                    "binary"
                }
            ),
        }
    }
    eprintln!("mesh mutations: {ran} ran, {refused} refused");
    assert!(
        ran > 1_000 && refused > 1_000,
        "{ran} ran, {refused} refused"
    );
}

/// A mesh of a million triangles (a 1000 x 500 grid of squares, 50 MB of binary STL) loads and runs a step.
#[test]
fn a_mesh_of_a_million_triangles_loads_and_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let (nx, ny) = (1000usize, 500usize);
    let h = 0.05 / nx as f32;
    let mut t = Vec::with_capacity(2 * nx * ny);
    for i in 0..nx {
        for j in 0..ny {
            let (x, y) = (i as f32 * h, j as f32 * h);
            t.push([[x, y, 0.0], [x + h, y, 0.0], [x, y + h, 0.0]]);
            t.push([[x + h, y, 0.0], [x + h, y + h, 0.0], [x, y + h, 0.0]]);
        }
    }
    std::fs::write(tmp.path().join("m.stl"), binary_stl(&t)).unwrap();
    let scene = wgdem::scene::parse(MESH_SCENE, &tmp.path().join("scene.toml"))
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(scene.meshes[0].triangles.len(), 1_000_000);
    let mut engine = wgdem::cpu::CpuEngine::new(&scene);
    engine.step_one().unwrap();
    engine.step_two();
}
