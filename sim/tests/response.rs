//! The zero-input response of Figs 2.10–2.12: from alpha = 170°, beta = -10°, the roll swings
//! between about 170° and 190° and the balancer between about ±12° over 10 s, and the linear
//! model (2.42) agrees closely (MODEL-NOTES.md); RK4 at 1 ms agrees with a tight
//! Dormand–Prince run to 1e-6 rad over 10 s (issue 2).

use draisine_sim::ModelParams;
use draisine_sim::linear::{self, About};
use draisine_sim::response::{Integrator, ResponseModel, parse_init, zero_input};

#[test]
fn figs_2_11_and_2_12() {
    let p = ModelParams::thesis();
    let init = parse_init(
        "alpha=170deg,beta=-10deg",
        &draisine_sim::case1::STATE_NAMES,
    )
    .unwrap();
    let rk = zero_input(
        &p,
        ResponseModel::BalancerOnly,
        &init,
        0.0,
        10.0,
        1e-3,
        Integrator::Rk4,
    )
    .unwrap();
    let dp = zero_input(
        &p,
        ResponseModel::BalancerOnly,
        &init,
        0.0,
        10.0,
        1e-3,
        Integrator::Dopri5,
    )
    .unwrap();
    assert_eq!(rk.rows.len(), 10_001);
    assert_eq!(dp.rows.len(), 10_001);
    let mut worst: f64 = 0.0;
    for (a, b) in rk.rows.iter().zip(&dp.rows) {
        assert!((a[0] - b[0]).abs() < 1e-12);
        worst = worst.max((a[1] - b[1]).abs()).max((a[2] - b[2]).abs());
    }
    assert!(worst < 1e-6, "RK4 vs dopri5: {worst:e} rad");
    assert!(dp.energy_drift < 1e-9 && rk.energy_drift < 1e-6);

    let alpha: Vec<f64> = rk
        .column("alpha")
        .unwrap()
        .iter()
        .map(|a| a.to_degrees())
        .collect();
    let beta: Vec<f64> = rk
        .column("beta")
        .unwrap()
        .iter()
        .map(|b| b.to_degrees())
        .collect();
    let (amin, amax) = alpha
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &a| (lo.min(a), hi.max(a)));
    let bmax = beta.iter().fold(0.0f64, |m, b| m.max(b.abs()));
    // Fig. 2.11: 170°..190°; Fig. 2.12: about ±12° (the plot's axis is ±25°).
    assert!(
        (amin - 170.0).abs() < 0.5 && (amax - 190.0).abs() < 0.5,
        "roll {amin}..{amax}"
    );
    assert!((10.0..14.0).contains(&bmax), "balancer {bmax}");

    // The linear model (2.42) from the same start stays close (same scale as the plots).
    let lin = linear::case1(&p, About::Downward);
    let mut x =
        nalgebra::SVector::<f64, 4>::new(-10f64.to_radians(), -10f64.to_radians(), 0.0, 0.0);
    let h = 1e-3;
    let mut lin_worst: f64 = 0.0;
    for k in 1..=10_000 {
        // RK4 on the linear system.
        let f = |y: &nalgebra::SVector<f64, 4>| lin.a * y;
        let k1 = f(&x);
        let k2 = f(&(x + k1 * (h / 2.0)));
        let k3 = f(&(x + k2 * (h / 2.0)));
        let k4 = f(&(x + k3 * h));
        x += (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0);
        let nl = &rk.rows[k];
        lin_worst = lin_worst.max((x[0] + std::f64::consts::PI - nl[1]).abs());
    }
    assert!(
        lin_worst.to_degrees() < 2.0,
        "linear vs nonlinear roll: {}°",
        lin_worst.to_degrees()
    );
}

#[test]
fn init_strings_are_checked() {
    let names = &draisine_sim::full::STATE_NAMES;
    let ok = parse_init("alpha=170deg, v_r=3m/s,sigma=0.1", names).unwrap();
    assert_eq!(ok.len(), 3);
    assert!(
        (ok[0].1 - 170f64.to_radians()).abs() < 1e-15 && ok[1] == (6, 3.0) && ok[2] == (4, 0.1)
    );
    let e = parse_init("alpha=170deg,gamma=1", names).unwrap_err();
    assert_eq!(e.col, 14);
    assert!(e.reason.contains("unknown state"));
    assert!(
        parse_init("alpha=1.7.0deg", names)
            .unwrap_err()
            .reason
            .contains("not a number")
    );
    assert!(
        parse_init("alpha=170grad", names)
            .unwrap_err()
            .reason
            .contains("unknown unit")
    );
    assert!(
        parse_init("alpha", names)
            .unwrap_err()
            .reason
            .contains("NAME=VALUE")
    );
}
