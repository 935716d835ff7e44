//! Property test of the loaders: 10,000 mutated scene files and 10,000 mutated particle CSVs. The loader may accept
//! a mutation or refuse it, but never panics, and every refusal names the file it refuses; an accepted scene runs
//! its first five steps on the CPU engine without a panic. Checkpoints and meshes: `fuzz_files`.
use std::panic::{AssertUnwindSafe, catch_unwind};
use wgdem::scene;
use wgdem::scene::generate::Stream;

const BASE: &str = r#"[simulation]
steps = 10
dt = "auto"
dt_safety = 0.1
gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "grain"
density = 2500.0
model = "linear"
kn = 1.0e6
ks = 4.0e5
friction = 0.5
restitution = 0.5
clip_attractive = true

[[materials]]
name = "steel"
density = 7800.0
model = "linear"
kn = 2.0e6
damping_ratio_normal = 0.1

[[particles.sphere]]
position = [0.0, 0.0, 0.05]
radius = 0.01
material = "grain"
velocity = [0.0, 0.0, -1.0]

[[particles.lattice]]
origin = [0.1, 0.1, 0.0]
counts = [3, 2, 2]
spacing = 0.025
radius_range = [0.008, 0.01]
jitter = 0.001
material = "steel"

[[particles.random]]
box_min = [0.3, 0.3, 0.0]
box_max = [0.4, 0.4, 0.1]
count = 10
radius_mix = [[0.005, 1.0], [0.01, 1.0]]
material = "grain"

[[particles.csv]]
file = "p.csv"
material = "grain"

[[walls.box]]
min = [-0.1, -0.1, -0.01]
max = [0.6, 0.6, 0.5]
open = ["+z"]
material = "steel"

[output]
every = 5
"#;

const CSV: &str = "x,y,z,radius,vx,vy,vz,material,fixed\n0.5,0.5,0.02,0.01,0,0,0,grain,0\n0.5,0.53,0.02,0.01,0,0,1,steel,1\n";

const VALUES: [&str; 22] = [
    "-1",
    "0",
    "1",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "\"x\"",
    "\"\"",
    "true",
    "[1, 2]",
    "[]",
    "[[1, 2]]",
    "{}",
    "1e9",
    "0.5",
    "\"auto\"",
    "\"linear\"",
    "\"hertz-mindlin\"",
    "[0.0, 0.0, 1e9]",
    "3",
    "-0.0",
];
const CELLS: [&str; 12] = [
    "", "-1", "0", "nan", "inf", "abc", "1e308", "grain", "steel", "2", "true", "0.01",
];

fn pick<'a>(rng: &mut Stream, items: &[&'a str]) -> &'a str {
    items[(rng.next_f64() * items.len() as f64) as usize % items.len()]
}

fn mutate_scene(rng: &mut Stream) -> String {
    let mut lines: Vec<String> = BASE.lines().map(String::from).collect();
    for _ in 0..1 + (rng.next_f64() * 3.0) as usize {
        let k = (rng.next_f64() * lines.len() as f64) as usize % lines.len();
        match (rng.next_f64() * 6.0) as usize {
            0 => {
                lines.remove(k);
            }
            1 => {
                let l = lines[k].clone();
                lines.insert(k, l);
            }
            2 => {
                let j = (rng.next_f64() * lines.len() as f64) as usize % lines.len();
                lines.swap(k, j);
            }
            3 => {
                // Truncate the line somewhere.
                let cut = (rng.next_f64() * lines[k].len() as f64) as usize;
                lines[k].truncate(cut);
            }
            _ => {
                if let Some((key, _)) = lines[k].split_once(" = ") {
                    lines[k] = format!("{key} = {}", pick(rng, &VALUES));
                }
            }
        }
    }
    lines.join("\n")
}

fn mutate_csv(rng: &mut Stream) -> String {
    let mut rows: Vec<Vec<String>> = CSV
        .lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    for _ in 0..1 + (rng.next_f64() * 3.0) as usize {
        let r = (rng.next_f64() * rows.len() as f64) as usize % rows.len();
        match (rng.next_f64() * 4.0) as usize {
            0 if rows.len() > 1 => {
                rows.remove(r);
            }
            1 => {
                let c = (rng.next_f64() * rows[r].len() as f64) as usize % rows[r].len();
                rows[r].remove(c);
            }
            _ => {
                let c = (rng.next_f64() * rows[r].len() as f64) as usize % rows[r].len();
                rows[r][c] = pick(rng, &CELLS).to_string();
            }
        }
    }
    rows.iter()
        .map(|r| r.join(","))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Load a scene and, where it loads, run its first five steps on the CPU engine: a scene that loads can still blow
/// up a step, where an engine error is an answer and a panic is not.
fn load_and_run(text: &str, path: &std::path::Path) -> Result<(), scene::SceneError> {
    let s = scene::parse(text, path)?;
    let mut engine = wgdem::cpu::CpuEngine::new(&s);
    for _ in 0..5 {
        if engine.step_one().is_err() {
            break;
        }
        engine.step_two();
    }
    Ok(())
}

#[test]
fn the_unmutated_inputs_load() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("p.csv"), CSV).unwrap();
    let s = scene::parse(BASE, &dir.path().join("scene.toml")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.spheres.len(), 1 + 12 + 10 + 2);
}

#[test]
fn mutated_scene_files_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("p.csv"), CSV).unwrap();
    let path = dir.path().join("scene.toml");
    let mut rng = Stream::new(2026);
    let (mut accepted, mut refused) = (0, 0);
    for k in 0..10_000 {
        let text = mutate_scene(&mut rng);
        match catch_unwind(AssertUnwindSafe(|| load_and_run(&text, &path))) {
            Ok(Ok(())) => accepted += 1,
            Ok(Err(e)) => {
                let msg = e.to_string();
                let names_file = msg.contains("scene.toml") || msg.contains("p.csv");
                assert!(
                    names_file && msg.len() > 20,
                    "mutation {k}: vague message {msg:?}\n{text}"
                );
                refused += 1;
            }
            Err(_) => panic!("mutation {k} panicked the loader or the first steps:\n{text}"),
        }
    }
    eprintln!("scene mutations: {accepted} accepted, {refused} refused");
    assert!(refused > 5_000, "most mutations break something");
}

#[test]
fn mutated_particle_csvs_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scene.toml");
    let csv = dir.path().join("p.csv");
    let mut rng = Stream::new(7);
    let (mut accepted, mut refused) = (0, 0);
    for k in 0..10_000 {
        let text = mutate_csv(&mut rng);
        std::fs::write(&csv, &text).unwrap();
        match catch_unwind(AssertUnwindSafe(|| load_and_run(BASE, &path))) {
            Ok(Ok(())) => accepted += 1,
            Ok(Err(e)) => {
                let msg = e.to_string();
                assert!(
                    msg.contains("p.csv") || msg.contains("scene.toml"),
                    "csv mutation {k}: vague message {msg:?}\n{text}"
                );
                refused += 1;
            }
            Err(_) => panic!("csv mutation {k} panicked the loader or the first steps:\n{text}"),
        }
    }
    eprintln!("csv mutations: {accepted} accepted, {refused} refused");
    assert!(refused > 3_000, "most mutations break something");
}
