//! The lift (issue 7, docs/wheelie.md §4): at the end of a straight at 1 m/s the front
//! wheel lifts and the wheelie is caught near its equilibrium pitch without overshoot
//! or run-away speed, also from a small initial roll (the sensors' errors are tenths of
//! a degree: the robot file's IMU bias 0.1°).

use draisine_behaviours::wheelie::balance::WheelieBalance;
use draisine_behaviours::wheelie::phases::{Phase, SequenceSettings, WheelieSequence};
use draisine_engine::{Behaviour, Plant, Reference};
use draisine_sim::wheelie::model::{NQ, NU, join, q, u};
use draisine_sim::wheelie::{Contact, WheelieModel, WheeliePlant};

/// What one lift showed.
#[derive(Debug)]
struct Lift {
    /// Largest pitch, rad.
    max_pitch: f64,
    /// Largest |rear wheel speed|, m/s.
    max_speed: f64,
    /// Largest |roll|, rad.
    max_roll: f64,
    /// Largest |balancer wheel rate|, rad/s.
    max_beta_rate: f64,
    /// The phase at the end.
    end_phase: Phase,
    /// |roll| at the end, rad.
    end_roll: f64,
    /// Pitch error at the end, rad.
    end_pitch_err: f64,
    /// The robot fell (roll beyond 10° or the pitch beyond recovery).
    fell: bool,
}

/// Lift at the end of a straight at 1 m/s with the roll `roll0` rad and hold for
/// `seconds` (no turn asked for; the sequence holds `hold_s`).
fn lift(roll0: f64, seconds: f64) -> Lift {
    let m = WheelieModel::nominal();
    lift_with(WheelieBalance::nominal(m).expect("design"), roll0, seconds)
}

fn lift_with(balance: WheelieBalance, roll0: f64, seconds: f64) -> Lift {
    let m = balance.model;
    let settings = SequenceSettings {
        hold_s: seconds,
        last_phase: Phase::Hold,
        ..SequenceSettings::default()
    };
    let mut seq = WheelieSequence::new(balance, settings);
    let pitch_ref = seq.pitch_ref();
    let mut qv = [0.0; NQ];
    qv[q::ALPHA] = roll0;
    let mut uv = [0.0; NU];
    uv[u::PHI] = 1.0 / m.consts.r;
    let mut plant = WheeliePlant::new(m, join(&qv, &uv), Contact::BothWheels);
    seq.reset(&plant.observe());
    let reference = Reference::default();
    let dt = 1e-3;
    let mut r = Lift {
        max_pitch: 0.0,
        max_speed: 0.0,
        max_roll: 0.0,
        max_beta_rate: 0.0,
        end_phase: Phase::Lift,
        end_roll: 0.0,
        end_pitch_err: 0.0,
        fell: false,
    };
    for _ in 0..(seconds / dt) as usize {
        let obs = plant.observe();
        r.max_pitch = r.max_pitch.max(obs.pitch);
        r.max_speed = r.max_speed.max(obs.v_r.abs());
        r.max_roll = r.max_roll.max(obs.alpha.abs());
        r.max_beta_rate = r.max_beta_rate.max(obs.beta_dot.abs());
        if obs.alpha.abs() > 10f64.to_radians()
            || (obs.pitch - pitch_ref).abs() > 0.5 && seq.phase() == Phase::Hold
        {
            r.fell = true;
            break;
        }
        let c = seq.update(&obs, &reference, dt);
        plant.actuate(&c);
        plant.advance(dt).expect("advances");
    }
    let obs = plant.observe();
    r.end_phase = seq.phase();
    r.end_roll = obs.alpha.abs();
    r.end_pitch_err = (obs.pitch - pitch_ref).abs();
    r
}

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
#[ignore = "measurement (docs/wheelie.md §4): the lift from small initial rolls"]
fn lift_from_small_rolls() {
    for roll0_deg in [0.0, 0.01, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 1.0, 2.0] {
        let r = lift(f64::to_radians(roll0_deg), 20.0);
        println!(
            "roll0 {roll0_deg}°: max pitch {:.2}°, max speed {:.2} m/s, max roll {:.3}°, \
             wheel {:.1} rad/s, end {:?} roll {:.3}° pitch err {:.3}°{}",
            r.max_pitch.to_degrees(),
            r.max_speed,
            r.max_roll.to_degrees(),
            r.max_beta_rate,
            r.end_phase,
            r.end_roll.to_degrees(),
            r.end_pitch_err.to_degrees(),
            if r.fell { " FELL" } else { "" }
        );
    }
}

/// The hold at rest for `seconds` with the roll observed `bias` rad off: the largest
/// |roll|, the largest and the last |balancer wheel rate|, and whether it was lost.
fn hold_with_bias(balance: WheelieBalance, bias: f64, seconds: f64) -> (f64, f64, f64, bool) {
    let m = balance.model;
    let (q0, _) = m.static_wheelie(0.0, balance.beta2_0).expect("equilibrium");
    let mut plant = WheeliePlant::new(m, join(&q0, &[0.0; NU]), Contact::RearOnly);
    let mut hold = draisine_behaviours::wheelie::hold::WheelieHold::new(balance);
    hold.reset(&plant.observe());
    let (mut roll, mut wheel) = (0.0f64, 0.0f64);
    for _ in 0..(seconds / 1e-3) as usize {
        let mut obs = plant.observe();
        roll = roll.max(obs.alpha.abs());
        wheel = wheel.max(obs.beta_dot.abs());
        if obs.alpha.abs() > 10f64.to_radians() {
            return (roll, wheel, obs.beta_dot.abs(), true);
        }
        obs.alpha += bias;
        let c = hold.update(&obs, &Reference::default(), 1e-3);
        plant.actuate(&c);
        plant.advance(1e-3).expect("advances");
    }
    (roll, wheel, plant.observe().beta_dot.abs(), false)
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

#[test]
#[ignore = "search"]
fn bias_weight_search() {
    use draisine_behaviours::wheelie::balance::{BalanceWeights, ROLL_AXIS_ELEVATION_RAD};
    let m = WheelieModel::nominal();
    let b2 = WheelieBalance::tilted_beta2(&m, ROLL_AXIS_ELEVATION_RAD);
    for (wb, th, tb) in [
        (2.0, 1.0, 20.0),
        (2.0, f64::INFINITY, 20.0),
        (1.0, f64::INFINITY, 20.0),
        (3.0, f64::INFINITY, 20.0),
    ] {
        let mut w = BalanceWeights::WHEELIE;
        w.state[8] = wb;
        w.state[10] = th;
        w.input[1] = tb;
        let Ok(bal) = WheelieBalance::with_weights(m, b2, &BalanceWeights::WHEELIE, &w) else {
            println!("{wb} {th} {tb}: no design");
            continue;
        };
        let k = bal.law_at_speed(0.0).k;
        print!(
            "beta' {wb} theta {th} tau_b {tb}: K_alpha {:.0} K_beta' {:.2} |",
            k[(1, 0)],
            k[(1, 8)]
        );
        for b in [0.1f64, 0.2, 0.3] {
            let (roll, wheel, last, lost) = hold_with_bias(bal, b.to_radians(), 30.0);
            print!(
                " bias {b}°: roll {:.3}° wheel {:.1}/{:.1}{}",
                roll.to_degrees(),
                wheel,
                last,
                if lost { " LOST" } else { "" }
            );
        }
        let mut lifted = String::new();
        for r0 in [0.1f64, 0.3, 0.5] {
            let l = lift_with(bal, r0.to_radians(), 12.0);
            lifted += &format!(" lift {r0}°: {}", if l.fell { "FELL" } else { "ok" });
        }
        println!(" |{lifted}");
    }
}

#[test]
#[ignore = "measurement"]
fn sequence_hold_with_bias() {
    let m = WheelieModel::nominal();
    let balance = WheelieBalance::nominal(m).expect("design");
    let bias = 0.1f64.to_radians();
    let settings = SequenceSettings {
        hold_s: 100.0,
        last_phase: Phase::Hold,
        ..SequenceSettings::default()
    };
    let mut seq = WheelieSequence::new(balance, settings).starting_at(Phase::Hold);
    let (q0, _) = m.static_wheelie(0.0, balance.beta2_0).expect("equilibrium");
    let mut plant = WheeliePlant::new(m, join(&q0, &[0.0; NU]), Contact::RearOnly);
    seq.reset(&plant.observe());
    for k in 0..30_000 {
        let mut obs = plant.observe();
        if k % 1000 == 0 {
            println!(
                "t {:.0} roll {:.3}° wheel {:.2} offset {:.3}° theta {:.2}°",
                obs.t_s,
                obs.alpha.to_degrees(),
                obs.beta_dot,
                seq.roll_offset().to_degrees(),
                obs.theta.to_degrees()
            );
        }
        obs.alpha += bias;
        let c = seq.update(&obs, &Reference::default(), 1e-3);
        plant.actuate(&c);
        plant.advance(1e-3).expect("advances");
    }
}
