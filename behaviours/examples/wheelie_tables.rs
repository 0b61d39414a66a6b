//! Measurement tables of the wheelie on the wheelie plant: what chose the lift, the hold,
//! the swing and the stick–slip ratchet turn of `docs/wheelie.md`. Prints, per table:
//! - `lift-rolls`: the lift from small initial rolls (docs/wheelie.md §4).
//! - `bias-weights`: the hold's wheel-rate and heading weights against an IMU roll bias,
//!   and the lift with each.
//! - `sequence-bias`: the sequence holding at rest 30 s under a 0.1° roll bias, once a
//!   second.
//! - `yaw-per-cycle`: a swing loop's yaw per cycle with the mass out (docs/wheelie.md).
//! - `hold-region`: the hold's roll region at rest within the drive (docs/wheelie.md §4).
//! - `turn-margin`: the turn after a small roll perturbation (docs/wheelie.md §4).
//! - `ratchet`: the ratchet turn over axis elevation, pulse speed and roll law
//!   (docs/wheelie.md §3.4).
//! - `pulse`: one pulse's yaw and roll against the axis elevation (docs/wheelie.md §3.4).
//!
//! `cargo run --release -p draisine-behaviours --example wheelie_tables [-- TABLE]`
//! (all tables without a name; the ratchet and turn tables take minutes).

#[allow(dead_code)]
#[path = "../tests/common/wheelie_hold.rs"]
mod hold_runs;
#[allow(dead_code)]
#[path = "../tests/common/wheelie_lift.rs"]
mod lift_runs;
#[allow(dead_code)]
#[path = "../tests/common/wheelie_pulse.rs"]
mod pulse_runs;
mod support;

use draisine_behaviours::wheelie::balance::{
    BalanceLaw, BalanceWeights, WheelieBalance, command_of,
};
use draisine_behaviours::wheelie::lqr::state_of;
use draisine_behaviours::wheelie::phases::{Phase, SequenceSettings, WheelieSequence};
use draisine_behaviours::wheelie::turn::{SwingLoop, yaw_per_cycle};
use draisine_engine::{Behaviour, Plant, Reference};
use draisine_sim::wheelie::model::{NU, join, q, split, u};
use draisine_sim::wheelie::{Contact, WheelieModel, WheeliePlant};
use hold_runs::*;
use lift_runs::*;
use pulse_runs::*;
use std::process::ExitCode;

fn main() -> ExitCode {
    support::run(&[
        (
            "lift-rolls",
            "the lift from small initial rolls (docs/wheelie.md §4)",
            lift_from_small_rolls,
        ),
        (
            "bias-weights",
            "the hold's wheel-rate and heading weights against an IMU roll bias, and the lift with each",
            bias_weight_search,
        ),
        (
            "sequence-bias",
            "the sequence holding at rest 30 s under a 0.1° roll bias, once a second",
            sequence_hold_with_bias,
        ),
        (
            "yaw-per-cycle",
            "a swing loop's yaw per cycle with the mass out (docs/wheelie.md)",
            yaw_per_cycle_table,
        ),
        (
            "hold-region",
            "the hold's roll region at rest within the drive (docs/wheelie.md §4)",
            the_hold_roll_region,
        ),
        (
            "turn-margin",
            "the turn after a small roll perturbation (docs/wheelie.md §4)",
            the_turn_after_a_roll_perturbation,
        ),
        (
            "ratchet",
            "the ratchet turn over axis elevation, pulse speed and roll law (docs/wheelie.md §3.4)",
            ratchet_table,
        ),
        (
            "pulse",
            "one pulse's yaw and roll against the axis elevation (docs/wheelie.md §3.4)",
            one_pulse_against_the_elevation,
        ),
    ])
}

/// The lift from small initial rolls (docs/wheelie.md §4).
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

/// The hold's wheel-rate and heading weights against an IMU roll bias, and the lift with each.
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

/// The sequence holding at rest 30 s under a 0.1° roll bias, once a second.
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

/// A swing loop's yaw per cycle with the mass out (docs/wheelie.md).
fn yaw_per_cycle_table() {
    // Loops about the levelled second axis (arm vertical, roll axis level at the top
    // of the loop): beta2 from beta2_0 - 2B .. beta2_0, so the axis tilts up to 2B.
    let m = mass_out();
    let level = WheelieBalance::levelled_beta2(&m);
    println!("levelled beta2 = {:.1}°", level.to_degrees());
    for (a, b) in [(0.1, 0.1), (0.2, 0.2), (0.3, 0.3), (0.4, 0.4), (0.5, 0.4)] {
        let sw = SwingLoop {
            beta_amp: a,
            beta2_amp: b,
            period_s: 4.0,
            beta2_0: level - 2.0 * b,
            sign: 1.0,
        };
        let y = yaw_per_cycle(&m, &sw, 400).expect("on the manifold");
        println!(
            "A = {a:.1} rad, B = {b:.1} rad: {:.2}° per cycle, {:.0} cycles for 180°",
            y.to_degrees(),
            (std::f64::consts::PI / y.abs()).ceil()
        );
    }
}

/// The hold's roll region at rest within the drive (docs/wheelie.md §4).
fn the_hold_roll_region() {
    for r0 in [0.25f64, 0.35, 0.5, 0.6, 0.7, 0.8, 1.0] {
        let (worst, _, roll) = hold_from(0.0, r0.to_radians(), 6.0, 0.0);
        println!(
            "roll0 {r0}°: largest roll {:.3}°, pitch error {:.3}°",
            roll.to_degrees(),
            worst.to_degrees()
        );
    }
}

/// The turn after a small roll perturbation (docs/wheelie.md §4).
fn the_turn_after_a_roll_perturbation() {
    // From the static wheelie with the roll off by a few hundredths of a degree, hold
    // 2 s, then turn towards 180° for 60 s: prints the heading reached or where it was
    // lost. The sequence tests start from exact symmetry; this says how much margin there is.
    use draisine_sim::wheelie::model::{join, q};
    let m = WheelieModel::nominal();
    let balance = WheelieBalance::nominal(m).expect("design");
    for roll0_deg in [0.02, 0.05, 0.1, 0.2] {
        let (mut q0, _) = m.static_wheelie(0.0, balance.beta2_0).expect("equilibrium");
        q0[q::ALPHA] += f64::to_radians(roll0_deg);
        let settings = SequenceSettings {
            turn_rad: std::f64::consts::PI,
            last_phase: Phase::Turn,
            ..SequenceSettings::default()
        };
        let mut seq = WheelieSequence::new(balance, settings).starting_at(Phase::Hold);
        let mut plant = WheeliePlant::new(
            m,
            join(&q0, &[0.0; 6]),
            draisine_sim::wheelie::Contact::RearOnly,
        );
        seq.reset(&plant.observe());
        let mut lost = None;
        for _ in 0..60_000 {
            let obs = plant.observe();
            if obs.alpha.abs() > 10f64.to_radians() || obs.front_contact {
                lost = Some(obs.t_s);
                break;
            }
            let c = seq.update(&obs, &Reference::default(), 1e-3);
            plant.actuate(&c);
            plant.advance(1e-3).expect("advances");
        }
        println!(
            "roll {roll0_deg}°: heading {:.1}° after {:.1} s, {} pulses, {}",
            plant.observe().theta.to_degrees(),
            plant.t_s(),
            seq.pulses(),
            lost.map_or("held".to_string(), |t| format!("lost at {t:.1} s"))
        );
    }
}

/// The ratchet turn over axis elevation, pulse speed and roll law (docs/wheelie.md §3.4).
fn ratchet_table() {
    println!(
        "| e | design | beta' weight | omega_p | tau_slow | roll law in slip | heading after | pulses | roll | pitch | wheel | power |"
    );
    for (elev_deg, yaw_held, bw, omega_p, tau_slow, freeze) in [
        (60.0, false, 30.0, 6.0, 2.0, false),
        (60.0, false, 30.0, 10.0, 2.0, false),
        (60.0, false, 30.0, 15.0, 2.0, false),
        (60.0, false, 30.0, 20.0, 2.0, false),
        (60.0, true, 30.0, 10.0, 2.0, false),
        (75.0, true, 30.0, 10.0, 2.0, false),
        (90.0, false, 30.0, 10.0, 2.0, false),
        (104.0, true, 30.0, 10.0, 2.0, false),
        (120.0, true, 30.0, 8.0, 1.5, false),
        (120.0, true, 30.0, 8.0, 2.0, false),
        (120.0, true, 30.0, 10.0, 1.5, false),
        (120.0, true, 30.0, 10.0, 2.5, false),
        (120.0, true, 10.0, 6.0, 1.5, false),
        (113.0, true, 30.0, 5.0, 2.0, true),
        (113.0, true, 30.0, 3.0, 2.0, true),
        (116.0, true, 30.0, 3.0, 2.0, true),
    ] {
        let r = ratchet(
            f64::to_radians(elev_deg),
            yaw_held,
            bw,
            omega_p,
            tau_slow,
            60.0,
            freeze,
        );
        println!(
            "| {elev_deg}° | {} | {bw} | {omega_p} | {tau_slow} | {} | {:.1}° in {:.1} s{} | {} | {:.2}° | {:.2}° | {:.1} rad/s | {:.0} W |",
            if yaw_held { "stuck" } else { "free" },
            if freeze { "off" } else { "on" },
            r.heading_deg,
            r.t_s,
            if r.lost { " (roll lost)" } else { "" },
            r.pulses,
            r.roll_deg,
            r.pitch_deg,
            r.wheel_rad_s,
            r.power_w
        );
    }
}

/// One pulse's yaw and roll against the axis elevation (docs/wheelie.md §3.4).
fn one_pulse_against_the_elevation() {
    // One swing to 5 rad/s at full torque, then the wheel free until the frame stops
    // yawing; the pitch law running, no roll feedback. Prints the yaw gained and the roll
    // state left: the pulse is roll-neutral near e = 92-100° (roll rate and roll angle
    // cross zero there), where the stuck tyre's roll authority also vanishes (the
    // wheel's torque is then about the vertical).
    let m = WheelieModel::nominal();
    let clamp = WheelieBalance::nominal(m).expect("design");
    for e_deg in [60.0, 75.0, 90.0, 95.0, 100.0, 105.0, 113.0, 120.0] {
        let (q0, w0) = m
            .static_wheelie(
                0.0,
                WheelieBalance::tilted_beta2(&m, f64::to_radians(e_deg)),
            )
            .expect("equilibrium");
        let mut weights = BalanceWeights::WHEELIE;
        weights.state[4] = f64::INFINITY;
        weights.state[10] = f64::INFINITY;
        let law = BalanceLaw::design_yaw_held(&m, q0, w0, &weights).expect("design");
        let (o, t_coast) = one_pulse(&m, &clamp, &law, 5.0);
        println!(
            "e {e_deg}°: yaw {:.2}°, roll {:.3}°, roll rate {:.3}°/s after a {:.2} s coast",
            o.theta.to_degrees(),
            o.alpha.to_degrees(),
            o.alpha_dot.to_degrees(),
            t_coast
        );
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Stage {
    Swing,
    Coast,
    Slow,
    Done,
}

/// What one ratchet run showed.
#[derive(Debug)]
struct Ratchet {
    heading_deg: f64,
    t_s: f64,
    pulses: usize,
    roll_deg: f64,
    pitch_deg: f64,
    wheel_rad_s: f64,
    power_w: f64,
    lost: bool,
}

/// Pulses towards 180° for at most `seconds`, with the roll axis `elev` rad above the
/// horizontal, the law designed with the tyre stuck (`yaw_held`) or yaw free, the
/// balancer wheel's rate weighted by `beta_rate_weight` rad/s (Bryson), `tau_b` by 40 N·m.
/// `freeze`: no roll feedback through the wheel while the tyre slips (swing and coast),
/// and in the stuck phases the wheel's torque kept below the breakaway's yaw share.
fn ratchet(
    elev: f64,
    yaw_held: bool,
    beta_rate_weight: f64,
    omega_p: f64,
    tau_slow: f64,
    seconds: f64,
    freeze: bool,
) -> Ratchet {
    let target = std::f64::consts::PI;
    let m = WheelieModel::nominal();
    let clamp = WheelieBalance::nominal(m).expect("design");
    let (q0, w0) = m
        .static_wheelie(0.0, WheelieBalance::tilted_beta2(&m, elev))
        .expect("equilibrium");
    // No heading or yaw-rate weight: the tyre holds the heading between pulses.
    let mut weights = BalanceWeights::WHEELIE;
    weights.state[4] = f64::INFINITY;
    weights.state[10] = f64::INFINITY;
    weights.state[8] = beta_rate_weight;
    weights.input[1] = 40.0;
    let law = if yaw_held {
        BalanceLaw::design_yaw_held(&m, q0, w0, &weights)
    } else {
        BalanceLaw::design(&m, Contact::RearOnly, q0, w0, &weights)
    }
    .expect("design");
    let mm = m.mass_matrix(&q0);
    // The wheel's inertia about its axis with the frame held, and the sense of beta'
    // that yaws the frame positive (H_z = 0: theta' = -(M_theta,beta / M_theta,theta) beta').
    let j = mm[(u::BETA, u::BETA)];
    let dir = -mm[(u::THETA, u::BETA)].signum();
    let mut plant = WheeliePlant::new(m, join(&q0, &[0.0; 6]), Contact::RearOnly);
    let (mut stage, mut w_ref, mut t_in, mut last_theta) = (Stage::Swing, 0.0, 0.0, 0.0);
    let mut r = Ratchet {
        heading_deg: 0.0,
        t_s: 0.0,
        pulses: 0,
        roll_deg: 0.0,
        pitch_deg: 0.0,
        wheel_rad_s: 0.0,
        power_w: 0.0,
        lost: false,
    };
    let dt = 1e-3;
    for _ in 0..(seconds / dt) as usize {
        let obs = plant.observe();
        if obs.front_contact || obs.alpha.abs() > 0.3 {
            r.lost = true;
            break;
        }
        let yaw_rate = (obs.theta - last_theta) / dt;
        last_theta = obs.theta;
        r.roll_deg = r.roll_deg.max(obs.alpha.abs().to_degrees());
        r.pitch_deg = r.pitch_deg.max((obs.pitch - q0[q::PSI]).abs().to_degrees());
        r.wheel_rad_s = r.wheel_rad_s.max(obs.beta_dot.abs());
        let (qv, uv) = split(plant.state());
        let mut q_ref = q0;
        q_ref[q::THETA] = obs.theta;
        let mut u_ref = [0.0; 6];
        u_ref[u::THETA] = uv[u::THETA];
        t_in += dt;
        let mut ff = 0.0;
        let s = (target - obs.theta).signum();
        match stage {
            Stage::Swing => {
                let goal = s * dir * omega_p;
                u_ref[u::BETA] = obs.beta_dot;
                ff = 80.0 * goal.signum();
                if (obs.beta_dot - goal) * goal.signum() >= 0.0 {
                    stage = Stage::Coast;
                    t_in = 0.0;
                    w_ref = obs.beta_dot;
                    r.pulses += 1;
                }
            }
            Stage::Coast => {
                u_ref[u::BETA] = w_ref;
                if t_in > 0.05 && yaw_rate.abs() < 0.02 {
                    stage = Stage::Slow;
                }
            }
            Stage::Slow => {
                let step = tau_slow / j * dt;
                if w_ref.abs() <= step {
                    w_ref = 0.0;
                } else {
                    w_ref -= step * w_ref.signum();
                    ff = -tau_slow * w_ref.signum();
                }
                u_ref[u::BETA] = w_ref;
                if w_ref == 0.0 && obs.beta_dot.abs() < 0.5 {
                    stage = if (target - obs.theta).abs() < 2f64.to_radians() {
                        Stage::Done
                    } else {
                        Stage::Swing
                    };
                }
            }
            Stage::Done => break,
        }
        let mut w = law.command(&state_of(&qv, &uv), &state_of(&q_ref, &u_ref), &w0);
        w.tau_b += ff;
        if freeze {
            match stage {
                // Slipping: the wheel's torque is the pulse's alone (full in the swing,
                // none in the coast), no roll feedback through it.
                Stage::Swing | Stage::Coast => w.tau_b = ff,
                // Stuck: the roll law, its torque kept below the breakaway's yaw share.
                _ => {
                    let lim = 0.9 * m.scrub_torque_max_nm / elev.sin();
                    w.tau_b = w.tau_b.clamp(-lim, lim);
                }
            }
        }
        plant.actuate(&command_of(clamp.clamp(w)));
        plant.advance(dt).expect("advances");
        let (tb, _) = plant.balancer_torques_nm();
        r.power_w = r.power_w.max((tb * plant.state()[8 + u::BETA]).abs());
    }
    let end = plant.observe();
    r.heading_deg = end.theta.to_degrees();
    r.t_s = end.t_s;
    r
}
