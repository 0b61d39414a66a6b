//! [`Registry`]: the engine's [`BehaviourRegistry`] for the thesis controllers. The CLI
//! builds one from the robot file and its gain table and hands it to the compiler.
//!
//! | spec | behaviour |
//! |---|---|
//! | `Stationary`, balancer, output zeroing | [`FlywheelBalance`] with [`ShiftPolicy::Balancer`] (holds the mass out) |
//! | `Stationary`, balancer, LQR | [`LqrBalance`] |
//! | `Stationary`, flywheel / switching | [`FlywheelBalance`] with that policy |
//! | `Stop` | [`StopAndBalance`]: the balance of the spec, the rear wheel decelerating at `decel`, then braked |
//! | `Track`, balancer mode | [`Tracker`] with [`CooperativeBalance`] weighted by the spec's γ |
//! | `Track`, flywheel / switching | refused: the tracker balances with the mass out |
//! | `Wheelie`, phase `Lift` | [`WheelieSequence`] from `Lift`, stopping there (the mode ends on `front_wheel_lifted`) |
//! | `Wheelie`, phase `Turn` | [`WheelieSequence`] from `Lift` (it is entered the tick the front wheel leaves the ground and must catch the pitch) to the end of `Turn` (`segment_done`) |
//! | `Wheelie`, phase `Land` | [`WheelieSequence`] from `SetDown` to `Land` (the mode ends on `landed`) |
//!
//! The wheelie's design ([`WheelieBalance::nominal`]) is made once, in [`Registry::new`],
//! from the robot file's Table 2.1 and the wheelie section's nominal values
//! ([`WheelieParams::default`], the same as `missions/robots/passol-wheelie.ron`, until the
//! section is merged into the robot file). The registry's envelope carries
//! [`TurnEnvelope::TESTED`]: its wheelie speed and largest turn.
//!
//! γ > 0 at a standstill changes nothing (the steering cannot balance without speed: the
//! balancer works alone, as CONTROL-NOTES says).

use crate::balance::{LqrBalance, OutputZeroingBalance};
use crate::cooperative::CooperativeBalance;
use crate::flywheel::{FlywheelBalance, ShiftPolicy};
use crate::gains::GainTable;
use crate::model::{BalancerGeometry, DesignParams};
use crate::track::Tracker;
use crate::wheelie::balance::WheelieBalance;
use crate::wheelie::check::{TurnEnvelope, check_wheelie_turn_in, lift_off_force};
use crate::wheelie::phases::{Phase, SequenceSettings, WheelieSequence};
use draisine_engine::limits::Envelope;
use draisine_engine::mission::path::Turn;
use draisine_engine::mission::spec::{
    BalanceKind, BalanceSpec, BehaviourSpec, Controller, WheeliePhase,
};
use draisine_engine::plant::{Actuator, DriveState};
use draisine_engine::registry::{BehaviourRegistry, BuildContext, CheckContext, Finding};
use draisine_engine::{Behaviour, BehaviourStatus, Channels, Command, Observation, Reference};
use draisine_sim::params::ModelParams;
use draisine_sim::robot::Robot;
use draisine_sim::wheelie::{WheelieModel, WheelieParams};

/// The behaviours of `draisine-behaviours`, for one robot and gain table.
#[derive(Debug, Clone)]
pub struct Registry {
    params: DesignParams,
    geometry: BalancerGeometry,
    gains: GainTable,
    wheelie: Result<WheelieBalance, String>,
    robot: Robot,
    wheelie_section: Option<WheelieParams>,
    turn_envelope: TurnEnvelope,
}

impl Registry {
    /// A registry for this robot (nominal parameters) with these gains.
    pub fn new(robot: &Robot, gains: GainTable) -> Registry {
        let params = DesignParams::from_robot(robot);
        let model = WheelieModel::new(&ModelParams::from_robot(robot), &WheelieParams::default());
        Registry {
            params,
            geometry: BalancerGeometry::from_robot(robot, &params),
            gains,
            wheelie: WheelieBalance::nominal(model).map_err(|e| format!("wheelie balance: {e}")),
            robot: robot.clone(),
            wheelie_section: None,
            turn_envelope: TurnEnvelope::TESTED,
        }
    }

    /// The same registry, checking wheelie turns against the robot's wheelie section
    /// (`<robot name>-wheelie.ron` beside the robot file; `None`: the robot has none, and
    /// a wheelie turn is refused) and the turn envelope `turns` ([`TurnEnvelope::TESTED`]
    /// unless a dry run asks for [`TurnEnvelope::ON_THE_WHEELIE_PLANT`]).
    pub fn checking_wheelies(
        mut self,
        section: Option<WheelieParams>,
        turns: TurnEnvelope,
    ) -> Registry {
        self.wheelie_section = section;
        self.turn_envelope = turns;
        self
    }

    /// The gain table in use.
    pub fn gains(&self) -> &GainTable {
        &self.gains
    }

    /// The frontal balance behaviour for a spec.
    pub fn balance(&self, spec: &BalanceSpec) -> Result<Box<dyn Behaviour>, String> {
        let g = &self.gains;
        let policy = match spec.kind {
            BalanceKind::Balancer => ShiftPolicy::Balancer,
            BalanceKind::Flywheel => ShiftPolicy::Flywheel,
            BalanceKind::Switching => ShiftPolicy::Switching,
        };
        match (spec.controller, spec.kind) {
            (Controller::Lqr, BalanceKind::Balancer) => {
                LqrBalance::new(self.params, &g.lqr, &g.output_zeroing)
                    .map(|b| {
                        Box::new(b.holding_shift(self.geometry.shift_out)) as Box<dyn Behaviour>
                    })
                    .map_err(|e| format!("LQR balance: {e}"))
            }
            (Controller::Lqr, kind) => Err(format!(
                "the LQR baseline is designed on (2.41), the balancer with the mass out; \
                 it cannot run in {kind:?} mode (use controller: OutputZeroing)"
            )),
            (Controller::OutputZeroing, _) => Ok(Box::new(FlywheelBalance::new(
                self.params,
                self.geometry,
                &g.output_zeroing,
                &g.flywheel,
                policy,
            ))),
        }
    }
}

impl BehaviourRegistry for Registry {
    fn build(
        &self,
        spec: &BehaviourSpec,
        _ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Behaviour>, String> {
        match spec {
            BehaviourSpec::Stationary { balance } => Ok(Box::new(SteeringHold::new(
                &self.params,
                Box::new(WheelHold {
                    balance: self.balance(balance)?,
                }),
            ))),
            BehaviourSpec::Stop {
                balance,
                decel_m_s2,
            } => Ok(Box::new(SteeringHold::new(
                &self.params,
                Box::new(StopAndBalance {
                    balance: self.balance(balance)?,
                    mass_kg: self.params.m + self.params.m_b,
                    decel_m_s2: *decel_m_s2,
                    stopped: false,
                    braking: false,
                    v0_m_s: 0.0,
                    t_s: 0.0,
                    wheel_lost_at_s: None,
                }),
            ))),
            BehaviourSpec::Track {
                balance,
                path,
                profile,
            } => {
                if balance.kind != BalanceKind::Balancer {
                    return Err(format!(
                        "the trajectory tracker balances with the balancer mass out; \
                         {:?} mode is for standing still",
                        balance.kind
                    ));
                }
                let g = &self.gains;
                let chain = OutputZeroingBalance::with_geometry(
                    self.params,
                    self.geometry,
                    &g.output_zeroing,
                );
                let coop = CooperativeBalance::new(
                    self.params,
                    &g.cooperative,
                    chain,
                    self.geometry.shift_out,
                )
                .map_err(|e| format!("cooperative balance: {e}"))?;
                Ok(Box::new(
                    Tracker::new(
                        path.clone(),
                        *profile,
                        coop,
                        &g.tracker,
                        balance.gamma,
                        self.params.m + self.params.m_b,
                    )
                    .with_rolling_resistance(
                        self.robot.wheels.rolling_resistance
                            * (self.params.m + self.params.m_b)
                            * self.robot.g,
                    ),
                ))
            }
            BehaviourSpec::Wheelie {
                phase,
                angle_rad,
                turn,
                ..
            } => {
                let balance = self.wheelie.clone()?;
                let (start, last_phase) = match phase {
                    WheeliePhase::Lift => (Phase::Lift, Phase::Lift),
                    WheeliePhase::Turn => (Phase::Lift, Phase::Turn),
                    WheeliePhase::Land => (Phase::SetDown, Phase::Land),
                };
                let settings = SequenceSettings {
                    turn_rad: turn.sign() * angle_rad,
                    last_phase,
                    ..SequenceSettings::default()
                };
                Ok(Box::new(
                    WheelieSequence::new(balance, settings).starting_at(start),
                ))
            }
        }
    }

    fn envelope(&self) -> Envelope {
        // The turn angles as the registry checks them (tested, or the bare plant's).
        Envelope {
            max_wheelie_angle_rad: self.turn_envelope.angle_max_rad,
            wheelie_angle_gap_rad: self.turn_envelope.angle_gap_rad,
            ..envelope_of(&self.gains)
        }
    }

    /// A wheelie turn's own feasibility, beyond the envelope's speed and angle: the robot
    /// must have a wheelie section (the simulator's wheelie plant and the controller are
    /// built from it), its rear wheel must be allowed the force that lifts the front
    /// wheel, and the turn must fit the wheelie controller's envelope
    /// ([`check_wheelie_turn_in`]). A turn that passes gets a note with the room it
    /// needs: the disc it sweeps about the rear contact against the circle a riding
    /// U-turn at that speed needs.
    fn check(&self, spec: &BehaviourSpec, ctx: &CheckContext<'_>) -> Vec<Finding> {
        let BehaviourSpec::Wheelie {
            phase: WheeliePhase::Turn,
            angle_rad,
            turn,
            speed_m_s,
            ..
        } = *spec
        else {
            return Vec::new();
        };
        let robot = &self.robot;
        let Some(wheelie) = &self.wheelie_section else {
            return vec![Finding::Error(format!(
                "wheelie turn `{}`: the robot `{}` has no wheelie section \
                 (`{}-wheelie.ron` beside the robot file)",
                ctx.mode, robot.name, robot.name
            ))];
        };
        let envelope = TurnEnvelope {
            steer_max_rad: robot.limits.phi_max_deg.to_radians(),
            ..self.turn_envelope
        };
        let model = WheelieModel::new(&ModelParams::from_robot(robot), wheelie);
        let f_r_max = robot.limits.f_r_max.min(wheelie.rear_force_max_n);
        vec![
            match check_wheelie_turn_in(&model, &envelope, f_r_max, angle_rad, speed_m_s) {
                Ok(fp) => Finding::Note(format!(
                    "{}: wheelie turn of {:.0}° {} at {} m/s sweeps a disc of {:.2} m about the \
                     rear contact (a riding U-turn at that speed needs a circle of {:.2} m); the \
                     lift-off needs {:.0} N of the rear wheel's {:.0} N",
                    ctx.mode,
                    angle_rad.to_degrees(),
                    match turn {
                        Turn::Left => "left",
                        Turn::Right => "right",
                    },
                    speed_m_s,
                    fp.radius_m,
                    fp.turning_circle_radius_m,
                    lift_off_force(&model),
                    f_r_max
                )),
                Err(why) => Finding::Error(format!("wheelie turn `{}`: {why}", ctx.mode)),
            },
        ]
    }
}

/// The controllers' tested envelope for a gain table: the cooperative gains are scheduled
/// up to the last grid speed, and the tracker's curvature is bounded by its `sigma_max`.
///
/// The wheelie turn's envelope is [`TurnEnvelope::TESTED`]: the slowest and fastest approach tested
/// and the largest turn the closed-loop tests validate as a whole step.
pub fn envelope_of(g: &GainTable) -> Envelope {
    Envelope {
        max_speed_m_s: g.cooperative.speeds.last().copied().unwrap_or(0.0),
        max_curvature_per_m: g.tracker.sigma_max,
        max_wheelie_speed_m_s: TurnEnvelope::TESTED.speed_max,
        min_wheelie_speed_m_s: TurnEnvelope::TESTED.speed_min,
        max_wheelie_angle_rad: TurnEnvelope::TESTED.angle_max_rad,
        wheelie_run_out_m: TurnEnvelope::TESTED.lift_run_out_m,
        wheelie_angle_gap_rad: TurnEnvelope::TESTED.angle_gap_rad,
        ..Envelope::default()
    }
}

/// Bandwidth of the steering hold, rad/s: well above the roll dynamics' fastest pole of
/// (2.41), 7.42 rad/s, so the front wheel stays straight while the balancer works.
pub const STEERING_HOLD_OMEGA: f64 = 20.0;

/// Holds the front wheel straight (σ → 0) with a critically damped PD law on the steering
/// torque, around a behaviour that does not steer.
///
/// Why: the thesis' case 1, (2.30), has the steering fixed; on the robot the steering
/// motor is what fixes it. Left free at a standstill, the trail's gravity term of the σ
/// row of (2.26), `K4 = cΔ g m sin η sin α`, turns the front wheel into the lean and the
/// robot falls (seen: a standstill mission on the full model fell after 2.6 s). The gains
/// place both poles of the σ row, `M44(0) σ̈ = τ_σ + K4`, at `-ω`:
/// `k_p = M44(0) ω²`, `k_d = 2 M44(0) ω` with `M44(0) = J_s b² / sin² η`.
pub struct SteeringHold {
    inner: Box<dyn Behaviour>,
    k_p: f64,
    k_d: f64,
}

impl SteeringHold {
    /// Wrap `inner` (which must not drive the steering) for a robot with these parameters.
    pub fn new(p: &DesignParams, inner: Box<dyn Behaviour>) -> SteeringHold {
        let m44 = p.j_s * p.b * p.b / p.eta.sin().powi(2);
        SteeringHold {
            inner,
            k_p: m44 * STEERING_HOLD_OMEGA * STEERING_HOLD_OMEGA,
            k_d: 2.0 * m44 * STEERING_HOLD_OMEGA,
        }
    }
}

impl Behaviour for SteeringHold {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn drives(&self) -> Channels {
        self.inner.drives() | Channels::TAU_SIGMA
    }
    fn reset(&mut self, o: &Observation) {
        self.inner.reset(o);
    }
    fn update(&mut self, o: &Observation, r: &Reference, dt: f64) -> Command {
        let mut c = self.inner.update(o, r, dt);
        c.tau_sigma = -self.k_p * o.sigma - self.k_d * o.sigma_dot;
        c
    }
    fn status(&self) -> BehaviourStatus {
        self.inner.status()
    }
}

/// Balance at a standstill with the rear wheel braked (the thesis' case 1 holds `v_r = 0`).
/// The mode's lean set-point passes through to the balance behaviour.
pub struct WheelHold {
    balance: Box<dyn Behaviour>,
}

impl Behaviour for WheelHold {
    fn name(&self) -> &str {
        self.balance.name()
    }
    fn drives(&self) -> Channels {
        self.balance.drives() | Channels::F_R
    }
    fn reset(&mut self, o: &Observation) {
        self.balance.reset(o);
    }
    fn update(&mut self, o: &Observation, r: &Reference, dt: f64) -> Command {
        let mut c = self.balance.update(o, r, dt);
        c.f_r = 0.0;
        c.brake = true;
        c
    }
    fn status(&self) -> BehaviourStatus {
        self.balance.status()
    }
}

/// Below this rear speed the robot counts as stopped, m/s.
pub const STOPPED_SPEED_M_S: f64 = 0.05;

/// How far the rear speed may lag the stop's ramp before the brake takes over, m/s:
/// four times [`STOPPED_SPEED_M_S`], beyond what the speed loop's lag and the push of a
/// rough patch leave (a ramp of 1 m/s² is followed within a few cm/s).
pub const BRAKE_LAG_M_S: f64 = 0.2;

/// The wheel encoder's stream counts as lost past this age, s: 50 ms, the bundled
/// missions' `sensor_age` failsafe bound (25 samples of the encoder's 2 ms period).
pub const WHEEL_LOST_S: f64 = 0.05;

/// Decelerate the rear wheel at a set rate, then hold it braked, while the balance
/// behaviour keeps the robot up. `segment_done` once stopped. When the rear drive cannot
/// slow the robot (it reports a fault, or the speed lags the ramp by more than
/// [`BRAKE_LAG_M_S`]: a stuck, weak or saturated drive), the brake stops it. With the wheel
/// encoder lost ([`WHEEL_LOST_S`]) the speed read is stale: the brake stops the wheel,
/// and the robot counts as stopped once the last speed read would have ramped to rest at
/// `decel` (the brake decelerates faster), plus a second.
pub struct StopAndBalance {
    balance: Box<dyn Behaviour>,
    mass_kg: f64,
    decel_m_s2: f64,
    stopped: bool,
    braking: bool,
    v0_m_s: f64,
    t_s: f64,
    /// Time at which the wheel encoder was found lost, s (`None`: it is not).
    wheel_lost_at_s: Option<f64>,
}

impl Behaviour for StopAndBalance {
    fn name(&self) -> &str {
        "stop"
    }
    fn drives(&self) -> Channels {
        self.balance.drives() | Channels::F_R
    }
    fn reset(&mut self, o: &Observation) {
        self.stopped = o.v_r.abs() < STOPPED_SPEED_M_S;
        self.braking = false;
        self.v0_m_s = o.v_r.abs();
        self.t_s = 0.0;
        self.wheel_lost_at_s = None;
        self.balance.reset(o);
    }
    fn update(&mut self, o: &Observation, r: &Reference, dt: f64) -> Command {
        let upright = Reference {
            alpha_ref: 0.0,
            speed: 0.0,
            ..*r
        };
        let mut c = self.balance.update(o, &upright, dt);
        if o.v_r.abs() < STOPPED_SPEED_M_S {
            self.stopped = true;
        }
        self.t_s += dt;
        let ramp = (self.v0_m_s - self.decel_m_s2 * self.t_s).max(0.0);
        let faulted = o.health.drive(Actuator::RearWheel) == DriveState::Fault;
        if faulted || o.v_r.abs() > ramp + BRAKE_LAG_M_S {
            self.braking = true;
        }
        if o.health.wheel_encoder_age_s > WHEEL_LOST_S {
            self.braking = true;
            let since = *self.wheel_lost_at_s.get_or_insert(self.t_s);
            if self.t_s - since >= o.v_r.abs() / self.decel_m_s2 + 1.0 {
                self.stopped = true;
            }
        }
        if self.stopped || self.braking {
            c.f_r = 0.0;
            c.brake = true;
        } else {
            // (2.26)'s v_r row at small angles: (m + m_b) v_r_dot ≈ F_r.
            c.f_r = -self.mass_kg * self.decel_m_s2 * o.v_r.signum();
            c.brake = false;
        }
        c
    }
    fn status(&self) -> BehaviourStatus {
        BehaviourStatus {
            segment_done: self.stopped,
            ..BehaviourStatus::default()
        }
    }
}
