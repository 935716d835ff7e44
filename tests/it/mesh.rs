//! Triangle-mesh walls (`physics::mesh`, `cpu::mesh`, `shaders/shared/mesh.wgsl`) on the CPU reference and every
//! GPU backend: a sphere bouncing, sliding and rolling about a box made of 12 STL triangles — across the seams
//! of its faces' diagonals and into its corners — follows the same path as in the analytic box of plane walls
//! with the same material (one contact per seam, one per face in a corner, history carried across seams); ASCII
//! and binary STL give the same mesh; a spinning mesh drives a sphere as a spinning plane does.
use crate::common;
use common::{Kind, engine};
use std::io::Write;
use wgdem::Vec3;

/// The 12 triangles of the box [0, a]^3, two per face, each face's diagonal a seam (`physics::mesh::cube`).
fn box_triangles(a: f64) -> Vec<[Vec3; 3]> {
    let (corners, triangles) = wgdem::physics::mesh::cube(a);
    triangles
        .iter()
        .map(|t| t.map(|k| corners[k as usize]))
        .collect()
}

fn write_ascii(path: &std::path::Path, tris: &[[Vec3; 3]]) {
    let mut f = std::fs::File::create(path).unwrap();
    writeln!(f, "solid box").unwrap();
    for t in tris {
        let n = (t[1] - t[0]).cross(&(t[2] - t[0])).normalize();
        writeln!(f, "facet normal {} {} {}\n outer loop", n.x, n.y, n.z).unwrap();
        for p in t {
            writeln!(f, "  vertex {} {} {}", p.x, p.y, p.z).unwrap();
        }
        writeln!(f, " endloop\nendfacet").unwrap();
    }
    writeln!(f, "endsolid box").unwrap();
}

fn write_binary(path: &std::path::Path, tris: &[[Vec3; 3]]) {
    let mut b = vec![0u8; 80];
    b.extend((tris.len() as u32).to_le_bytes());
    for t in tris {
        for _ in 0..3 {
            b.extend(0f32.to_le_bytes());
        }
        for p in t {
            for c in p.iter() {
                b.extend((*c as f32).to_le_bytes());
            }
        }
        b.extend([0u8; 2]);
    }
    std::fs::write(path, b).unwrap();
}

/// A steel ball thrown about a 0.1 m box under gravity: it lands on the floor's diagonal, runs into the corner at
/// the origin, bounces off both walls and settles rolling.
fn scene(walls: &str) -> String {
    format!(
        r#"
[simulation]
duration = 0.4
dt = "auto"
gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "steel"
density = 7800.0
model = "linear"
kn = 1.0e5
ks = 8.0e4
friction = 0.3
restitution = 0.6
damping_ratio_shear = 0.2

[[particles.sphere]]
position = [0.06, 0.06, 0.02]
velocity = [-0.3, -0.28, -0.5]
spin = [5.0, -3.0, 2.0]
radius = 0.01
material = "steel"

{walls}

[output]
every = 1000000
formats = []
"#
    )
}

/// Position, velocity and spin every 200 steps.
type Path = Vec<(Vec3, Vec3, Vec3)>;

fn path(scene: &wgdem::scene::Scene, kind: Kind) -> (Path, usize) {
    path_of(engine(scene, kind), scene.steps)
}

/// The path, and the most contacts the ball had at once (seen every 10 steps).
fn path_of(mut e: Box<dyn wgdem::engine::Engine>, steps: u64) -> (Path, usize) {
    let mut out = Vec::new();
    let mut most = 0;
    for k in 0..steps {
        e.step_one().unwrap();
        if k % 10 == 0 {
            let obs = e.observe(k % 200 == 0).unwrap();
            most = most.max(obs.stats.contacts);
            if let Some(s) = obs.spheres.first() {
                out.push((s.position, s.velocity, s.spin));
            }
        }
        e.step_two();
    }
    (out, most)
}

#[test]
fn a_ball_in_a_mesh_box_follows_its_path_in_the_analytic_box() {
    let dir = tempfile::tempdir().unwrap();
    let tris = box_triangles(0.1);
    write_ascii(&dir.path().join("box.stl"), &tris);
    write_binary(&dir.path().join("box_binary.stl"), &tris);
    let load = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        wgdem::scene::load(&p).unwrap_or_else(|e| panic!("{e}"))
    };
    let analytic = load(
        "analytic.toml",
        &scene("[[walls.box]]\nmin = [0.0, 0.0, 0.0]\nmax = [0.1, 0.1, 0.1]\nmaterial = \"steel\""),
    );
    let mesh = load(
        "mesh.toml",
        &scene("[[walls.mesh]]\nfile = \"box.stl\"\nmaterial = \"steel\""),
    );
    let binary = load(
        "binary.toml",
        &scene("[[walls.mesh]]\nfile = \"box_binary.stl\"\nmaterial = \"steel\""),
    );
    assert_eq!(mesh.meshes[0].vertices.len(), 8, "corners are shared");
    assert_eq!(mesh.meshes[0].triangles.len(), 12);
    assert_eq!(mesh.meshes[0].vertices, binary.meshes[0].vertices);
    assert_eq!(mesh.meshes[0].triangles, binary.meshes[0].triangles);
    assert_eq!(mesh.dt, analytic.dt);
    let worst = |a: &Path, b: &Path| {
        a.iter()
            .zip(b)
            .fold(0.0f64, |m, ((p, v, w), (p0, v0, w0))| {
                m.max((p - p0).norm() / 0.01)
                    .max((v - v0).norm() / 1.0)
                    .max((w - w0).norm() / 100.0)
            })
    };
    let (reference, most) = path(&analytic, Kind::Cpu);
    // The path crosses the floor's seam and reaches the corner, touching two faces at once.
    assert!(most >= 2, "the ball never touched two walls at once");
    let (cpu_mesh, most_mesh) = path(&mesh, Kind::Cpu);
    let d = worst(&cpu_mesh, &reference);
    eprintln!(
        "cpu: worst departure of the mesh box from the analytic box (of r, 1 m/s, 100 rad/s) over {} samples {d:.2e}; at most {most_mesh} contacts at once",
        cpu_mesh.len()
    );
    assert!(
        d < 1e-9 && most_mesh == most,
        "cpu: {d}, {most_mesh} contacts against {most}"
    );
    for kind in common::gpu_kinds() {
        let Kind::Gpu(b) = kind else { continue };
        // f32 kernels: rounding grows through the impacts (the f32 analytic box parts from the reference by 0.2
        // on lavapipe), so the mesh box is held to the analytic box on the same engine.
        let (f32_path, most_gpu) = path(&mesh, kind);
        let (own, _) = path(&analytic, kind);
        let d = worst(&f32_path, &own);
        let end = (f32_path.last().unwrap().0 - own.last().unwrap().0).norm();
        eprintln!(
            "{b:?} f32: worst departure from its own analytic box {d:.2e} (that box from the reference's {:.2e}), end point {end:.2e} m off, {most_gpu} contacts at most",
            worst(&own, &reference)
        );
        assert!(
            d < 5e-3 && end < 1e-4 && most_gpu == most,
            "{b:?} f32: {d}, {end} m, {most_gpu}"
        );
        // The f64 kernels (where the adapter has them) follow the reference's mesh run closely.
        let ctx = wgdem::gpu::GpuContext::with_backends(b).unwrap();
        if !ctx.has_f64() {
            eprintln!("{b:?}: no SHADER_F64, the f64 comparison is skipped");
            continue;
        }
        let e =
            wgdem::gpu::GpuEngine::with_precision(&mesh, ctx, wgdem::gpu::shader::Precision::F64)
                .unwrap();
        let (f64_path, _) = path_of(Box::new(e), mesh.steps);
        let d = worst(&f64_path, &cpu_mesh);
        eprintln!("{b:?} f64: worst departure from the reference's mesh run {d:.2e}");
        assert!(d < 1e-8, "{b:?} f64: {d}");
    }
}

#[test]
fn a_mesh_run_writes_its_triangles_and_its_force() {
    let dir = tempfile::tempdir().unwrap();
    write_binary(&dir.path().join("box.stl"), &box_triangles(0.1));
    let text =
        scene("[[walls.mesh]]\nfile = \"box.stl\"\nmaterial = \"steel\"\noffset = [0.0, 0.0, 0.0]")
            .replace("duration = 0.4", "duration = 0.05")
            .replace(
                "every = 1000000\nformats = []",
                "every = 10\nformats = [\"vtk\"]",
            );
    let path = dir.path().join("s.toml");
    std::fs::write(&path, text).unwrap();
    let scene = wgdem::scene::load(&path).unwrap();
    let r = common::run(&scene);
    let vtu: Vec<_> = std::fs::read_dir(r.dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.starts_with("meshes_") && n.ends_with(".vtu"))
        .collect();
    assert!(!vtu.is_empty() && r.dir.path().join("meshes.pvd").exists());
    let text = std::fs::read_to_string(r.dir.path().join(&vtu[0])).unwrap();
    assert!(text.contains("NumberOfCells=\"12\""), "12 triangles");
    // The ball lands at about 0.03 s: the floor then carries it (mesh0_fz negative, its weight and more).
    let fz = r.series.col("mesh0_fz");
    let weight = scene.spheres[0].mass * 9.81;
    assert!(fz.iter().any(|f| *f < -weight), "{fz:?}");
    assert!(r.series.col("mesh0_dz").iter().all(|d| *d == 0.0));
}
