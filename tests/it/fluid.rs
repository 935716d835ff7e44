//! Fluid drag, buoyancy and applied loads on the CPU reference and every GPU backend, against closed forms: a
//! sphere settling in a viscous fluid under Stokes drag follows v(t) = v_t (1 - exp(-t / tau)) with
//! v_t = (rho_s - rho_f) g d^2 / (18 mu), tau = m / (3 pi mu d); under the Di Felice-type drag it reaches the
//! terminal speed of the force balance (`physics::fluid::terminal_speed`); a sphere lighter than the fluid rises;
//! an applied force and moment accelerate a free sphere by F/m and M/I; and a sphere in a flowing fluid is carried
//! at the fluid's velocity.
use crate::common;
use common::{engine, kinds, scene_text};

fn scene(fluid: &str, density: f64, extra: &str) -> String {
    format!(
        r#"
[simulation]
duration = 0.02
dt = 2.0e-6
gravity = [0.0, 0.0, -9.81]

[[materials]]
name = "glass"
density = {density}
model = "linear"
kn = 10.0

[[particles.sphere]]
position = [0.0, 0.0, 0.0]
radius = 5.0e-4
material = "glass"

[fluid]
{fluid}

{extra}

[output]
every = 100000
formats = []
"#
    )
}

/// Velocity and spin of the single sphere after each of `marks` steps.
fn trace(text: &str, kind: common::Kind, marks: &[u64]) -> Vec<(wgdem::Vec3, wgdem::Vec3)> {
    let (_dir, s) = scene_text(text);
    let mut e = engine(&s, kind);
    let mut out = Vec::new();
    for k in 0..=*marks.last().unwrap() {
        e.step_one().unwrap();
        if marks.contains(&k) {
            let r = e.observe(true).unwrap().spheres[0];
            out.push((r.velocity, r.spin));
        }
        e.step_two();
    }
    out
}

#[test]
fn stokes_settling_follows_the_closed_form() {
    let (rho_s, rho_f, mu, d, g) = (2500.0, 1000.0, 1.0, 1.0e-3, 9.81);
    let vt = (rho_s - rho_f) * g * d * d / (18.0 * mu);
    let m = rho_s * std::f64::consts::PI * d * d * d / 6.0;
    let tau = m / (3.0 * std::f64::consts::PI * mu * d);
    let dt = 2.0e-6;
    let marks: Vec<u64> = [0.5, 1.0, 2.0, 10.0, 40.0]
        .iter()
        .map(|f| (f * tau / dt).round() as u64)
        .collect();
    let text = scene(
        "density = 1000.0\nviscosity = 1.0\ndrag = \"stokes\"",
        rho_s,
        "",
    );
    for kind in kinds() {
        let v = trace(&text, kind, &marks);
        for (k, &mark) in marks.iter().enumerate() {
            // The scene's velocity is v(-dt/2) = 0: the exact solution starts half a step early.
            let t = mark as f64 * dt;
            let expected = -vt * (1.0 - (-(t + 0.5 * dt) / tau).exp());
            let got = v[k].0.z;
            eprintln!("{kind:?} t = {t:.3e} s: v = {got:.6e} against {expected:.6e} m/s");
            let tol = if kind_is_gpu(kind) { 1e-4 } else { 2e-5 };
            assert!(
                (got - expected).abs() < tol * vt,
                "{kind:?} t = {t}: {got} against {expected}"
            );
        }
    }
}

fn kind_is_gpu(kind: common::Kind) -> bool {
    matches!(kind, common::Kind::Gpu(_))
}

#[test]
fn di_felice_settling_reaches_its_terminal_speed_and_light_spheres_rise() {
    use wgdem::physics::fluid::{DragLaw, terminal_speed};
    // Glass in water: Re about 100 at the terminal speed.
    let (rho_s, rho_f, mu, d, g) = (2500.0, 1000.0, 1.0e-3, 1.0e-3, 9.81);
    let vt = terminal_speed(DragLaw::DiFelice, rho_s, rho_f, mu, d, g);
    let text = scene(
        "density = 1000.0\nviscosity = 1.0e-3\ndrag = \"di-felice\"",
        rho_s,
        "",
    )
    .replace("dt = 2.0e-6", "dt = 5.0e-5")
    .replace("duration = 0.02", "duration = 0.5");
    // A cork-like sphere (500 kg/m^3) in the same water rises at its own terminal speed.
    let vt_light = terminal_speed(DragLaw::DiFelice, 500.0, rho_f, mu, d, g);
    let light = text.replace("density = 2500", "density = 500");
    for kind in kinds() {
        let v = trace(&text, kind, &[10000])[0].0.z;
        eprintln!(
            "{kind:?}: Di Felice terminal speed {:.6} against {vt:.6} m/s (Re {:.0})",
            -v,
            rho_f * d * vt / mu
        );
        assert!((-v / vt - 1.0).abs() < 1e-4, "{kind:?}: {v} against {vt}");
        let up = trace(&light, kind, &[10000])[0].0.z;
        eprintln!("{kind:?}: the light sphere rises at {up:.6} against {vt_light:.6} m/s");
        assert!(
            (up / vt_light - 1.0).abs() < 1e-4,
            "{kind:?}: {up} against {vt_light}"
        );
    }
}

#[test]
fn loads_accelerate_and_a_flow_carries() {
    let (d, rho) = (1.0e-3f64, 2500.0);
    let m = rho * std::f64::consts::PI * d * d * d / 6.0;
    let inertia = 0.1 * m * d * d;
    // No gravity, no drag: F / m and M / I after 1000 steps of 2 us.
    let loaded = scene(
        "density = 0.0\ndrag = \"none\"",
        rho,
        "[[loads]]\nspheres = [0]\nforce = [1.0e-5, 0.0, 0.0]\ntorque = [0.0, 0.0, 1.0e-9]",
    )
    .replace("gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, 0.0, 0.0]");
    // A flow along y with Stokes drag and no gravity: the sphere ends at the fluid's speed.
    let carried = scene("density = 1000.0\nviscosity = 1.0\ndrag = \"stokes\"\nvelocity = [0.0, 0.02, 0.0]\nbuoyancy = false", rho, "")
        .replace("gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, 0.0, 0.0]");
    for kind in kinds() {
        let (v, w) = trace(&loaded, kind, &[1000])[0];
        // Observed at step 1000: the mean of v(t - dt/2) and v(t + dt/2), from v(-dt/2) = 0: a (t + dt/2).
        let t = 1000.5 * 2.0e-6;
        let (a, alpha) = (1.0e-5 / m, 1.0e-9 / inertia);
        eprintln!(
            "{kind:?}: v = {:.6e} against {:.6e}, spin {:.6e} against {:.6e}",
            v.x,
            a * t,
            w.z,
            alpha * t
        );
        // f32 on the GPU: 1e-4.
        let tol = if kind_is_gpu(kind) { 1e-4 } else { 1e-9 };
        assert!(
            (v.x / (a * t) - 1.0).abs() < tol && v.y == 0.0,
            "{kind:?}: {v:?}"
        );
        assert!((w.z / (alpha * t) - 1.0).abs() < tol, "{kind:?}: {w:?}");
        let u = trace(&carried, kind, &[5000])[0].0;
        eprintln!("{kind:?}: carried at {:.6e} m/s by a 0.02 m/s flow", u.y);
        assert!(
            (u.y / 0.02 - 1.0).abs() < tol && u.z.abs() < 1e-12,
            "{kind:?}: {u:?}"
        );
    }
}
