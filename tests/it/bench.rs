//! The benchmark scene built by `wgdem bench` is the one ../shared/bench defines (and the one in scenes/).
use crate::common;
use wgdem::cli::bench;

/// splitmix64 written out again from ../shared/bench/README.md, independently of the library's.
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E3779B97F4A7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
    z ^ (z >> 31)
}

#[test]
fn bench_scene_follows_the_definition() {
    for (n, dims) in [(10_000usize, [20usize, 20, 25]), (100_000, [50, 80, 25])] {
        assert_eq!(bench::lattice_for(n), dims);
        let s = bench::scene(n).unwrap();
        assert_eq!(s.spheres.len(), n);
        let (d, a) = (1.0e-3, 1.2e-3);
        for id in [0usize, 1, dims[0], n / 2, n - 1] {
            let idx = [
                id % dims[0],
                (id / dims[0]) % dims[1],
                id / (dims[0] * dims[1]),
            ];
            for (c, &cell) in idx.iter().enumerate() {
                let u = (splitmix64(12345 + 3 * id as u64 + c as u64) >> 11) as f64
                    / (1u64 << 53) as f64;
                let want = (cell as f64 + 0.5) * a + 0.05 * d * (2.0 * u - 1.0);
                assert!(
                    (s.spheres[id].position[c] - want).abs() < 1e-15,
                    "sphere {id} axis {c}"
                );
            }
            assert_eq!(s.spheres[id].radius, 0.5e-3);
        }
        // m = 1.308997e-6 kg, dt = 0.2 t_crit with t_crit = 2 sqrt(m / kn).
        assert!((s.spheres[0].mass - 1.308997e-6).abs() < 1e-12);
        assert!((s.dt - 0.2 * 2.0 * (s.spheres[0].mass / 100.0f64).sqrt()).abs() < 1e-10);
        // Six walls: the box [0, nx a] x [0, ny a] x [0, 2 nz a].
        assert_eq!(s.walls.len(), 6);
        let top = s.walls.iter().map(|w| w.point.z).fold(0.0, f64::max);
        assert!((top - 2.0 * 25.0 * a).abs() < 1e-12);
    }
    // The scene file in scenes/ is the same scene.
    let tmp = tempfile::tempdir().unwrap();
    let file = common::load(tmp.path(), "scenes/bench_10k.toml", &[]);
    let built = bench::scene(10_000).unwrap();
    assert!(
        file.spheres
            .iter()
            .zip(&built.spheres)
            .all(|(a, b)| a.position == b.position && a.radius == b.radius)
    );
    assert_eq!(file.dt, built.dt);
    // The standard scene's Verlet skin is 0.1 d; `--skin` replaces it, and a negative one is refused by name.
    assert!((built.skin - 1.0e-4).abs() < 1e-15);
    let protocol = bench::Protocol {
        settle: 0,
        steps: 1,
        repeats: 1,
        skin: Some(-1.0),
        settled: None,
        settle_on_cpu: false,
    };
    let err = bench::run(1000, false, bench::Model::Full, &protocol).unwrap_err();
    assert!(err.contains("--skin -1"), "{err}");
}

/// `wgdem bench`'s GPU time per kernel: on an adapter with timestamp queries every kernel of a step is timed (the
/// nine the standard scene dispatches, in order, `forces` doing step one; each above zero, their sum below the
/// wall-clock time the profiled steps took; the traffic count names the same kernels), and a profiled step — each
/// kernel in a compute pass of its own — computes exactly what an unprofiled one does (positions equal to the bit
/// after 30 steps). Without timestamps there are no times.
#[test]
fn gpu_time_per_kernel_from_timestamps() {
    use wgdem::engine::Engine;
    let scene = bench::scene(2000).unwrap();
    for kind in common::gpu_kinds() {
        let common::Kind::Gpu(b) = kind else { continue };
        let make = || {
            let ctx = wgdem::gpu::GpuContext::with_backends(b).unwrap();
            wgdem::gpu::GpuEngine::new(&scene, ctx).unwrap()
        };
        let (mut plain, mut profiled) = (make(), make());
        let stamps = profiled
            .device_features()
            .contains(wgpu::Features::TIMESTAMP_QUERY);
        for _ in 0..20 {
            for e in [&mut plain, &mut profiled] {
                Engine::step_one(e).unwrap();
                Engine::step_two(e);
            }
        }
        for _ in 0..10 {
            Engine::step_one(&mut plain).unwrap();
            Engine::step_two(&mut plain);
        }
        let t = std::time::Instant::now();
        let times = profiled.stage_times(10).unwrap();
        let wall = t.elapsed().as_secs_f64() * 1e9 / 10.0;
        let at = |e: &mut wgdem::gpu::GpuEngine| -> Vec<wgdem::Vec3> {
            Engine::step_one(e).unwrap();
            let o = e.observe(true).unwrap();
            Engine::step_two(e);
            o.spheres.iter().map(|s| s.position).collect()
        };
        assert_eq!(
            at(&mut plain),
            at(&mut profiled),
            "{b:?}: profiled steps differ"
        );
        let Some(times) = times else {
            assert!(!stamps, "{b:?}: timestamps but no times");
            eprintln!("{b:?}: no timestamp queries, no times");
            continue;
        };
        let names: Vec<&str> = times.iter().map(|t| t.0.as_str()).collect();
        assert_eq!(
            names,
            [
                "hash_count",
                "scan (cells)",
                "hash_scatter",
                "hash_sort_cells",
                "contacts_fill",
                "contacts_commit",
                "forces",
                "advance_positions",
                "step_end"
            ]
        );
        // The counted traffic has a line for every kernel timed, in the same order.
        let (traffic, _) = profiled.traffic(1.0 / 40.0).unwrap();
        let counted: Vec<&str> = traffic.iter().map(|k| k.kernel).collect();
        assert_eq!(counted, names, "{b:?}: the traffic count's kernels");
        let total: f64 = times.iter().map(|t| t.1).sum();
        eprintln!("{b:?}: {times:?}, kernels {total:.0} ns of {wall:.0} ns per step");
        assert!(times.iter().all(|t| t.1 > 0.0), "{times:?}");
        assert!(
            total < wall,
            "kernels {total} ns against {wall} ns per step"
        );
    }
}

/// `bench --settled`: a bed kept part-way and settled on is, to the bit, the bed settled in one go; a bed settled
/// as far as asked is reused untouched; one of another case, or settled further than asked, is refused by name.
/// On the CPU and, where there is an adapter, on the GPU.
#[test]
fn settled_beds_are_kept_continued_and_checked() {
    use bench::{Model, Protocol};
    use wgdem::io::checkpoint;
    let mut gpus = vec![false];
    if wgdem::gpu::GpuContext::new().is_ok() {
        gpus.push(true);
    }
    for gpu in gpus {
        let tmp = tempfile::tempdir().unwrap();
        let n = 1000;
        // 600 steps: the bottom layer has met the floor (about 70 steps) and the lower layers each other (0.75
        // contacts a sphere, each with its shear history).
        let protocol = |settle: u64, root: &std::path::Path, skin: Option<f64>| Protocol {
            settle,
            steps: 2,
            repeats: 1,
            skin,
            settled: Some(root.to_path_buf()),
            settle_on_cpu: false,
        };
        let (whole, cut) = (tmp.path().join("whole"), tmp.path().join("cut"));
        let a = bench::run(n, gpu, Model::Full, &protocol(600, &whole, None)).unwrap();
        bench::run(n, gpu, Model::Full, &protocol(300, &cut, None)).unwrap();
        let file = |root: &std::path::Path| {
            checkpoint::path_in(&bench::settled_dir(root, Model::Full, n, gpu))
        };
        let read = |root: &std::path::Path| {
            checkpoint::read(&bench::settled_dir(root, Model::Full, n, gpu)).unwrap()
        };
        assert_eq!(read(&cut).state.step(), 300);
        let b = bench::run(n, gpu, Model::Full, &protocol(600, &cut, None)).unwrap();
        let (kept_whole, kept_cut) = (read(&whole), read(&cut));
        assert_eq!(kept_whole.state.step(), 600);
        // The CPU's state is the same to the bit; the GPU's lists were built at other steps (a restored engine
        // builds them anew), so its step from each bed is compared: every sphere's row and the energies.
        if !gpu {
            assert!(
                kept_whole.state == kept_cut.state,
                "settled in two goes differs from settled in one"
            );
        }
        let next = |root: &std::path::Path| {
            let dir = bench::settled_dir(root, Model::Full, n, gpu);
            let cp = checkpoint::read(&dir).unwrap();
            let scene = wgdem::cli::run::checkpoint_scene(&dir, &cp).unwrap();
            let mut e: Box<dyn wgdem::engine::Engine> = if gpu {
                let ctx = wgdem::gpu::GpuContext::new().unwrap();
                Box::new(wgdem::gpu::GpuEngine::new(&scene, ctx).unwrap())
            } else {
                wgdem::cpu::renumber::engine_for(&scene, wgdem::cpu::CpuEngine::new)
            };
            e.restore_state(&cp.state).unwrap();
            e.step_one().unwrap();
            let o = e.observe(true).unwrap();
            assert_eq!(o.spheres.len(), scene.spheres.len());
            format!("{:?} {:?}", o.spheres, o.energies)
        };
        assert!(
            next(&whole) == next(&cut),
            "gpu {gpu}: the step after a bed settled in two goes differs from the one after a bed settled in one"
        );
        assert!(a.contacts_per_sphere > 0.5, "{}", a.contacts_per_sphere);
        assert_eq!(a.contacts_per_sphere, b.contacts_per_sphere);
        // Linux: the process's peak resident set, read from /proc/self/status (the process itself is megabytes).
        if cfg!(target_os = "linux") {
            let peak = a.peak_resident_bytes_per_sphere.unwrap() * a.n as f64;
            assert!(peak > 1e6, "peak resident set {peak} B");
        }
        // Reused as it is: not written again.
        let written = std::fs::metadata(file(&whole)).unwrap().modified().unwrap();
        let c = bench::run(n, gpu, Model::Full, &protocol(600, &whole, None)).unwrap();
        assert_eq!(c.contacts_per_sphere, a.contacts_per_sphere);
        assert_eq!(
            std::fs::metadata(file(&whole)).unwrap().modified().unwrap(),
            written
        );
        let err = bench::run(n, gpu, Model::Full, &protocol(100, &whole, None)).unwrap_err();
        assert!(
            err.contains("settled 600 steps, more than --settle 100")
                && err.contains(&file(&whole).display().to_string()),
            "{err}"
        );
        let err = bench::run(n, gpu, Model::Full, &protocol(600, &whole, Some(2e-4))).unwrap_err();
        assert!(err.contains("another scene"), "{err}");
    }
}

/// `bench --settle-on cpu`: a GPU case's bed is settled on the CPU reference and kept as the CPU case's (reused as
/// the CPU case left it, no GPU bed written); the GPU engine resumed from it counts the contacts a sphere the CPU
/// engine counts on that bed (to 0.01: f32 against f64, after the warm-up step), and each case says where its bed
/// was settled.
#[test]
fn a_gpu_case_settled_on_the_cpu_times_the_cpus_bed() {
    use bench::{Model, Protocol};
    use wgdem::io::checkpoint;
    if wgdem::gpu::GpuContext::new().is_err() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let n = 1000;
    let protocol = |settle_on_cpu: bool| Protocol {
        settle: 600,
        steps: 2,
        repeats: 1,
        skin: None,
        settled: Some(tmp.path().to_path_buf()),
        settle_on_cpu,
    };
    let cpu = bench::run(n, false, Model::Full, &protocol(false)).unwrap();
    let bed = checkpoint::path_in(&bench::settled_dir(tmp.path(), Model::Full, n, false));
    let written = std::fs::metadata(&bed).unwrap().modified().unwrap();
    let gpu = bench::run(n, true, Model::Full, &protocol(true)).unwrap();
    assert_eq!(
        (cpu.settled_on.as_str(), gpu.settled_on.as_str()),
        ("cpu", "cpu")
    );
    assert_eq!(
        std::fs::metadata(&bed).unwrap().modified().unwrap(),
        written
    );
    assert!(!bench::settled_dir(tmp.path(), Model::Full, n, true).exists());
    assert!(cpu.contacts_per_sphere > 0.5, "{}", cpu.contacts_per_sphere);
    assert!(
        (gpu.contacts_per_sphere - cpu.contacts_per_sphere).abs() < 0.01,
        "gpu {} against cpu {} contacts a sphere",
        gpu.contacts_per_sphere,
        cpu.contacts_per_sphere
    );
    assert!(bench::csv(&[gpu]).lines().nth(1).unwrap().ends_with(",cpu"));
}

/// A case as `bench` reports it, with the fields the scaling plot does not draw filled in.
fn result(backend: &str, n: usize, rate: f64) -> bench::BenchResult {
    bench::BenchResult {
        backend: backend.into(),
        model: "full".into(),
        n,
        threads: 2,
        settle_steps: 3000,
        settled_on: "cpu".into(),
        timed_steps: 200,
        repeats: 1,
        skin: 1e-4,
        particle_steps_per_s: rate,
        repeat_rates: vec![rate],
        contacts_per_sphere: 4.7,
        neighbour_rebuilds: 19,
        memory_bytes_per_sphere: 1140.0,
        peak_resident_bytes_per_sphere: Some(1555.0),
        dispatches_per_step: None,
        bytes_per_particle_step: None,
        traffic_floor_per_particle_step: None,
        traffic_by_kernel: Vec::new(),
        kernel_ns_per_step: vec![("forces".into(), 1.5e6), ("scan (cells)".into(), 2.0e3)],
        profiled_steps: 100,
    }
}

/// `wgdem plot-scaling` draws sizes measured in runs of their own: the CSV `bench` writes and the JSON it prints
/// read back as the cases they hold (a GPU label with commas and brackets included), the plot is drawn from one of
/// each, and a file that is neither is refused with its name, the line (or case), the column and the value.
#[test]
fn scaling_plots_are_drawn_from_the_csvs_of_separate_runs() {
    let dir = tempfile::tempdir().unwrap();
    let small = [
        result("cpu (2 threads)", 10_000, 6.66e6),
        result(
            "gpu f32 (llvmpipe (LLVM 15.0.6, 256 bits), Vulkan)",
            100_000,
            4.0e5,
        ),
    ];
    let large = [result("cpu (2 threads)", 9_985_600, 4.6711e6)];
    let (a, b) = (dir.path().join("small.csv"), dir.path().join("large.json"));
    std::fs::write(&a, bench::csv(&small)).unwrap();
    // The large size as `bench --json` printed it.
    std::fs::write(&b, serde_json::to_string_pretty(&large).unwrap()).unwrap();
    let back = bench::read_scaling_points(&a).unwrap();
    let want: Vec<_> = small.iter().map(bench::ScalingPoint::from).collect();
    assert_eq!(back, want);
    assert_eq!(
        bench::read_scaling_points(&b).unwrap(),
        vec![bench::ScalingPoint::from(&large[0])]
    );

    let png = dir.path().join("scaling.png");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_wgdem"))
        .args([
            "plot-scaling",
            a.to_str().unwrap(),
            b.to_str().unwrap(),
            "--out",
        ])
        .arg(&png)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(stderr.contains("3 measured cases"), "{stderr}");
    let picture = image::open(&png).unwrap();
    assert!(picture.width() > 100 && picture.height() > 100);

    let header = bench::csv(&[]);
    // The large case's row with one value replaced, under the header.
    let large_with = |from: &str, to: &str| {
        header.clone()
            + &bench::csv(&large)
                .lines()
                .nth(1)
                .unwrap()
                .replacen(from, to, 1)
    };
    let refusals = [
        (
            "backend,model,n\n\"cpu\",full,10\n".to_string(),
            "no column \"particle_steps_per_s\"",
        ),
        (
            large_with(",9985600,", ",ten,"),
            "line 2: n = \"ten\": not a positive whole number",
        ),
        (
            large_with(",4.6711e6,", ",NaN,"),
            "line 2: particle_steps_per_s = \"NaN\": not a positive number",
        ),
        (header, "no measured rows"),
    ];
    let mut slow = large[0].clone();
    slow.particle_steps_per_s = 0.0;
    let json_refusals = [
        ("[]".to_string(), "no measured cases"),
        (
            "{\"n\": 3}".to_string(),
            "not the JSON `wgdem bench --json` prints",
        ),
        (
            serde_json::to_string(&[slow]).unwrap(),
            "case 0: particle_steps_per_s = 0: not a positive number",
        ),
    ];
    let cases = refusals
        .iter()
        .map(|(t, m)| (t, m, "csv"))
        .chain(json_refusals.iter().map(|(t, m)| (t, m, "json")));
    for (k, (text, message, ext)) in cases.enumerate() {
        let path = dir.path().join(format!("bad{k}.{ext}"));
        std::fs::write(&path, text).unwrap();
        let e = bench::read_scaling_points(&path).unwrap_err();
        assert!(
            e.starts_with(&path.display().to_string()) && e.contains(message),
            "{e}"
        );
    }
    let missing = dir.path().join("absent.csv");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_wgdem"))
        .args(["plot-scaling", missing.to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && stderr.contains("absent.csv: cannot read the bench CSV"),
        "{stderr}"
    );
}

/// `bench` takes the mean coordination from the contact counts (`ContactStats::sphere_contacts`), without the
/// rows: on each engine the counts give the rows' sum of coordination to the contact, on a falling bed of 900
/// spheres with sphere–sphere and sphere–wall contacts.
#[test]
fn the_coordination_from_the_contact_counts_is_the_rows_sum() {
    let s = bench::scene(900).unwrap();
    for kind in common::kinds() {
        let mut e = common::engine(&s, kind);
        for _ in 0..600 {
            e.step_one().unwrap();
            e.step_two();
        }
        e.step_one().unwrap();
        let o = e.observe(true).unwrap();
        let rows: u32 = o.spheres.iter().map(|r| r.coordination).sum();
        let (all, pairs) = (o.stats.contacts, o.stats.sphere_contacts);
        assert!(
            pairs > 0 && all > pairs,
            "{kind:?}: {pairs} of {all} contacts with spheres"
        );
        assert_eq!(all + pairs, rows as usize, "{kind:?}");
    }
}
