//! Checkpoint and resume, on the CPU and on each GPU backend: a run checkpointed and resumed ends bitwise identical
//! to the same run uninterrupted — series and final snapshot byte for byte; an incompatible checkpoint is refused.
use crate::common;
use common::{kinds, load, run_files};
use wgdem::cli::run::{RunOptions, resume, resume_with, run_with};
use wgdem::engine::EngineState;
use wgdem::scene::Backend;

/// The two blocks of the elastic cloud, colliding at the checkpoint (contacts with sliding history); the run is short
/// enough for the software GPU.
fn colliding_cloud(dir: &std::path::Path) -> wgdem::scene::Scene {
    load(
        dir,
        "scenes/checks/cloud_elastic.toml",
        &[
            ("simulation.duration", toml::Value::Float(0.0025)),
            ("output.every", toml::Value::Integer(100)),
            ("materials[0].restitution", toml::Value::Float(0.7)),
        ],
    )
}

#[test]
fn resumed_run_is_bitwise_identical() {
    let tmp = tempfile::tempdir().unwrap();
    for kind in kinds() {
        let scene = colliding_cloud(tmp.path());
        resumes_identically(&scene, 1800, kind, tmp.path(), &|_| {});
    }
}

/// A bed of 1,152 spheres settling, whose neighbour list (about 3,500 pairs) spans several of the CPU's chunks of
/// 512 pairs and is rebuilt between checkpoints, checkpointed every 777 steps (never at a list build or an output):
/// every file the uninterrupted run wrote comes out the same, on the CPU at 1, 2 and 3 threads and on each GPU
/// backend. (The energies are summed by chunks of the list: a list rebuilt at the resume, not at the step the run
/// had built it, moved the chunks' edges and the last bit of `strain_energy`.)
#[test]
fn resumed_between_list_builds_is_bitwise_identical_at_any_thread_count() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = common::settling_bed(tmp.path());
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let dir = tmp.path().join(format!("threads{threads}"));
        pool.install(|| resumes_identically(&scene, 777, common::Kind::Cpu, &dir, &|_| {}));
    }
    for kind in common::gpu_kinds() {
        resumes_identically(&scene, 777, kind, tmp.path(), &|_| {});
    }
}

/// A GPU checkpoint written before the contact lists were kept as ranges (first entry, length) held them as n + 1
/// offsets with the entries in sphere order, and a status of eight words: such a checkpoint resumes bitwise too
/// (the lists carried into the first build's history).
#[test]
fn a_checkpoint_with_the_lists_as_offsets_resumes_bitwise() {
    let tmp = tempfile::tempdir().unwrap();
    for kind in common::gpu_kinds() {
        let scene = colliding_cloud(tmp.path());
        resumes_identically(&scene, 1800, kind, tmp.path(), &|state| {
            let EngineState::Gpu(g) = state else {
                panic!("a GPU checkpoint")
            };
            let take = |g: &mut wgdem::engine::GpuState, name: &str| {
                let k = g.buffers.iter().position(|b| b.name == name).unwrap();
                (k, std::mem::take(&mut g.buffers[k].words))
            };
            let (r, ranges) = take(g, "ranges");
            let (p, partners) = take(g, "partners");
            let (h, history) = take(g, "history");
            // Friction without rolling resistance, f32: three words of history an entry.
            let hw = 3;
            let (mut offsets, mut in_order, mut history_in_order) =
                (vec![0], Vec::new(), Vec::new());
            for range in ranges.chunks_exact(2) {
                let (first, len) = (range[0] as usize, range[1] as usize);
                in_order.extend_from_slice(&partners[first..first + len]);
                history_in_order.extend_from_slice(&history[hw * first..hw * (first + len)]);
                offsets.push(in_order.len() as u32);
            }
            assert!(
                in_order.iter().any(|e| e & wgdem::gpu::HELD != 0),
                "contacts with history"
            );
            in_order.resize(partners.len(), 0);
            history_in_order.resize(history.len(), 0);
            g.buffers[r] = wgdem::engine::DeviceBuffer {
                name: "offsets".into(),
                words: offsets,
            };
            g.buffers[p].words = in_order;
            g.buffers[h].words = history_in_order;
            let (st, status) = take(g, "status");
            g.buffers[st].words = status[..8].to_vec();
        });
    }
}

/// Clumps (their centres, momenta and orientations) and bonds between them (their forces, moments and breaks,
/// and contact bonds made at a later step) are in the checkpoint too: two bonded columns of clumps knocked over
/// resume bitwise.
#[test]
fn resumed_run_with_clumps_and_bonds_is_bitwise_identical() {
    let tmp = tempfile::tempdir().unwrap();
    let text = r#"
[simulation]
steps = 3000
dt = 2.0e-6
gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "rock"
density = 2650.0
model = "linear"
kn = 1.0e5
ks = 4.0e4
friction = 0.5
restitution = 0.05

[[clumps]]
name = "pair"
material = "rock"
spheres = [[0.0, 0.0, 0.0, 0.002], [0.003, 0.0, 0.0, 0.0015]]

[[particles.clump_lattice]]
template = "pair"
origin = [0.0, 0.0, 0.0]
counts = [2, 1, 4]
spacing = 0.0073
random_orientation = true
seed = 3
velocity = [0.3, 0.0, -1.5]

[[bonds]]
gap = 3.0e-3
normal_stiffness = 1.0e10
shear_stiffness = 4.0e9
tensile_strength = 3.0e5
shear_strength = 3.0e5

[[bonds]]
kind = "contact"
step = 1000
gap = 4.0e-3
tensile_strength = 0.05
shear_strength = 0.05

[[walls.plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "rock"

[output]
every = 100
"#;
    std::fs::write(tmp.path().join("bonded.toml"), text).unwrap();
    let scene = wgdem::scene::load(&tmp.path().join("bonded.toml")).unwrap();
    assert!(
        scene.clumps.len() == 8 && !scene.bonds.is_empty(),
        "{} bonds",
        scene.bonds.len()
    );
    for kind in kinds() {
        resumes_identically(&scene, 1500, kind, tmp.path(), &|_| {});
    }
}

/// Run `scene` whole, then checkpointing every `every` steps and resumed from the last checkpoint (its state first
/// passed through `edit`): the series and the final snapshot are byte for byte the same.
fn resumes_identically(
    scene: &wgdem::scene::Scene,
    every: u64,
    kind: common::Kind,
    tmp: &std::path::Path,
    edit: &dyn Fn(&mut EngineState),
) {
    let name =
        format!("{kind:?}{}", scene.spheres.len()).replace(|c: char| !c.is_alphanumeric(), "");
    let opts = |out: &std::path::Path, every: Option<u64>| RunOptions {
        out: Some(out.to_path_buf()),
        backend: Some(Backend::Cpu),
        checkpoint_every: every,
        ..Default::default()
    };
    let whole = tmp.join(format!("whole{name}"));
    run_with(
        scene,
        &opts(&whole, None),
        common::engine(scene, kind),
        None,
    )
    .unwrap();
    // A run that checkpoints; its last checkpoint is where the resumed part starts, which then recomputes
    // everything after it (rows and snapshots after the checkpoint are rewritten).
    let parted = tmp.join(format!("parted{name}"));
    run_with(
        scene,
        &opts(&parted, Some(every)),
        common::engine(scene, kind),
        None,
    )
    .unwrap();
    let mut cp = wgdem::io::checkpoint::read(&parted).unwrap();
    edit(&mut cp.state);
    let step = cp.state.step();
    assert!(step > 0 && step < scene.steps, "checkpoint mid-run");
    if let EngineState::Cpu(s) = &cp.state {
        assert!(
            !s.contacts.is_empty() || !s.wall_contacts.is_empty(),
            "contacts with history at the checkpoint"
        );
        assert_eq!(s.clumps.len(), scene.clumps.len());
        assert!(
            s.bonds.len() >= scene.bonds.len(),
            "bonds made later are kept"
        );
    }
    // Damage what comes after the checkpoint, so that the resumed part must write it again.
    std::fs::write(
        parted.join(format!("particles_{:06}.csv", scene.steps)),
        "garbage",
    )
    .unwrap();
    let resumed_scene = wgdem::cli::run::checkpoint_scene(&parted, &cp).unwrap();
    resume_with(
        &parted,
        &opts(&parted, None),
        &resumed_scene,
        &cp,
        common::engine(&resumed_scene, kind),
    )
    .unwrap();
    for (name, a, b) in run_files(&whole, &parted) {
        let first_difference = a.lines().zip(b.lines()).position(|(x, y)| x != y);
        assert!(
            a == b,
            "{kind:?}: {name} differs from line {first_difference:?}"
        );
    }
}

/// `wgdem resume` itself (CPU checkpoint) picks the engine from the checkpoint.
#[test]
fn resume_command_path() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = load(
        tmp.path(),
        "scenes/checks/box_damped.toml",
        &[("simulation.duration", toml::Value::Float(0.02))],
    );
    let out = tmp.path().join("out");
    let opts = RunOptions {
        out: Some(out.clone()),
        backend: Some(Backend::Cpu),
        checkpoint_every: Some(4000),
        ..Default::default()
    };
    wgdem::cli::run::run_scene(&scene, &opts).unwrap();
    let report = resume(
        &out,
        &RunOptions {
            out: Some(out.clone()),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(report.summary.steps_done, scene.steps);
}

#[test]
fn an_incompatible_checkpoint_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(
        tmp.path().join("checkpoint.json"),
        r#"{"format_version": 99}"#,
    )
    .unwrap();
    let err = resume(tmp.path(), &RunOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("checkpoint.json") && err.contains("99") && err.contains("version"),
        "{err}"
    );
    std::fs::write(tmp.path().join("checkpoint.json"), "not json").unwrap();
    let err = resume(tmp.path(), &RunOptions::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("not a wgdem checkpoint"), "{err}");
}

/// A CPU checkpoint resumed on the GPU (what `bench --settle-on cpu` does): the GPU engine takes the reference's
/// state at step 600 of the standard scene's 1000-sphere bed (about 0.6 contacts a sphere and 63 on the floor, each
/// with its shear), and 20 steps on its forces and torques match the reference's, continued from the same state, to
/// 1e-3 of the largest (f32 kernels; 1e-9 with the f64 kernels where the adapter has them). Resumed with the shear
/// histories zeroed, its torques are off by more than 10 % of the largest: the histories are carried. A scene with
/// bonds is refused by name.
#[test]
fn a_cpu_checkpoint_resumes_on_the_gpu_with_its_histories() {
    use wgdem::cli::bench;
    use wgdem::cpu::CpuEngine;
    use wgdem::engine::Engine;
    use wgdem::gpu::shader::Precision;
    use wgdem::gpu::{GpuContext, GpuEngine};
    let text = bench::scene_text(bench::lattice_for(1000), 1);
    let scene = wgdem::scene::parse(&text, std::path::Path::new("bench.toml")).unwrap();
    let mut settling = CpuEngine::new(&scene);
    for _ in 0..600 {
        settling.advance().unwrap();
    }
    let state = Engine::save_state(&mut settling).unwrap();
    let EngineState::Cpu(st) = &state else {
        panic!("the CPU engine wrote a GPU state")
    };
    assert!(
        st.contacts.len() > 250 && st.wall_contacts.len() > 50,
        "{} contacts, {} wall contacts",
        st.contacts.len(),
        st.wall_contacts.len()
    );
    let mut forgotten = st.clone();
    forgotten
        .contacts
        .iter_mut()
        .for_each(|c| c.shear = [0.0; 3]);
    forgotten
        .wall_contacts
        .iter_mut()
        .for_each(|c| c.shear = [0.0; 3]);
    let forgotten = EngineState::Cpu(forgotten);
    for kind in common::gpu_kinds() {
        let common::Kind::Gpu(backends) = kind else {
            continue;
        };
        let errors = |from: &EngineState, precision: Precision| {
            let mut reference = CpuEngine::new(&scene);
            Engine::restore_state(&mut reference, &state).unwrap();
            let ctx = GpuContext::with_backends(backends).unwrap();
            let mut gpu = GpuEngine::with_precision(&scene, ctx, precision).unwrap();
            Engine::restore_state(&mut gpu, from).unwrap();
            common::forces_after(&mut reference, &mut gpu, 20)
        };
        let (f, t) = errors(&state, Precision::F32);
        let (_, t_forgotten) = errors(&forgotten, Precision::F32);
        // The f64 kernels, where the adapter has them: the positions whole in the high part, the history in f64.
        if GpuContext::with_backends(backends).is_ok_and(|c| c.has_f64()) {
            let (f, t) = errors(&state, Precision::F64);
            eprintln!("{kind:?} f64: force error {f:.2e}, torque {t:.2e} of the largest");
            assert!(f < 1e-9 && t < 1e-9, "f64: force {f:e}, torque {t:e}");
        }
        eprintln!(
            "{kind:?}: resumed from the CPU, force error {f:.2e}, torque {t:.2e} of the largest; without the \
             histories the torques are off by {t_forgotten:.2e}"
        );
        assert!(f < 1e-3 && t < 1e-3, "force {f:e}, torque {t:e}");
        assert!(t_forgotten > 0.1, "the histories matter: {t_forgotten:e}");
    }

    let bonded = common::BONDED_LATTICE.replace(
        "LAW",
        "normal_stiffness = 1.0e12\nshear_stiffness = 4.0e11\ntensile_strength = 3.0e5\nshear_strength = 6.0e5",
    );
    let (_dir, bonded) = common::scene_text(&bonded);
    let mut cpu = CpuEngine::new(&bonded);
    let state = Engine::save_state(&mut cpu).unwrap();
    for kind in common::gpu_kinds() {
        let mut gpu = common::engine(&bonded, kind);
        let err = gpu.restore_state(&state).unwrap_err();
        assert!(
            err.contains("bonds") && err.contains("--backend cpu"),
            "{err}"
        );
    }
}
