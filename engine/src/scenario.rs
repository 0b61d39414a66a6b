//! Scenario items for dry runs: disturbances and faults, declared by a mission and applied
//! by the simulator (the robot ignores them; the robot emulator applies bus faults).
//!
//! Bus and node faults ([`ScenarioItem::BusFault`], [`ScenarioItem::NodeFault`]) act on
//! the robot's bus: only the robot emulator (`draisine run --emulate`) applies them;
//! the simulator, which has no bus, and the real robot ignore them. The engine keeps
//! them as the mission declares them; what a node id or a drive's fault code may be is
//! the plant side's to say ([`FaultTarget`]), and `draisine-drivers` turns them into
//! frames.
//!
//! These are the *resolved* forms, in SI units, that the mission loader produces from the
//! mission's `scenario: [...]` list and the simulator consumes. Everything random in them
//! is drawn from the run's seed, so a run is reproducible.

use serde::{Deserialize, Serialize};

pub use crate::plant::Actuator;

/// When a scenario item starts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Trigger {
    /// At a simulated time, s.
    AtTime(f64),
    /// When the distance travelled by the rear contact reaches this, m.
    AtDistance(f64),
}

/// Which sensor a sensor fault hits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Sensor {
    /// The inertial measurement unit (roll, roll rate, yaw rate, pitch).
    Imu,
    /// The balancer joint encoder.
    BalancerEncoder,
    /// The steering encoder.
    SteeringEncoder,
    /// The rear wheel encoder.
    WheelEncoder,
}

/// What a sensor fault does.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum SensorFault {
    /// No new samples: the observation ages (`Health` shows it).
    Dropout,
    /// Samples keep coming but repeat the last value.
    Freeze,
    /// A constant offset is added, in the sensor's SI unit (rad, rad/s, m/s).
    Bias(f64),
    /// Extra white noise of this standard deviation, in the sensor's SI unit.
    Noise(f64),
}

/// What an actuator fault does.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ActuatorFault {
    /// The actuator holds the output it had when the fault began.
    Stuck,
    /// The output is scaled by this factor in (0, 1).
    Weak(f64),
    /// The output saturates at this magnitude (N·m, N or m).
    Saturated(f64),
    /// The drive goes to fault: zero output, reported in `Health`.
    DriveFault,
}

/// What a bus fault does to the emulated bus, as declared.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum BusFaultKind {
    /// Each frame is lost with this probability (0..=1), drawn from the run's seed;
    /// with `node`, only the frames that node sends.
    Loss {
        /// Probability of losing a frame.
        probability: f64,
        /// Only the frames of this node (an id [`FaultTarget::node`] accepted); `None`
        /// for every frame.
        node: Option<u8>,
    },
    /// Every frame to the computer arrives this much later, s.
    Delay {
        /// Extra delay, s.
        delay_s: f64,
    },
    /// Each frame to the computer is corrupted (cut or garbled) with this probability.
    Malformed {
        /// Probability of corrupting a frame.
        probability: f64,
    },
    /// The computer's bus controller goes bus-off: it neither sends nor receives.
    BusOff,
}

/// What a node fault does to one emulated bus node, as declared (the node ids and the
/// fault code as [`FaultTarget`] accepted them).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum NodeFaultKind {
    /// The node stops its heartbeat only.
    NoHeartbeat {
        /// Node id.
        node: u8,
    },
    /// The node sends nothing at all (a dead node or a broken wire).
    Silent {
        /// Node id.
        node: u8,
    },
    /// The drive of this actuator goes to fault (once, at the fault's start) and reports
    /// this error code; it stays in fault until the computer resets it.
    DriveFault {
        /// The actuator.
        actuator: Actuator,
        /// The error code the drive reports ([`FaultTarget::drive_fault_code`]).
        code: u16,
    },
}

/// One disturbance or fault of a dry run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ScenarioItem {
    /// A lateral push on the frame: an impulse (N·s, positive to the right seen from
    /// behind, the direction of positive roll) applied at a height above the ground (m).
    Push {
        /// When.
        at: Trigger,
        /// Impulse, N·s.
        impulse_n_s: f64,
        /// Height of application above the ground, m.
        height_m: f64,
    },
    /// A roll torque from side wind: a steady part and a gust part (seeded random, with
    /// this standard deviation), N·m, from a start time to an end time (s).
    Wind {
        /// Mean roll torque, N·m.
        mean_nm: f64,
        /// Gust standard deviation, N·m.
        gust_std_nm: f64,
        /// Start, s.
        from_s: f64,
        /// End, s (`f64::INFINITY` for the rest of the run).
        until_s: f64,
    },
    /// Rough ground between two distances: seeded random bumps that tilt the contact
    /// (roll disturbance), with an amplitude (m) and a typical wavelength (m).
    RoughGround {
        /// Bump height, m.
        amplitude_m: f64,
        /// Typical bump wavelength, m.
        wavelength_m: f64,
        /// Start distance, m.
        from_m: f64,
        /// End distance, m.
        until_m: f64,
    },
    /// A sensor fault for a duration (s; `f64::INFINITY` for the rest of the run).
    Sensor {
        /// Which sensor.
        sensor: Sensor,
        /// What happens to it.
        fault: SensorFault,
        /// When it begins.
        at: Trigger,
        /// How long, s.
        duration_s: f64,
    },
    /// An actuator fault for a duration (s; `f64::INFINITY` for the rest of the run).
    Actuator {
        /// Which actuator.
        actuator: Actuator,
        /// What happens to it.
        fault: ActuatorFault,
        /// When it begins.
        at: Trigger,
        /// How long, s.
        duration_s: f64,
    },
    /// A fault of the robot's bus from a start time to an end time (s, mission time;
    /// `f64::INFINITY` for the rest of the run). Applied by the robot emulator only.
    BusFault {
        /// What happens.
        kind: BusFaultKind,
        /// Start, s.
        from_s: f64,
        /// End, s.
        until_s: f64,
    },
    /// A fault of one bus node from a start time to an end time (s, mission time;
    /// `f64::INFINITY` for the rest of the run). Applied by the robot emulator only.
    NodeFault {
        /// What happens.
        kind: NodeFaultKind,
        /// Start, s.
        from_s: f64,
        /// End, s.
        until_s: f64,
    },
}

impl ScenarioItem {
    /// True for the items only the robot emulator applies (bus and node faults).
    pub fn is_bus_fault(&self) -> bool {
        matches!(
            self,
            ScenarioItem::BusFault { .. } | ScenarioItem::NodeFault { .. }
        )
    }
}

/// Why the plant side refuses a fault, said to the mission's author at the culprit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    /// What is wrong.
    pub reason: String,
    /// How to put it right ("" for nothing to add).
    pub help: String,
}

impl Refusal {
    /// A refusal with its help.
    pub fn new(reason: impl Into<String>, help: impl Into<String>) -> Refusal {
        Refusal {
            reason: reason.into(),
            help: help.into(),
        }
    }
}

/// What the plant side can inject: the mission check asks it about every bus and node
/// fault (`draisine_drivers::bus::BusNodes` answers from the robot file's `bus` section
/// and the bus protocol's rules), so the engine knows no bus protocol.
pub trait FaultTarget {
    /// The node a fault names, `id` as written, or why the robot has no such node.
    fn node(&self, id: i64) -> Result<u8, Refusal>;
    /// Whether `actuator` has a drive that can be sent to fault.
    fn drive(&self, actuator: Actuator) -> Result<(), Refusal>;
    /// The error code a drive fault reports: `code` as written, `None` where the mission
    /// gives none.
    fn drive_fault_code(&self, code: Option<i64>) -> Result<u16, Refusal>;
}

/// The target when nothing is known of the plant (engine-only checks and tests): every
/// fault whose numbers fit the scenario's types is accepted; a missing code is 0.
#[derive(Debug, Clone, Copy, Default)]
pub struct AnyTarget;

impl FaultTarget for AnyTarget {
    fn node(&self, id: i64) -> Result<u8, Refusal> {
        u8::try_from(id).map_err(|_| Refusal::new(format!("a node id is 0..=255, found {id}"), ""))
    }
    fn drive(&self, _actuator: Actuator) -> Result<(), Refusal> {
        Ok(())
    }
    fn drive_fault_code(&self, code: Option<i64>) -> Result<u16, Refusal> {
        let code = code.unwrap_or(0);
        u16::try_from(code)
            .map_err(|_| Refusal::new(format!("a fault code is 16 bits, found {code}"), ""))
    }
}

/// The scenario of a dry run: all its items, in the order the mission declared them.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Scenario {
    /// The items.
    pub items: Vec<ScenarioItem>,
}
