//! [`WheelieSequence`]: the wheelie's phases as one engine behaviour.
//!
//! `Lift → Hold → Turn → SetDown → Land → RideOn`, with the events the engine's guards
//! read (`front_wheel_lifted`, `landed`: from [`Observation::front_contact`]) and the
//! failsafes. The engine's three modes of a `WheelieTurn` step each run part of it
//! ([`SequenceSettings::last_phase`], [`WheelieSequence::starting_at`]; the registry
//! builds them). `docs/wheelie.md` §4 says what works, within the balancer drive's
//! limits and with the tyre's stick: the whole sequence with a turn, slowly (about
//! 0.23°/s of turn) and with little margin (faster pulses lose the roll; through the
//! sensors the turn goes on by retreats to the hold, §5.1).
//!
//! - `Lift`: energy-shaped (docs/wheelie.md §4.1): the rear wheel pushes at
//!   `lift_force_n` (480 N, a little above the 456 N lift-off force) until the energy
//!   reaches what the coast needs to arrive at the wheelie pitch with zero pitch rate
//!   ([`WheelieSequence::lift_energy_deficit`]), then coasts with the rear wheel free and
//!   the second axis held; the hold law catches it, its speed reference ramping to rest
//!   at `catch_deceleration_m_s2`. Ends when the pitch is within 3° of the reference and
//!   settled and the robot slower than `caught_speed_m_s`. At rest the wheel-speed loop
//!   finds the roll's balance point (`roll_offset_time_s`; an IMU bias).
//! - `Hold`: the same law, the heading held; ends after `hold_s` once the wheel is
//!   slow and the pitch within 1° (→ `Turn`), or after `hold_s` with no turn asked for,
//!   or after `hold_timeout_s` (→ `SetDown`).
//! - `Turn`: the stick–slip ratchet ([`StickSlipTurn`], docs/wheelie.md §3.3): the second
//!   axis tilts the roll axis from 60° to [`TURN_AXIS_ELEVATION_RAD`] (113°) with the
//!   wheel at rest, the wheel's pulses turn the robot on its stuck-and-slipping tyre
//!   under the turn's law ([`WheelieBalance::turn`]), until the heading is within
//!   `heading_tolerance_rad` with the wheel at rest; the axis tilts back to 60°. It
//!   starts once the wheel's low-passed rate is below `turn_start_wheel_rad_s`; a turn
//!   within the heading tolerance is done at once, without the tilts. When the observed
//!   roll or the wheel leaves the stuck law's reach (after the tilt in or between pulses:
//!   [`RatchetSettings::retreat_roll_rad`], [`RatchetSettings::retreat_wheel_rad_s`]),
//!   the sequence retreats: the axis tilts back, the hold's side with the full drive, and
//!   the phase returns to `Hold` (its region 0.8°, its wheel-speed loop); the turn then
//!   resumes towards the same target. Through the sensors most of the heading is gained
//!   in these retreats (docs/wheelie.md §5).
//! - At rest (`Hold`, `Turn`) the rear wheel's speed loop finds the pitch's balance point
//!   (`pitch_offset_time_s`): an IMU pitch bias otherwise makes the wheelie creep (2.5 cm/s
//!   for the robot file's 0.1°, 10 m over a 10-minute turn).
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

use super::balance::{TURN_AXIS_ELEVATION_RAD, WHEELIE_CHANNELS, WheelieBalance, command_of};
use super::hold::WheelieHold;
use super::lqr::state_of;
use super::turn::{PulseStage, RatchetSettings, StickSlipTurn};

/// The phase of the sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Phase {
    /// Lifting the front wheel.
    Lift,
    /// Holding the wheelie (the pitch caught, the heading held).
    Hold,
    /// Turning: the stick–slip ratchet ([`StickSlipTurn`]) between two tilts of the
    /// roll axis; ends when the heading is within
    /// [`SequenceSettings::heading_tolerance_rad`] with the wheel at rest.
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
    /// Rate of the heading reference of the earlier heading-ramp turn, rad/s. Not used
    /// by the ratchet turn (the ramp needed the balancer wheel at 292 rad/s,
    /// docs/wheelie.md §4); kept so that settings written for it still build.
    pub turn_rate_rad_s: f64,
    /// The stick–slip ratchet's settings.
    pub ratchet: RatchetSettings,
    /// Time constant of the wheel-speed loop that finds the roll's balance point at rest,
    /// s.
    pub roll_offset_time_s: f64,
    /// The largest roll offset it may find, rad.
    pub roll_offset_max_rad: f64,
    /// The turn starts once the balancer wheel's low-passed rate (1 s) is below this,
    /// rad/s (the wheel-speed loop has found the balance point).
    pub turn_start_wheel_rad_s: f64,
    /// The lift ends (→ `Hold`) once the rear wheel is slower than this, m/s (the
    /// energy-shaped lift leaves it rolling at 6–8 m/s; braking, the law leans back
    /// beyond the static pitch).
    pub caught_speed_m_s: f64,
    /// Deceleration of the hold's speed reference after the lift's coast is caught,
    /// m/s² (the lift leaves the robot rolling at several m/s: a step to rest would make
    /// the law lean far back to brake, the overshoot the energy-shaped lift avoids).
    pub catch_deceleration_m_s2: f64,
    /// Longest turn, s (then `SetDown`, the turn not done).
    pub turn_timeout_s: f64,
    /// The turn's pulses stop when the heading is within this of the target with the
    /// balancer wheel at rest, rad.
    pub heading_tolerance_rad: f64,
    /// Yaw rate below which the earlier heading-ramp turn counted as settled, rad/s. Not
    /// used by the ratchet turn; kept so that settings written for it still build.
    pub settled_yaw_rate_rad_s: f64,
    /// Time the pitch law settles after each tilt of the roll axis, s.
    pub turn_settle_s: f64,
    /// Time constant of the rear wheel's speed loop that finds the pitch's balance point
    /// at rest, s (slower than the roll's: with 3 s it overshot to 0.28° for the 0.1° of
    /// bias and lost the tilt; 20 s finds 0.10°–0.13°, measured through the sensors).
    pub pitch_offset_time_s: f64,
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
            hold_timeout_s: 40.0,
            turn_start_speed_m_s: 0.05,
            turn_rate_rad_s: 0.5,
            ratchet: RatchetSettings::default(),
            catch_deceleration_m_s2: 1.5,
            caught_speed_m_s: 0.2,
            roll_offset_time_s: 3.0,
            roll_offset_max_rad: 1f64.to_radians(),
            turn_start_wheel_rad_s: 0.5,
            turn_timeout_s: 900.0,
            // 0.5°: with 2° the narrow alley's turn stopped up to 2.5° short in the
            // estimate, and the tracker's start on the path after it lost the roll
            // (seed 3); with 0.5° seeds 1-3 complete (docs/wheelie.md §5.1).
            heading_tolerance_rad: 0.5f64.to_radians(),
            settled_yaw_rate_rad_s: 0.05,
            turn_settle_s: 0.5,
            pitch_offset_time_s: 20.0,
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
                && obs.pitch_dot.abs() < s.settled_rate_rad_s
                && obs.v_r.abs() < s.caught_speed_m_s =>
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

/// The gain of a wheel-speed loop at rest: in the rest law's row and angle column `at`
/// and the wheel's rate column `rate`, a steady wheel rate `w` under an observed angle's
/// bias `b` satisfies `K_angle b + K_rate w = 0`, so moving the angle's zero at
/// `-(K_rate / K_angle) w / T` closes the bias with the time constant `T`. 0 if the law
/// has no such gain.
fn speed_loop_gain(
    balance: &WheelieBalance,
    at: (usize, usize),
    rate: usize,
    time_constant_s: f64,
) -> f64 {
    let k = balance.law_at_speed(0.0).k;
    let ratio = k[(at.0, rate)] / k[at];
    if ratio.is_finite() {
        ratio / time_constant_s
    } else {
        0.0
    }
}

/// Time constant of the low-pass filter of the balancer wheel's rate that gates the
/// turn's start, s.
const WHEEL_RATE_FILTER_S: f64 = 1.0;

/// Time constant of the balancer wheel's spin-down before the turn's tilt, s.
const SPIN_DOWN_TIME_S: f64 = 0.2;
/// The wheel counts as at rest for the tilt below this, rad/s.
const SPIN_DOWN_REST_RAD_S: f64 = 0.05;

/// The part of the `Turn` phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TurnStage {
    /// The second axis tilting the roll axis to the turn's elevation.
    TiltIn,
    /// The ratchet's pulses.
    Pulses,
    /// The second axis tilting it back to the hold's.
    TiltOut,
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
    beta_at_landing: f64,
    roll_failed: bool,
    lifted: bool,
    landed: bool,
    heading_start: f64,
    heading_hold: f64,
    turned: bool,
    /// The turn has begun (its target heading is set): after a retreat to the hold it
    /// resumes towards the same target.
    turn_begun: bool,
    /// The current tilt out is a retreat to the hold, not the turn's end.
    retreating: bool,
    /// The retreat's tilt is over: back to `Hold`.
    retreat_done: bool,
    /// Retreats to the hold so far.
    retreats: usize,
    start: Phase,
    ratchet: StickSlipTurn,
    turn_stage: TurnStage,
    stage_time_s: f64,
    prev_theta: Option<f64>,
    yaw_rate: f64,
    /// The balancer wheel is being brought to rest before the turn's tilt.
    spinning_down: bool,
    /// The balancer wheel's inertia about its axis, kg m² (`M_beta,beta` at the wheelie).
    wheel_inertia: f64,
    /// The lift's stage: the rear wheel has given the frame the energy to reach the
    /// wheelie pitch (the push is over).
    lift_pushed: bool,
    /// The lift's stage: the coast has reached the wheelie pitch (the hold law catches it).
    lift_caught: bool,
    /// The balance point's roll in the observation, rad (learned by the wheel-speed loop).
    roll_offset: f64,
    /// The balancer wheel's low-passed rate at rest, rad/s.
    wheel_rate_lp: f64,
    /// The wheel-speed loop's gain, rad per rad of wheel angle.
    roll_offset_gain: f64,
    /// The pitch of the balance point in the observation, rad (learned at rest by the
    /// rear wheel's speed loop).
    pitch_offset: f64,
    /// The rear wheel's speed loop gain, rad per rad of rear wheel angle.
    pitch_offset_gain: f64,
    /// The rear wheel's speed when the coast was caught, m/s: the hold's speed
    /// reference ramps from it to rest at [`SequenceSettings::catch_deceleration_m_s2`].
    catch_speed: f64,
    /// Time since the catch, s.
    since_catch_s: f64,
}

impl WheelieSequence {
    /// A sequence around `balance`'s wheelie.
    pub fn new(balance: WheelieBalance, settings: SequenceSettings) -> Self {
        let ratchet = StickSlipTurn::new(
            &balance.model,
            &balance.turn.q0,
            TURN_AXIS_ELEVATION_RAD,
            settings.ratchet,
        );
        WheelieSequence {
            ratchet,
            turn_stage: TurnStage::TiltIn,
            stage_time_s: 0.0,
            prev_theta: None,
            yaw_rate: 0.0,
            spinning_down: false,
            wheel_inertia: balance.model.mass_matrix(&balance.law.q0)[(u::BETA, u::BETA)],
            lift_pushed: false,
            lift_caught: false,
            roll_offset: 0.0,
            wheel_rate_lp: 0.0,
            // Steady at rest under a roll bias b: K_alpha b + K_beta' beta' = 0 (the
            // roll axis's row of the rest law).
            roll_offset_gain: speed_loop_gain(
                &balance,
                (1, 0),
                4 + u::BETA,
                settings.roll_offset_time_s,
            ),
            pitch_offset: 0.0,
            // Steady creep at rest under a pitch bias b: K_psi b + K_phi' phi' = 0 (the
            // rear wheel's row).
            pitch_offset_gain: speed_loop_gain(
                &balance,
                (0, 1),
                4 + u::PHI,
                settings.pitch_offset_time_s,
            ),
            catch_speed: 0.0,
            since_catch_s: 0.0,
            hold: WheelieHold::new(balance),
            balance,
            settings,
            phase: Phase::Lift,
            time_in_phase_s: 0.0,
            beta2_at_landing: 0.0,
            beta_at_landing: 0.0,
            roll_failed: false,
            lifted: false,
            landed: false,
            heading_start: 0.0,
            heading_hold: 0.0,
            turned: false,
            turn_begun: false,
            retreating: false,
            retreat_done: false,
            retreats: 0,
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

    /// The heading the hold law holds now and its rate, rad, rad/s (during the turn's
    /// pulses the heading is not fed back: the tyre holds it).
    pub fn heading_reference(&self) -> (f64, f64) {
        (self.heading_hold, 0.0)
    }

    /// The turn's stage (meaningful in [`Phase::Turn`]).
    pub fn turn_stage(&self) -> TurnStage {
        self.turn_stage
    }

    /// The roll of the balance point in the observation found by the wheel-speed loop,
    /// rad (the observed roll's bias, at rest).
    pub fn roll_offset(&self) -> f64 {
        self.roll_offset
    }

    /// The ratchet's pulses so far (since the turn last resumed after a retreat).
    pub fn pulses(&self) -> usize {
        self.ratchet.pulses()
    }

    /// The turn's retreats to the hold so far.
    pub fn retreats(&self) -> usize {
        self.retreats
    }

    /// The pitch of the balance point in the observation found by the rear wheel's
    /// speed loop, rad (the observed pitch's bias, at rest).
    pub fn pitch_offset(&self) -> f64 {
        self.pitch_offset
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

impl WheelieSequence {
    /// The energy still missing for the coast to reach the wheelie pitch, J: with the
    /// rear wheel free (`F_r = 0`) the wheel's momentum `p_phi = (M u)_phi` is conserved
    /// (`phi` is cyclic and no input but `F_r` enters its row) and so is the energy
    /// `T + V` (the second axis held, no yaw). At the top of the coast the pitch rate is
    /// zero and everything rolls with the wheel: `T = p_phi^2 / (2 M_phi,phi(q_e))`. The
    /// push stops when `T + V` reaches `p_phi^2 / (2 M_phi,phi(q_e)) + V(q_e)`.
    pub fn lift_energy_deficit(&self, obs: &Observation) -> f64 {
        let m = &self.balance.model;
        let (qv, uv) = self.hold.model_state(obs);
        let (t, v) = m.energy(&qv, &uv);
        let p_phi = (m.mass_matrix(&qv) * nalgebra::Vector6::from_row_slice(&uv))[u::PHI];
        let mut qe = self.balance.law.q0;
        qe[draisine_sim::wheelie::model::q::BETA2] = obs.beta2;
        let (_, v_e) = m.energy(&qe, &[0.0; 6]);
        let m_phi = m.mass_matrix(&qe)[(u::PHI, u::PHI)];
        0.5 * p_phi * p_phi / m_phi + v_e - (t + v)
    }

    /// The wheelie held with the tyre stuck ([`WheelieBalance::hold_stuck`]): the second
    /// axis at `beta2` moving at `beta2_dot` (the pitch following the equilibrium
    /// manifold), no heading feedback.
    fn stuck_towards(&self, obs: &Observation, beta2: f64, beta2_dot: f64) -> Command {
        self.stuck_with(&self.balance.hold_stuck, obs, beta2, beta2_dot, 0.0)
    }

    /// A stuck-tyre law's command towards the static wheelie with the second axis at
    /// `beta2` moving at `beta2_dot` and the balancer wheel at `beta_dot` rad/s.
    fn stuck_with(
        &self,
        law: &super::balance::BalanceLaw,
        obs: &Observation,
        beta2: f64,
        beta2_dot: f64,
        beta_dot: f64,
    ) -> Command {
        let b = &self.balance;
        let Some(r) = b.reference(
            0.0,
            beta2,
            beta_dot,
            beta2_dot,
            0.0,
            obs.theta,
            self.yaw_rate,
        ) else {
            return Command::default();
        };
        let (qv, mut uv) = self.hold.model_state(obs);
        uv[u::THETA] = self.yaw_rate;
        // The full drive: a roll correction may slip the tyre a little (the heading
        // moves), which costs less than losing the roll.
        command_of(b.clamp(law.command(&state_of(&qv, &uv), &r.z, &r.w_ff)))
    }

    /// One step of the wheel-speed loop: a balancer wheel turning steadily at rest means
    /// the observed roll is off the true balance point (an IMU bias); the roll's zero
    /// moves until the wheel stops. Also keeps the wheel's low-passed rate.
    fn adapt_roll_offset(&mut self, beta_dot: f64, dt: f64) {
        let lim = self.settings.roll_offset_max_rad;
        self.roll_offset =
            (self.roll_offset - self.roll_offset_gain * beta_dot * dt).clamp(-lim, lim);
        let a = (dt / WHEEL_RATE_FILTER_S).min(1.0);
        self.wheel_rate_lp += (beta_dot - self.wheel_rate_lp) * a;
    }

    /// The second axis's torque holding it at `beta2` (a stiff PD around the arm's
    /// gravity moment), N·m.
    fn beta2_held(&self, obs: &Observation, beta2: f64) -> f64 {
        let c = &self.balance.model.consts;
        let tau_hold = c.m_b * c.g * c.h_b * (obs.pitch - obs.beta2).sin();
        tau_hold - 200.0 * (obs.beta2 - beta2) - 30.0 * obs.beta2_dot
    }

    /// The observed roll or the balancer wheel is beyond what the turn's stuck-tyre law
    /// recovers ([`RatchetSettings::retreat_roll_rad`],
    /// [`RatchetSettings::retreat_wheel_rad_s`]).
    fn out_of_reach(&self, obs: &Observation) -> bool {
        let r = &self.settings.ratchet;
        obs.alpha.abs() > r.retreat_roll_rad || obs.beta_dot.abs() > r.retreat_wheel_rad_s
    }

    /// Start the retreat to the hold: the roll axis tilts back (the hold's side with the
    /// full drive), then the phase returns to `Hold`.
    fn retreat(&mut self, obs: &Observation) {
        self.heading_hold = obs.theta;
        self.turn_stage = TurnStage::TiltOut;
        self.stage_time_s = 0.0;
        self.retreating = true;
        self.retreats += 1;
    }

    /// The `Turn` phase's command: tilt in, pulse, tilt out (module docs).
    fn turn_command(&mut self, obs: &Observation, dt: f64) -> Command {
        let b = self.balance;
        let tilt_s = self.settings.ratchet.tilt_s;
        let beta2_turn = b.turn.q0[draisine_sim::wheelie::model::q::BETA2];
        self.stage_time_s += dt;
        match self.turn_stage {
            TurnStage::TiltIn | TurnStage::TiltOut => {
                let tilt_in = self.turn_stage == TurnStage::TiltIn;
                let (from, to) = if tilt_in {
                    (b.beta2_0, beta2_turn)
                } else {
                    (beta2_turn, b.beta2_0)
                };
                let (law_from, law_to) = if tilt_in {
                    (&b.hold_stuck, &b.turn)
                } else {
                    (&b.turn, &b.hold_stuck)
                };
                if tilt_in && self.spinning_down {
                    // First the balancer wheel is brought to rest (the hold leaves it
                    // turning; a spinning wheel tilted gives a gyroscopic roll torque):
                    // a torque against its speed, no more than the slow spin-down's, the
                    // tyre stuck, the roll law at 60° on.
                    let r = &self.settings.ratchet;
                    let ff = (-self.wheel_inertia * obs.beta_dot / SPIN_DOWN_TIME_S)
                        .clamp(-r.slow_torque_nm, r.slow_torque_nm);
                    let mut c = self.stuck_with(law_from, obs, from, 0.0, 0.0);
                    self.adapt_roll_offset(obs.beta_dot, dt);
                    let lim = self.ratchet.stuck_limit_nm();
                    c.tau_b = (c.tau_b + ff).clamp(-lim, lim);
                    self.stage_time_s = 0.0;
                    self.spinning_down = obs.beta_dot.abs() > SPIN_DOWN_REST_RAD_S;
                    return c;
                }
                let s = (self.stage_time_s / tilt_s).min(1.0);
                let rate = if s < 1.0 { (to - from) / tilt_s } else { 0.0 };
                let c = if s < 1.0 {
                    // Between the two elevations the stuck wheel's roll authority passes
                    // through zero (its torque about the vertical at 90°), so the tilt is
                    // quick; the pitch law runs.
                    let b2_now = from + (to - from) * s;
                    let mut c = self.stuck_with(law_from, obs, b2_now, rate, 0.0);
                    // The roll law of the nearer elevation while the stuck wheel's roll
                    // authority is at least a third of the hold's (|cos e| >= 0.17,
                    // outside 80°–100°), within the stuck tyre's share; free between.
                    let e = obs.pitch - obs.beta2;
                    let lim = self.ratchet.stuck_limit_nm();
                    // Tilting in and retreating, the hold's side has the full drive: a
                    // slip of the tyre costs less than the roll (through the sensors the
                    // tilt in was lost from 0.1° of roll within the stuck share).
                    let lim_hold = if tilt_in || self.retreating {
                        f64::INFINITY
                    } else {
                        lim
                    };
                    c.tau_b = if e < 80f64.to_radians() {
                        let hold = if tilt_in { law_from } else { law_to };
                        self.stuck_with(hold, obs, b2_now, rate, 0.0)
                            .tau_b
                            .clamp(-lim_hold, lim_hold)
                    } else if e > 100f64.to_radians() {
                        let turn = if tilt_in { law_to } else { law_from };
                        self.stuck_with(turn, obs, b2_now, rate, 0.0)
                            .tau_b
                            .clamp(-lim, lim)
                    } else {
                        0.0
                    };
                    c
                } else {
                    let mut c = self.stuck_with(law_to, obs, to, 0.0, 0.0);
                    if tilt_in {
                        // The turn's law, as in the pulses: within the stuck tyre's share.
                        let lim = self.ratchet.stuck_limit_nm();
                        c.tau_b = c.tau_b.clamp(-lim, lim);
                    }
                    c
                };
                if tilt_in && s >= 1.0 && self.out_of_reach(obs) {
                    // The tilt left the roll beyond the turn's law: straight back.
                    self.retreat(obs);
                    return c;
                }
                if s >= 1.0 && self.stage_time_s >= tilt_s + self.settings.turn_settle_s {
                    if tilt_in {
                        self.turn_stage = TurnStage::Pulses;
                        self.ratchet.start();
                    } else if self.retreating {
                        self.retreat_done = true;
                    } else {
                        self.turned = true;
                    }
                    self.stage_time_s = 0.0;
                }
                c
            }
            TurnStage::Pulses => {
                let target = self.heading_start + self.settings.turn_rad;
                let (pulse, done) = self.ratchet.update(
                    target - obs.theta,
                    self.settings.heading_tolerance_rad,
                    obs.beta_dot,
                    self.yaw_rate,
                    dt,
                );
                if done {
                    // Hold where the ratchet left the heading (the hold law must not
                    // spin the wheel against the stuck tyre to correct the rest).
                    self.heading_hold = obs.theta;
                    self.turn_stage = TurnStage::TiltOut;
                    self.stage_time_s = 0.0;
                } else if self.ratchet.stage() == PulseStage::Slow && self.out_of_reach(obs) {
                    // Out of the stuck law's reach: back to the hold's elevation and law.
                    self.retreat(obs);
                }
                let (qv, mut uv) = self.hold.model_state(obs);
                uv[u::THETA] = self.yaw_rate;
                let z = state_of(&qv, &uv);
                let mut q_ref = b.turn.q0;
                q_ref[draisine_sim::wheelie::model::q::THETA] = obs.theta;
                let mut u_ref = [0.0; 6];
                u_ref[u::THETA] = self.yaw_rate;
                u_ref[u::BETA] = pulse.beta_dot_ref.unwrap_or(obs.beta_dot);
                let mut w = b.turn.command(&z, &state_of(&q_ref, &u_ref), &b.turn.w0);
                w.tau_b = match pulse.roll_limit_nm {
                    Some(lim) => (w.tau_b + pulse.tau_ff).clamp(-lim, lim),
                    None => pulse.tau_ff,
                };
                command_of(b.clamp(w))
            }
        }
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
        self.turned = false;
        self.turn_begun = false;
        self.retreating = false;
        self.retreat_done = false;
        self.retreats = 0;
        self.turn_stage = TurnStage::TiltIn;
        self.stage_time_s = 0.0;
        self.prev_theta = Some(observation.theta);
        self.yaw_rate = 0.0;
        // Entered after the lift (`starting_at`), the wheelie is caught already.
        self.lift_pushed = self.start > Phase::Lift;
        self.lift_caught = self.start > Phase::Lift;
        self.roll_offset = 0.0;
        self.pitch_offset = 0.0;
        self.wheel_rate_lp = observation.beta_dot;
        self.catch_speed = 0.0;
        self.since_catch_s = 0.0;
    }

    fn update(&mut self, raw: &Observation, reference: &Reference, dt: f64) -> Command {
        if !raw.front_contact {
            self.lifted = true;
        }
        if raw.alpha.abs() > self.settings.roll_limit_rad {
            self.roll_failed = true;
        }
        // The laws see the roll and, on the rear wheel, the pitch from the balance point
        // the wheel-speed loops found.
        let corrected = Observation {
            alpha: raw.alpha - self.roll_offset,
            pitch: if raw.front_contact {
                raw.pitch
            } else {
                raw.pitch - self.pitch_offset
            },
            ..*raw
        };
        let obs = &corrected;
        let next = next_phase(
            self.phase,
            self.time_in_phase_s,
            obs,
            self.pitch_ref(),
            &self.settings,
        );
        if let Some(prev) = self.prev_theta
            && dt > 0.0
        {
            self.yaw_rate = (obs.theta - prev) / dt;
        }
        self.prev_theta = Some(obs.theta);
        let mut next = next;
        if self.phase == Phase::Turn
            && next == Phase::Turn
            && (self.turned || self.time_in_phase_s >= self.settings.turn_timeout_s)
        {
            next = Phase::SetDown;
        }
        if self.phase == Phase::Turn && next == Phase::Turn && self.retreat_done {
            next = Phase::Hold;
        }
        if self.phase == Phase::Hold
            && next == Phase::Turn
            && self.wheel_rate_lp.abs() >= self.settings.turn_start_wheel_rad_s
        {
            // The wheel-speed loop has not found the balance point yet.
            next = Phase::Hold;
        }
        if next > self.phase && self.phase >= self.settings.last_phase {
            // This mode's part of the sequence is over: hold where it is (the engine's
            // guard moves on).
            next = self.phase;
        }
        if next != self.phase {
            if next == Phase::Land {
                self.landed = true;
                self.beta2_at_landing = obs.beta2;
                self.beta_at_landing = obs.beta;
            }
            if next == Phase::Hold && self.phase == Phase::Turn {
                self.retreat_done = false;
                self.retreating = false;
            }
            if next == Phase::Turn {
                if !self.turn_begun {
                    self.heading_start = self.heading_hold;
                    self.turn_begun = true;
                }
                self.turn_stage = TurnStage::TiltIn;
                self.stage_time_s = 0.0;
                self.spinning_down = true;
                // A turn within the heading tolerance is done where it stands: the
                // ratchet would stop before its first pulse (the heading within the
                // tolerance, the wheel at rest), so the roll axis is not tilted.
                self.turned = self.settings.turn_rad.abs() <= self.settings.heading_tolerance_rad;
            }
            self.phase = next;
            self.time_in_phase_s = 0.0;
        }
        self.time_in_phase_s += dt;
        if matches!(self.phase, Phase::Lift | Phase::Hold) && self.lift_caught {
            self.since_catch_s += dt;
            if !obs.front_contact && obs.v_r.abs() <= super::balance::REST_SPEED_M_S {
                // The wheel-speed loop at rest (`adapt_roll_offset`).
                self.adapt_roll_offset(obs.beta_dot, dt);
            }
        }
        let at_rest_ref =
            self.settings.catch_deceleration_m_s2 * self.since_catch_s >= self.catch_speed.abs();
        if matches!(self.phase, Phase::Hold | Phase::Turn)
            && at_rest_ref
            && !obs.front_contact
            && obs.v_r.abs() <= super::balance::REST_SPEED_M_S
        {
            // The rear wheel's speed loop at rest (the speed reference at rest): a steady
            // creep means the observed pitch is off the balance point.
            let lim = self.settings.roll_offset_max_rad;
            let phi_dot = obs.v_r / self.balance.model.consts.r;
            self.pitch_offset =
                (self.pitch_offset - self.pitch_offset_gain * phi_dot * dt).clamp(-lim, lim);
        }
        let heading = self.heading_reference();
        let b = &self.balance;
        match self.phase {
            Phase::Turn if !(self.turned && self.turn_stage == TurnStage::TiltIn) => {
                self.turn_command(obs, dt)
            }
            Phase::Lift | Phase::Hold | Phase::Turn => {
                let dv = self.settings.catch_deceleration_m_s2 * self.since_catch_s;
                let speed = self.catch_speed.signum() * (self.catch_speed.abs() - dv).max(0.0);
                let mut c = self
                    .hold
                    .update_towards(obs, speed, b.beta2_0, 0.0, heading, dt);
                if self.phase == Phase::Lift && !self.lift_caught {
                    // The energy-shaped lift: push until the frame has the energy to
                    // coast up to the wheelie pitch, then coast with the rear wheel
                    // free and the second axis held, until the pitch stops rising.
                    if !self.lift_pushed && self.lift_energy_deficit(obs) <= 0.0 {
                        self.lift_pushed = true;
                    }
                    if self.lift_pushed
                        && !obs.front_contact
                        && (obs.pitch_dot <= 0.0
                            || obs.pitch > self.pitch_ref() - 1f64.to_radians())
                    {
                        self.lift_caught = true;
                        self.catch_speed = obs.v_r;
                        self.since_catch_s = 0.0;
                    }
                    if !self.lift_caught {
                        c.f_r = if self.lift_pushed {
                            0.0
                        } else {
                            self.settings.lift_force_n
                        };
                        c.tau_b2 = self.beta2_held(obs, b.beta2_0);
                    }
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
                    self.stuck_towards(obs, beta2, -b.beta2_0 / prep)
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
                // The balancer's mass is at the centre: its angle moves no weight, and
                // after the turn's pulses it is many turns from 0. Hold it where it landed.
                zr[2] = self.beta_at_landing;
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
