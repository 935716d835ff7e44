//! Published verification cases A–E of ../shared/validation/README.md, each a scene file in scenes/validation/
//! run through the same path as `wgdem run`, with the tolerances given there — on the CPU reference and on the GPU
//! engine (every backend `common::gpu_kinds` finds).
use crate::common;
use common::{load, rel, runs};
use toml::Value;

fn f(x: f64) -> Value {
    Value::Float(x)
}
fn b(x: bool) -> Value {
    Value::Boolean(x)
}

/// Case A: two identical spheres, head-on at 20 m/s. delta_max and F_max within 0.5 %, t_c within 1 % or 2 dt,
/// rebound 10 m/s within 1e-4.
#[test]
fn case_a_two_spheres_head_on() {
    let tmp = tempfile::tempdir().unwrap();
    // (E, nu, rho, delta_max, F_max, t_c)
    for (e, nu, rho, dmax, fmax, tc) in [
        (4.8e10, 0.20, 2800.0, 274.11e-6, 10.697e3, 40.34e-6),
        (2.0e10, 0.25, 2500.0, 368.30e-6, 7.108e3, 54.20e-6),
    ] {
        let scene = load(
            tmp.path(),
            "scenes/validation/case_a.toml",
            &[
                ("materials[0].youngs_modulus", f(e)),
                ("materials[0].poisson_ratio", f(nu)),
                ("materials[0].density", f(rho)),
                ("simulation.duration", f(1.5 * tc)),
            ],
        );
        for r in runs(&scene) {
            let who = &r.label;
            common::assert_impact(&r, &format!("case A E={e}"), dmax, fmax, tc);
            let snap = r.final_snapshot();
            let vx = snap.col("vx");
            eprintln!(
                "{who} case A E={e}: rebound err {:.2e}",
                rel(-vx[0], 10.0).max(rel(vx[1], 10.0))
            );
            assert!(
                rel(-vx[0], 10.0) < 1e-4 && rel(vx[1], 10.0) < 1e-4,
                "{who} E={e}: rebound {vx:?}"
            );
        }
    }
}

/// Case B: a sphere on a rigid plane at 0.2 m/s. Tolerances as case A.
#[test]
fn case_b_sphere_on_rigid_plane() {
    let tmp = tempfile::tempdir().unwrap();
    for (e, nu, rho, dmax, fmax, tc) in [
        (7.0e10, 0.30, 2699.0, 49.717e-6, 11.370e3, 731.66e-6),
        (4.0e10, 0.35, 1800.0, 52.123e-6, 7.233e3, 767.07e-6),
    ] {
        let scene = load(
            tmp.path(),
            "scenes/validation/case_b.toml",
            &[
                ("materials[0].youngs_modulus", f(e)),
                ("materials[0].poisson_ratio", f(nu)),
                ("materials[0].density", f(rho)),
                ("simulation.duration", f(1.3 * tc)),
            ],
        );
        for r in runs(&scene) {
            let who = &r.label;
            common::assert_impact(&r, &format!("case B E={e}"), dmax, fmax, tc);
            let vz = r.final_snapshot().col("vz")[0];
            assert!(rel(vz, 0.2) < 1e-4, "{who} E={e}: rebound {vz}");
        }
    }
}

/// Case C: restitution on a rigid plane. With the damping calibrated to its clipping convention the measured
/// e = -v_out/v_in equals the target within 1e-3, for both materials; the elastic kinematics match the table.
#[test]
fn case_c_restitution_calibrated() {
    let tmp = tempfile::tempdir().unwrap();
    for (e_mod, nu, rho, dmax, fmax, tc) in [
        (3.8e11, 0.23, 4000.0, 8.0888e-6, 615.35, 6.1045e-6),
        (1.0e11, 0.25, 7000.0, 17.189e-6, 506.76, 12.972e-6),
    ] {
        for target in [0.2, 0.4, 0.6, 0.8, 1.0] {
            for clip in [true, false] {
                let scene = load(
                    tmp.path(),
                    "scenes/validation/case_c.toml",
                    &[
                        ("materials[0].youngs_modulus", f(e_mod)),
                        ("materials[0].poisson_ratio", f(nu)),
                        ("materials[0].density", f(rho)),
                        ("materials[0].restitution", f(target)),
                        ("materials[0].clip_attractive", b(clip)),
                        ("simulation.duration", f(2.0 * tc)),
                    ],
                );
                for r in runs(&scene) {
                    let who = &r.label;
                    let e = r.final_snapshot().col("vz")[0] / 3.9;
                    eprintln!(
                        "{who} case C E={e_mod} target {target} clip {clip}: e err {:.2e}",
                        (e - target).abs()
                    );
                    assert!(
                        (e - target).abs() < 1e-3,
                        "{who} E={e_mod} target {target} clip {clip}: e = {e}"
                    );
                    if target == 1.0 {
                        common::assert_impact(&r, &format!("case C E={e_mod}"), dmax, fmax, tc);
                    }
                }
            }
        }
    }
}

/// Case C, the published table: the Tsuji-type dashpot with beta from the closed form gives the target e when
/// the force may attract, and the larger tabulated e when it is clipped (within 1e-3).
#[test]
fn case_c_clipping_table() {
    let tmp = tempfile::tempdir().unwrap();
    for (target, clipped) in [(0.1, 0.2527), (0.3, 0.3971), (0.7, 0.7182), (0.9, 0.9020)] {
        let l = f64::ln(target);
        let zeta = -l / (std::f64::consts::PI.powi(2) + l * l).sqrt();
        for (clip, expected) in [(false, target), (true, clipped)] {
            // The scene file gives restitution; replace it by the explicit damping ratio.
            let path = common::scene_file_edit(
                &tmp.path().join(format!("t{target}{clip}")),
                "scenes/validation/case_c.toml",
                &[
                    ("materials[0].restitution", None),
                    ("materials[0].damping_ratio_normal", Some(f(zeta))),
                    ("materials[0].clip_attractive", Some(b(clip))),
                    ("simulation.duration", Some(f(2.0e-5))),
                ],
            );
            let scene = wgdem::scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
            for r in runs(&scene) {
                let who = &r.label;
                let e = r.final_snapshot().col("vz")[0] / 3.9;
                assert!(
                    (e - expected).abs() < 1e-3,
                    "{who} target {target} clip {clip}: e = {e}, expected {expected}"
                );
            }
        }
    }
}

/// Case D: linear spring-dashpot on a rigid wall. e within 1e-3, t_c and delta_max within 0.5 %, at dt = t_c/500;
/// clipped: the tabulated e and contact time.
#[test]
fn case_d_linear_spring_dashpot() {
    let tmp = tempfile::tempdir().unwrap();
    // (target e, zeta, t_c, delta_max, clipped e, clipped contact time)
    let table = [
        (1.0, 0.0, 3.214876e-4, 1.023327e-4, 1.0000, 3.2149e-4),
        (0.9, 0.033518, 3.216683e-4, 9.719051e-5, 0.90203, 3.1480e-4),
        (0.5, 0.215454, 3.292196e-4, 7.591147e-5, 0.55028, 2.8371e-4),
        (0.1, 0.591155, 3.985920e-4, 5.144488e-5, 0.25273, 2.3810e-4),
    ];
    for (target, zeta, tc, dmax, e_clip, tc_clip) in table {
        for clip in [false, true] {
            let path = common::scene_file_edit(
                &tmp.path().join(format!("d{target}{clip}")),
                "scenes/validation/case_d.toml",
                &[
                    ("materials[0].restitution", None),
                    ("materials[0].damping_ratio_normal", Some(f(zeta))),
                    ("materials[0].clip_attractive", Some(b(clip))),
                ],
            );
            let scene = wgdem::scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(scene.dt <= tc / 50.0);
            for r in runs(&scene) {
                let who = &r.label;
                let e = r.final_snapshot().col("vz")[0];
                let (e_want, t_want) = if clip {
                    (e_clip, tc_clip)
                } else {
                    (target, tc)
                };
                eprintln!(
                    "{who} case D e={target} clip={clip}: e err {:.2e}",
                    (e - e_want).abs()
                );
                assert!(
                    (e - e_want).abs() < 1e-3,
                    "{who} e={target} clip={clip}: measured {e}, expected {e_want}"
                );
                // Clipped, the contact ends when the force vanishes, before the overlap does (the table's convention).
                let t = if clip {
                    r.force_time()
                } else {
                    r.contact_time()
                };
                assert!(
                    rel(t, t_want) < 5e-3,
                    "{who} e={target} clip={clip}: t_c {t} vs {t_want}"
                );
                if !clip {
                    assert!(
                        rel(r.max("max_overlap"), dmax) < 5e-3,
                        "{who} e={target}: delta_max {} vs {dmax}",
                        r.max("max_overlap")
                    );
                }
            }
        }
    }
    // The scene file itself asks for restitution 0.5, force allowed to attract.
    for r in runs(&load(tmp.path(), "scenes/validation/case_d.toml", &[])) {
        let e = r.final_snapshot().col("vz")[0];
        assert!((e - 0.5).abs() < 1e-3, "{}: e = {e}", r.label);
    }
}

/// Case E: local damping on the linear wall contact. e within 1e-3, t_c within 1 %, delta_max within 0.5 %.
#[test]
fn case_e_local_damping() {
    let tmp = tempfile::tempdir().unwrap();
    for (alpha, e_want, tc, dmax) in [
        (0.0, 1.0, 3.214876e-4, 1.023327e-4),
        (0.5, 0.577350, 3.585728e-4, 8.355428e-5),
        (0.7, 0.420084, 4.167615e-4, 7.848558e-5),
    ] {
        let scene = load(
            tmp.path(),
            "scenes/validation/case_e.toml",
            &[("materials[0].local_damping", f(alpha))],
        );
        for r in runs(&scene) {
            let who = &r.label;
            let e = r.final_snapshot().col("vz")[0];
            eprintln!(
                "{who} case E alpha={alpha}: e err {:.2e}, t_c err {:.2e}",
                (e - e_want).abs(),
                rel(r.contact_time(), tc)
            );
            assert!(
                (e - e_want).abs() < 1e-3,
                "{who} alpha={alpha}: e {e} vs {e_want}"
            );
            let t = r.contact_time();
            assert!(rel(t, tc) < 1e-2, "{who} alpha={alpha}: t_c {t} vs {tc}");
            assert!(
                rel(r.max("max_overlap"), dmax) < 5e-3,
                "{who} alpha={alpha}: delta_max {}",
                r.max("max_overlap")
            );
        }
    }
}
