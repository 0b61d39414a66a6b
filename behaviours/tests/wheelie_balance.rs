//! The wheelie's controllers on the wheelie plant (issue 7). What is checked is what
//! works; `docs/wheelie.md` ("Status") has what does not, with numbers.

use draisine_behaviours::wheelie::balance::{
    BalanceLaw, BalanceWeights, DESIGN_STEP_S, WheelieBalance,
};
use draisine_behaviours::wheelie::check::{
    TurnEnvelope, check_wheelie_turn, check_wheelie_turn_in, footprint, lift_off_force,
};
use draisine_behaviours::wheelie::lqr;
use draisine_behaviours::wheelie::turn::{SwingLoop, yaw_per_cycle};
use draisine_sim::wheelie::{Contact, WheelieModel};

#[allow(dead_code)]
#[path = "common/wheelie_hold.rs"]
mod hold_runs;
use hold_runs::*;

#[test]
fn the_yaw_held_design_stabilises_its_linearisation() {
    // The design with the rear tyre stuck in yaw (BalanceLaw::design_yaw_held, used by
    // the ratchet measurement): stable except the balancer wheel's angle and the held
    // heading and yaw rate (zero columns: not states there), three marginal modes; and the
    // heading gets no gain (no weight, and nothing depends on it).
    let b = balance();
    let mut weights = BalanceWeights::WHEELIE;
    weights.state[4] = f64::INFINITY;
    weights.state[10] = f64::INFINITY;
    let law = BalanceLaw::design_yaw_held(&b.model, b.law.q0, b.law.w0, &weights).expect("design");
    let (a, bm) = lqr::linearise_yaw_held(&b.model.without_scrub(), &law.q0, &law.w0);
    let (ad, bd) = lqr::discretise(&a, &bm, DESIGN_STEP_S);
    let eig = (ad - bd * law.k).complex_eigenvalues();
    assert_eq!(
        eig.iter().filter(|e| e.norm() > 1.0 + 1e-9).count(),
        0,
        "{eig:?}"
    );
    assert_eq!(
        eig.iter().filter(|e| e.norm() > 1.0 - 1e-9).count(),
        3,
        "{eig:?}"
    );
    assert!(law.k.column(lqr::Z_THETA).norm() < 1e-9);
    // The open loop is the unstable wheelie.
    assert!(a.complex_eigenvalues().iter().any(|e| e.re > 1.0));
}

#[test]
fn the_designs_stabilise_their_linearisations() {
    // Every closed-loop discrete eigenvalue is inside the unit circle except the modes
    // the ground or the symmetry leave free: in the wheelie, the balancer wheel's angle
    // (its mass at the centre, it moves no weight and has no weight in the cost) and the
    // yaw momentum about the contact (no internal torque changes it without scrub); with
    // both wheels down pitch, pitch rate, yaw rate and heading (held by the ground, so
    // not states there). The hold law at rest (`BalanceWeights::WHEELIE_REST`) does not
    // feed the heading back (the tyre holds it at rest), so the heading is free too.
    let b = balance();
    for (law, contact, free) in [
        (&b.law, Contact::RearOnly, 3),
        (&b.ground, Contact::BothWheels, 4),
    ] {
        // The design model: the scrub is a disturbance to the law (balance.rs).
        let (a, bm) = lqr::linearise(&b.model.without_scrub(), contact, &law.q0, &law.w0);
        let (ad, bd) = lqr::discretise(&a, &bm, DESIGN_STEP_S);
        let cl = ad - bd * law.k;
        let eig = cl.complex_eigenvalues();
        let marginal = eig.iter().filter(|e| e.norm() > 1.0 - 1e-9).count();
        let unstable = eig.iter().filter(|e| e.norm() > 1.0 + 1e-9).count();
        assert_eq!(unstable, 0, "{contact:?}: {eig:?}");
        assert_eq!(marginal, free, "{contact:?}: {eig:?}");
        // The open loop of the wheelie is unstable (the inverted pendulum about the
        // rear contact): the design does something.
        if contact == Contact::RearOnly {
            assert!(a.complex_eigenvalues().iter().any(|e| e.re > 1.0));
        }
    }
}

#[test]
fn the_speed_scheduled_designs_stabilise_the_rolling_wheelie() {
    // Each scheduled design stabilises the linearisation at its own steady rolling
    // wheelie (the rear wheel's gyroscopic coupling changes the roll law's gains by a
    // factor of 30 between rest and 10 m/s): no closed-loop eigenvalue outside the unit
    // circle. The designs are discounted (balance.rs, `SCHEDULE_DISCOUNT`), so this is
    // checked, not implied.
    use draisine_behaviours::wheelie::balance::SCHEDULE_SPEEDS_M_S;
    use draisine_sim::wheelie::model::{NU, u};
    let b = balance();
    for (k, v) in b.scheduled.iter().zip(SCHEDULE_SPEEDS_M_S) {
        let mut u0 = [0.0; NU];
        u0[u::PHI] = v / b.model.consts.r;
        let (a, bm) = lqr::linearise_at(
            &b.model.without_scrub(),
            Contact::RearOnly,
            &b.law.q0,
            &u0,
            &b.law.w0,
        );
        let (ad, bd) = lqr::discretise(&a, &bm, DESIGN_STEP_S);
        let eig = (ad - bd * k).complex_eigenvalues();
        // The marginal modes (wheel angle, yaw momentum, heading at rest) sit at 1 to
        // the finite differences' accuracy (measured 1 + 1.5e-9 at -1.5 m/s).
        let unstable = eig.iter().filter(|e| e.norm() > 1.0 + 1e-7).count();
        assert_eq!(unstable, 0, "{v} m/s: {eig:?}");
    }
}

#[test]
fn the_hold_recovers_a_three_degree_pitch_error() {
    // Issue 7: pitch held within ±3° of its reference. From 3° off, the sagittal
    // controller brings it within 0.5° in 1 s with the rear force within its 600 N
    // limit, and stays there.
    let (worst_after_1s, last, roll) = hold_from(3f64.to_radians(), 0.0, 3.0, 1.0);
    assert!(
        worst_after_1s < 0.5f64.to_radians(),
        "{}",
        worst_after_1s.to_degrees()
    );
    assert!(last < 0.1f64.to_radians());
    assert!(roll < 1e-6);
}

#[test]
fn the_hold_recovers_a_large_roll_error_within_the_drive() {
    // With the balancer's mass at the centre the wheelie's roll is held by the balancer
    // wheel's reaction alone (docs/wheelie.md §3.1), and the drive bounds the wheel's
    // momentum (80 N·m, 400 W, 25 rad/s no-load: passol.ron's limits). The bound: the
    // roll's unstable pole lambda = 3.47 rad/s with roll inertia 34.9 kg m² needs a roll
    // impulse I lambda alpha_0, at most 2 h_max cos(60°) from a wheel of h_max =
    // 0.111 kg m² × 25 rad/s: alpha_0 <= 1.3° with unbounded torque, less under the power
    // limit. Measured with the rest law (`BalanceWeights::WHEELIE_REST`, the wheel's rate
    // fed back): 0.8° is recovered (roll never beyond it), 1° is lost (the earlier law,
    // roll gain 15 kN·m/rad saturating the drive at 0.3°: 0.25° recovered, 0.35° lost).
    let (worst, last, roll) = hold_from(0.0, 0.8f64.to_radians(), 6.0, 0.0);
    assert!(
        worst < 3f64.to_radians(),
        "pitch error {}",
        worst.to_degrees()
    );
    assert!(last < 0.5f64.to_radians());
    assert!(
        roll <= 0.8f64.to_radians() + 1e-9,
        "roll {}",
        roll.to_degrees()
    );
    // And 1° is beyond what the drive can recover: the roll is lost.
    let (_, _, roll) = hold_from(0.0, 1f64.to_radians(), 6.0, 0.0);
    assert!(roll > 10f64.to_radians(), "roll {}", roll.to_degrees());
}

#[test]
fn with_the_mass_out_the_roll_region_is_tiny() {
    // docs/wheelie.md §3.1: with Table 2.1's balancer (mass out, 0.25 m) the frontal
    // block has a right-half-plane zero at 2.96 rad/s just below its slow unstable pole
    // at 3.47 rad/s; the same law loses 1° of roll (the robot falls).
    let m = mass_out();
    let b = WheelieBalance::nominal(m).expect("design");
    let (_, _, roll) = hold_with(b, 0.0, 1f64.to_radians(), 4.0, 0.0);
    assert!(roll > 10f64.to_radians(), "roll {}", roll.to_degrees());
}

#[test]
fn the_swing_leaves_a_net_yaw_that_reverses_with_its_orientation() {
    // A geometric phase: odd in the loop's orientation, growing with the loop's area
    // (for small loops, proportional to it: doubling both amplitudes about quadruples it).
    let m = mass_out();
    let swing = |a: f64, b: f64, sign: f64| SwingLoop {
        beta_amp: a,
        beta2_amp: b,
        period_s: 2.0,
        beta2_0: 0.0,
        sign,
    };
    let plus = yaw_per_cycle(&m, &swing(0.25, 0.3, 1.0), 400).expect("on the manifold");
    let minus = yaw_per_cycle(&m, &swing(0.25, 0.3, -1.0), 400).expect("on the manifold");
    assert!((plus + minus).abs() < 1e-6 * plus.abs(), "{plus} {minus}");
    println!("yaw per cycle: {:.2}°", plus.to_degrees());
    assert!(
        plus.to_degrees() < -1.0 && plus.to_degrees() > -3.0,
        "{}",
        plus.to_degrees()
    );
    let small = yaw_per_cycle(&m, &swing(0.05, 0.05, 1.0), 400).expect("on the manifold");
    let double = yaw_per_cycle(&m, &swing(0.1, 0.1, 1.0), 400).expect("on the manifold");
    let ratio = double / small;
    assert!((3.6..4.4).contains(&ratio), "area scaling {ratio}");
}

#[test]
fn the_check_reports_the_footprint_and_rejects_untested_turns() {
    let m = WheelieModel::nominal();
    // The check's logic, with the envelope the wheelie plant's tests show (TESTED, what
    // validate uses, holds 1°: the same logic, tested through the registry).
    let env = TurnEnvelope::ON_THE_WHEELIE_PLANT;
    // Footprint at 1 m/s: the front wheel's reach at the 54° wheelie, b cos(psi_e) + r
    // = 1.06 cos(54.3°) + 0.212 = 0.83 m, against a U-turn's outer radius of
    // sqrt(R² + b²) + r = 1.86 m with R = b / tan(40°) = 1.26 m.
    let fp = footprint(&m, 1.0, &env);
    assert!((fp.radius_m - 0.83).abs() < 0.02, "{fp:?}");
    assert!((fp.turning_circle_radius_m - 1.86).abs() < 0.02, "{fp:?}");
    assert!(fp.radius_m < fp.turning_circle_radius_m);
    // Lift-off force of the rigid robot: M g c_tot / h_tot = 61.6 × 9.81 × 0.35 / 0.464
    // (the balancer's mass at the centre, on the joint at l = 0.68 m).
    let f = lift_off_force(&m);
    assert!((f - 456.0).abs() < 5.0, "{f}");
    // The closed-loop tests validate the whole step at 1 m/s up to 180°
    // (wheelie_sequence.rs): within it the footprint comes back, beyond it the reason.
    let f_max = m.params.rear_force_max_n;
    assert_eq!(
        check_wheelie_turn_in(&m, &env, f_max, 180f64.to_radians(), 1.0),
        Ok(fp)
    );
    let err =
        check_wheelie_turn_in(&m, &env, f_max, 200f64.to_radians(), 1.0).expect_err("untested");
    assert!(
        err.contains("exceeds the largest tested turn, 180.0°"),
        "{err}"
    );
    let err =
        check_wheelie_turn_in(&m, &env, f_max, 90f64.to_radians(), 3.0).expect_err("too fast");
    assert!(err.contains("3.00 m/s"), "{err}");
    let err = check_wheelie_turn_in(&m, &env, f_max, -1.0, 1.0).expect_err("negative");
    assert!(err.contains("positive"), "{err}");
    // With no validated turn, the reason says so.
    let none = TurnEnvelope {
        angle_max_rad: 0.0,
        ..env
    };
    let err = check_wheelie_turn_in(&m, &none, f_max, 90f64.to_radians(), 1.0).expect_err("none");
    assert!(err.contains("not yet validated"), "{err}");
    let wide = env;
    // ... unless the rear wheel cannot lift the front.
    let err =
        check_wheelie_turn_in(&m, &wide, 150.0, 180f64.to_radians(), 1.0).expect_err("too weak");
    assert!(err.contains("456 N") && err.contains("150 N"), "{err}");
}

#[test]
fn the_check_reads_the_robot_file() {
    // The robot file of the repository with its wheelie section: a 1° turn at 1 m/s (the
    // hop, inside TESTED) is feasible when the robot file's rear drive lifts the front
    // (456 N, lift_off_force), else the reason; never a panic.
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../missions/robots/");
    let robot = draisine_sim::robot::load_file(std::path::Path::new(&format!("{dir}passol.ron")))
        .expect("robot file loads");
    let text = std::fs::read_to_string(format!("{dir}passol-wheelie.ron")).expect("exists");
    let wheelie = draisine_sim::wheelie::WheelieParams::from_ron_str(&text).expect("parses");
    let got = check_wheelie_turn(&robot, &wheelie, 1f64.to_radians(), 1.0);
    let lift = lift_off_force(&WheelieModel::new(
        &draisine_sim::params::ModelParams::from_robot(&robot),
        &wheelie,
    ));
    if robot.limits.f_r_max.min(wheelie.rear_force_max_n) >= lift {
        assert!(got.is_ok(), "{got:?}");
    } else {
        let err = got.expect_err("the drive cannot lift the front");
        assert!(err.contains("rear wheel force"), "{err}");
    }
    // The U-turn is inside TESTED (through the sensors, docs/wheelie.md §5.1), a quarter
    // turn is not (the envelope's gap between the hop and the U-turn).
    assert!(check_wheelie_turn(&robot, &wheelie, 180f64.to_radians(), 1.0).is_ok());
    let err = check_wheelie_turn(&robot, &wheelie, 90f64.to_radians(), 1.0).expect_err("gap");
    assert!(err.contains("outside the tested envelope"), "{err}");
    let err = check_wheelie_turn(&robot, &wheelie, 200f64.to_radians(), 1.0).expect_err("no");
    assert!(err.contains("largest tested turn"), "{err}");
}
