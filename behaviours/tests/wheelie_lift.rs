//! The lift (issue 7, docs/wheelie.md §4): at the end of a straight at 1 m/s the front
//! wheel lifts and the wheelie is caught near its equilibrium pitch without overshoot
//! or run-away speed, also from a small initial roll (the sensors' errors are tenths of
//! a degree: the robot file's IMU bias 0.1°).

use draisine_behaviours::wheelie::balance::WheelieBalance;
use draisine_behaviours::wheelie::phases::Phase;
use draisine_sim::wheelie::WheelieModel;

#[allow(dead_code)]
#[path = "common/wheelie_lift.rs"]
mod lift_runs;
use lift_runs::*;

#[test]
fn the_lift_arrives_without_overshoot_from_small_rolls() {
    // The wheelie pitch with the mass at the centre: 54.3° (docs/wheelie.md §1). The
    // earlier lift (480 N held until the pitch was near it) overshot to 86° at 9.9 m/s
    // and fell from 0.01° of roll (§5). The robot file's IMU bias is 0.1°; 0.3° is the
    // largest roll measured to be caught (§4).
    for roll0_deg in [0.0, 0.1, 0.3] {
        let r = lift(f64::to_radians(roll0_deg), 12.0);
        println!("roll0 {roll0_deg}°: {r:?}");
        assert!(!r.fell, "fell from {roll0_deg}°");
        assert_eq!(r.end_phase, Phase::Hold);
        // The coast reaches 54.3° with the rate near zero; the braking from the lift's
        // speed (1.5 m/s² a leans the frame back by about atan(a/g) ≈ 9°, with the
        // transient 12.4° measured) is all the pitch beyond it.
        assert!(
            r.max_pitch < 68f64.to_radians(),
            "{}",
            r.max_pitch.to_degrees()
        );
        // 0.73 s of push at 480 N on 61.6 kg from 1 m/s: 6.7 m/s, plus the coast's
        // roll-out (7.5 m/s measured); the old lift reached 9.9 m/s.
        assert!(r.max_speed < 8.0, "{}", r.max_speed);
        assert!(
            r.end_roll < 0.05f64.to_radians(),
            "{}",
            r.end_roll.to_degrees()
        );
        assert!(r.end_pitch_err < 1f64.to_radians());
        assert!(
            r.max_beta_rate < 26.0,
            "the drive's no-load speed is 25 rad/s"
        );
    }
}

#[test]
fn the_hold_at_rest_finds_the_balance_under_an_imu_roll_bias() {
    // The robot file's IMU roll bias is 0.1° (passol.ron). With the wheel's rate fed
    // back (`BalanceWeights::WHEELIE_REST`) the law leans by the bias and the wheel
    // settles at a steady rate (the sequence's wheel-speed loop then removes it); without it (the earlier law) the wheel ran
    // to its 25 rad/s no-load speed and the roll was lost (measured: `bias_weight_search`).
    let m = WheelieModel::nominal();
    let balance = WheelieBalance::nominal(m).expect("design");
    for (bias_deg, wheel_max) in [(0.1f64, 10.0), (0.3, 22.0)] {
        let (roll, wheel, last, lost) = hold_with_bias(balance, bias_deg.to_radians(), 30.0);
        println!(
            "bias {bias_deg}°: roll {:.3}°, wheel {wheel:.1} rad/s, last {last:.1}",
            roll.to_degrees()
        );
        assert!(!lost, "bias {bias_deg}°");
        // The true roll stays within the bias (it leans towards the true balance point).
        assert!(roll < bias_deg.to_radians(), "{}", roll.to_degrees());
        // Measured 8.0 and 18.5 rad/s; the drive's no-load speed is 25 rad/s.
        assert!(wheel < wheel_max, "{wheel}");
    }
}
