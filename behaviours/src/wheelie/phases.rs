//! [`WheelieSequence`]: the wheelie's phases as one engine behaviour.
//!
//! `Lift → Hold → Turn → SetDown → Land → RideOn`, with the events the engine's guards
//! read (`front_wheel_lifted`, `landed`: from [`Observation::front_contact`]) and the
//! failsafes. The engine's three modes of a `WheelieTurn` step each run part of it
//! ([`SequenceSettings::last_phase`], [`WheelieSequence::starting_at`]; the registry
//! builds them). `docs/wheelie.md` §4 says what works: the turn on the spot does, the
//! whole sequence with a turn does not yet (the balancer wheel still spins at the
//! set-down).
//!
//! - `Lift`: the wheelie law from the first tick, its rear wheel force bounded a little
//!   above the lift-off force (456 N); ends when the pitch is within 3° of the
//!   reference and settled.
//! - `Hold`: the same law, the heading held; ends after `hold_s` once the wheel is
//!   slow and the pitch within 1° (→ `Turn`), or after `hold_s` with no turn asked for,
//!   or after `hold_timeout_s` (→ `SetDown`).
//! - `Turn`: the heading reference ramps to the target at `turn_rate_rad_s`; the same
//!   law tracks it through the balancer wheel's yaw reaction (the roll axis tilted 60°);
//!   ends when the heading has settled within `heading_tolerance_rad`.
//! - `SetDown`: still balanced, the second axis moves to 0 (arm square to the frame, so
//!   upright once the frame is down); then a short backward push of the rear wheel
//!   starts the fall forward, the wheel is free and the second axis is held at 0 until
//!   the front lands.
//! - `Land`: the plastic impact (the plant's); `RideOn` starts on the next tick.
//! - `RideOn`: the both-wheels law at the reference speed, the second axis brought back
//!   to 0 along a ramp so that its torque does not saturate.
//!
//! Failsafes: pitch more than [`SequenceSettings::pitch_recovery_rad`] from the
//! reference in `Hold` or `Turn` → `SetDown`; roll beyond
//! [`SequenceSettings::roll_limit_rad`] sets [`WheelieSequence::roll_failed`] for the
//! mission's failsafe (the mission's own roll guard acts on the same observation).

use draisine_engine::{Behaviour, BehaviourStatus, Channels, Command, Observation, Reference};
use draisine_sim::wheelie::Inputs;
use draisine_sim::wheelie::model::u;

use super::balance::{WHEELIE_CHANNELS, WheelieBalance, command_of};
use super::hold::WheelieHold;
use super::lqr::state_of;

/// The phase of the sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Phase {
    /// Lifting the front wheel.
    Lift,
    /// Holding the wheelie (the pitch caught, the heading held).
    Hold,
    /// Turning: the heading reference ramps to the target at the turn rate; ends when
    /// the heading has settled within [`SequenceSettings::heading_tolerance_rad`].
    Turn,
    /// Letting the front wheel down.
    SetDown,
    /// The front wheel has touched down this tick.
    Land,
    /// Riding on both wheels.
    RideOn,
}

/// Settings of the sequence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SequenceSettings {
    /// Time in `Hold` before setting down, s.
    pub hold_s: f64,
    /// Pitch error beyond which the wheelie cannot be recovered, rad (→ `SetDown`).
    pub pitch_recovery_rad: f64,
    /// Roll beyond which the mission's failsafe must act, rad.
    pub roll_limit_rad: f64,
    /// Rear wheel force of the push that starts the set-down, N (negative: backward).
    pub set_down_push_n: f64,
    /// Duration of that push, s.
    pub set_down_push_s: f64,
    /// Time over which the second axis returns to 0 after landing, s.
    pub beta2_return_s: f64,
    /// Time to bring the second axis to 0 before the fall, s.
    pub set_down_prepare_s: f64,
    /// Pitch rate below which the lifted wheelie counts as caught, rad/s.
    pub settled_rate_rad_s: f64,
    /// Rear wheel force bound while lifting, N: a little above the lift-off force
    /// (456 N), so the robot does not shoot forward.
    pub lift_force_n: f64,
    /// Heading change of the turn, rad, signed (positive: to the left, counter-clockwise
    /// seen from above, as `theta`). 0: no turn, the sequence holds for `hold_s`.
    pub turn_rad: f64,
    /// Longest hold waiting for the turn to be able to start, s (then `SetDown`).
    pub hold_timeout_s: f64,
    /// The turn starts once the rear wheel is slower than this, m/s (the law is
    /// designed at rest; the lift leaves the robot rolling, and the hold brakes it).
    pub turn_start_speed_m_s: f64,
    /// Rate of the heading reference during the turn, rad/s.
    pub turn_rate_rad_s: f64,
    /// The turn is done when the heading is within this of the target, rad...
    pub heading_tolerance_rad: f64,
    /// ... and turns slower than this, rad/s, ...
    pub settled_yaw_rate_rad_s: f64,
    /// ... for this long, s.
    pub turn_settle_s: f64,
    /// The sequence stops after this phase (the engine's modes each run part of it:
    /// `.lift` ends at the lift-off, `.turn` after [`Phase::Turn`], `.land` at the
    /// landing); [`Phase::RideOn`] runs it to the end.
    pub last_phase: Phase,
}

impl Default for SequenceSettings {
    fn default() -> Self {
        SequenceSettings {
            hold_s: 2.0,
            pitch_recovery_rad: 25f64.to_radians(),
            roll_limit_rad: 10f64.to_radians(),
            set_down_push_n: -150.0,
            set_down_push_s: 0.3,
            beta2_return_s: 2.0,
            set_down_prepare_s: 2.0,
            settled_rate_rad_s: 0.1,
            lift_force_n: 480.0,
            turn_rad: 0.0,
            hold_timeout_s: 15.0,
            turn_start_speed_m_s: 0.05,
            turn_rate_rad_s: 0.5,
            heading_tolerance_rad: 2f64.to_radians(),
            settled_yaw_rate_rad_s: 0.05,
            turn_settle_s: 0.5,
            last_phase: Phase::RideOn,
        }
    }
}

/// The transition function of the sequence: a pure function of the phase, the time in
/// it, the observation and the wheelie's pitch reference.
pub fn next_phase(
    phase: Phase,
    time_in_phase_s: f64,
    obs: &Observation,
    pitch_ref: f64,
    s: &SequenceSettings,
) -> Phase {
    match phase {
        Phase::Lift
            if !obs.front_contact
                && (obs.pitch - pitch_ref).abs() < 3f64.to_radians()
                && obs.pitch_dot.abs() < s.settled_rate_rad_s =>
        {
            Phase::Hold
        }
        Phase::Hold | Phase::Turn if (obs.pitch - pitch_ref).abs() > s.pitch_recovery_rad => {
            Phase::SetDown
        }
        Phase::Hold
            if time_in_phase_s >= s.hold_s
                && s.turn_rad != 0.0
                && obs.v_r.abs() < s.turn_start_speed_m_s
                && (obs.pitch - pitch_ref).abs() < 1f64.to_radians() =>
        {
            Phase::Turn
        }
        Phase::Hold if time_in_phase_s >= s.hold_s && s.turn_rad == 0.0 => Phase::SetDown,
        Phase::Hold if time_in_phase_s >= s.hold_timeout_s => Phase::SetDown,
        Phase::SetDown if obs.front_contact => Phase::Land,
        Phase::SetDown
            if time_in_phase_s < s.set_down_prepare_s
                && (obs.pitch - pitch_ref).abs() > s.pitch_recovery_rad =>
        {
            Phase::SetDown
        }
        Phase::Land => Phase::RideOn,
        p => p,
    }
}

/// The wheelie sequence behaviour.
#[derive(Debug, Clone)]
pub struct WheelieSequence {
    hold: WheelieHold,
    balance: WheelieBalance,
    settings: SequenceSettings,
    phase: Phase,
    time_in_phase_s: f64,
    beta2_at_landing: f64,
    roll_failed: bool,
    lifted: bool,
    landed: bool,
    heading_start: f64,
    heading_hold: f64,
    settled_s: f64,
    turned: bool,
    start: Phase,
}

impl WheelieSequence {
    /// A sequence around `balance`'s wheelie.
    pub fn new(balance: WheelieBalance, settings: SequenceSettings) -> Self {
        WheelieSequence {
            hold: WheelieHold::new(balance),
            balance,
            settings,
            phase: Phase::Lift,
            time_in_phase_s: 0.0,
            beta2_at_landing: 0.0,
            roll_failed: false,
            lifted: false,
            landed: false,
            heading_start: 0.0,
            heading_hold: 0.0,
            settled_s: 0.0,
            turned: false,
            start: Phase::Lift,
        }
    }

    /// The same sequence entered at `start` (an engine mode that runs a later part of
    /// the turn: `.turn` starts at [`Phase::Lift`] too, since it is entered the tick
    /// the front wheel leaves the ground and must still catch the pitch; `.land` starts
    /// at [`Phase::SetDown`]).
    pub fn starting_at(mut self, start: Phase) -> Self {
        self.start = start;
        self.phase = start;
        self
    }

    /// The turn has reached its heading and settled.
    pub fn turned(&self) -> bool {
        self.turned
    }

    /// The heading reference and its rate now, rad, rad/s.
    pub fn heading_reference(&self) -> (f64, f64) {
        if self.phase != Phase::Turn {
            return (self.heading_hold, 0.0);
        }
        let s = &self.settings;
        let total = s.turn_rad.abs();
        let done = (s.turn_rate_rad_s * self.time_in_phase_s).min(total);
        let rate = if done < total { s.turn_rate_rad_s } else { 0.0 };
        let sign = s.turn_rad.signum();
        (self.heading_start + sign * done, sign * rate)
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }
    /// The front wheel has lifted (`front_wheel_lifted`) since the start.
    pub fn front_wheel_lifted(&self) -> bool {
        self.lifted
    }
    /// The front wheel has landed after lifting (`landed`).
    pub fn landed(&self) -> bool {
        self.landed
    }
    /// Roll went beyond the limit: the mission's failsafe must act.
    pub fn roll_failed(&self) -> bool {
        self.roll_failed
    }
    /// The wheelie's pitch reference, rad.
    pub fn pitch_ref(&self) -> f64 {
        self.balance.law.q0[draisine_sim::wheelie::model::q::PSI]
    }
}

impl Behaviour for WheelieSequence {
    fn name(&self) -> &str {
        "wheelie_sequence"
    }

    fn drives(&self) -> Channels {
        WHEELIE_CHANNELS
    }

    fn reset(&mut self, observation: &Observation) {
        self.hold.reset(observation);
        self.phase = self.start;
        self.time_in_phase_s = 0.0;
        self.roll_failed = false;
        self.lifted = !observation.front_contact;
        self.landed = false;
        self.heading_start = observation.theta;
        self.heading_hold = observation.theta;
        self.settled_s = 0.0;
        self.turned = false;
    }

    fn update(&mut self, obs: &Observation, reference: &Reference, dt: f64) -> Command {
        if !obs.front_contact {
            self.lifted = true;
        }
        if obs.alpha.abs() > self.settings.roll_limit_rad {
            self.roll_failed = true;
        }
        let next = next_phase(
            self.phase,
            self.time_in_phase_s,
            obs,
            self.pitch_ref(),
            &self.settings,
        );
        // The turn's end: the heading within tolerance of the target and settled.
        let mut next = next;
        if self.phase == Phase::Turn && next == Phase::Turn {
            let s = &self.settings;
            let target = self.heading_start + s.turn_rad;
            let ramp_done = s.turn_rate_rad_s * self.time_in_phase_s >= s.turn_rad.abs();
            let yaw_rate = self.hold.yaw_rate();
            if ramp_done
                && (obs.theta - target).abs() < s.heading_tolerance_rad
                && yaw_rate.abs() < s.settled_yaw_rate_rad_s
            {
                self.settled_s += dt;
            } else {
                self.settled_s = 0.0;
            }
            if self.settled_s >= s.turn_settle_s {
                self.turned = true;
                self.heading_hold = target;
                next = Phase::SetDown;
            }
        }
        if next != self.phase && self.phase >= self.settings.last_phase {
            // This mode's part of the sequence is over: hold where it is (the engine's
            // guard moves on).
            next = self.phase;
        }
        if next != self.phase {
            if next == Phase::Land {
                self.landed = true;
                self.beta2_at_landing = obs.beta2;
            }
            if next == Phase::Turn {
                self.heading_start = self.heading_hold;
            }
            self.phase = next;
            self.time_in_phase_s = 0.0;
        }
        self.time_in_phase_s += dt;
        let heading = self.heading_reference();
        let b = &self.balance;
        match self.phase {
            Phase::Lift | Phase::Hold | Phase::Turn => {
                let mut c = self
                    .hold
                    .update_towards(obs, 0.0, b.beta2_0, 0.0, heading, dt);
                if self.phase == Phase::Lift {
                    let lim = self.settings.lift_force_n;
                    c.f_r = c.f_r.clamp(-lim, lim);
                }
                c
            }
            Phase::SetDown => {
                let prep = self.settings.set_down_prepare_s;
                if self.time_in_phase_s < prep {
                    // Still balanced: the second axis moves to 0 (arm square to the
                    // frame), the pitch following the equilibrium manifold, so that the
                    // arm comes down upright when the frame lands.
                    let s = self.time_in_phase_s / prep;
                    let beta2 = b.beta2_0 * (1.0 - s);
                    self.hold
                        .update_towards(obs, 0.0, beta2, -b.beta2_0 / prep, heading, dt)
                } else {
                    // The second axis held at 0 (a stiff PD around the arm's gravity
                    // moment at the wheelie); the wheel pushed back briefly, then free.
                    let tau_hold = b.model.consts.m_b
                        * b.model.consts.g
                        * b.model.consts.h_b
                        * obs.pitch.sin();
                    let tau_b2 = tau_hold - 200.0 * obs.beta2 - 30.0 * obs.beta2_dot;
                    let f_r = if self.time_in_phase_s < prep + self.settings.set_down_push_s {
                        self.settings.set_down_push_n
                    } else {
                        0.0
                    };
                    command_of(b.clamp(Inputs {
                        f_r,
                        tau_b: 0.0,
                        tau_b2,
                    }))
                }
            }
            Phase::Land | Phase::RideOn => {
                let (qv, uv) = self.hold.model_state(obs);
                let z = state_of(&qv, &uv);
                let mut zr = state_of(&b.ground.q0, &[0.0; 6]);
                let s = (self.time_in_phase_s / self.settings.beta2_return_s).min(1.0);
                zr[3] = self.beta2_at_landing * (1.0 - s);
                zr[4 + u::BETA2] = if s < 1.0 {
                    -self.beta2_at_landing / self.settings.beta2_return_s
                } else {
                    0.0
                };
                zr[4 + u::PHI] = reference.speed / b.model.consts.r;
                command_of(b.clamp(b.ground.command(&z, &zr, &b.ground.w0)))
            }
        }
    }

    fn status(&self) -> BehaviourStatus {
        BehaviourStatus {
            segment_done: self.phase == Phase::RideOn
                || (self.settings.last_phase == Phase::Turn && self.turned),
            ..BehaviourStatus::default()
        }
    }
}
