//! Joint locks (2.27)–(2.28) and the reduced models (issue 2: "Locked-balancer motion
//! equals the reduced model's; steering-locked likewise"; MODEL-NOTES.md).

use draisine_sim::ModelParams;
use draisine_sim::case1::BalancerOnly;
use draisine_sim::full::{FullModel, Locks, ix, kkt_reference};
use draisine_sim::ode::{Dopri5, Dopri5Options, OdeSystem};

const DEG: f64 = std::f64::consts::PI / 180.0;

fn run<const N: usize>(sys: &impl OdeSystem<N>, x0: [f64; N], t: f64) -> [f64; N] {
    let mut d = Dopri5::new(Dopri5Options::reference(), 0.0, x0);
    d.advance_to(sys, t, |_, _| {}).unwrap();
    *d.x()
}

/// The reduced model with beta removed: a compound pendulum about the contact line with the
/// balancer frozen at beta0, `M11(beta0) alpha_ddot = g ((m h + m_b l) sin a + m_b h_b
/// sin(a + beta0))` (from the case-1 Lagrangian with beta_dot = 0, written out here
/// independently of the library).
struct FrozenBalancer {
    p: ModelParams,
    beta0: f64,
}
impl OdeSystem<2> for FrozenBalancer {
    fn rhs(&self, _t: f64, x: &[f64; 2]) -> [f64; 2] {
        let p = &self.p;
        let m11 = p.m * p.h * p.h
            + p.m_b * (p.h_b * p.h_b + p.l * p.l)
            + p.i_b
            + 2.0 * p.h_b * p.l * p.m_b * self.beta0.cos();
        let g = p.g
            * ((p.m * p.h + p.m_b * p.l) * x[0].sin() + p.m_b * p.h_b * (x[0] + self.beta0).sin());
        [x[1], g / m11]
    }
}

#[test]
fn locked_balancer_equals_the_reduced_pendulum() {
    let p = ModelParams::thesis();
    let beta0 = -10.0 * DEG;
    // Hanging (alpha = 170°, the Fig. 2.10 start) so the motion is a bounded swing over 3 s.
    let reduced = run(&FrozenBalancer { p, beta0 }, [170.0 * DEG, 0.0], 3.0);
    // Case 1 with the joint locked by its multiplier.
    let case1 = BalancerOnly {
        balancer_locked: true,
        ..BalancerOnly::new(p)
    };
    let c = run(&case1, [170.0 * DEG, beta0, 0.0, 0.0], 3.0);
    assert!(
        (c[0] - reduced[0]).abs() < 1e-8 && (c[2] - reduced[1]).abs() < 1e-8,
        "{c:?} {reduced:?}"
    );
    assert_eq!(c[1], beta0);
    // The full model, balancer and steering locked, standing: the same.
    let full = FullModel::new(p).with_locks(Locks {
        balancer: true,
        steering: true,
        rear_speed: true,
    });
    let mut x0 = [0.0; 10];
    x0[ix::ALPHA] = 170.0 * DEG;
    x0[ix::BETA] = beta0;
    let f = run(&full, x0, 3.0);
    assert!(
        (f[ix::ALPHA] - reduced[0]).abs() < 1e-8,
        "{} vs {}",
        f[ix::ALPHA],
        reduced[0]
    );
    assert!((f[ix::ALPHA_DOT] - reduced[1]).abs() < 1e-8);
}

#[test]
fn steering_locked_straight_equals_case_1_moving_at_constant_speed() {
    // With sigma = sigma_dot = 0, (2.26) loses every speed term: M12 = 0, K2 = 0 and K1, K3
    // become (2.30)'s, so the roll and balancer move as in case 1 while the bicycle rolls
    // straight on at v_r (x = v_r t).
    let p = ModelParams::thesis();
    let case1 = run(
        &BalancerOnly::new(p),
        [170.0 * DEG, -10.0 * DEG, 0.0, 0.0],
        3.0,
    );
    let full = FullModel::new(p).with_locks(Locks {
        steering: true,
        ..Locks::default()
    });
    let mut x0 = [0.0; 10];
    x0[ix::ALPHA] = 170.0 * DEG;
    x0[ix::BETA] = -10.0 * DEG;
    x0[ix::V_R] = 3.0;
    let f = run(&full, x0, 3.0);
    for (i, j) in [
        (0, ix::ALPHA),
        (1, ix::BETA),
        (2, ix::ALPHA_DOT),
        (3, ix::BETA_DOT),
    ] {
        assert!(
            (case1[i] - f[j]).abs() < 1e-8,
            "state {i}: {} vs {}",
            case1[i],
            f[j]
        );
    }
    assert!((f[ix::V_R] - 3.0).abs() < 1e-12);
    assert!((f[ix::X] - 9.0).abs() < 1e-9 && f[ix::Y].abs() < 1e-12 && f[ix::SIGMA] == 0.0);
}

#[test]
fn steering_locked_in_a_turn_keeps_its_curvature_and_conserves_energy() {
    // A locked joint does no work; sigma stays put; the yaw rate is sigma v_r (2.19).
    let p = ModelParams::thesis();
    let full = FullModel::new(p).with_locks(Locks {
        steering: true,
        ..Locks::default()
    });
    let mut x0 = [0.0; 10];
    x0[ix::ALPHA] = 0.01;
    x0[ix::SIGMA] = 0.2;
    x0[ix::V_R] = 2.0;
    let e0 = full.energy(&x0);
    let f = run(&full, x0, 0.5);
    assert_eq!(f[ix::SIGMA], 0.2);
    assert!(((full.energy(&f) - e0) / e0).abs() < 1e-10);
}

#[test]
fn block_solve_equals_the_kkt_system_2_28() {
    // The partitioned solve against (2.28) solved as printed with a 7x7 LU, for every
    // combination of locks at a generic state with inputs.
    let p = ModelParams::thesis();
    let mut x = [0.0; 10];
    for (i, v) in [0.3, -0.7, 0.4, -1.1, 0.25, 0.6, 2.5, 0.9, 3.0, -1.0]
        .into_iter()
        .enumerate()
    {
        x[i] = v;
    }
    for bits in 0..8u8 {
        let locks = Locks {
            balancer: bits & 1 != 0,
            steering: bits & 2 != 0,
            rear_speed: bits & 4 != 0,
        };
        let mut m = FullModel::new(p).with_locks(locks);
        m.u.f_r = 12.0;
        m.u.tau_b = -3.0;
        m.u.tau_sigma = 0.7;
        let fast = m.accelerations(&x);
        let kkt = kkt_reference(&m, &x).unwrap();
        for i in 0..4 {
            assert!(
                (fast.q_ddot[i] - kkt.q_ddot[i]).abs() < 1e-10,
                "{locks:?} q_ddot[{i}]"
            );
        }
        for i in 0..3 {
            assert!(
                (fast.lambda[i] - kkt.lambda[i]).abs() < 1e-9,
                "{locks:?} lambda[{i}]"
            );
        }
    }
}

#[test]
fn rear_speed_held_needs_the_force_the_multiplier_reports() {
    // Holding v_r with the multiplier is the same as driving the free wheel with
    // F_r = -lambda_v_r (the constraint force), at any state.
    let p = ModelParams::thesis();
    let mut x = [0.0; 10];
    x[ix::ALPHA] = 0.2;
    x[ix::ALPHA_DOT] = 0.5;
    x[ix::BETA_DOT] = -0.4;
    x[ix::SIGMA] = 0.3;
    x[ix::SIGMA_DOT] = 0.2;
    x[ix::V_R] = 2.0;
    let held = FullModel::new(p).with_locks(Locks {
        rear_speed: true,
        ..Locks::default()
    });
    let a = held.accelerations(&x);
    let mut driven = FullModel::new(p);
    driven.u.f_r = -a.lambda[0];
    let b = driven.accelerations(&x);
    assert!(b.q_ddot[1].abs() < 1e-12);
    for i in 0..4 {
        assert!((a.q_ddot[i] - b.q_ddot[i]).abs() < 1e-12);
    }
}
