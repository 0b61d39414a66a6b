//! One stick–slip pulse of the ratchet turn from the static wheelie: shared by
//! `tests/wheelie_ratchet.rs` and `examples/wheelie_tables.rs`.

use draisine_behaviours::wheelie::balance::{BalanceLaw, WheelieBalance, command_of};
use draisine_behaviours::wheelie::lqr::state_of;
use draisine_engine::Plant;
use draisine_sim::wheelie::model::{join, q, split, u};
use draisine_sim::wheelie::{Contact, WheelieModel, WheeliePlant};

/// One pulse from the static wheelie of `law`: the wheel spun up at full torque to
/// `omega_p`, then free until the frame stops yawing (after at least 50 ms of coast); the
/// pitch law of `law` running, no roll feedback. Returns the final observation and the
/// coast's length, s.
pub fn one_pulse(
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
