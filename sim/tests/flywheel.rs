//! The flywheel balancer (chapter 5; model derived in `sim/src/flywheel.rs`).

use draisine_sim::ModelParams;
use draisine_sim::case1::BalancerOnly;
use draisine_sim::flywheel::{FlywheelBalancer, ShiftParams};
use draisine_sim::ode::{Dopri5, Dopri5Options, OdeSystem};

const DEG: f64 = std::f64::consts::PI / 180.0;

#[test]
fn with_the_mass_out_it_is_case_1() {
    // ShiftParams makes the balancer Table 2.1's at shift_out; with the servo at rest
    // there, the flywheel model is (2.30) exactly.
    let p = ModelParams::thesis();
    let sh = ShiftParams::thesis();
    let (h_b, i_b) = sh.h_b_i_b(sh.r_out, p.m_b);
    assert!((h_b - 0.22).abs() < 1e-12 && (i_b - 0.18).abs() < 1e-12);
    let fw = FlywheelBalancer {
        tau_b: 3.0,
        ..FlywheelBalancer::new(p, sh)
    };
    let c1 = BalancerOnly {
        tau_b: 3.0,
        ..BalancerOnly::new(p)
    };
    let x = [0.3, -1.2, 0.4, 2.0];
    let a = fw.rhs(0.0, &[x[0], x[1], x[2], x[3], sh.r_out, 0.0]);
    let b = c1.rhs(0.0, &x);
    for i in 0..4 {
        assert!((a[i] - b[i]).abs() < 1e-12, "{i}: {} vs {}", a[i], b[i]);
    }
}

#[test]
fn at_the_centre_gravity_does_not_depend_on_beta() {
    // passol.ron's moving mass (m_b h_b / 0.25 m) balances the arm at r = 0: S = 0, so the
    // beta row has no gravity term and whole turns of the arm cost no potential energy.
    let p = ModelParams::thesis();
    let sh = ShiftParams::thesis();
    let fw = FlywheelBalancer {
        shift_target: 0.0,
        ..FlywheelBalancer::new(p, sh)
    };
    let e = |beta: f64| fw.energy(&[0.1, beta, 0.0, 0.0, 0.0, 0.0]);
    assert!((e(0.0) - e(2.0)).abs() < 1e-9 && (e(0.0) - e(5.0)).abs() < 1e-9);
    // Spinning the arm through whole turns with a constant torque: beta passes 4π.
    let mut fw = fw;
    fw.tau_b = 2.0;
    let mut d = Dopri5::new(
        Dopri5Options::reference(),
        0.0,
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    d.advance_to(&fw, 2.0, |_, _| {}).unwrap();
    assert!(d.x()[1] > 4.0 * std::f64::consts::PI, "beta {}", d.x()[1]);
}

/// The flywheel model augmented with the servo's work `W = ∫ F r_dot dt` and the balancer
/// motor's work `∫ tau_b beta_dot dt`: `E - W` must stay constant (power balance).
struct WithWork(FlywheelBalancer);
impl OdeSystem<7> for WithWork {
    fn rhs(&self, t: f64, x: &[f64; 7]) -> [f64; 7] {
        let y = [x[0], x[1], x[2], x[3], x[4], x[5]];
        let d = self.0.rhs(t, &y);
        let w = self.0.servo_force(&y) * x[5] + self.0.tau_b * x[3];
        [d[0], d[1], d[2], d[3], d[4], d[5], w]
    }
}

#[test]
fn moving_the_mass_changes_the_energy_by_the_servos_work() {
    // Mass from out (0.25 m) to the centre while the frame swings hanging down from 170°:
    // every velocity-dependent term of the derivation is exercised.
    let p = ModelParams::thesis();
    let sh = ShiftParams::thesis();
    let fw = FlywheelBalancer {
        shift_target: 0.0,
        tau_b: 1.5,
        ..FlywheelBalancer::new(p, sh)
    };
    let x0 = [170.0 * DEG, -10.0 * DEG, 0.3, -0.5, 0.25, 0.0, 0.0];
    let sys = WithWork(fw);
    let e0 = fw.energy(&[x0[0], x0[1], x0[2], x0[3], x0[4], x0[5]]);
    let mut d = Dopri5::new(Dopri5Options::reference(), 0.0, x0);
    let mut worst: f64 = 0.0;
    d.advance_to(&sys, 1.5, |_, x| {
        let e = fw.energy(&[x[0], x[1], x[2], x[3], x[4], x[5]]);
        worst = worst.max((e - x[6] - e0).abs());
    })
    .unwrap();
    assert!(
        d.x()[4].abs() < 1e-3,
        "the mass reached the centre: {}",
        d.x()[4]
    );
    assert!(
        d.x()[6].abs() > 1.0,
        "the servo and motor did work: {} J",
        d.x()[6]
    );
    assert!(worst < 1e-8, "power balance error {worst:e} J");
}
