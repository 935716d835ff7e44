//! Energy balance of the reference engine: bounded and O(dt^2) when elastic, closing after collisions end, and the
//! dissipated column accounting for what damping removed.
use crate::common;
use common::{load, run};
use toml::Value;

/// Largest |total - total_0| over the run, and the total at the start and end.
fn balance(r: &common::Run) -> (f64, f64, f64) {
    let total = r.series("total_energy");
    let e0 = total[0];
    let worst = total.iter().map(|e| (e - e0).abs()).fold(0.0, f64::max);
    (worst, e0, *total.last().unwrap())
}

/// Elastic (no dashpots, no local damping; friction slip is counted as dissipation): the balance error stays
/// bounded and shrinks as dt^2 — halving dt divides the worst error by 3 to 6 (a first-order error would halve it;
/// the spread comes from where contacts start within a step) — and after all collisions end the total is back at its
/// initial value within 1e-4 at dt = 0.025 dt_crit.
#[test]
fn elastic_balance_is_second_order_and_closes() {
    let tmp = tempfile::tempdir().unwrap();
    let mut worst = Vec::new();
    for safety in [0.1, 0.05, 0.025] {
        let r = run(&load(
            tmp.path(),
            "scenes/checks/cloud_elastic.toml",
            &[("simulation.dt_safety", Value::Float(safety))],
        ));
        let (w, e0, end) = balance(&r);
        let contacts = r.series("contacts");
        assert!(r.max("contacts") >= 3.0, "the blocks must collide");
        assert_eq!(*contacts.last().unwrap(), 0.0, "collisions must have ended");
        assert!(
            r.max("friction_dissipation") > 1e-2 * e0,
            "sliding must take part"
        );
        eprintln!(
            "dt_safety {safety}: worst |dE|/E0 = {:.3e}, final {:.3e}",
            w / e0,
            (end - e0).abs() / e0
        );
        worst.push(w / e0);
        if safety == 0.025 {
            assert!(
                (end - e0).abs() < 1e-4 * e0,
                "safety {safety}: final total {end} vs {e0}"
            );
        }
    }
    for k in 0..2 {
        let ratio = worst[k] / worst[k + 1];
        assert!(
            (3.0..6.0).contains(&ratio),
            "halving dt should quarter the error: {worst:?}"
        );
    }
}

/// Damped pour: what the mechanical energy lost is what the dissipation columns say, within 1e-3 of the energy
/// released (initial kinetic plus the potential energy given up).
#[test]
fn damped_dissipation_accounts_for_the_loss() {
    let tmp = tempfile::tempdir().unwrap();
    let r = run(&load(tmp.path(), "scenes/checks/box_damped.toml", &[]));
    let (ke, re, pe, se, d) = (
        r.series("kinetic_energy"),
        r.series("rotational_energy"),
        r.series("potential_energy"),
        r.series("strain_energy"),
        r.series("dissipated_energy"),
    );
    let last = ke.len() - 1;
    let released = ke[0] + re[0] + pe[0] - pe[last];
    let lost = (ke[0] + re[0] + pe[0] + se[0]) - (ke[last] + re[last] + pe[last] + se[last]);
    eprintln!(
        "released {released:.4e} J, lost {lost:.4e} J, dissipated {:.4e} J, residual {:.3e}",
        d[last],
        (lost - d[last]).abs() / released
    );
    assert!(
        d[last] > 0.9 * released,
        "the pour must have mostly settled"
    );
    for name in [
        "viscous_dissipation",
        "local_damping_dissipation",
        "friction_dissipation",
    ] {
        assert!(r.max(name) > 0.0, "{name} must take part");
    }
    assert!(
        (lost - d[last]).abs() < 1e-3 * released,
        "lost {lost} vs dissipated {}",
        d[last]
    );
}
