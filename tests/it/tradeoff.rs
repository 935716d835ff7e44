//! `wgdem tradeoff` on a short damped pour (CPU rows): the energy-balance residual grows with the time step and is
//! second order in it below 0.2 dt_crit; the neighbour skin changes cost, never the answer; the CSV and the PNG
//! are written; the contact-model rows hold the scene's own model and its Hertz–Mindlin twin.
use crate::common;
use common::Table;

#[test]
fn tradeoff_measures_error_against_cost() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = common::scene_file(
        tmp.path(),
        "scenes/checks/box_damped.toml",
        &[("simulation.duration", toml::Value::Float(0.01))],
    );
    let out = tmp.path().join("to");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_wgdem"))
        .args([
            "tradeoff",
            scene.to_str().unwrap(),
            "--no-gpu",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let t = Table::read(&out.join("tradeoff.csv"));
    let axis = t.header.iter().position(|h| h == "axis").unwrap();
    let (frac, skin) = (t.col("dt_fraction"), t.col("skin"));
    let (residual, ke) = (t.col("energy_residual"), t.col("kinetic_energy_error"));
    let dt_rows: Vec<usize> = (0..t.rows.len())
        .filter(|&k| t.rows[k][axis] == "dt")
        .collect();
    assert_eq!(dt_rows.len(), 6);
    assert_eq!(ke[dt_rows[0]], 0.0, "the smallest step is the reference");
    for w in dt_rows.windows(2) {
        assert!(
            residual[w[1]] > residual[w[0]],
            "residual grows with dt: {residual:?}"
        );
    }
    // Second order: doubling dt from 0.1 to 0.2 multiplies the residual by about 4 (3 to 6).
    let at = |f: f64| {
        dt_rows
            .iter()
            .find(|&&k| frac[k] == f)
            .map(|&k| residual[k])
            .unwrap()
    };
    let order = at(0.2) / at(0.1);
    assert!((3.0..6.0).contains(&order), "residual ratio {order}");
    // The skin only changes when the neighbour list is rebuilt: every skin gives the dt = 0.1 answer exactly.
    let reference = dt_rows.iter().find(|&&k| frac[k] == 0.1).copied().unwrap();
    let skins: Vec<usize> = (0..t.rows.len())
        .filter(|&k| t.rows[k][axis] == "skin")
        .collect();
    assert_eq!(skins.len(), 4);
    for &k in &skins {
        assert_eq!(ke[k], ke[reference], "skin {}", skin[k]);
        assert_eq!(residual[k], residual[reference], "skin {}", skin[k]);
    }
    // The contact model: the scene's own (linear) at 0.1 dt_crit is the dt = 0.1 run exactly; its Hertz–Mindlin
    // twin (same impact duration) is a different model, so it differs from the reference by more.
    let engine = t.header.iter().position(|h| h == "engine").unwrap();
    let models: Vec<usize> = (0..t.rows.len())
        .filter(|&k| t.rows[k][axis] == "model")
        .collect();
    assert_eq!(models.len(), 2);
    assert_eq!(
        t.rows[models[0]][engine].trim_matches('"'),
        "cpu f64 linear"
    );
    assert_eq!(
        t.rows[models[1]][engine].trim_matches('"'),
        "cpu f64 hertz-mindlin"
    );
    assert_eq!(ke[models[0]], ke[reference]);
    assert_eq!(residual[models[0]], residual[reference]);
    assert!(
        ke[models[1]] > ke[reference],
        "Hertz twin {} against {}",
        ke[models[1]],
        ke[reference]
    );
    let png = image::open(out.join("tradeoff.png")).unwrap();
    assert_eq!((png.width(), png.height()), (900, 600));
    println!(
        "residual ratio 0.2/0.1 = {order:.2}; residuals {:?}",
        dt_rows.iter().map(|&k| residual[k]).collect::<Vec<_>>()
    );
}
