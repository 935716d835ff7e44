//! Outputs read back: VTK snapshots of spheres, walls and contacts (vtkio) against the CSV ones, the LAMMPS dump,
//! the contact network on every engine against the CPU reference, `--force`, unwritable and full disks.
use crate::common;
use common::{Kind, Table, gpu_kinds, load, run_on};
use vtkio::model::{Attribute, DataSet, Piece, UnstructuredGridPiece, Vtk};

fn read_vtu(path: &std::path::Path) -> UnstructuredGridPiece {
    let vtk = Vtk::import(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        panic!("not an unstructured grid")
    };
    let Piece::Inline(piece) = pieces.into_iter().next().expect("a piece") else {
        panic!("not inline")
    };
    *piece
}

fn cell_array(piece: &UnstructuredGridPiece, name: &str) -> Vec<f64> {
    piece
        .data
        .cell
        .iter()
        .find_map(|a| match a {
            Attribute::DataArray(d) if d.name == name => d.data.clone().cast_into::<f64>(),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no cell array {name}"))
}

#[test]
fn vtk_snapshots_match_the_csv_ones() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = load(
        tmp.path(),
        "scenes/checks/box_damped.toml",
        &[
            ("simulation.duration", toml::Value::Float(0.01)),
            (
                "output.formats",
                toml::Value::Array(vec!["csv".into(), "vtk".into()]),
            ),
        ],
    );
    let r = common::run(&scene);
    let last = scene.steps;
    let vtu = r.dir.path().join(format!("particles_{last:06}.vtu"));
    let vtk = Vtk::import(&vtu).unwrap_or_else(|e| panic!("{}: {e}", vtu.display()));
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        panic!("not an unstructured grid")
    };
    let Piece::Inline(piece) = &pieces[0] else {
        panic!("not inline")
    };
    let points: Vec<f64> = piece.points.clone().cast_into().unwrap();
    let csv = r.final_snapshot();
    assert_eq!(points.len(), 3 * csv.rows.len());
    let x = csv.col("x");
    for (i, xi) in x.iter().enumerate() {
        assert_eq!(points[3 * i], *xi, "sphere {i}");
    }
    let radius = piece
        .data
        .point
        .iter()
        .find_map(|a| match a {
            Attribute::DataArray(d) if d.name == "radius" => d.data.clone().cast_into::<f64>(),
            _ => None,
        })
        .expect("radius array");
    assert_eq!(radius, csv.col("radius"));
    let pvd = std::fs::read_to_string(r.dir.path().join("particles.pvd")).unwrap();
    let listed = pvd.matches("<DataSet").count();
    let vtus = std::fs::read_dir(r.dir.path())
        .unwrap()
        .filter(|e| {
            let name = e
                .as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .to_string();
            name.starts_with("particles_") && name.ends_with(".vtu")
        })
        .count();
    assert_eq!(listed, vtus);
    assert!(vtus >= 2 && pvd.contains(&format!("particles_{last:06}.vtu")));
}

/// An existing output directory is refused without --force; with it, an earlier run's files are removed first.
#[test]
fn force_replaces_an_earlier_run() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = load(
        tmp.path(),
        "scenes/checks/box_damped.toml",
        &[("simulation.duration", toml::Value::Float(0.002))],
    );
    let out = tmp.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("particles_999999.csv"), "stale").unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let opts = |force| wgdem::cli::run::RunOptions {
        out: Some(out.clone()),
        force,
        backend: Some(wgdem::scene::Backend::Cpu),
        ..Default::default()
    };
    let err = wgdem::cli::run::run_scene(&scene, &opts(false))
        .unwrap_err()
        .to_string();
    assert!(err.contains("--force") && err.contains("out"), "{err}");
    wgdem::cli::run::run_scene(&scene, &opts(true)).unwrap();
    assert!(
        !out.join("particles_999999.csv").exists(),
        "the stale snapshot is gone"
    );
    assert!(
        out.join("notes.txt").exists(),
        "files that are not wgdem's are kept"
    );
}

/// An output directory that cannot be created is a clear error naming it.
#[test]
fn unwritable_output_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = load(
        tmp.path(),
        "scenes/checks/box_damped.toml",
        &[("simulation.duration", toml::Value::Float(0.002))],
    );
    let blocker = tmp.path().join("file");
    std::fs::write(&blocker, "x").unwrap();
    let out = blocker.join("out");
    let opts = wgdem::cli::run::RunOptions {
        out: Some(out.clone()),
        backend: Some(wgdem::scene::Backend::Cpu),
        ..Default::default()
    };
    let err = wgdem::cli::run::run_scene(&scene, &opts)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains(&out.display().to_string()) && err.contains("cannot write"),
        "{err}"
    );
}

/// The box_damped scene, short, with every output format.
fn all_formats(dir: &std::path::Path, duration: f64) -> wgdem::scene::Scene {
    load(
        dir,
        "scenes/checks/box_damped.toml",
        &[
            ("simulation.duration", toml::Value::Float(duration)),
            (
                "output.formats",
                toml::Value::Array(vec![
                    "csv".into(),
                    "vtk".into(),
                    "lammps".into(),
                    "contacts".into(),
                ]),
            ),
        ],
    )
}

/// Walls as VTK quads carry the `series.csv` wall forces; the contact network's VTK lines and CSV rows agree, and
/// its wall rows sum to the wall forces; the LAMMPS dump holds the CSV snapshot's spheres.
#[test]
fn walls_contacts_and_lammps_dump_match_the_csv_outputs() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = all_formats(tmp.path(), 0.06);
    let r = common::run(&scene);
    let last = scene.steps;
    let dir = r.dir.path();
    // Walls.
    let walls = read_vtu(&dir.join(format!("walls_{last:06}.vtu")));
    let nw = scene.walls.len();
    let points: Vec<f64> = walls.points.clone().cast_into().unwrap();
    assert_eq!(points.len(), 12 * nw);
    let force = cell_array(&walls, "force");
    for w in 0..nw {
        for (a, axis) in ["fx", "fy", "fz"].iter().enumerate() {
            let col = *r.series(&format!("wall{w}_{axis}")).last().unwrap();
            assert_eq!(force[3 * w + a], col, "wall {w} {axis}");
        }
    }
    // The floor (-z, wall 4) is the box's bottom face: its corners span the box at z = 0.
    let floor: Vec<f64> = points[48..60].to_vec();
    assert!(floor.chunks(3).all(|c| c[2] == 0.0));
    assert!(
        r.series("wall4_fz").last().unwrap() < &0.0,
        "spheres press on the floor"
    );
    // Contacts: CSV rows, VTK lines, and the wall forces.
    let contacts = Table::read(&dir.join(format!("contacts_{last:06}.csv")));
    let lines = read_vtu(&dir.join(format!("contacts_{last:06}.vtu")));
    assert!(!contacts.rows.is_empty());
    assert_eq!(
        cell_array(&lines, "normal_force"),
        contacts.col("normal_force")
    );
    let contacts_col = *r.series("contacts").last().unwrap() as usize;
    assert_eq!(contacts.rows.len(), contacts_col);
    let kind = contacts.header.iter().position(|h| h == "kind").unwrap();
    let j = contacts.col("j");
    let (fnn, nz) = (contacts.col("normal_force"), contacts.col("nz"));
    let fsz = contacts.col("fsz");
    let mut floor_fz = 0.0;
    for (k, row) in contacts.rows.iter().enumerate() {
        if row[kind] == "wall" && j[k] == 4.0 {
            floor_fz -= fnn[k] * nz[k] + fsz[k];
        }
    }
    let col = *r.series("wall4_fz").last().unwrap();
    assert!(
        (floor_fz - col).abs() <= 1e-6 * col.abs(),
        "{floor_fz} vs {col}"
    );
    // LAMMPS dump.
    let dump = std::fs::read_to_string(dir.join(format!("particles_{last:06}.lammpstrj"))).unwrap();
    let lines: Vec<&str> = dump.lines().collect();
    assert_eq!(lines[0], "ITEM: TIMESTEP");
    assert_eq!(lines[1], last.to_string());
    assert_eq!(lines[3], scene.spheres.len().to_string());
    assert!(lines[8].starts_with("ITEM: ATOMS id type x y z"));
    let csv = r.final_snapshot();
    let (x, z) = (csv.col("x"), csv.col("z"));
    for (i, line) in lines[9..].iter().enumerate() {
        let f: Vec<f64> = line.split(' ').map(|v| v.parse().unwrap()).collect();
        assert_eq!(f[0] as usize, i + 1);
        assert_eq!((f[2], f[4]), (x[i], z[i]), "sphere {i}");
    }
    assert_eq!(lines.len(), 9 + scene.spheres.len());
    for pvd in ["particles.pvd", "walls.pvd", "contacts.pvd"] {
        assert!(dir.join(pvd).exists(), "{pvd}");
    }
}

/// The contact network of each GPU backend matches the CPU reference's after 30 steps of a compressed, spinning
/// lattice pressed onto a floor: the same contacts, forces within 1e-4 of the largest, the same sliding flags where the
/// friction limit is not borderline (at most 1 % differ).
#[test]
fn contact_network_on_the_gpu_matches_the_reference() {
    let text = r#"
[simulation]
steps = 30
gravity = [0.0, 0.0, -9.81]
max_initial_overlap = 0.2

[[materials]]
name = "m"
density = 2500.0
model = "linear"
kn = 1.0e4
ks = 5.0e3
friction = 0.2
restitution = 0.6

[[particles.lattice]]
origin = [0.0, 0.0, 0.0]
counts = [8, 8, 4]
spacing = 0.00198
radius = 0.001
spin = [300.0, 200.0, 100.0]
velocity = [0.0, 0.0, -0.01]
material = "m"

[[walls.plane]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
material = "m"

[output]
every = 30
formats = ["contacts"]
"#;
    let (_d, scene) = common::scene_text(text);
    let cpu = run_on(&scene, Kind::Cpu);
    let read = |r: &common::Run| Table::read(&r.dir.path().join("contacts_000030.csv"));
    let reference = read(&cpu);
    let key = |t: &Table, k: usize| {
        (
            t.rows[k][0].clone(),
            t.rows[k][1].clone(),
            t.rows[k][2].clone(),
        )
    };
    let mut by_key = std::collections::HashMap::new();
    for k in 0..reference.rows.len() {
        by_key.insert(key(&reference, k), k);
    }
    let fmax = reference
        .col("normal_force")
        .iter()
        .fold(0.0f64, |m, f| m.max(f.abs()));
    let walls = reference.rows.iter().filter(|r| r[2] == "wall").count();
    assert!(
        walls > 0 && reference.rows.len() > 200,
        "{} contacts",
        reference.rows.len()
    );
    for kind in gpu_kinds() {
        let r = run_on(&scene, kind);
        let t = read(&r);
        assert_eq!(t.rows.len(), reference.rows.len(), "{}", r.label);
        let mut worst = 0.0f64;
        let (slide, slide_ref) = (t.col("sliding"), reference.col("sliding"));
        let mut flips = 0;
        for (k, &sliding) in slide.iter().enumerate() {
            let c = *by_key.get(&key(&t, k)).unwrap_or_else(|| {
                panic!("{}: contact {:?} not in the reference", r.label, key(&t, k))
            });
            for col in ["normal_force", "fsx", "fsy", "fsz"] {
                worst = worst.max((t.col(col)[k] - reference.col(col)[c]).abs() / fmax);
            }
            flips += (sliding != slide_ref[c]) as usize;
        }
        let sliding = slide_ref.iter().filter(|&&x| x == 1.0).count();
        assert!(
            worst < 1e-4,
            "{}: worst force difference {worst:e} of the largest",
            r.label
        );
        // A contact at the friction limit may slide in one precision and stick in the other.
        assert!(
            sliding > 10 && flips * 100 <= t.rows.len(),
            "{}: {flips} sliding flags differ",
            r.label
        );
        println!(
            "{}: {} contacts ({walls} with the wall, {sliding} sliding), worst force difference {worst:.2e} of the largest, {flips} sliding flags differ",
            r.label,
            t.rows.len()
        );
    }
}

/// A disk that fills up mid-run (here: a file-size limit, which fails writes the same way) stops the run with an
/// error naming the file; what was written before stays whole and no temporary file is left behind.
#[test]
fn a_full_disk_is_a_clear_error_and_leaves_whole_files() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = common::scene_file(
        tmp.path(),
        "scenes/checks/box_damped.toml",
        &[
            ("simulation.duration", toml::Value::Float(0.02)),
            ("output.every", toml::Value::Integer(10)),
        ],
    );
    let out = tmp.path().join("out");
    // 24 blocks of 512 bytes: series.csv outgrows it after a few dozen rows. SIGXFSZ is ignored so that the
    // write fails with EFBIG instead of killing the process (an ignored signal stays ignored across exec).
    let status = std::process::Command::new("sh")
        .arg("-c")
        .arg(format!(
            "trap '' XFSZ; ulimit -f 24; exec '{}' run '{}' --backend cpu --out '{}'",
            env!("CARGO_BIN_EXE_wgdem"),
            scene.display(),
            out.display()
        ))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&status.stderr);
    assert!(!status.status.success(), "the run must fail");
    assert!(
        stderr.contains("cannot write") && stderr.contains(&out.display().to_string()),
        "{stderr}"
    );
    let left: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    assert!(
        !left.iter().any(|n| n.contains(".tmp")),
        "temporary files left: {left:?}"
    );
    if left.iter().any(|n| n == "series.csv") {
        let series = Table::read(&out.join("series.csv"));
        let width = series.header.len();
        assert!(
            series.rows.iter().all(|r| r.len() == width),
            "no half-written row"
        );
    }
    println!("{stderr}");
}

/// A run on a machine without `XDG_RUNTIME_DIR` (a container, a fresh login) says only wgdem's own words: the GL
/// probe's "error: XDG_RUNTIME_DIR is invalid or not set in the environment." (twice, before the fix) is kept off
/// the terminal, and the one line about the engine chosen names the adapter.
#[test]
fn a_run_without_a_runtime_dir_prints_only_wgdem_s_words() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = common::scene_file(
        tmp.path(),
        "scenes/checks/box_damped.toml",
        &[("simulation.duration", toml::Value::Float(0.002))],
    );
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_wgdem"))
        .arg("run")
        .arg(&scene)
        .arg("--out")
        .arg(tmp.path().join("out"))
        .env_remove("XDG_RUNTIME_DIR")
        .env("TMPDIR", tmp.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains("XDG_RUNTIME_DIR"), "{stderr}");
    for line in stderr.lines() {
        assert!(
            line.starts_with("note: "),
            "a line that is not wgdem's: {line:?}\n{stderr}"
        );
    }
    // Where the only adapter is a software one, the note says which and that the CPU engine runs.
    if stderr.contains("software") {
        assert!(stderr.contains("running on the cpu engine"), "{stderr}");
    }
}
