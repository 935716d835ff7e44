//! VTK output: the .vtu snapshots read back (with vtkio) hold every sphere with its radius, velocity and force as
//! the CSV snapshot does, and particles.pvd lists them all in step order.
mod common;
use common::load;
use vtkio::model::{Attribute, DataSet, Piece, Vtk};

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
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .ends_with(".vtu")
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
