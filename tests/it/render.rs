//! `wgdem render`: the GPU pictures against the CPU twin (same camera, hit test and shading), pixel by pixel, on
//! every GPU backend; the command draws a run's snapshots to PNG files of the asked size.
use crate::common;
use common::{Kind, gpu_kinds};
use wgdem::Vec3;
use wgdem::cpu::render::render_cpu;
use wgdem::engine::picture::Camera;
use wgdem::io::render::{Field, colour_spheres, read_snapshot};

/// The settled box of spheres, seen from the default camera and from inside the heap's top layer.
#[test]
fn gpu_pictures_match_the_cpu_twin() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = common::load(
        tmp.path(),
        "scenes/checks/box_damped.toml",
        &[("simulation.duration", toml::Value::Float(0.05))],
    );
    let r = common::run(&scene);
    let snap = read_snapshot(
        &r.dir
            .path()
            .join(format!("particles_{:06}.csv", scene.steps)),
    )
    .unwrap();
    let spheres = colour_spheres(&snap, Field::Speed);
    let framing = Camera::framing(&spheres, 320, 240, 40.0);
    let close = Camera {
        eye: Vec3::new(0.015, -0.01, 0.03),
        target: Vec3::new(0.015, 0.015, 0.0),
        ..framing
    };
    for kind in gpu_kinds() {
        let Kind::Gpu(b) = kind else { continue };
        let ctx = wgdem::gpu::GpuContext::with_backends(b).unwrap();
        for camera in [framing, close] {
            let gpu = wgdem::gpu::render::render(&ctx, &spheres, &camera).unwrap();
            let cpu = render_cpu(&spheres, &camera);
            assert_eq!((gpu.width, gpu.height), (320, 240));
            let (mut covered, mut differ) = (0, 0);
            for y in 0..240 {
                for x in 0..320 {
                    let (g, c) = (gpu.pixel(x, y), cpu.pixel(x, y));
                    if c != [255, 255, 255, 255] || g != [255, 255, 255, 255] {
                        covered += 1;
                        if (0..3).any(|k| (g[k] as i32 - c[k] as i32).abs() > 3) {
                            differ += 1;
                        }
                    }
                }
            }
            // Pixels on a silhouette or where two spheres meet may go either way in f32 against f64.
            assert!(covered > 5000, "{b:?}: {covered} pixels covered");
            assert!(
                differ * 100 <= covered,
                "{b:?}: {differ} of {covered} covered pixels differ"
            );
            println!("{b:?}: {differ} of {covered} covered pixels differ by more than 3/255");
        }
    }
}

#[test]
fn render_command_draws_every_snapshot() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = common::scene_file(
        tmp.path(),
        "scenes/checks/box_damped.toml",
        &[
            ("simulation.duration", toml::Value::Float(0.01)),
            ("output.formats", toml::Value::Array(vec!["csv".into()])),
            ("output.every", toml::Value::Integer(1500)),
            (
                "render",
                toml::Value::Table(toml::toml! { width = 200
                height = 120
                colour_by = "radius" }),
            ),
        ],
    );
    let out = tmp.path().join("out");
    let bin = env!("CARGO_BIN_EXE_wgdem");
    let ok = |args: &[&str]| {
        let o = std::process::Command::new(bin).args(args).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).to_string()
    };
    ok(&[
        "run",
        scene.to_str().unwrap(),
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    let frames = tmp.path().join("frames");
    let listed = ok(&[
        "render",
        out.to_str().unwrap(),
        "--every",
        "--out",
        frames.to_str().unwrap(),
    ]);
    let snapshots = std::fs::read_dir(&out)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .ends_with(".csv")
        })
        .count()
        - 1; // series.csv
    assert_eq!(listed.lines().count(), snapshots);
    for line in listed.lines() {
        let img = image::open(line).unwrap_or_else(|e| panic!("{line}: {e}"));
        assert_eq!(
            (img.width(), img.height()),
            (200, 120),
            "{line}: the scene's [render] size"
        );
    }
    // Flags override the scene; a bad field is a clear error.
    let one = tmp.path().join("one.png");
    ok(&[
        "render",
        out.to_str().unwrap(),
        "--width",
        "64",
        "--height",
        "48",
        "--out",
        one.to_str().unwrap(),
    ]);
    assert_eq!(image::open(&one).unwrap().width(), 64);
    let o = std::process::Command::new(bin)
        .args([
            "render",
            out.to_str().unwrap(),
            "--colour-by",
            "temperature",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("colour-by") && err.contains("temperature"),
        "{err}"
    );
}
