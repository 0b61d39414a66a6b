//! The stick–slip ratchet turn, measured (docs/wheelie.md §3.3): what it gives on the
//! wheelie plant with the balancer drive's limits and the tyre's stick phase. Not a
//! behaviour: the measurement that decided against it (`--ignored`, prints the table).
//!
//! One pulse: the balancer wheel spun fast to `omega_p` (full torque, the frame's yaw
//! torque `tau sin(e)` far above the scrub: the tyre breaks loose), the frame coasts
//! against the kinetic scrub until its yaw rate is below 0.02 rad/s, then the wheel is
//! spun down slowly (`tau_slow`, its yaw part `tau_slow sin(e)` below the kinetic
//! torque: the tyre sticks). Pulses repeat towards the heading target. The roll and
//! pitch are held by an LQR designed either with yaw free or with the tyre stuck, with no
//! heading feedback; the wheel's speed reference is the pulse's.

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
fn ratchet(
    elev: f64,
    yaw_held: bool,
    beta_rate_weight: f64,
    omega_p: f64,
    tau_slow: f64,
    seconds: f64,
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
#[ignore = "measurement (docs/wheelie.md §3.3): prints the ratchet table"]
fn ratchet_table() {
    println!(
        "| e | design | beta' weight | omega_p | tau_slow | heading after | pulses | roll | pitch | wheel | power |"
    );
    for (elev_deg, yaw_held, bw, omega_p, tau_slow) in [
        (60.0, false, 30.0, 6.0, 2.0),
        (60.0, false, 30.0, 10.0, 2.0),
        (60.0, false, 30.0, 15.0, 2.0),
        (60.0, false, 30.0, 20.0, 2.0),
        (60.0, true, 30.0, 10.0, 2.0),
        (75.0, true, 30.0, 10.0, 2.0),
        (90.0, false, 30.0, 10.0, 2.0),
        (104.0, true, 30.0, 10.0, 2.0),
        (120.0, true, 30.0, 8.0, 1.5),
        (120.0, true, 30.0, 8.0, 2.0),
        (120.0, true, 30.0, 10.0, 1.5),
        (120.0, true, 30.0, 10.0, 2.5),
        (120.0, true, 10.0, 6.0, 1.5),
    ] {
        let r = ratchet(
            f64::to_radians(elev_deg),
            yaw_held,
            bw,
            omega_p,
            tau_slow,
            60.0,
        );
        println!(
            "| {elev_deg}° | {} | {bw} | {omega_p} | {tau_slow} | {:.1}° in {:.1} s{} | {} | {:.2}° | {:.2}° | {:.1} rad/s | {:.0} W |",
            if yaw_held { "stuck" } else { "free" },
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
