//! [`WheelieHold`]: the wheelie balance as an engine [`Behaviour`].
//!
//! Holds the robot on its rear wheel at the static wheelie with the balancer's second
//! axis at `beta2_0`, at the reference's speed, through [`WheelieBalance`]'s hold law
//! scheduled on the rear wheel's speed ([`WheelieBalance::law_at_speed`]). The sequence
//! ([`super::phases::WheelieSequence`]) runs it in its `Lift` and `Hold` phases.

use draisine_engine::{Behaviour, BehaviourStatus, Channels, Command, Observation, Reference};
use draisine_sim::wheelie::model::{NQ, NU, q, u};

use super::balance::{WHEELIE_CHANNELS, WheelieBalance, command_of};
use super::lqr::state_of;

/// The wheelie hold behaviour.
#[derive(Debug, Clone)]
pub struct WheelieHold {
    balance: WheelieBalance,
    last_theta: Option<f64>,
    yaw_rate: f64,
    heading: f64,
}

impl WheelieHold {
    /// A hold around `balance`'s nominal wheelie.
    pub fn new(balance: WheelieBalance) -> Self {
        WheelieHold {
            balance,
            last_theta: None,
            yaw_rate: 0.0,
            heading: 0.0,
        }
    }

    /// The configuration and speeds of the plant model seen in an observation. The
    /// observation has no yaw rate: it is the difference of successive yaws.
    pub fn model_state(&self, obs: &Observation) -> ([f64; NQ], [f64; NU]) {
        let mut qv = [0.0; NQ];
        qv[q::X] = obs.x;
        qv[q::Y] = obs.y;
        qv[q::THETA] = obs.theta;
        qv[q::ALPHA] = obs.alpha;
        qv[q::PSI] = obs.pitch;
        qv[q::BETA] = obs.beta;
        qv[q::BETA2] = obs.beta2;
        let mut uv = [0.0; NU];
        uv[u::THETA] = self.yaw_rate;
        uv[u::ALPHA] = obs.alpha_dot;
        uv[u::PSI] = obs.pitch_dot;
        uv[u::PHI] = obs.v_r / self.balance.model.consts.r;
        uv[u::BETA] = obs.beta_dot;
        uv[u::BETA2] = obs.beta2_dot;
        (qv, uv)
    }
}

impl WheelieHold {
    /// The yaw rate estimate (the difference of the last two headings), rad/s.
    pub fn yaw_rate(&self) -> f64 {
        self.yaw_rate
    }

    /// One step of the hold towards the static wheelie with the second axis at `beta2`
    /// moving at `beta2_dot` (the pitch follows the equilibrium manifold), at `speed`,
    /// with the heading at `heading.0` turning at `heading.1` rad/s.
    pub fn update_towards(
        &mut self,
        observation: &Observation,
        speed: f64,
        beta2: f64,
        beta2_dot: f64,
        heading: (f64, f64),
        dt: f64,
    ) -> Command {
        if let Some(prev) = self.last_theta
            && dt > 0.0
        {
            self.yaw_rate = (observation.theta - prev) / dt;
        }
        self.last_theta = Some(observation.theta);
        let (qv, uv) = self.model_state(observation);
        let z = state_of(&qv, &uv);
        let Some(r) = self
            .balance
            .reference(0.0, beta2, 0.0, beta2_dot, speed, heading.0, heading.1)
        else {
            return Command::default();
        };
        let law = self.balance.law_at_speed(observation.v_r);
        command_of(self.balance.clamp(law.command(&z, &r.z, &r.w_ff)))
    }
}

impl Behaviour for WheelieHold {
    fn name(&self) -> &str {
        "wheelie_hold"
    }

    fn drives(&self) -> Channels {
        WHEELIE_CHANNELS
    }

    fn reset(&mut self, observation: &Observation) {
        self.last_theta = Some(observation.theta);
        self.yaw_rate = 0.0;
        self.heading = observation.theta;
    }

    fn update(&mut self, observation: &Observation, reference: &Reference, dt: f64) -> Command {
        let beta2 = self.balance.beta2_0;
        let heading = (self.heading, 0.0);
        self.update_towards(observation, reference.speed, beta2, 0.0, heading, dt)
    }

    fn status(&self) -> BehaviourStatus {
        BehaviourStatus::default()
    }
}
