//! Energy conservation with zero inputs (MODEL-NOTES.md, "Checks every implementation of
//! the model should pass"; issue 2's thresholds: relative drift ≤ 1e-9 with dopri5 over 1 s,
//! ≤ 1e-6 with RK4 at 1 kHz).

use draisine_sim::ModelParams;
use draisine_sim::case1::BalancerOnly;
use draisine_sim::full::{FullModel, Locks, ix};
use draisine_sim::ode::{Dopri5, Dopri5Options, rk4_step};

const DEG: f64 = std::f64::consts::PI / 180.0;

/// The zero-input initial condition of Figs 2.10–2.12: alpha = 170°, beta = -10°.
fn case1_x0() -> [f64; 4] {
    [170.0 * DEG, -10.0 * DEG, 0.0, 0.0]
}

/// A full-model state at 3 m/s (the speed MODEL-NOTES.md checked), leaning, steered and
/// with every velocity non-zero so every term of (2.26) is exercised, scaled by `k`.
/// Unforced, the upright bicycle falls (growth about e^8.5 per second here): `k = 0.001`
/// reaches 0.21 rad at 1 s, `k = 1` falls past 0.6 rad in 0.3 s.
fn full_x0(k: f64) -> [f64; 10] {
    let mut x = [0.0; 10];
    x[ix::ALPHA] = 0.15 * k;
    x[ix::BETA] = -0.3 * k;
    x[ix::ALPHA_DOT] = 0.2 * k;
    x[ix::BETA_DOT] = 0.5 * k;
    x[ix::SIGMA] = 0.1 * k;
    x[ix::SIGMA_DOT] = -0.2 * k;
    x[ix::V_R] = 3.0;
    x
}

fn rel_drift_rk4<const N: usize>(
    sys: &impl draisine_sim::OdeSystem<N>,
    energy: impl Fn(&[f64; N]) -> f64,
    x0: [f64; N],
    t_end: f64,
    h: f64,
) -> f64 {
    let e0 = energy(&x0);
    let mut x = x0;
    let n = (t_end / h).round() as usize;
    let mut worst = 0.0f64;
    for i in 0..n {
        rk4_step(sys, i as f64 * h, &mut x, h);
        worst = worst.max(((energy(&x) - e0) / e0).abs());
    }
    worst
}

fn rel_drift_dopri<const N: usize>(
    sys: &impl draisine_sim::OdeSystem<N>,
    energy: impl Fn(&[f64; N]) -> f64,
    x0: [f64; N],
    t_end: f64,
) -> f64 {
    let e0 = energy(&x0);
    let mut d = Dopri5::new(Dopri5Options::reference(), 0.0, x0);
    let mut worst = 0.0f64;
    d.advance_to(sys, t_end, |_, x| {
        worst = worst.max(((energy(x) - e0) / e0).abs())
    })
    .unwrap();
    worst
}

#[test]
fn case1_energy_is_conserved() {
    let sys = BalancerOnly::new(ModelParams::thesis());
    let d = rel_drift_dopri(&sys, |x| sys.energy(x), case1_x0(), 1.0);
    assert!(d <= 1e-9, "dopri5 drift {d:e}");
    let r = rel_drift_rk4(&sys, |x| sys.energy(x), case1_x0(), 1.0, 1e-3);
    assert!(r <= 1e-6, "rk4 drift {r:e}");
}

#[test]
fn full_model_energy_is_conserved_at_3_m_s() {
    let sys = FullModel::new(ModelParams::thesis());
    let d = rel_drift_dopri(&sys, |x| sys.energy(x), full_x0(0.001), 1.0);
    assert!(d <= 1e-9, "dopri5 drift {d:e}");
    let r = rel_drift_rk4(&sys, |x| sys.energy(x), full_x0(0.001), 1.0, 1e-3);
    assert!(r <= 1e-6, "rk4 drift {r:e}");
    // Large motion (a fall to 0.66 rad with the balancer whirling) over 0.3 s.
    let d = rel_drift_dopri(&sys, |x| sys.energy(x), full_x0(1.0), 0.3);
    assert!(d <= 1e-9, "dopri5 drift, large motion {d:e}");
    let r = rel_drift_rk4(&sys, |x| sys.energy(x), full_x0(1.0), 0.3, 1e-3);
    assert!(r <= 1e-6, "rk4 drift, large motion {r:e}");
}

#[test]
fn full_model_energy_is_conserved_with_balancer_or_steering_locked() {
    // Locks at constant joint position do no work (beta_dot = 0 or sigma_dot = 0 there).
    for locks in [
        Locks {
            balancer: true,
            ..Locks::default()
        },
        Locks {
            steering: true,
            ..Locks::default()
        },
        Locks {
            balancer: true,
            steering: true,
            rear_speed: false,
        },
    ] {
        let sys = FullModel::new(ModelParams::thesis()).with_locks(locks);
        let mut x0 = full_x0(1.0);
        if locks.balancer {
            x0[ix::BETA_DOT] = 0.0;
        }
        if locks.steering {
            x0[ix::SIGMA_DOT] = 0.0;
        }
        let d = rel_drift_dopri(&sys, |x| sys.energy(x), x0, 0.3);
        assert!(d <= 1e-9, "{locks:?}: dopri5 drift {d:e}");
    }
}

#[test]
fn the_printed_k2_term_does_not_conserve_energy() {
    // MODEL-NOTES.md: "with the printed K2 term uncorrected it is not". The printed term
    // differs from the corrected one by 2 l sigma v_r alpha_dot h_b sigma (sin(a+b) -
    // sin(2a+b)) times m_b: add that as a force in the v_r row and see energy drift.
    let p = ModelParams::thesis();
    struct Printed(FullModel);
    impl draisine_sim::OdeSystem<10> for Printed {
        fn rhs(&self, t: f64, x: &[f64; 10]) -> [f64; 10] {
            let p = &self.0.p;
            let (a, b) = (x[ix::ALPHA], x[ix::BETA]);
            let extra = -p.m_b
                * 2.0
                * p.l
                * x[ix::SIGMA]
                * x[ix::V_R]
                * x[ix::ALPHA_DOT]
                * p.h_b
                * x[ix::SIGMA]
                * ((a + b).sin() - (2.0 * a + b).sin());
            let mut m = self.0;
            m.u.f_r = extra;
            draisine_sim::OdeSystem::rhs(&m, t, x)
        }
    }
    let sys = Printed(FullModel::new(p));
    let d = rel_drift_dopri(&sys, |x| sys.0.energy(x), full_x0(1.0), 0.3);
    assert!(d > 1e-6, "printed K2 should drift, drift {d:e}");
}
