//! The stick–slip ratchet turn (docs/wheelie.md §3.4): what one pulse does, the state
//! machine of `StickSlipTurn`. The measurements that chose the turn's roll-axis elevation
//! (113°), the pulse speed and the roll law are tables of `examples/wheelie_tables.rs`.
//!
//! One pulse: the balancer wheel spun fast to `omega_p` (full torque, the frame's yaw
//! torque `tau sin(e)` far above the scrub: the tyre breaks loose), the frame coasts
//! against the kinetic scrub until its yaw rate is below 0.02 rad/s, then the wheel is
//! spun down slowly (`tau_slow`, its yaw part `tau_slow sin(e)` below the kinetic
//! torque: the tyre sticks). Pulses repeat towards the heading target. In the table's
//! harness the roll and pitch are held by an LQR designed either with yaw free or with
//! the tyre stuck, with no heading feedback; the wheel's speed reference is the pulse's.

use draisine_behaviours::wheelie::balance::WheelieBalance;
use draisine_sim::wheelie::WheelieModel;
use draisine_sim::wheelie::model::u;

#[allow(dead_code)]
#[path = "common/wheelie_pulse.rs"]
mod pulse_runs;
use pulse_runs::*;

#[test]
fn one_pulse_turns_as_the_momentum_balance_says() {
    // §3.4: a swing to omega_p, then the wheel free until the frame stops, turns the frame
    // by (J omega_p sin e)^2 / (2 I_zz tau_k): J = M_beta,beta, I_zz = M_theta,theta at the
    // turn's wheelie, tau_k the kinetic scrub. At e = 113°, omega_p = 5 rad/s that is
    // about 1°; the coupled motion (roll, pitch, the bristle's twist) changes it by less
    // than a quarter. And the roll is left nearly undisturbed (the spin-up is
    // roll-neutral at 113°; the scrub's coupling during the coast leaves 0.05°, 0.5°/s,
    // one_pulse_against_the_elevation): under 0.1° and 1°/s.
    let m = WheelieModel::nominal();
    let b = WheelieBalance::nominal(m).expect("design");
    let q0 = b.turn.q0;
    let mm = m.mass_matrix(&q0);
    let omega_p = 5.0;
    let e = draisine_behaviours::wheelie::balance::TURN_AXIS_ELEVATION_RAD;
    let expect = (mm[(u::BETA, u::BETA)] * omega_p * e.sin()).powi(2)
        / (2.0 * mm[(u::THETA, u::THETA)] * m.scrub_torque_max_nm);
    let (o, _) = one_pulse(&m, &b, &b.turn, omega_p);
    let yaw = o.theta.abs();
    assert!(
        (yaw - expect).abs() < 0.25 * expect,
        "yaw {:.3}°, momentum balance {:.3}°",
        yaw.to_degrees(),
        expect.to_degrees()
    );
    assert!(
        o.alpha.abs() < 0.1f64.to_radians(),
        "roll {}",
        o.alpha.to_degrees()
    );
    assert!(
        o.alpha_dot.abs() < 1f64.to_radians(),
        "roll rate {}",
        o.alpha_dot.to_degrees()
    );
}

#[test]
fn the_ratchet_cycles_and_stops_only_at_rest_within_tolerance() {
    use draisine_behaviours::wheelie::turn::{PulseStage, RatchetSettings, StickSlipTurn};
    let m = WheelieModel::nominal();
    let b = WheelieBalance::nominal(m).expect("design");
    let e = draisine_behaviours::wheelie::balance::TURN_AXIS_ELEVATION_RAD;
    let s = RatchetSettings::default();
    let mut r = StickSlipTurn::new(&m, &b.turn.q0, e, s);
    r.start();
    let tol = 2f64.to_radians();
    // Far from the target, at rest: a pulse starts, at full torque, no roll feedback.
    let (c, done) = r.update(1.0, tol, 0.0, 0.0, 1e-3);
    assert!(!done && r.pulses() == 1);
    let (c2, _) = r.update(1.0, tol, 0.0, 0.0, 1e-3);
    assert_eq!(r.stage(), PulseStage::Swing, "{c:?}");
    assert_eq!(c2.tau_ff.abs(), s.swing_torque_nm);
    assert!(c2.roll_limit_nm.is_none());
    // The wheel reaches the pulse speed: coast, the wheel free.
    let w = c2.tau_ff.signum() * s.pulse_speed_rad_s;
    let (c3, _) = r.update(1.0, tol, w, 0.3, 1e-3);
    assert_eq!(r.stage(), PulseStage::Coast);
    assert_eq!(c3.tau_ff, 0.0);
    assert!(c3.roll_limit_nm.is_none());
    // The frame stops (after the shortest coast): the slow spin-down, its torque's yaw
    // share below the kinetic scrub, the roll law within the stuck tyre's budget.
    let mut c4 = c3;
    for _ in 0..100 {
        c4 = r.update(1.0, tol, w, 0.0, 1e-3).0;
    }
    assert_eq!(r.stage(), PulseStage::Slow);
    assert!(c4.tau_ff.abs() * e.sin() < m.scrub_torque_max_nm);
    let lim = c4.roll_limit_nm.expect("stuck: roll law on");
    assert!(lim * e.sin() < m.scrub_torque_max_nm);
    // Within tolerance but the wheel still spinning: not done.
    let (_, done) = r.update(0.01, tol, w, 0.0, 1e-3);
    assert!(!done);
    // Spun down and within tolerance: done, no new pulse.
    let mut done = false;
    for _ in 0..2000 {
        done = r.update(0.01, tol, 0.0, 0.0, 1e-3).1;
        if done {
            break;
        }
    }
    assert!(done && r.pulses() == 1);
}
