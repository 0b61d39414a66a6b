//! Linear models against the thesis' printed numbers (2.41), (2.42) (MODEL-NOTES.md: with
//! Table 2.1 and g = 9.81 they are reproduced to all printed digits), the numerical Jacobian
//! against the analytic models, and self-stabilisation (2.38)–(2.39).

// Matrices are indexed as the thesis prints them.
#![allow(clippy::needless_range_loop)]

use draisine_sim::ModelParams;
use draisine_sim::full::{FullModel, Locks, ix};
use draisine_sim::linear::{self, About};

fn round4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

#[test]
fn upright_model_is_2_41() {
    let lin = linear::case1(&ModelParams::thesis(), About::Upright);
    let a21 = [[22.2589, -4.9563], [-40.0869, 49.0748]];
    for i in 0..2 {
        for j in 0..2 {
            assert_eq!(
                round4(lin.a[(2 + i, j)]),
                a21[i][j],
                "A[{}][{j}] = {}",
                2 + i,
                lin.a[(2 + i, j)]
            );
        }
    }
    assert_eq!(lin.a[(0, 2)], 1.0);
    assert_eq!(lin.a[(1, 3)], 1.0);
    let b: Vec<f64> = lin.b.iter().map(|v| round4(*v)).collect();
    assert_eq!(b, vec![0.0, 0.0, -0.3181, 2.5067]);
    // (2.41): λ = [7.4243, -7.4243, 4.0265, -4.0265].
    let e = linear::eigenvalues(&lin.a);
    let re: Vec<f64> = e.iter().map(|z| round4(z.re)).collect();
    assert_eq!(re, vec![7.4243, 4.0265, -4.0265, -7.4243]);
    assert!(e.iter().all(|z| z.im.abs() < 1e-9));
}

#[test]
fn downward_model_is_2_42() {
    let lin = linear::case1(&ModelParams::thesis(), About::Downward);
    let a21 = [[-22.2589, 4.9563], [40.0869, -49.0748]];
    for i in 0..2 {
        for j in 0..2 {
            assert_eq!(round4(lin.a[(2 + i, j)]), a21[i][j]);
        }
    }
    assert_eq!(round4(lin.b[2]), -0.3181);
    assert_eq!(round4(lin.b[3]), 2.5067);
    // (2.42): λ = ±7.4243i, ±4.0265i.
    let mut im: Vec<f64> = linear::eigenvalues(&lin.a)
        .iter()
        .map(|z| round4(z.im))
        .collect();
    im.sort_by(f64::total_cmp);
    assert_eq!(im, vec![-7.4243, -4.0265, 4.0265, 7.4243]);
    assert!(
        linear::eigenvalues(&lin.a)
            .iter()
            .all(|z| z.re.abs() < 1e-9)
    );
}

#[test]
fn numerical_jacobian_equals_the_analytic_models() {
    let p = ModelParams::thesis();
    for about in [About::Upright, About::Downward] {
        let lin = linear::case1(&p, about);
        let num = linear::case1_numerical(&p, &[about.alpha(), 0.0, 0.0, 0.0], 0.0);
        assert!(
            (lin.a - num.a).amax() < 1e-6,
            "{about:?} A: {}",
            (lin.a - num.a).amax()
        );
        assert!((lin.b - num.b).amax() < 1e-6, "{about:?} B");
    }
}

#[test]
fn full_model_jacobian_at_rest_is_2_31() {
    // The full model standing upright with steering locked and the rear wheel held is case 1:
    // its Jacobian's (alpha, beta) block is (2.31)'s A.
    let p = ModelParams::thesis();
    let m = FullModel::new(p).with_locks(Locks {
        steering: true,
        rear_speed: true,
        balancer: false,
    });
    let j = linear::jacobian(&m, 0.0, &[0.0; 10]);
    let lin = linear::case1(&p, About::Upright);
    let idx = [ix::ALPHA, ix::BETA, ix::ALPHA_DOT, ix::BETA_DOT];
    for (r, &i) in idx.iter().enumerate() {
        for (c, &k) in idx.iter().enumerate() {
            assert!((j[(i, k)] - lin.a[(r, c)]).abs() < 1e-6, "({r},{c})");
        }
    }
}

#[test]
fn full_model_jacobian_at_speed_is_2_34_without_the_balancer() {
    // (2.33)–(2.34) leave the balancer out (M_s11 = m h²). The full model with m_b = I_b = 0,
    // balancer locked and v_r held is that model: its alpha_ddot row at (alpha, sigma) = 0
    // and speed V must be (2.34)'s coefficients, at several speeds.
    let p = ModelParams {
        m_b: 0.0,
        i_b: 0.0,
        ..ModelParams::thesis()
    };
    let m = FullModel::new(p).with_locks(Locks {
        balancer: true,
        rear_speed: true,
        steering: false,
    });
    for v in [0.0, 1.0, 2.2, 4.0] {
        let mut x = [0.0; 10];
        x[ix::V_R] = v;
        let j = linear::jacobian(&m, 0.0, &x);
        let lin = linear::steering_frame(&p, v);
        assert!((j[(ix::ALPHA_DOT, ix::ALPHA)] - lin.a[(1, 0)]).abs() < 1e-6);
        assert!(
            (j[(ix::ALPHA_DOT, ix::SIGMA)] - lin.b[(1, 0)]).abs() < 1e-6,
            "v = {v}"
        );
        assert!(
            (j[(ix::ALPHA_DOT, ix::SIGMA_DOT)] - lin.b[(1, 1)]).abs() < 1e-6,
            "v = {v}"
        );
        assert!(j[(ix::ALPHA_DOT, ix::ALPHA_DOT)].abs() < 1e-9);
    }
}

#[test]
fn self_stability_speed_is_2_20_m_s() {
    // MODEL-NOTES.md: V_c = sqrt(b g cos(eta) / sin(eta)) ≈ 2.20 m/s for Table 2.1; the
    // (2.38) damping changes sign there; (2.40) b h > c Δ tan(eta) holds, so above V_c the
    // roll is stable.
    let p = ModelParams::thesis();
    let vc = p.critical_speed();
    assert!((vc - 2.20).abs() < 0.005, "{vc}");
    assert!(linear::self_stability(&p, 2.19).damping < 0.0);
    assert!(linear::self_stability(&p, 2.21).damping > 0.0);
    assert!(p.b * p.h > p.c * p.delta * p.eta.tan());
    let fast = linear::self_stability(&p, 3.0);
    assert!(fast.stiffness > 0.0 && fast.eigenvalues().iter().all(|z| z.re < 0.0));
    let slow = linear::self_stability(&p, 1.0);
    assert!(slow.eigenvalues().iter().any(|z| z.re > 0.0));
}
