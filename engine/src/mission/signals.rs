//! The named signals guards read, their units and physical ranges.
//!
//! The runtime fills one [`SignalValues`] array per tick from the observation, the active
//! behaviour's status and its own clocks; a compiled guard reads it by index. Booleans and
//! events are `0.0` or `1.0`.

use super::units::Dim;

/// What kind of value a signal carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SignalKind {
    /// A physical quantity.
    Number(Dim),
    /// A condition that holds for a while (`drive_fault`, `front_contact`).
    Flag,
    /// Something that happens at one tick (`segment_done`, `landed`).
    Event,
}

macro_rules! signals {
    ($( $variant:ident = $name:literal $(| $alias:literal)?, $kind:expr, [$lo:expr, $hi:expr], $doc:literal; )*) => {
        /// A named signal of the guard language.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        #[repr(u8)]
        pub enum Signal {
            $( #[doc = $doc] $variant, )*
        }

        impl Signal {
            /// Every signal, in index order.
            pub const ALL: &'static [Signal] = &[$(Signal::$variant),*];
            /// How many signals there are.
            pub const COUNT: usize = Signal::ALL.len();

            /// The name a mission writes.
            pub fn name(self) -> &'static str {
                match self { $(Signal::$variant => $name,)* }
            }

            /// The thesis symbol the code and the log use for it (`alpha` for `roll`: the
            /// field of `/estimate` and `/state`), which a mission may write instead.
            pub fn alias(self) -> Option<&'static str> {
                match self { $(Signal::$variant => None $(.or(Some($alias)))?,)* }
            }

            /// What it carries.
            pub fn kind(self) -> SignalKind {
                match self { $(Signal::$variant => $kind,)* }
            }

            /// The range the value can physically take (SI), for the "can never hold"
            /// check. Generous: a bound here must never be wrong.
            pub fn range(self) -> (f64, f64) {
                match self { $(Signal::$variant => ($lo, $hi),)* }
            }

            /// One line of documentation.
            pub fn doc(self) -> &'static str {
                match self { $(Signal::$variant => $doc,)* }
            }
        }
    };
}

const INF: f64 = f64::INFINITY;
const PI: f64 = std::f64::consts::PI;

signals! {
    Time = "time", SignalKind::Number(Dim::TIME), [0.0, INF], "Time since the start of the run, s.";
    TimeInMode = "time_in_mode", SignalKind::Number(Dim::TIME), [0.0, INF], "Time since the active mode was entered, s.";
    Roll = "roll" | "alpha", SignalKind::Number(Dim::ANGLE), [-PI, PI], "Roll `alpha` of the frame from vertical, positive to the right seen from behind, rad.";
    RollRate = "roll_rate" | "alpha_dot", SignalKind::Number(Dim::ANGULAR_RATE), [-INF, INF], "Roll rate `alpha_dot`, rad/s.";
    Balancer = "balancer" | "beta", SignalKind::Number(Dim::ANGLE), [-INF, INF], "Balancer angle `beta` relative to the frame, rad (whole turns in flywheel mode).";
    BalancerRate = "balancer_rate" | "beta_dot", SignalKind::Number(Dim::ANGULAR_RATE), [-INF, INF], "Balancer rate `beta_dot`, rad/s.";
    Steering = "steering" | "sigma", SignalKind::Number(Dim::CURVATURE), [-INF, INF], "Virtual steering `sigma = tan(phi)/b`, the rear contact path's curvature, 1/m.";
    Speed = "speed" | "v_r", SignalKind::Number(Dim::SPEED), [-INF, INF], "Rear wheel speed `v_r`, m/s.";
    Yaw = "yaw" | "theta", SignalKind::Number(Dim::ANGLE), [-INF, INF], "Yaw `theta`, rad.";
    X = "x", SignalKind::Number(Dim::LENGTH), [-INF, INF], "Rear contact position x, m.";
    Y = "y", SignalKind::Number(Dim::LENGTH), [-INF, INF], "Rear contact position y, m.";
    Pitch = "pitch", SignalKind::Number(Dim::ANGLE), [-PI, PI], "Pitch about the rear contact (wheelie), rad.";
    PitchRate = "pitch_rate" | "pitch_dot", SignalKind::Number(Dim::ANGULAR_RATE), [-INF, INF], "Pitch rate, rad/s.";
    Balancer2 = "balancer2" | "beta2", SignalKind::Number(Dim::ANGLE), [-INF, INF], "Second (sagittal) balancer axis angle, rad.";
    Shift = "shift", SignalKind::Number(Dim::LENGTH), [-INF, INF], "Balancer mass distance from its joint (linear motor), m.";
    Distance = "distance", SignalKind::Number(Dim::LENGTH), [0.0, INF], "Distance travelled by the rear contact since the start of the run, m.";
    DistanceInMode = "distance_in_mode", SignalKind::Number(Dim::LENGTH), [0.0, INF], "Distance travelled since the active mode was entered, m.";
    Progress = "progress", SignalKind::Number(Dim::LENGTH), [-INF, INF], "Progress along the active mode's path segment, m.";
    PathError = "path_error", SignalKind::Number(Dim::LENGTH), [0.0, INF], "Distance of the rear contact from the active path, m (0 without a path).";
    SensorAge = "sensor_age", SignalKind::Number(Dim::TIME), [0.0, INF], "Age of the oldest sensor stream (IMU, encoders), s.";
    ImuAge = "imu_age", SignalKind::Number(Dim::TIME), [0.0, INF], "Age of the newest IMU sample (a frozen stream, whose sample counter repeats, ages as a dropped one), s.";
    EncoderAge = "encoder_age", SignalKind::Number(Dim::TIME), [0.0, INF], "Age of the oldest encoder stream (balancer, steering, wheel), s.";
    BalancerEncoderAge = "balancer_encoder_age", SignalKind::Number(Dim::TIME), [0.0, INF], "Age of the newest balancer joint encoder sample, s.";
    SteeringEncoderAge = "steering_encoder_age", SignalKind::Number(Dim::TIME), [0.0, INF], "Age of the newest steering encoder sample, s.";
    WheelEncoderAge = "wheel_encoder_age", SignalKind::Number(Dim::TIME), [0.0, INF], "Age of the newest rear wheel encoder sample, s.";
    BalancerResidual = "balancer_residual", SignalKind::Number(Dim::TORQUE), [0.0, INF], "Balancer torque beyond the commanded one, from command against response (a weak, stuck or saturated drive), |N m|, filtered.";
    DriveResidual = "drive_residual", SignalKind::Number(Dim::FORCE), [0.0, INF], "Rear wheel force beyond the commanded one, from command against response (not while braking), |N|, filtered.";
    ActuatorResidual = "actuator_residual", SignalKind::Number(Dim::NONE), [0.0, INF], "The largest actuator residual over its threshold in the robot file's `monitor` section (1 at the threshold).";
    GyroBias = "gyro_bias", SignalKind::Number(Dim::ANGULAR_RATE), [0.0, INF], "The roll gyro's bias the estimator has learnt against the IMU's angle, |rad/s|: the gyro-against-angle consistency check (the robot file's IMU has 0.2 deg/s; an IMU bias fault shifts it).";
    DriveFault = "drive_fault", SignalKind::Flag, [0.0, 1.0], "Some drive reports a fault.";
    HeartbeatLost = "heartbeat_lost", SignalKind::Flag, [0.0, 1.0], "A bus node missed its heartbeat (robot only).";
    FrontContact = "front_contact", SignalKind::Flag, [0.0, 1.0], "The front wheel touches the ground.";
    SegmentDone = "segment_done", SignalKind::Event, [0.0, 1.0], "The active mode's segment, stop or turn is finished (latched until the mode is left).";
    FrontWheelLifted = "front_wheel_lifted", SignalKind::Event, [0.0, 1.0], "The front wheel left the ground at this tick.";
    Landed = "landed", SignalKind::Event, [0.0, 1.0], "The front wheel came back to the ground at this tick.";
    Abort = "abort", SignalKind::Event, [0.0, 1.0], "The operator asked to abort (latched).";
    BusErrors = "bus_errors", SignalKind::Number(Dim::NONE), [0.0, INF], "Bus errors (error frames, bus-off) since the start of the run (robot only; 0 in the simulator).";
    MalformedFrames = "malformed_frames", SignalKind::Number(Dim::NONE), [0.0, INF], "Malformed frames counted and ignored since the start of the run (robot only; 0 in the simulator).";
}

impl Signal {
    /// The signal named `name` (its mission name or its thesis symbol).
    pub fn from_name(name: &str) -> Option<Signal> {
        Signal::ALL
            .iter()
            .copied()
            .find(|s| s.name() == name || s.alias() == Some(name))
    }

    /// Index in [`SignalValues`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// True for flags and events.
    pub fn is_boolean(self) -> bool {
        !matches!(self.kind(), SignalKind::Number(_))
    }
}

/// The value of every signal at one tick, indexed by [`Signal::index`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalValues(pub [f64; Signal::COUNT]);

impl Default for SignalValues {
    fn default() -> Self {
        SignalValues([0.0; Signal::COUNT])
    }
}

impl SignalValues {
    /// The value of one signal.
    pub fn get(&self, s: Signal) -> f64 {
        self.0[s.index()]
    }
    /// Set one signal.
    pub fn set(&mut self, s: Signal, v: f64) {
        self.0[s.index()] = v;
    }
    /// Set a boolean signal.
    pub fn set_bool(&mut self, s: Signal, v: bool) {
        self.0[s.index()] = if v { 1.0 } else { 0.0 };
    }
    /// Read a boolean signal.
    pub fn is_set(&self, s: Signal) -> bool {
        self.0[s.index()] != 0.0
    }
}

/// The names of all signals, for "expected one of ..." messages.
pub fn all_names() -> String {
    Signal::ALL
        .iter()
        .map(|s| s.name())
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_round_trip() {
        for (i, s) in Signal::ALL.iter().enumerate() {
            assert_eq!(s.index(), i);
            assert_eq!(Signal::from_name(s.name()), Some(*s));
        }
        assert_eq!(Signal::from_name("rol"), None);
    }

    /// A thesis symbol names the same signal as the mission's word, and is the field the
    /// log writes for it (`/estimate`'s `alpha` is `roll`): one name per thing, read either
    /// way. No alias is another signal's name.
    #[test]
    fn thesis_symbols_are_aliases() {
        assert_eq!(Signal::from_name("alpha"), Some(Signal::Roll));
        assert_eq!(Signal::from_name("beta_dot"), Some(Signal::BalancerRate));
        assert_eq!(Signal::from_name("sigma"), Some(Signal::Steering));
        assert_eq!(Signal::from_name("v_r"), Some(Signal::Speed));
        for s in Signal::ALL {
            if let Some(a) = s.alias() {
                assert!(Signal::ALL.iter().all(|o| o.name() != a), "{a}");
            }
        }
    }
}
