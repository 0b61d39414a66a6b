//! [`SimPlant`]: the simulator behind the engine's `Plant` trait.
//!
//! One `advance(dt)`:
//! 1. the scenario's effects for the tick (pushes, wind, rough ground, faults);
//! 2. the held [`Command`] through the actuator models: saturation at the robot's
//!    [`LimitsSection`], then faults (drive fault: zero; stuck: the output of the fault's start;
//!    weak: scaled; saturated: capped); the brake is a force on the rear wheel beside
//!    the drive (a drive fault leaves it), opposing the motion,
//!    `-F_brake clamp(v_r / 0.05 m/s, ±1)` with the robot file's `wheels.brake_force_max_n`;
//!    the drive is asked for nothing while it brakes; in the full model, rolling
//!    resistance `-c_rr (m + m_b) g clamp(v_r / 0.05 m/s, ±1)` (`wheels.rolling_resistance`;
//!    not in the wheelie plant, whose tyre model is its own);
//!    the steering motor gives no torque that would drive it past its speed limit
//!    (`phi_dot_max`), and the end stops ([`STOP_OMEGA`]) push back beyond `phi_max` and,
//!    while the balancer's mass is out (not drawn in to the flywheel's centre: see
//!    [`STOP_CLEAR_FRACTION`]), beyond `beta_max`;
//! 3. pushes as velocity jumps through the model's mass matrix (see [`crate::disturb`]);
//! 4. RK4 substeps of at most [`SimOptions::max_substep_s`] of the model of the current
//!    [`Configuration`], inputs and disturbance torques held over the tick;
//! 5. the ground ([`GROUND_CONTACT_RAD`]): the frame's roll stops where it lies on the
//!    ground (not in the wheelie plant, whose roll the fall check ends long before);
//! 6. the sensors sample the new state ([`crate::sensors`]) and the observation is made:
//!    from an [`Estimator`] or, for tests, the true state ([`ObservationSource::PerfectState`]).
//!
//! Nothing in `observe`, `actuate` or `advance` allocates (except the error message of a
//! diverged run, which ends it).
//!
//! # The wheelie handover
//! The full model (2.26) has no pitch: it cannot lift the front wheel. A plant built
//! [`SimPlant::with_wheelie`] also carries the wheelie plant of [`crate::wheelie`] (built
//! from the run's model parameters and the robot's wheelie section) and integrates it
//! instead of the full model while a wheelie runs:
//! - **Trigger**: the [`PlantConfig`] of the mode entered ([`Plant::enter_mode`], which
//!   the engine's runner calls on entry to each mode, before the tick's command): the
//!   first `advance` after a wheelie mode was entered hands the state over to the
//!   wheelie plant (both wheels down); every `advance` after another mode was entered
//!   hands it back once the front wheel is down (a mode that leaves the wheelie with the
//!   front wheel up, a failsafe's safe stop, keeps the wheelie plant until the front
//!   wheel lands).
//! - **In** (`[x, y, theta, alpha, beta, alpha', beta', v_r]` carried over): the wheel's
//!   spin rate `v_r / r`, pitch, `beta2` and their rates 0, the yaw rate 0 (the steering
//!   is locked straight in the wheelie plant, so `sigma`, `sigma'` are taken as 0: the
//!   wheelie starts from a straight). The wheel's spin angle starts at the rolled
//!   distance over `r` (it drops out of the equations).
//! - **Out**: the same eight, `v_r = r phi'`, `sigma = sigma' = 0` (steering straight).
//!   The full model has no second axis: `beta2` (held at 0 by the set-down) and its rate
//!   are dropped, as is the yaw rate (0 with both wheels down).
//! - **The balancer's mass** must be at the centre (the wheelie section's
//!   `balancer_shift_m`, the flywheel "centre" of the robot file): the full model moves
//!   it, the wheelie plant has it fixed. A handover with the mass elsewhere (more than
//!   [`WHEELIE_SHIFT_TOLERANCE_M`] off, or still moving) is **refused with a run error**
//!   ([`PlantError::Diverged`] saying so): the mission must draw the mass in before its
//!   wheelie (a flywheel balance step), as `missions/narrow-alley.ron` does. The
//!   wheelie's behaviours do not drive the linear motor, so the engine holds its target
//!   at the bottom of its range (the centre) throughout.
//! - **Actuators** go through the same limits and faults (the second axis is drive 4,
//!   `balancer_pitch`, limited to the wheelie section's `tau_b2_max_nm`); the brake is the
//!   same rear-wheel force law. **Sensors** keep sampling the wheelie's state (the IMU's
//!   pitch and pitch rate, the second axis' encoder, the front contact switch), and the
//!   estimator sees them as on the robot. **Disturbances**: sensor and actuator faults
//!   act through the wheelie; pushes, wind and rough ground as one generalised roll
//!   impulse per tick through the wheelie model's mass matrix (`disturb_wheelie`).
//!
//! The linear motor (balancer shift) is always simulated as the servo of
//! [`crate::flywheel`]. In [`Configuration::Flywheel`] its motion enters the dynamics
//! exactly; in [`Configuration::Full`] and [`Configuration::BalancerOnly`] the current
//! shift sets `h_b` and `I_b` at each tick (quasi-static: the shift's own reaction forces
//! are left out there).

use crate::robot::{LimitsSection, Robot, Wheels};
use draisine_engine::plant::{Actuator, DriveState, Health};
use draisine_engine::scenario::Scenario;
use draisine_engine::{
    Command, Estimator, Measurement, Observation, Plant, PlantConfig, PlantError,
};

use crate::case1::BalancerOnly;
use crate::disturb::{Effects, ScenarioRun};
use crate::flywheel::{FlywheelBalancer, ShiftParams};
use crate::full::{FullInput, FullModel, Locks, ix};
use crate::ode::{OdeSystem, rk4_substeps};
use crate::params::ModelParams;
use crate::sensors::{SensorModel, Truth};
use crate::wheelie::model::{NQ, q as wq, u as wu};
use crate::wheelie::{Contact, ContactEvent, WheelieModel, WheelieParams, WheeliePlant};

/// How far from the wheelie section's balancer shift (the centre) the linear motor may be
/// when a wheelie starts, m: 5 mm, half a percent of the travel (`shift_out` 0.25 m); the
/// 10 Hz servo settles inside it 0.5 s after being sent to the centre. Also the largest
/// shift speed, m/s, at the handover (the mass must be at rest there).
pub const WHEELIE_SHIFT_TOLERANCE_M: f64 = 0.005;

/// `angle` wrapped into `(-π, π]`, rad.
fn wrap_angle(angle: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    angle - tau * ((angle + std::f64::consts::PI) / tau).ceil() + tau
}

/// Fraction of the linear motor's way from the centre to "out" beyond which the
/// balancer's end stops catch the mass's carriage ([`SimPlant`]'s stop model). A design
/// choice of this reconstruction (chapter 5 is missing): the stops must hold the arm with
/// the mass out (the balancer mode's travel) and let it turn freely with the mass at the
/// centre (the flywheel mode); halfway is where neither mode's operating point is.
pub const STOP_CLEAR_FRACTION: f64 = 0.5;

/// Speed below which the brake's and the rolling resistance's force fall linearly to
/// zero, m/s: a friction force against the motion that does not chatter at a standstill
/// (at 1 ms ticks the brake's 480 N on 61.6 kg takes 0.156 of this speed a tick: stable).
pub const BRAKE_SPEED_M_S: f64 = 0.05;

/// Natural frequency of the mechanical end stops (steering at `phi_max`, balancer at
/// `beta_max` outside flywheel mode), rad/s: a critically damped spring-damper scaled by
/// the joint's inertia, stiff enough to stop a joint within a few degrees and soft enough
/// for RK4 at 1 ms (`omega h = 0.1`). A reasoned choice: the thesis gives no stops.
pub const STOP_OMEGA: f64 = 100.0;

/// Roll at which the frame lies on the ground, rad: 90°.
///
/// Derivation, for the model the simulator integrates ((2.26), Table 2.1): every body of
/// the frame lies in the frame's plane through the wheels' contact line, a point at height
/// `d` above the line at `d cos(alpha)`; the model gives the frame no lateral width (Table
/// 2.1 has heights, `h` and `l`, and no handlebar or wheel width), so its first point to
/// reach the ground does so at `|alpha| = 90°`, the plane lying flat. The balancer's
/// pendulum (at `l cos(alpha) + h_b cos(alpha + beta)`) is not a contact of the model.
/// The engine's fall angle (30°, `Limits::fall_roll_rad`) is well below it: a dry run,
/// which judges the fall by the true roll, ends `fell` before the frame lands; the ground
/// keeps the state physical for what goes on observing the plant (the emulated robot,
/// whose run judges by its estimate).
pub const GROUND_CONTACT_RAD: f64 = std::f64::consts::FRAC_PI_2;

/// Which model the plant integrates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Configuration {
    /// Case 1, (2.30): standing, steering locked straight (entering it sets `sigma`,
    /// `sigma_dot` and `v_r` to zero).
    BalancerOnly,
    /// The full model (2.26) with these joint locks (2.27)–(2.28).
    Full(Locks),
    /// The flywheel balancer of chapter 5 in the frontal plane (standing, steering
    /// straight; entering it sets `sigma`, `sigma_dot` and `v_r` to zero).
    Flywheel,
}

/// Where the plant's [`Observation`] comes from.
pub enum ObservationSource {
    /// The true state, exactly (for tests and for controller design; health still comes
    /// from the sensor models).
    PerfectState,
    /// An estimator fed with the sensor models' measurements (as on the robot).
    Estimator(Box<dyn Estimator>),
}

impl std::fmt::Debug for ObservationSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ObservationSource::PerfectState => write!(f, "PerfectState"),
            ObservationSource::Estimator(_) => write!(f, "Estimator(..)"),
        }
    }
}

/// Options of a [`SimPlant`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    /// Seed of every random stream (sensor noise, wind, ground).
    pub seed: u64,
    /// Longest RK4 substep, s (1 ms: one substep per tick at the 1 kHz control rate).
    pub max_substep_s: f64,
    /// The model to integrate.
    pub configuration: Configuration,
    /// The ground stops the frame's roll at [`GROUND_CONTACT_RAD`] (inelastic: the frame
    /// stays where it lands). Off only for a bicycle hanging in a test rig (the thesis'
    /// Figs 2.10–2.12 start from `alpha = 170°`).
    pub ground: bool,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            seed: 0,
            max_substep_s: 1e-3,
            configuration: Configuration::Full(Locks::default()),
            ground: true,
        }
    }
}

/// The simulated robot.
#[derive(Debug)]
pub struct SimPlant {
    p0: ModelParams,
    shift_p: ShiftParams,
    limits: LimitsSection,
    wheels: Wheels,
    options: SimOptions,
    t: f64,
    x: [f64; 10],
    shift: [f64; 2],
    wheel_distance: f64,
    travelled: f64,
    command: Command,
    applied: Command,
    held: [f64; 5],
    effects: Effects,
    scenario: ScenarioRun,
    sensors: SensorModel,
    source: ObservationSource,
    measurement: Measurement,
    observation: Observation,
    wheelie: Option<Wheelie>,
    /// The configuration of the mode last entered ([`Plant::enter_mode`]).
    mode_config: PlantConfig,
}

/// The wheelie plant of a [`SimPlant`]: its model, and the plant while a wheelie runs.
#[derive(Debug, Clone)]
struct Wheelie {
    model: WheelieModel,
    active: Option<WheeliePlant>,
    /// Contact events of the wheelies so far (lift-offs and landings, run time).
    events: [Option<ContactEvent>; WHEELIE_EVENTS],
    n_events: usize,
    /// Run time at the start of the current wheelie plant (its own clock starts at 0).
    t0: f64,
    /// Events of the current wheelie plant already copied.
    seen: usize,
}

/// The most wheelie contact events a [`SimPlant`] keeps (the first ones).
pub const WHEELIE_EVENTS: usize = 16;

/// A servo-only system for the shift when the model does not carry it.
struct Servo<'a> {
    p: &'a ShiftParams,
    target: f64,
}

impl OdeSystem<2> for Servo<'_> {
    fn rhs(&self, _t: f64, x: &[f64; 2]) -> [f64; 2] {
        [x[1], self.p.servo(self.target, x[0], x[1])]
    }
}

impl SimPlant {
    /// A plant for this robot and scenario, at rest upright, balancer mass "out".
    pub fn new(
        robot: &Robot,
        scenario: &Scenario,
        options: SimOptions,
        source: ObservationSource,
    ) -> Self {
        Self::with_params(
            robot,
            ModelParams::from_robot(robot),
            scenario,
            options,
            source,
        )
    }

    /// As [`SimPlant::new`] with other model parameters than the file's nominal ones (a
    /// sweep's draw, [`ModelParams::sample`]); limits, sensors and flywheel stay the file's.
    pub fn with_params(
        robot: &Robot,
        p0: ModelParams,
        scenario: &Scenario,
        options: SimOptions,
        source: ObservationSource,
    ) -> Self {
        let shift_p = ShiftParams::from_robot(robot, &p0);
        let mut plant = SimPlant {
            p0,
            shift_p,
            limits: robot.limits,
            wheels: robot.wheels,
            options,
            t: 0.0,
            x: [0.0; 10],
            shift: [shift_p.r_out, 0.0],
            wheel_distance: 0.0,
            travelled: 0.0,
            command: Command {
                shift_target: shift_p.r_out,
                ..Command::default()
            },
            applied: Command {
                shift_target: shift_p.r_out,
                ..Command::default()
            },
            held: [0.0; 5],
            effects: Effects::default(),
            scenario: ScenarioRun::new(scenario, options.seed),
            sensors: SensorModel::new(robot.sensors, options.seed),
            source,
            measurement: Measurement::default(),
            observation: Observation::default(),
            wheelie: None,
            mode_config: PlantConfig::default(),
        };
        plant.set_configuration(options.configuration);
        plant.restart();
        plant
    }

    /// The same plant able to run wheelies: it carries the wheelie plant built from its
    /// model parameters and the robot's wheelie section `wheelie` (module docs, "The
    /// wheelie handover").
    pub fn with_wheelie(mut self, wheelie: &WheelieParams) -> Self {
        self.wheelie = Some(Wheelie {
            model: WheelieModel::new(&self.p0, wheelie),
            active: None,
            events: [None; WHEELIE_EVENTS],
            n_events: 0,
            t0: 0.0,
            seen: 0,
        });
        self
    }

    /// Whether the wheelie plant is running (between the two handovers).
    pub fn in_wheelie(&self) -> bool {
        self.wheelie.as_ref().is_some_and(|w| w.active.is_some())
    }

    /// The running wheelie plant, if a wheelie runs.
    pub fn wheelie_plant(&self) -> Option<&WheeliePlant> {
        self.wheelie.as_ref().and_then(|w| w.active.as_ref())
    }

    /// The wheelie plant's model, if the plant can run wheelies.
    pub fn wheelie_model(&self) -> Option<&WheelieModel> {
        self.wheelie.as_ref().map(|w| &w.model)
    }

    /// The contact events of every wheelie so far, in run time (the first
    /// [`WHEELIE_EVENTS`]).
    pub fn wheelie_events(&self) -> impl Iterator<Item = ContactEvent> + '_ {
        self.wheelie
            .iter()
            .flat_map(|w| w.events.iter().take(w.n_events).flatten().copied())
    }

    /// Set the state (full-model layout, [`crate::full::ix`]) and the linear motor's
    /// position, and restart the sensors and the estimator from there (a wheelie that
    /// runs ends: the full model takes the state).
    pub fn set_state(&mut self, x: [f64; 10], shift: f64) {
        self.leave_wheelie();
        self.x = x;
        self.shift = [shift.clamp(self.shift_p.r_min, self.shift_p.r_max), 0.0];
        self.command.shift_target = self.shift[0];
        self.set_configuration(self.options.configuration);
        self.restart();
    }

    fn restart(&mut self) {
        self.sensors.reset();
        self.measurement =
            self.sensors
                .sample(self.truth_sample(), &self.effects.sensors, self.health());
        if let ObservationSource::Estimator(e) = &mut self.source {
            e.reset(&self.measurement);
        }
        self.observation = self.make_observation(0.0);
    }

    /// Switch the model (mode change of a mission). The state carries over.
    pub fn set_configuration(&mut self, c: Configuration) {
        if matches!(c, Configuration::BalancerOnly | Configuration::Flywheel) {
            self.x[ix::SIGMA] = 0.0;
            self.x[ix::SIGMA_DOT] = 0.0;
            self.x[ix::V_R] = 0.0;
        }
        if let Configuration::Full(l) = c {
            if l.balancer {
                self.x[ix::BETA_DOT] = 0.0;
            }
            if l.steering {
                self.x[ix::SIGMA_DOT] = 0.0;
            }
        }
        self.options.configuration = c;
    }

    /// Put the ground under the frame, or take it away (a test rig that hangs the
    /// bicycle): [`SimOptions::ground`].
    pub fn set_ground(&mut self, on: bool) {
        self.options.ground = on;
    }

    /// The frame on the ground ([`GROUND_CONTACT_RAD`]) stays there: its roll is held at
    /// the contact angle and a roll rate into the ground is taken away (an inelastic
    /// contact, no bounce); a rate away from it lifts the frame off.
    fn ground(&mut self) {
        let a = self.x[ix::ALPHA];
        if !self.options.ground || a.abs() < GROUND_CONTACT_RAD {
            return;
        }
        let side = a.signum();
        self.x[ix::ALPHA] = side * GROUND_CONTACT_RAD;
        if self.x[ix::ALPHA_DOT] * side > 0.0 {
            self.x[ix::ALPHA_DOT] = 0.0;
        }
    }

    /// The current configuration.
    pub fn configuration(&self) -> Configuration {
        self.options.configuration
    }

    /// The true state (full-model layout, [`crate::full::ix`]).
    pub fn state(&self) -> &[f64; 10] {
        &self.x
    }

    /// The linear motor's position and speed, m and m/s.
    pub fn shift(&self) -> [f64; 2] {
        self.shift
    }

    /// Time, s.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Distance travelled by the rear contact, m.
    pub fn travelled(&self) -> f64 {
        self.travelled
    }

    /// The latest sensor measurement.
    pub fn measurement(&self) -> &Measurement {
        &self.measurement
    }

    /// What the actuators delivered in the last tick (after limits and faults).
    pub fn applied(&self) -> &Command {
        &self.applied
    }

    /// The model parameters in effect (`h_b`, `I_b` at the current shift).
    pub fn params(&self) -> ModelParams {
        let (h_b, i_b) = self.shift_p.h_b_i_b(self.shift[0], self.p0.m_b);
        ModelParams {
            h_b,
            i_b,
            ..self.p0
        }
    }

    /// The constrained energy of the current state in the current model, J (in a
    /// wheelie: the wheelie model's `T + V`, whose potential has another zero).
    pub fn energy(&self) -> f64 {
        if let Some(wp) = self.wheelie_plant() {
            let (qv, uv) = crate::wheelie::model::split(wp.state());
            let (t, v) = wp.model().energy(&qv, &uv);
            return t + v;
        }
        match self.options.configuration {
            Configuration::Flywheel => {
                FlywheelBalancer::new(self.p0, self.shift_p).energy(&self.flywheel_x())
            }
            _ => FullModel::new(self.params()).energy(&self.x),
        }
    }

    /// The true state as an observation (with the sensors' health). In a wheelie the
    /// full-model state follows the wheelie plant (roll, balancer, pose, speed); pitch, the
    /// second axis and the front contact come from the wheelie plant.
    pub fn truth(&self) -> Observation {
        let mut o = self.full_truth();
        if let Some(wp) = self.wheelie_plant() {
            let (qv, uv) = crate::wheelie::model::split(wp.state());
            o.pitch = qv[wq::PSI];
            o.pitch_dot = uv[wu::PSI];
            o.beta2 = qv[wq::BETA2];
            o.beta2_dot = uv[wu::BETA2];
            o.front_contact = wp.contact() == Contact::BothWheels;
        }
        o
    }

    fn full_truth(&self) -> Observation {
        let x = &self.x;
        Observation {
            t_s: self.t,
            alpha: x[ix::ALPHA],
            alpha_dot: x[ix::ALPHA_DOT],
            beta: x[ix::BETA],
            beta_dot: x[ix::BETA_DOT],
            sigma: x[ix::SIGMA],
            sigma_dot: x[ix::SIGMA_DOT],
            v_r: x[ix::V_R],
            theta: x[ix::THETA],
            x: x[ix::X],
            y: x[ix::Y],
            pitch: 0.0,
            pitch_dot: 0.0,
            beta2: 0.0,
            beta2_dot: 0.0,
            shift: self.shift[0],
            front_contact: true,
            health: self.measurement.health,
        }
    }

    /// `[alpha, beta, alpha_dot, beta_dot]`: the case-1 state.
    fn frontal(&self) -> [f64; 4] {
        let x = &self.x;
        [x[ix::ALPHA], x[ix::BETA], x[ix::ALPHA_DOT], x[ix::BETA_DOT]]
    }

    fn set_frontal(&mut self, y: &[f64]) {
        self.x[ix::ALPHA] = y[0];
        self.x[ix::BETA] = y[1];
        self.x[ix::ALPHA_DOT] = y[2];
        self.x[ix::BETA_DOT] = y[3];
    }

    fn flywheel_x(&self) -> [f64; 6] {
        let x = &self.x;
        [
            x[ix::ALPHA],
            x[ix::BETA],
            x[ix::ALPHA_DOT],
            x[ix::BETA_DOT],
            self.shift[0],
            self.shift[1],
        ]
    }

    fn health(&self) -> Health {
        let mut h = Health::default();
        for (i, d) in h.drives.iter_mut().enumerate() {
            *d = if self.effects.actuators[i].drive_fault {
                DriveState::Fault
            } else {
                DriveState::OperationEnabled
            };
        }
        h
    }

    fn truth_sample(&self) -> Truth {
        let x = &self.x;
        let mut truth = Truth {
            t_s: self.t,
            alpha: x[ix::ALPHA],
            alpha_dot: x[ix::ALPHA_DOT],
            yaw_rate: x[ix::SIGMA] * x[ix::V_R],
            beta: x[ix::BETA],
            phi: (self.p0.b * x[ix::SIGMA]).atan(),
            wheel_distance: self.wheel_distance,
            shift: self.shift[0],
            pitch: 0.0,
            pitch_rate: 0.0,
            beta2: 0.0,
            front_contact: true,
        };
        if let Some(wp) = self.wheelie_plant() {
            // `self.x` follows the wheelie plant's roll, balancer and speed (see
            // `advance`); the wheelie adds pitch, yaw rate, the second axis and contact.
            let (qv, uv) = crate::wheelie::model::split(wp.state());
            truth.yaw_rate = uv[wu::THETA];
            truth.pitch = qv[wq::PSI];
            truth.pitch_rate = uv[wu::PSI];
            truth.beta2 = qv[wq::BETA2];
            truth.front_contact = wp.contact() == Contact::BothWheels;
        }
        truth
    }

    /// Hand the state over from the full model to the wheelie plant (module docs), or
    /// refuse with the reason.
    fn enter_wheelie(&mut self) -> Result<(), PlantError> {
        let t_s = self.t;
        let refuse = |reason: String| PlantError::Diverged {
            t_s,
            reason: format!("wheelie handover refused: {reason}"),
        };
        let Some(w) = self.wheelie.as_mut() else {
            return Err(refuse(
                "the mission runs a wheelie, but this simulated robot has no wheelie \
                 section (`<robot>-wheelie.ron` beside the robot file)"
                    .to_string(),
            ));
        };
        if !matches!(self.options.configuration, Configuration::Full(_)) {
            return Err(refuse(format!(
                "the simulator runs the {:?} model, which does not ride; a wheelie starts \
                 from the full model",
                self.options.configuration
            )));
        }
        let centre = w.model.params.balancer_shift_m;
        let [shift, shift_dot] = self.shift;
        if (shift - centre).abs() > WHEELIE_SHIFT_TOLERANCE_M
            || shift_dot.abs() > WHEELIE_SHIFT_TOLERANCE_M
        {
            return Err(refuse(format!(
                "the balancer's mass is {shift:.3} m from the joint (moving at \
                 {shift_dot:.3} m/s); the wheelie needs it at rest at {centre:.3} m \
                 (± {WHEELIE_SHIFT_TOLERANCE_M} m): draw it in before the wheelie (a \
                 flywheel balance step)"
            )));
        }
        let x = &self.x;
        let r = w.model.consts.r;
        let mut qv = [0.0; NQ];
        qv[wq::X] = x[ix::X];
        qv[wq::Y] = x[ix::Y];
        qv[wq::THETA] = x[ix::THETA];
        qv[wq::ALPHA] = x[ix::ALPHA];
        qv[wq::PHI] = self.wheel_distance / r;
        qv[wq::BETA] = x[ix::BETA];
        let mut uv = [0.0; crate::wheelie::model::NU];
        uv[wu::ALPHA] = x[ix::ALPHA_DOT];
        uv[wu::PHI] = x[ix::V_R] / r;
        uv[wu::BETA] = x[ix::BETA_DOT];
        let x0 = crate::wheelie::model::join(&qv, &uv);
        w.active = Some(WheeliePlant::new(w.model, x0, Contact::BothWheels));
        w.t0 = self.t;
        w.seen = 0;
        self.x[ix::SIGMA] = 0.0;
        self.x[ix::SIGMA_DOT] = 0.0;
        Ok(())
    }

    /// Hand the state back from the wheelie plant to the full model (module docs).
    fn leave_wheelie(&mut self) {
        if let Some(w) = self.wheelie.as_mut() {
            w.active = None;
        }
        self.x[ix::SIGMA] = 0.0;
        self.x[ix::SIGMA_DOT] = 0.0;
    }

    /// The scenario's pushes, wind and rough ground in the wheelie: one generalised roll
    /// impulse per tick, `P = push cos(alpha) + tau_alpha dt` with
    /// `tau_alpha = wind - M y_g'' z_c` (`z_c` the centre of mass's height above the rear
    /// contact, `y_g'' = v_r² κ` the ground's lateral acceleration: the full model's terms
    /// for the pitched robot), applied as a jump of the free speeds through the mass
    /// matrix, `M_ff du_f = P e_alpha` (free: roll, wheel, both balancer axes with both
    /// wheels down; all six with the front up). Splitting the wind into per-tick impulses
    /// is first order in the tick (1 ms), against RK4's exact torque in the full model.
    fn disturb_wheelie(&mut self, dt: f64) {
        let e = &self.effects;
        if e.push_moment_n_m_s == 0.0 && e.wind_nm == 0.0 && e.ground_curvature == 0.0 {
            return;
        }
        let (push, wind, curvature) = (e.push_moment_n_m_s, e.wind_nm, e.ground_curvature);
        let Some(wp) = self.wheelie.as_mut().and_then(|w| w.active.as_mut()) else {
            return;
        };
        let m = *wp.model();
        let (qv, _) = crate::wheelie::model::split(wp.state());
        let v = self.x[ix::V_R];
        let z_c = m.com(&qv)[2];
        let tau_alpha = wind - m.total_mass() * v * v * curvature * z_c;
        let p = push * qv[wq::ALPHA].cos() + tau_alpha * dt;
        if p == 0.0 {
            return;
        }
        let mm = m.mass_matrix(&qv);
        let mut du = [0.0; crate::wheelie::model::NU];
        match wp.contact() {
            Contact::RearOnly => {
                let mut rhs = nalgebra::Vector6::zeros();
                rhs[wu::ALPHA] = p;
                if let Some(d) = mm.lu().solve(&rhs) {
                    du.copy_from_slice(d.as_slice());
                }
            }
            Contact::BothWheels => {
                const FREE: [usize; 4] = [wu::ALPHA, wu::PHI, wu::BETA, wu::BETA2];
                let mf = nalgebra::Matrix4::from_fn(|i, j| mm[(FREE[i], FREE[j])]);
                let mut rhs = nalgebra::Vector4::zeros();
                rhs[0] = p;
                if let Some(d) = mf.lu().solve(&rhs) {
                    for (k, &i) in FREE.iter().enumerate() {
                        du[i] = d[k];
                    }
                }
            }
        }
        wp.add_to_speeds(&du);
    }

    /// One tick of the wheelie plant with the applied inputs; `self.x` follows its
    /// state (roll, balancer, heading, position, speed; steering straight).
    fn advance_wheelie(
        &mut self,
        dt: f64,
        f_r: f64,
        tau_b: f64,
        tau_b2: f64,
    ) -> Result<(), PlantError> {
        let Some(w) = self.wheelie.as_mut() else {
            return Ok(());
        };
        let Some(wp) = w.active.as_mut() else {
            return Ok(());
        };
        wp.actuate(&Command {
            f_r,
            tau_b,
            tau_b2,
            ..Command::default()
        });
        wp.advance(dt).map_err(|e| match e {
            PlantError::Diverged { t_s, reason } | PlantError::Io { t_s, reason } => {
                PlantError::Diverged {
                    t_s: w.t0 + t_s,
                    reason,
                }
            }
        })?;
        let fresh: usize = wp.events().count();
        if fresh > w.seen {
            for e in wp.events().skip(w.seen) {
                let e = match *e {
                    ContactEvent::LiftOff { t_s } => ContactEvent::LiftOff { t_s: w.t0 + t_s },
                    ContactEvent::Landing {
                        t_s,
                        normal_impulse_ns,
                        energy_loss_j,
                    } => ContactEvent::Landing {
                        t_s: w.t0 + t_s,
                        normal_impulse_ns,
                        energy_loss_j,
                    },
                };
                if w.n_events < WHEELIE_EVENTS {
                    w.events[w.n_events] = Some(e);
                    w.n_events += 1;
                }
            }
            w.seen = fresh;
        }
        let (qv, uv) = crate::wheelie::model::split(wp.state());
        let r = w.model.consts.r;
        let x = &mut self.x;
        x[ix::X] = qv[wq::X];
        x[ix::Y] = qv[wq::Y];
        x[ix::THETA] = qv[wq::THETA];
        x[ix::ALPHA] = qv[wq::ALPHA];
        x[ix::BETA] = qv[wq::BETA];
        x[ix::ALPHA_DOT] = uv[wu::ALPHA];
        x[ix::BETA_DOT] = uv[wu::BETA];
        x[ix::V_R] = r * uv[wu::PHI];
        x[ix::SIGMA] = 0.0;
        x[ix::SIGMA_DOT] = 0.0;
        Ok(())
    }

    fn make_observation(&mut self, dt: f64) -> Observation {
        match &mut self.source {
            ObservationSource::PerfectState => self.truth(),
            ObservationSource::Estimator(e) => e.update(&self.measurement, dt),
        }
    }

    /// The steering motor's speed limit and the mechanical end stops (module docs): the
    /// torques `(tau_b, tau_sigma)` the joints feel.
    fn stops(&self, p: &ModelParams, mut tau_b: f64, mut tau_sigma: f64) -> (f64, f64) {
        let lim = &self.limits;
        let w = STOP_OMEGA;
        let (s, sd) = (self.x[ix::SIGMA], self.x[ix::SIGMA_DOT]);
        let b2s2 = 1.0 + p.b * p.b * s * s;
        let phi_dot = p.b * sd / b2s2;
        if phi_dot.abs() >= lim.phi_dot_max_deg_s.to_radians() && tau_sigma * sd > 0.0 {
            tau_sigma = 0.0;
        }
        let s_stop = lim.phi_max_deg.to_radians().tan() / p.b;
        if s.abs() > s_stop {
            let se = p.eta.sin();
            let m44 = p.j_s * p.b * p.b / (se * se * b2s2 * b2s2);
            tau_sigma -= m44 * (w * w * (s - s_stop.copysign(s)) + 2.0 * w * sd);
        }
        let beta_stop = lim.beta_max_deg.to_radians();
        // The stop sits at an angle of the arm, whatever whole turns it made as a flywheel.
        let beta = wrap_angle(self.x[ix::BETA]);
        if !matches!(self.options.configuration, Configuration::Flywheel)
            && self.balancer_stops_engaged()
            && beta.abs() > beta_stop
        {
            let bd = self.x[ix::BETA_DOT];
            tau_b -= p.j_joint() * (w * w * (beta - beta_stop.copysign(beta)) + 2.0 * w * bd);
        }
        (tau_b, tau_sigma)
    }

    /// Whether the balancer's end stops catch the arm: they act on the carriage of the
    /// moving mass, which passes under them once the linear motor has drawn it in past
    /// half of its way from "out" to the centre ([`STOP_CLEAR_FRACTION`]). So the flywheel
    /// turns through whole turns in every configuration, as the hardware would, and the
    /// plain balancer (no linear motor: the mass stays out) keeps its stops.
    fn balancer_stops_engaged(&self) -> bool {
        let sp = &self.shift_p;
        self.shift[0] > sp.r_centre + STOP_CLEAR_FRACTION * (sp.r_out - sp.r_centre)
    }

    /// Rolling resistance of the tyres at rear speed `v`: `c_rr (m + m_b) g` against the
    /// motion (the whole weight, on one wheel or two), N.
    fn rolling_resistance(&self, v: f64) -> f64 {
        let p = &self.p0;
        -self.wheels.rolling_resistance
            * (p.m + p.m_b)
            * p.g
            * (v / BRAKE_SPEED_M_S).clamp(-1.0, 1.0)
    }

    /// The actuator model: limits, then faults, for channel `i` of value `v` (limit `max`).
    fn actuator(&mut self, a: Actuator, v: f64, max: f64) -> f64 {
        let i = a.index();
        let f = self.effects.actuators[i];
        if f.drive_fault {
            return 0.0;
        }
        if f.stuck {
            // The output of the last tick before the fault began, held.
            return self.held[i];
        }
        let out = (v.clamp(-max, max) * f.scale).clamp(-f.cap, f.cap);
        self.held[i] = out;
        out
    }
}

impl Plant for SimPlant {
    fn observe(&mut self) -> Observation {
        self.observation
    }

    fn enter_mode(&mut self, config: &PlantConfig) {
        self.mode_config = *config;
    }

    fn actuate(&mut self, command: &Command) {
        self.command = *command;
    }

    fn advance(&mut self, dt: f64) -> Result<(), PlantError> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(PlantError::Diverged {
                t_s: self.t,
                reason: format!("advance by {dt} s"),
            });
        }
        self.effects = self.scenario.update(self.t, self.travelled, dt);
        let c = self.command;
        let lim = self.limits;
        let v = self.x[ix::V_R];
        let tau_b = self.actuator(Actuator::Balancer, c.tau_b, lim.tau_b_max);
        let tau_sigma = self.actuator(Actuator::Steering, c.tau_sigma, lim.tau_sigma_max);
        // The brake acts on the wheel, beside the rear drive (whose faults leave it be);
        // braking, the drive is asked for nothing.
        let brake = if c.brake {
            -self.wheels.brake_force_max_n * (v / BRAKE_SPEED_M_S).clamp(-1.0, 1.0)
        } else {
            0.0
        };
        let f_drive = self.actuator(
            Actuator::RearWheel,
            if c.brake { 0.0 } else { c.f_r },
            lim.f_r_max,
        );
        let f_r = f_drive + brake;
        let shift = self.effects.actuators[Actuator::Shift.index()];
        let shift_target = if shift.drive_fault || shift.stuck {
            self.shift[0]
        } else {
            c.shift_target.clamp(lim.shift_min, lim.shift_max)
        };
        // The wheelie handovers (module docs): in on the first tick of a wheelie mode,
        // out on the first tick with the front wheel down once another mode was entered.
        let wheelie = self.mode_config.wheelie;
        if wheelie && !self.in_wheelie() {
            self.enter_wheelie()?;
        } else if !wheelie
            && self
                .wheelie_plant()
                .is_some_and(|wp| wp.contact() == Contact::BothWheels)
        {
            self.leave_wheelie();
        }
        let in_wheelie = self.in_wheelie();
        let tau_b2 = match &self.wheelie {
            Some(w) if in_wheelie => self.actuator(
                Actuator::BalancerPitch,
                c.tau_b2,
                w.model.params.tau_b2_max_nm,
            ),
            _ => 0.0,
        };
        self.applied = Command {
            tau_b,
            tau_sigma: if in_wheelie { 0.0 } else { tau_sigma },
            f_r,
            tau_b2,
            shift_target,
            brake: c.brake,
        };
        let n = (dt / self.options.max_substep_s).ceil().max(1.0) as usize;
        let v0 = self.x[ix::V_R];
        if in_wheelie {
            self.disturb_wheelie(dt);
            self.advance_wheelie(dt, f_r, tau_b, tau_b2)?;
            let servo = Servo {
                p: &self.shift_p,
                target: shift_target,
            };
            rk4_substeps(&servo, self.t, &mut self.shift, dt, n);
            return self.finish_tick(dt, v0);
        }

        let p = self.params();
        let (tau_b, tau_sigma) = self.stops(&p, tau_b, tau_sigma);
        let ca = self.x[ix::ALPHA].cos();
        let cab = (self.x[ix::ALPHA] + self.x[ix::BETA]).cos();
        // Rough ground: base acceleration v_r² y_g''(s) (crate::disturb).
        let y_dd = v * v * self.effects.ground_curvature;
        let tau_alpha = self.effects.wind_nm
            - (p.m * p.h + p.m_b * p.l) * y_dd * ca
            - p.m_b * p.h_b * y_dd * cab;
        let push = self.effects.push_moment_n_m_s * ca;

        match self.options.configuration {
            Configuration::BalancerOnly => {
                let mut sys = BalancerOnly::new(p);
                sys.tau_b = tau_b;
                sys.tau_alpha = tau_alpha;
                let mut y = self.frontal();
                if push != 0.0 {
                    let (da, db) = sys.solve_mass(&y, push, 0.0);
                    y[2] += da;
                    y[3] += db;
                }
                rk4_substeps(&sys, self.t, &mut y, dt, n);
                self.set_frontal(&y);
            }
            Configuration::Full(locks) => {
                let mut sys = FullModel::new(p).with_locks(locks);
                sys.u = FullInput {
                    f_r: f_r + self.rolling_resistance(v),
                    tau_b,
                    tau_sigma,
                    tau_alpha,
                };
                if push != 0.0 {
                    let dq = sys.solve_mass(&self.x, [push, 0.0, 0.0, 0.0]);
                    self.x[ix::ALPHA_DOT] += dq[0];
                    self.x[ix::V_R] += dq[1];
                    self.x[ix::BETA_DOT] += dq[2];
                    self.x[ix::SIGMA_DOT] += dq[3];
                }
                rk4_substeps(&sys, self.t, &mut self.x, dt, n);
            }
            Configuration::Flywheel => {
                let mut sys = FlywheelBalancer::new(self.p0, self.shift_p);
                sys.tau_b = tau_b;
                sys.tau_alpha = tau_alpha;
                sys.shift_target = shift_target;
                let mut y = self.flywheel_x();
                if push != 0.0 {
                    let (da, db) = BalancerOnly::new(p).solve_mass(&self.frontal(), push, 0.0);
                    y[2] += da;
                    y[3] += db;
                }
                rk4_substeps(&sys, self.t, &mut y, dt, n);
                self.set_frontal(&y[..4]);
                self.shift = [y[4], y[5]];
            }
        }
        self.ground();
        if !matches!(self.options.configuration, Configuration::Flywheel) {
            let servo = Servo {
                p: &self.shift_p,
                target: shift_target,
            };
            rk4_substeps(&servo, self.t, &mut self.shift, dt, n);
        }
        self.finish_tick(dt, v0)
    }
}

impl SimPlant {
    /// The end of a tick: distance, time, the divergence check, the sensors and the
    /// observation (`v0`: the rear speed at the tick's start).
    fn finish_tick(&mut self, dt: f64, v0: f64) -> Result<(), PlantError> {
        let v1 = self.x[ix::V_R];
        let ds = 0.5 * (v0 + v1) * dt;
        self.wheel_distance += ds;
        self.travelled += ds.abs();
        self.t += dt;
        if self
            .x
            .iter()
            .chain(self.shift.iter())
            .any(|v| !v.is_finite())
        {
            return Err(PlantError::Diverged {
                t_s: self.t,
                reason: "non-finite state".to_string(),
            });
        }
        let health = self.health();
        self.measurement = self
            .sensors
            .sample(self.truth_sample(), &self.effects.sensors, health);
        self.observation = self.make_observation(dt);
        Ok(())
    }
}
