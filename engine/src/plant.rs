//! The [`Plant`] trait and the data that crosses it: [`Observation`] in, [`Command`] out,
//! and the [`PlantConfig`] of each mode as it is entered.
//!
//! Symbols follow the thesis (Keo 2010, chapter 2): roll `alpha` (frame from vertical,
//! positive to the right seen from behind, as in Fig. 2.7), balancer angle `beta` relative
//! to the frame, virtual steering `sigma = tan(phi) / b` (the curvature of the rear
//! contact's path, 1/m), yaw `theta`, rear contact position `x, y`, rear wheel speed
//! `v_r`. Inputs: rear wheel force `F_r`, balancer torque `tau_b`, steering generalised
//! torque `tau_sigma` (the force conjugate to `sigma`, N·m²·… per (2.26); see sim's docs).

/// The robot's actuators: one name for the command channels ([`crate::Channels`]),
/// the drives of [`Health`], the drivers' drive slots and the scenarios' faults, in
/// this order ([`Actuator::ALL`], [`Actuator::index`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Actuator {
    /// The balancer motor (`tau_b`).
    Balancer,
    /// The steering motor (`tau_sigma`).
    Steering,
    /// The rear wheel motor (`F_r`, and the brake).
    RearWheel,
    /// The linear motor of the flywheel balancer (the shift target).
    Shift,
    /// The second (sagittal) balancer axis (`tau_b2`).
    BalancerPitch,
}

impl Actuator {
    /// How many there are.
    pub const COUNT: usize = 5;
    /// Every actuator, in index order.
    pub const ALL: [Actuator; Actuator::COUNT] = [
        Actuator::Balancer,
        Actuator::Steering,
        Actuator::RearWheel,
        Actuator::Shift,
        Actuator::BalancerPitch,
    ];

    /// Its index in [`Actuator::ALL`] (and in [`Health::drives`]).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// Its name in logs and messages (`rear_wheel`; the log's `/health` says
    /// `drive_rear_wheel`).
    pub const fn name(self) -> &'static str {
        match self {
            Actuator::Balancer => "balancer",
            Actuator::Steering => "steering",
            Actuator::RearWheel => "rear_wheel",
            Actuator::Shift => "shift",
            Actuator::BalancerPitch => "balancer_pitch",
        }
    }
}

/// State of one drive as the engine sees it (the drivers map the drive profile's states
/// onto these; the simulator reports [`DriveState::OperationEnabled`] unless a fault is
/// injected).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum DriveState {
    /// Not reported yet (before the first status word).
    #[default]
    Unknown,
    /// Powered but not enabled: no torque.
    Disabled,
    /// Enabled and following commands.
    OperationEnabled,
    /// Quick stop active.
    QuickStop,
    /// Fault: no torque until reset.
    Fault,
}

/// Health of the plant's sensors and actuators. Every flag is named so that `false`
/// (or zero) means "no failure", after PX4's failsafe flags.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Health {
    /// Age of the newest IMU sample at the observation time, s.
    pub imu_age_s: f64,
    /// Age of the oldest encoder stream (balancer, steering, wheel) at the observation time, s.
    pub encoder_age_s: f64,
    /// Age of the newest balancer joint encoder sample, s (a frozen stream ages too).
    pub balancer_encoder_age_s: f64,
    /// Age of the newest steering encoder sample, s.
    pub steering_encoder_age_s: f64,
    /// Age of the newest rear wheel encoder sample, s.
    pub wheel_encoder_age_s: f64,
    /// Drive states, indexed by [`Actuator::index`].
    pub drives: [DriveState; Actuator::COUNT],
    /// A heartbeat from a bus node was missed (robot only).
    pub heartbeat_lost: bool,
    /// Bus errors (error frames, bus-off) since the start.
    pub bus_errors: u32,
    /// Malformed frames counted and ignored since the start.
    pub malformed_frames: u32,
    /// The roll gyro's bias the state estimator has learnt against the IMU's angle, rad/s
    /// (0 where no estimator runs): the gyro-against-angle consistency check (an IMU bias
    /// fault shifts it; the robot file's IMU has 0.2°/s).
    pub imu_gyro_bias_rad_s: f64,
}

impl Health {
    /// The state of `actuator`'s drive.
    pub fn drive(&self, actuator: Actuator) -> DriveState {
        self.drives[actuator.index()]
    }

    /// True when any drive reports [`DriveState::Fault`].
    pub fn any_drive_fault(&self) -> bool {
        self.drives.contains(&DriveState::Fault)
    }
}

/// What the engine knows of the robot at one instant: the estimated state and health.
///
/// Time comes in with the observation: nothing in a tick reads a clock.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Observation {
    /// Time since the start of the run, s.
    pub t_s: f64,
    /// Roll `alpha`, rad.
    pub alpha: f64,
    /// Roll rate `alpha_dot`, rad/s.
    pub alpha_dot: f64,
    /// Balancer angle `beta` relative to the frame, rad (may pass ±π in flywheel mode).
    pub beta: f64,
    /// Balancer rate `beta_dot`, rad/s.
    pub beta_dot: f64,
    /// Virtual steering `sigma = tan(phi)/b`, 1/m.
    pub sigma: f64,
    /// Virtual steering rate, 1/(m·s).
    pub sigma_dot: f64,
    /// Rear wheel speed `v_r`, m/s.
    pub v_r: f64,
    /// Yaw `theta`, rad.
    pub theta: f64,
    /// Rear contact position, m.
    pub x: f64,
    /// Rear contact position, m.
    pub y: f64,
    /// Pitch about the rear contact (wheelie), rad; 0 with both wheels down.
    pub pitch: f64,
    /// Pitch rate, rad/s.
    pub pitch_dot: f64,
    /// Second (sagittal) balancer axis angle, rad.
    pub beta2: f64,
    /// Second balancer axis rate, rad/s.
    pub beta2_dot: f64,
    /// Linear motor position: the balancer mass's distance from the joint, m
    /// (the flywheel balancer's `h_b`; the nominal `h_b` when there is no linear motor).
    pub shift: f64,
    /// The front wheel touches the ground.
    pub front_contact: bool,
    /// Sensor and actuator health.
    pub health: Health,
}

/// What the engine asks of the actuators for one tick. The engine clamps every field to
/// the robot's limits in one place before the plant sees it.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Command {
    /// Balancer torque `tau_b`, N·m.
    pub tau_b: f64,
    /// Steering generalised torque `tau_sigma` (the input of the `sigma` row of (2.26)).
    pub tau_sigma: f64,
    /// Rear wheel force `F_r`, N.
    pub f_r: f64,
    /// Second (sagittal) balancer axis torque, N·m.
    pub tau_b2: f64,
    /// Linear motor (balancer shift) position target, m from the balancer joint.
    pub shift_target: f64,
    /// Brake the rear wheel (safe stop).
    pub brake: bool,
}

/// What a mode needs the plant to be set up as, beyond the commands of its ticks: a part
/// of the mode ([`crate::automaton::Mode::plant`]), fixed when the mission is lowered
/// from the mode's behaviour spec, and handed to the plant when the mode is entered
/// ([`Plant::enter_mode`]). It is the mode's, not a command's: a command holds for one
/// tick, this for the whole mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PlantConfig {
    /// The mode is a phase of a wheelie turn (`BehaviourSpec::Wheelie`): the front wheel
    /// may lift and the second balancer axis is driven. The simulator runs its wheelie
    /// plant from the first tick of such a mode until a mode without it has been entered
    /// and the front wheel is down; the robot needs nothing for it.
    pub wheelie: bool,
}

/// A plant failure that ends the run (not a fault the mission can react to: those are
/// reported through [`Health`]).
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum PlantError {
    /// The numerical integration failed (non-finite state, step size underflow).
    #[error("simulation diverged at t = {t_s} s: {reason}")]
    Diverged {
        /// Time of the failure, s.
        t_s: f64,
        /// What went wrong.
        reason: String,
    },
    /// The robot's bus or drives failed in a way that ends the run.
    #[error("robot I/O failed at t = {t_s} s: {reason}")]
    Io {
        /// Time of the failure, s.
        t_s: f64,
        /// What went wrong.
        reason: String,
    },
}

/// The thing the engine drives: the simulator or the robot.
///
/// One tick of the runtime calls `observe`, then — at the tick a mode is entered —
/// `enter_mode` with that mode's configuration, then `actuate` with the clamped command,
/// then `advance` by the tick period. The simulator integrates its physics in `advance`;
/// the robot waits for its next bus cycle there.
pub trait Plant {
    /// The current observation (estimated state and health) at the plant's current time.
    fn observe(&mut self) -> Observation;
    /// A mode was entered (the initial mode at the first tick, then every transition and
    /// failsafe): set the plant up as `config` says from the next `advance` on. The
    /// default does nothing (the robot needs no set-up per mode).
    fn enter_mode(&mut self, config: &PlantConfig) {
        let _ = config;
    }
    /// Apply a command; it holds until the next `actuate`.
    fn actuate(&mut self, command: &Command);
    /// Advance by `dt` seconds.
    fn advance(&mut self, dt: f64) -> Result<(), PlantError>;
}
