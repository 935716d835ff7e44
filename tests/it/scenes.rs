//! Every example scene in `scenes/` (the README's list) loads: its file, materials, walls, meshes and outputs
//! validate, so a scene the README tells users to run cannot rot unnoticed.
use crate::common;

#[test]
fn every_example_scene_loads() {
    let dir = common::repo("scenes");
    let mut names = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let scene =
                wgdem::scene::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(!scene.spheres.is_empty(), "{}: no spheres", path.display());
            names.push(path.file_name().unwrap().to_string_lossy().into_owned());
        }
    }
    names.sort();
    eprintln!("{names:?}");
    for expected in [
        "pour.toml",
        "repose_2d.toml",
        "repose_heap.toml",
        "hopper.toml",
        "ballast.toml",
        "triaxial_loose.toml",
        "triaxial_dense.toml",
        "triaxial_cemented.toml",
    ] {
        assert!(names.iter().any(|n| n == expected), "{expected} missing");
    }
}
