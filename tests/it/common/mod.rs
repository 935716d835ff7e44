//! Test helpers: load a scene file with some keys overridden, run it through the user's code path
//! (`cli::run::run_scene`), and read back what it wrote.
#![allow(dead_code, reason = "each test module uses some of the helpers")]
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use wgdem::cli::run::RunOptions;
use wgdem::gpu::shader::Precision;
use wgdem::scene::{self, Scene};

pub fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// Split `name[i]` into ("name", Some(i)).
fn split(part: &str) -> (&str, Option<usize>) {
    match part.find('[') {
        Some(b) => (
            &part[..b],
            Some(part[b + 1..part.len() - 1].parse::<usize>().expect("index")),
        ),
        None => (part, None),
    }
}

/// The table holding the last part of `key` (dotted, with `name[i]` for array elements), created as needed.
fn parent<'a>(doc: &'a mut toml::Table, key: &str) -> (&'a mut toml::Table, String) {
    let parts: Vec<&str> = key.split('.').collect();
    let mut table = doc;
    for part in &parts[..parts.len() - 1] {
        let (name, index) = split(part);
        let entry = table
            .entry(name.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let item = match index {
            Some(i) => &mut entry.as_array_mut().expect("array")[i],
            None => entry,
        };
        table = item.as_table_mut().expect("table");
    }
    (table, parts[parts.len() - 1].to_string())
}

/// Set a key in a TOML document.
pub fn set(doc: &mut toml::Table, key: &str, value: toml::Value) {
    let (table, last) = parent(doc, key);
    table.insert(last, value);
}

/// Remove a key from a TOML document.
pub fn remove(doc: &mut toml::Table, key: &str) {
    let (table, last) = parent(doc, key);
    table.remove(&last);
}

/// A scene file (from the repository) with keys set (`Some`) or removed (`None`), written into `dir`.
pub fn scene_file_edit(dir: &Path, file: &str, edits: &[(&str, Option<toml::Value>)]) -> PathBuf {
    let text = std::fs::read_to_string(repo(file)).expect("scene file");
    let mut doc: toml::Table = toml::from_str(&text).expect("toml");
    for (k, v) in edits {
        match v {
            Some(v) => set(&mut doc, k, v.clone()),
            None => remove(&mut doc, k),
        }
    }
    std::fs::create_dir_all(dir).expect("dir");
    let path = dir.join(Path::new(file).file_name().expect("name"));
    std::fs::write(&path, toml::to_string(&doc).expect("serialise")).expect("write");
    path
}

/// A scene file with overrides, written into `dir`.
pub fn scene_file(dir: &Path, file: &str, overrides: &[(&str, toml::Value)]) -> PathBuf {
    let edits: Vec<(&str, Option<toml::Value>)> = overrides
        .iter()
        .map(|(k, v)| (*k, Some(v.clone())))
        .collect();
    scene_file_edit(dir, file, &edits)
}

/// Load a scene file with overrides, as a user would.
pub fn load(dir: &Path, file: &str, overrides: &[(&str, toml::Value)]) -> Scene {
    scene::load(&scene_file(dir, file, overrides)).unwrap_or_else(|e| panic!("{e}"))
}

/// A scene from its text, loaded from a file in a fresh temporary directory (kept alive by the returned handle).
pub fn scene_text(text: &str) -> (tempfile::TempDir, Scene) {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("scene.toml");
    std::fs::write(&path, text).expect("write");
    let s = scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    (dir, s)
}

/// A CSV file as rows of named columns.
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Table {
    pub fn read(path: &Path) -> Table {
        let text =
            std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut lines = text.lines();
        let header = lines
            .next()
            .expect("header")
            .split(',')
            .map(String::from)
            .collect();
        let rows = lines
            .map(|l| l.split(',').map(String::from).collect())
            .collect();
        Table { header, rows }
    }
    pub fn col(&self, name: &str) -> Vec<f64> {
        let k = self
            .header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name}"));
        self.rows
            .iter()
            .map(|r| r[k].parse::<f64>().unwrap_or(f64::NAN))
            .collect()
    }
}

/// The result of a run: its directory and series.
pub struct Run {
    pub dir: tempfile::TempDir,
    pub series: Table,
    pub dt: f64,
    /// The engine it ran on.
    pub label: String,
}

impl Run {
    pub fn series(&self, name: &str) -> Vec<f64> {
        self.series.col(name)
    }
    /// The last particle snapshot.
    pub fn final_snapshot(&self) -> Table {
        let mut snaps: Vec<PathBuf> = std::fs::read_dir(self.dir.path())
            .expect("dir")
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("particles_") && n.ends_with(".csv"))
            })
            .collect();
        snaps.sort();
        Table::read(snaps.last().expect("a snapshot"))
    }
    pub fn summary(&self) -> HashMap<String, serde_json::Value> {
        let text = std::fs::read_to_string(self.dir.path().join("summary.json")).expect("summary");
        serde_json::from_str(&text).expect("json")
    }
    /// Largest value of a series column.
    pub fn max(&self, name: &str) -> f64 {
        self.series(name)
            .into_iter()
            .fold(f64::NEG_INFINITY, f64::max)
    }
    /// Contact duration: output rows (every step) with contacts, times dt.
    pub fn contact_time(&self) -> f64 {
        self.series("contacts").iter().filter(|&&c| c > 0.0).count() as f64 * self.dt
    }
    /// Time with a repulsive normal force: output rows (every step) with max_normal_force > 0, times dt.
    pub fn force_time(&self) -> f64 {
        self.series("max_normal_force")
            .iter()
            .filter(|&&c| c > 0.0)
            .count() as f64
            * self.dt
    }
}

/// An engine to run tests on.
#[derive(Clone, Copy, Debug)]
pub enum Kind {
    Cpu,
    Gpu(wgpu::Backends),
}

/// The GPU backends to test: the one `WGPU_BACKEND` names, else Vulkan (lavapipe) and GL (llvmpipe). Each must
/// have an adapter; outside CI a missing one is reported and skipped, in CI (CI=true) it fails the test.
pub fn gpu_kinds() -> Vec<Kind> {
    let wanted = match wgpu::Backends::from_env() {
        Some(b) => vec![b],
        None => vec![wgpu::Backends::VULKAN, wgpu::Backends::GL],
    };
    let mut kinds = Vec::new();
    for b in wanted {
        match wgdem::gpu::GpuContext::with_backends(b) {
            Ok(_) => kinds.push(Kind::Gpu(b)),
            Err(e) if std::env::var("CI").is_ok_and(|v| v == "true") => {
                panic!("no GPU adapter for {b:?} in CI: {e}")
            }
            Err(e) => eprintln!("skipping the GPU on {b:?}: {e}"),
        }
    }
    kinds
}

/// The CPU reference and every GPU backend to test.
pub fn kinds() -> Vec<Kind> {
    let mut k = vec![Kind::Cpu];
    k.extend(gpu_kinds());
    k
}

pub fn engine(scene: &Scene, kind: Kind) -> Box<dyn wgdem::engine::Engine> {
    match kind {
        Kind::Cpu => Box::new(wgdem::cpu::CpuEngine::new(scene)),
        Kind::Gpu(b) => {
            let ctx = wgdem::gpu::GpuContext::with_backends(b).unwrap_or_else(|e| panic!("{e}"));
            Box::new(wgdem::gpu::GpuEngine::new(scene, ctx).unwrap_or_else(|e| panic!("{e}")))
        }
    }
}

/// The engines whose arithmetic a scene's periodic motion exercises: the CPU (f64), each GPU backend in f32, and
/// its f64 kernels where the adapter has SHADER_F64 (their sine and cosine are their own).
pub fn kinds_and_precisions() -> Vec<(Kind, Precision)> {
    let mut k: Vec<(Kind, Precision)> = kinds()
        .into_iter()
        .map(|k| match k {
            Kind::Cpu => (k, Precision::F64),
            Kind::Gpu(_) => (k, Precision::F32),
        })
        .collect();
    for kind in gpu_kinds() {
        let Kind::Gpu(b) = kind else { continue };
        if wgdem::gpu::GpuContext::with_backends(b).is_ok_and(|c| c.has_f64()) {
            k.push((kind, Precision::F64));
        }
    }
    k
}

/// `engine`, with the GPU's kernels in the given precision (the CPU is always f64).
pub fn engine_in(
    scene: &Scene,
    kind: Kind,
    precision: Precision,
) -> Box<dyn wgdem::engine::Engine> {
    match kind {
        Kind::Cpu => engine(scene, kind),
        Kind::Gpu(b) => {
            let ctx = wgdem::gpu::GpuContext::with_backends(b).unwrap_or_else(|e| panic!("{e}"));
            Box::new(
                wgdem::gpu::GpuEngine::with_precision(scene, ctx, precision)
                    .unwrap_or_else(|e| panic!("{e}")),
            )
        }
    }
}

/// `steps` full steps, then step one: the state at that step (with the per-sphere rows).
pub fn observe_after(e: &mut dyn wgdem::engine::Engine, steps: u64) -> wgdem::engine::Observation {
    for _ in 0..steps {
        e.step_one().expect("step one");
        e.step_two();
    }
    e.step_one().expect("step one");
    e.observe(true).expect("observe")
}

/// Run a loaded scene on one engine into a fresh temporary directory.
pub fn run_on(scene: &Scene, kind: Kind) -> Run {
    let dir = tempfile::tempdir().expect("tempdir");
    let opts = RunOptions {
        out: Some(dir.path().to_path_buf()),
        force: true,
        progress: false,
        ..Default::default()
    };
    let e = engine(scene, kind);
    let label = e.label();
    wgdem::cli::run::run_with(scene, &opts, e, None).unwrap_or_else(|e| panic!("{label}: {e}"));
    let series = Table::read(&dir.path().join("series.csv"));
    Run {
        dir,
        series,
        dt: scene.dt,
        label,
    }
}

/// Run a loaded scene on the CPU reference.
pub fn run(scene: &Scene) -> Run {
    run_on(scene, Kind::Cpu)
}

/// Run a loaded scene on every engine.
pub fn runs(scene: &Scene) -> Vec<Run> {
    kinds().into_iter().map(|k| run_on(scene, k)).collect()
}

/// Relative difference.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// The kinematics tolerances of ../shared/validation cases A-C: delta_max and F_max within 0.5 %, contact time
/// within 1 % or 2 dt.
pub fn assert_impact(r: &Run, what: &str, dmax: f64, fmax: f64, tc: f64) {
    let (d, f, t) = (
        r.max("max_overlap"),
        r.max("max_normal_force"),
        r.contact_time(),
    );
    eprintln!(
        "{} {what}: delta_max err {:.2e}, F_max err {:.2e}, t_c err {:.2e}",
        r.label,
        rel(d, dmax),
        rel(f, fmax),
        rel(t, tc)
    );
    assert!(
        rel(d, dmax) < 5e-3,
        "{} {what}: delta_max {d} vs {dmax}",
        r.label
    );
    assert!(
        rel(f, fmax) < 5e-3,
        "{} {what}: F_max {f} vs {fmax}",
        r.label
    );
    assert!(
        rel(t, tc) < 1e-2 || (t - tc).abs() <= 2.0 * r.dt,
        "{} {what}: t_c {t} vs {tc}",
        r.label
    );
}

/// The largest |a_i - b_i| relative to the largest |b_i|.
pub fn worst_relative(a: &[wgdem::Vec3], b: &[wgdem::Vec3]) -> f64 {
    let big = b.iter().map(|v| v.norm()).fold(0.0, f64::max);
    (0..a.len())
        .map(|i| (a[i] - b[i]).norm())
        .fold(0.0, f64::max)
        / big
}

/// Both engines `steps` full steps on, then step one: the GPU's force and torque errors relative to the largest
/// of the CPU reference's.
pub fn forces_after(
    cpu: &mut wgdem::cpu::CpuEngine,
    gpu: &mut wgdem::gpu::GpuEngine,
    steps: usize,
) -> (f64, f64) {
    use wgdem::engine::Engine;
    for _ in 0..steps {
        cpu.advance().expect("cpu step");
        Engine::step_one(gpu).expect("gpu step");
        Engine::step_two(gpu);
    }
    cpu.step_one().expect("cpu step");
    // Where `forces` does step one the torques are kept at recorded steps only.
    Engine::record_next_step(gpu);
    Engine::step_one(gpu).expect("gpu step");
    let (f, t) = gpu.read_forces().expect("read back");
    (
        worst_relative(&f, &cpu.spheres.force),
        worst_relative(&t, &cpu.spheres.torque),
    )
}

/// 216 spheres of 1 mm on a 2 mm lattice, each bonded (`LAW`) to its six neighbours.
pub const BONDED_LATTICE: &str = r#"
[simulation]
steps = 50
dt = 2.0e-7
gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "rock"
density = 2600.0
model = "linear"
kn = 1.0e4
ks = 4.0e3
friction = 0.5

[[particles.lattice]]
origin = [0.0, 0.0, 0.0]
counts = [6, 6, 6]
spacing = 2.0e-3
radius = 1.0e-3
material = "rock"

[[bonds]]
gap = 1.0e-6
LAW

[output]
every = 10
formats = []
"#;

/// Every file a run wrote into `a`, beside the file of the same name in `b`: (name, text in a, text in b; empty
/// where b lacks it). The checkpoint is left out (a resumed run's differs in what it has not yet done) and the
/// summary's wall-clock time and speed; a picture is compared by its bytes.
pub fn run_files(a: &Path, b: &Path) -> Vec<(String, String, String)> {
    let read = |p: &Path| -> String {
        let Ok(bytes) = std::fs::read(p) else {
            return String::new();
        };
        if p.file_name().is_some_and(|n| n == "summary.json") {
            let mut v: serde_json::Value = serde_json::from_slice(&bytes).expect("summary");
            if let Some(o) = v.as_object_mut() {
                o.remove("wall_time_s");
                o.remove("particle_steps_per_s");
            }
            return v.to_string();
        }
        String::from_utf8(bytes.clone()).unwrap_or_else(|_| format!("{bytes:?}"))
    };
    let mut names: Vec<String> = std::fs::read_dir(a)
        .expect("run directory")
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_file())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != "checkpoint.json")
        .collect();
    names.sort();
    assert!(
        names.iter().any(|n| n == "series.csv"),
        "{} holds no series.csv",
        a.display()
    );
    names
        .into_iter()
        .map(|n| {
            let (x, y) = (read(&a.join(&n)), read(&b.join(&n)));
            (n, x, y)
        })
        .collect()
}

/// `scenes/checks/settle_5k.toml` cut to 12 x 12 x 8 spheres (1,152) and 0.06 s (about 1,700 steps), a series row
/// and a snapshot in every format every 100 steps: a bed that settles and touches, whose neighbour list spans several of the CPU's
/// chunks of 512 pairs and is rebuilt now and then.
pub fn settling_bed(dir: &Path) -> Scene {
    let int = |v: i64| toml::Value::Integer(v);
    load(
        dir,
        "scenes/checks/settle_5k.toml",
        &[
            ("simulation.duration", toml::Value::Float(0.06)),
            (
                "particles.lattice[0].counts",
                toml::Value::Array(vec![int(12), int(12), int(8)]),
            ),
            ("output.every", int(100)),
            (
                "output.formats",
                toml::Value::Array(
                    ["csv", "contacts", "vtk", "lammps"]
                        .map(|f| toml::Value::String(f.into()))
                        .to_vec(),
                ),
            ),
        ],
    )
}

/// A scene from its text, written as `scene.toml` into `dir` and loaded from there.
pub fn scene_text_in(dir: &Path, text: &str) -> Scene {
    let path = dir.join("scene.toml");
    std::fs::write(&path, text).expect("write");
    scene::load(&path).unwrap_or_else(|e| panic!("{e}"))
}
