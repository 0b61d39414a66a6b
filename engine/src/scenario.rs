//! Scenario items for dry runs: disturbances and faults, declared by a mission and applied
//! by the simulator (the robot ignores them; the robot emulator applies bus faults).
//!
//! These are the *resolved* forms, in SI units, that the mission loader produces from the
//! mission's `scenario: [...]` list and the simulator consumes. Everything random in them
//! is drawn from the run's seed, so a run is reproducible.

use serde::{Deserialize, Serialize};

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

/// Which actuator an actuator fault hits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Actuator {
    /// The balancer motor (`tau_b`).
    Balancer,
    /// The steering motor (`tau_sigma`).
    Steering,
    /// The rear wheel motor (`F_r`).
    RearWheel,
    /// The linear motor of the flywheel balancer.
    Shift,
    /// The second (sagittal) balancer axis.
    BalancerPitch,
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
}

/// The scenario of a dry run: all its items, in the order the mission declared them.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Scenario {
    /// The items.
    pub items: Vec<ScenarioItem>,
}
