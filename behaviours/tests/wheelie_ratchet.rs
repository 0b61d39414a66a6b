//! The stick–slip ratchet turn (docs/wheelie.md §3.4): what one pulse does, the state
//! machine of `StickSlipTurn`, and (ignored, printing tables) the measurements that chose
//! the turn's roll-axis elevation (113°), the pulse speed and the roll law.
//!
//! One pulse: the balancer wheel spun fast to `omega_p` (full torque, the frame's yaw
//! torque `tau sin(e)` far above the scrub: the tyre breaks loose), the frame coasts
//! against the kinetic scrub until its yaw rate is below 0.02 rad/s, then the wheel is
//! spun down slowly (`tau_slow`, its yaw part `tau_slow sin(e)` below the kinetic
//! torque: the tyre sticks). Pulses repeat towards the heading target. In the table's
//! harness the roll and pitch are held by an LQR designed either with yaw free or with
//! the tyre stuck, with no heading feedback; the wheel's speed reference is the pulse's.

use draisine_behaviours::wheelie::balance::{
    BalanceLaw, BalanceWeights, WheelieBalance, command_of,
};
use draisine_behaviours::wheelie::lqr::state_of;
use draisine_engine::Plant;
use draisine_sim::wheelie::model::{join, q, split, u};
use draisine_sim::wheelie::{Contact, WheelieModel, WheeliePlant};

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

#[test]
#[ignore = "measurement (docs/wheelie.md §3.4): prints the ratchet table"]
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

/// One pulse from the static wheelie of `law`: the wheel spun up at full torque to
/// `omega_p`, then free until the frame stops yawing (after at least 50 ms of coast); the
/// pitch law of `law` running, no roll feedback. Returns the final observation and the
/// coast's length, s.
fn one_pulse(
    m: &WheelieModel,
    clamp: &WheelieBalance,
    law: &BalanceLaw,
    omega_p: f64,
) -> (draisine_engine::Observation, f64) {
    let (q0, w0) = (law.q0, law.w0);
    let mut plant = WheeliePlant::new(*m, join(&q0, &[0.0; 6]), Contact::RearOnly);
    let (mut coasting, mut t_coast) = (false, 0.0);
    for _ in 0..3000 {
        let obs = plant.observe();
        let (qv, uv) = split(plant.state());
        let mut q_ref = q0;
        q_ref[q::THETA] = obs.theta;
        let mut u_ref = [0.0; 6];
        u_ref[u::THETA] = uv[u::THETA];
        u_ref[u::BETA] = uv[u::BETA];
        let mut w = law.command(&state_of(&qv, &uv), &state_of(&q_ref, &u_ref), &w0);
        w.tau_b = if coasting { 0.0 } else { 80.0 };
        coasting |= obs.beta_dot.abs() > omega_p;
        plant.actuate(&command_of(clamp.clamp(w)));
        plant.advance(1e-3).expect("advances");
        if coasting {
            t_coast += 1e-3;
            if t_coast > 0.05 && plant.state()[8 + u::THETA].abs() < 1e-3 {
                break;
            }
        }
    }
    (plant.observe(), t_coast)
}

#[test]
#[ignore = "measurement (docs/wheelie.md §3.4): one pulse's yaw and roll against the axis elevation"]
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
