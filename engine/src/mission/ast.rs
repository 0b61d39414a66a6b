//! The mission language's types: what an author writes in RON (see `missions/README.md`
//! for the reference with an example of every construct).
//!
//! Every physical number is a string with its unit (`"1.2 m/s"`), read by
//! [`super::units`]; guards are strings in the guard language ([`super::guard`]). Values
//! that later checks must point at are [`Spanned`], so a diagnostic can name the file,
//! line and column.

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::mission::path::Turn;
use crate::source::Spanned;

/// A text value with its place in the file.
pub type Text = Spanned<String>;

/// A mission file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mission {
    /// Name, for logs and summaries.
    pub name: Text,
    /// The robot file, relative to the mission file (`"robots/passol.ron"`).
    pub robot: Text,
    /// Library files whose sub-missions and failsafes this mission uses.
    #[serde(default)]
    pub include: Vec<Text>,
    /// How every step balances unless it says otherwise.
    #[serde(default)]
    pub balance: Option<Spanned<BalanceChoice>>,
    /// Which balance law, unless a step says otherwise.
    #[serde(default)]
    pub controller: Option<crate::mission::spec::Controller>,
    /// Acceleration of the speed profiles, unless a step says otherwise (default: the
    /// robot's `a_max` / 2).
    #[serde(default)]
    pub accel: Option<Text>,
    /// Failsafes: hold in every mode, before any transition, first listed first.
    #[serde(default)]
    pub failsafes: Vec<FailsafeDecl>,
    /// The safe stop's deceleration and hold time.
    #[serde(default)]
    pub safe_stop: Option<SafeStopDecl>,
    /// The end the mission expects (a fault-injection mission expects its safe stop).
    #[serde(default)]
    pub expect: Expect,
    /// The sequence: each step is a mode; each ends (by default on `segment_done`) into
    /// the next; the last ends the mission.
    pub steps: Spanned<Vec<Step>>,
    /// Modes outside the sequence, reached only by transitions and failsafes (recovery).
    #[serde(default)]
    pub modes: Vec<Step>,
    /// Reusable sub-missions defined here.
    #[serde(default)]
    pub subs: Vec<SubDecl>,
    /// Disturbances and faults for dry runs (the robot ignores them).
    #[serde(default)]
    pub scenario: Vec<Spanned<ScenarioDecl>>,
}

/// An included file: sub-missions and failsafes to share.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Library {
    /// Further includes.
    #[serde(default)]
    pub include: Vec<Text>,
    /// Sub-missions.
    #[serde(default)]
    pub subs: Vec<SubDecl>,
    /// Failsafes added to every mission that includes this file (after its own).
    #[serde(default)]
    pub failsafes: Vec<FailsafeDecl>,
}

/// The end a mission expects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
pub enum Expect {
    /// The sequence runs to its end.
    #[default]
    Completed,
    /// The mission is expected to end in its safe stop (fault injection).
    SafeStop,
}

/// How a step balances.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
pub enum BalanceChoice {
    /// The balancer alone (mass out).
    Balancer,
    /// The flywheel (mass at the centre).
    Flywheel,
    /// Switching between balancer and flywheel by the switching law.
    Switching,
    /// Steering and balancer together, weighted by γ (the thesis used 1 and 2).
    Cooperative {
        /// The weighting gain γ ≥ 0.
        gamma: f64,
    },
}

/// A failsafe.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Failsafe")]
pub struct FailsafeDecl {
    /// Name, for logs.
    pub name: Text,
    /// The guard.
    pub when: Text,
    /// Where it takes the robot.
    pub then: Spanned<Target>,
}

/// Where a failsafe or transition goes.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub enum Target {
    /// The safe stop.
    SafeStop,
    /// A named mode.
    Goto(String),
}

/// The safe stop's parameters.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "SafeStop")]
pub struct SafeStopDecl {
    /// Deceleration (default: the robot's `a_max`).
    #[serde(default)]
    pub decel: Option<Text>,
    /// How long to hold balance once stopped before the run ends (default `1 s`).
    #[serde(default)]
    pub hold: Option<Text>,
    /// How long the safe stop may take, from its entry to the end of its hold, before the
    /// drives are quick-stopped (outcome `quick_stop`). Default
    /// [`crate::mission::analyze::default_safe_stop_timeout_s`]: twice the stop from the
    /// robot's top speed at the deceleration, the hold, and 5 s.
    #[serde(default)]
    pub timeout: Option<Text>,
}

/// A transition written by the author.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct On {
    /// The guard.
    pub when: Text,
    /// The target: a mode's name, `"done"` or `"safe_stop"`.
    pub goto: Text,
    /// Lower first; default 0; the step's own end has priority 100.
    #[serde(default)]
    pub priority: i32,
    /// What the target's behaviour does on entry.
    #[serde(default)]
    pub reset: crate::automaton::Reset,
}

/// A sub-mission: steps with parameters.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Sub")]
pub struct SubDecl {
    /// Name, used by `Use(sub: ...)`.
    pub name: Text,
    /// Parameters; `$name` in any text of the steps is replaced by the argument.
    #[serde(default)]
    pub params: Vec<ParamDecl>,
    /// The steps.
    pub steps: Spanned<Vec<Step>>,
}

/// A parameter of a sub-mission.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, rename = "Param")]
pub struct ParamDecl {
    /// Name (`speed` is used as `$speed`).
    pub name: Text,
    /// Default text; without one the argument is required.
    #[serde(default)]
    pub default: Option<Text>,
}

/// What every step may say besides its own fields.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Common {
    /// The mode's name (default: `<kind>-<n>`).
    #[serde(default)]
    pub name: Option<Text>,
    /// How this step balances.
    #[serde(default)]
    pub balance: Option<Spanned<BalanceChoice>>,
    /// The guard that ends the step (instead of its default).
    #[serde(default)]
    pub until: Option<Text>,
    /// Where the step's end goes (instead of the next step).
    #[serde(default)]
    pub next: Option<Text>,
    /// Extra transitions.
    #[serde(default)]
    pub on: Vec<On>,
    /// A condition that must hold throughout; if it fails, the safe stop.
    #[serde(default)]
    pub invariant: Option<Text>,
}

macro_rules! step_structs {
    ($( $(#[$m:meta])* $name:ident { $( $(#[$fm:meta])* $field:ident : $ty:ty ),* $(,)? } )*) => {
        $(
            $(#[$m])*
            #[derive(Debug, Clone, Deserialize)]
            #[serde(deny_unknown_fields)]
            pub struct $name {
                $( $(#[$fm])* pub $field: $ty, )*
                /// The mode's name (default: `<kind>-<n>`).
                #[serde(default)]
                pub name: Option<Text>,
                /// How this step balances.
                #[serde(default)]
                pub balance: Option<Spanned<BalanceChoice>>,
                /// The guard that ends the step (instead of its default).
                #[serde(default)]
                pub until: Option<Text>,
                /// Where the step's end goes (instead of the next step).
                #[serde(default)]
                pub next: Option<Text>,
                /// Extra transitions.
                #[serde(default)]
                pub on: Vec<On>,
                /// A condition that must hold throughout; if it fails, the safe stop.
                #[serde(default)]
                pub invariant: Option<Text>,
            }

            impl $name {
                /// The fields every step has.
                pub fn common(&self) -> Common {
                    Common {
                        name: self.name.clone(),
                        balance: self.balance.clone(),
                        until: self.until.clone(),
                        next: self.next.clone(),
                        on: self.on.clone(),
                        invariant: self.invariant.clone(),
                    }
                }
            }
        )*
    };
}

step_structs! {
    /// A straight segment.
    StraightStep { /// Length (`"5 m"`).
        length: Text, /// Cruise speed.
        speed: Text, /// Acceleration of the speed ramps.
        #[serde(default)] accel: Option<Text> }
    /// A circular arc.
    ArcStep { /// Radius.
        radius: Text, /// Angle turned (`"90 deg"`).
        angle: Text, /// Left or Right.
        turn: Turn, /// Cruise speed.
        speed: Text, /// Acceleration of the speed ramps.
        #[serde(default)] accel: Option<Text> }
    /// Whole circles.
    CircleStep { /// Radius.
        radius: Text, /// Left or Right.
        turn: Turn, /// Cruise speed.
        speed: Text, /// Number of laps (default 1).
        #[serde(default)] laps: Option<Spanned<f64>>, /// Acceleration of the speed ramps.
        #[serde(default)] accel: Option<Text> }
    /// A sinusoidal weave.
    SinusoidStep { /// Base line length.
        length: Text, /// Lateral amplitude.
        amplitude: Text, /// Wavelength.
        wavelength: Text, /// Cruise speed.
        speed: Text, /// Acceleration of the speed ramps.
        #[serde(default)] accel: Option<Text> }
    /// A figure eight (lemniscate of Bernoulli).
    FigureEightStep { /// Half-width (crossing to a lobe's tip).
        size: Text, /// Side of the first lobe.
        turn: Turn, /// Cruise speed.
        speed: Text, /// Acceleration of the speed ramps.
        #[serde(default)] accel: Option<Text> }
    /// Straight legs through waypoints (metres, in the frame of the step's start:
    /// x ahead, y to the left), corners rounded.
    PolylineStep { /// Waypoints, m.
        points_m: Spanned<Vec<(f64, f64)>>, /// Radius of the corner arcs.
        corner_radius: Text, /// Cruise speed.
        speed: Text, /// Acceleration of the speed ramps.
        #[serde(default)] accel: Option<Text> }
    /// Balance at a standstill.
    BalanceStep { /// How long (without it the step needs `until` or `on`).
        #[serde(default)] duration: Option<Text> }
    /// Brake to a standstill and hold, balancing.
    StopStep { /// Deceleration (default: the robot's `a_max` / 2).
        #[serde(default)] decel: Option<Text> }
    /// A wheelie turn: lift the front wheel, turn on the rear wheel, land.
    WheelieTurnStep { /// Heading change (`"90 deg"`).
        angle: Text, /// Left or Right.
        direction: Turn, /// Forward speed during the turn.
        speed: Text }
    /// A sub-mission, inlined with its arguments.
    UseStep { /// The sub-mission's name.
        sub: Text, /// Arguments by parameter name.
        #[serde(default)] args: BTreeMap<String, Text> }
}

/// A step of a sequence; each becomes one mode (a wheelie turn three, a sub-mission its
/// steps).
#[derive(Debug, Clone, Deserialize)]
pub enum Step {
    /// A straight segment.
    Straight(StraightStep),
    /// A circular arc.
    Arc(ArcStep),
    /// Whole circles.
    Circle(CircleStep),
    /// A sinusoidal weave.
    Sinusoid(SinusoidStep),
    /// A figure eight.
    FigureEight(FigureEightStep),
    /// A polyline through waypoints.
    Polyline(PolylineStep),
    /// Stationary balance.
    Balance(BalanceStep),
    /// A stop.
    Stop(StopStep),
    /// A wheelie turn.
    WheelieTurn(WheelieTurnStep),
    /// A sub-mission.
    Use(UseStep),
}

impl Step {
    /// The kind's name, used in default mode names.
    pub fn kind(&self) -> &'static str {
        match self {
            Step::Straight(_) => "straight",
            Step::Arc(_) => "arc",
            Step::Circle(_) => "circle",
            Step::Sinusoid(_) => "sinusoid",
            Step::FigureEight(_) => "figure-eight",
            Step::Polyline(_) => "polyline",
            Step::Balance(_) => "balance",
            Step::Stop(_) => "stop",
            Step::WheelieTurn(_) => "wheelie-turn",
            Step::Use(_) => "use",
        }
    }

    /// The fields every step has.
    pub fn common(&self) -> Common {
        match self {
            Step::Straight(s) => s.common(),
            Step::Arc(s) => s.common(),
            Step::Circle(s) => s.common(),
            Step::Sinusoid(s) => s.common(),
            Step::FigureEight(s) => s.common(),
            Step::Polyline(s) => s.common(),
            Step::Balance(s) => s.common(),
            Step::Stop(s) => s.common(),
            Step::WheelieTurn(s) => s.common(),
            Step::Use(s) => s.common(),
        }
    }
}

/// A sensor fault's effect as written.
#[derive(Debug, Clone, Deserialize)]
pub enum SensorFaultDecl {
    /// No new samples.
    Dropout,
    /// Samples repeat the last value.
    Freeze,
    /// A constant offset (an angle for the IMU and the joint encoders, a speed for the
    /// wheel encoder).
    Bias(Text),
    /// Extra white noise of this standard deviation (same units as `Bias`).
    Noise(Text),
}

/// An actuator fault's effect as written.
#[derive(Debug, Clone, Deserialize)]
pub enum ActuatorFaultDecl {
    /// Holds its output.
    Stuck,
    /// Output scaled by this factor in (0, 1).
    Weak(Spanned<f64>),
    /// Output saturates at this torque, force or length.
    Saturated(Text),
    /// The drive goes to fault.
    DriveFault,
}

/// What a bus fault does, as written (`Loss(probability: 0.3)`, `Delay(by: "60 ms")`,
/// `Malformed(probability: 0.2)`, `BusOff`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum BusFaultDecl {
    /// Each frame (or each frame one node sends) is lost with this probability, in [0, 1].
    Loss {
        /// Probability of losing a frame.
        probability: Spanned<f64>,
        /// Only the frames this node sends (default: every frame).
        #[serde(default)]
        node: Option<Spanned<i64>>,
    },
    /// Frames to the computer arrive this much later.
    Delay {
        /// Extra delay (a time).
        by: Text,
    },
    /// Each frame to the computer is corrupted with this probability, in [0, 1].
    Malformed {
        /// Probability of corrupting a frame.
        probability: Spanned<f64>,
    },
    /// The computer's bus controller goes bus-off.
    BusOff,
}

/// What a node fault does, as written (`NoHeartbeat(node: 3)`, `Silent(node: 10)`,
/// `DriveFault(actuator: Balancer, emcy: 0x2310)`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum NodeFaultDecl {
    /// The node stops its heartbeat only.
    NoHeartbeat {
        /// Node id (the robot's bus says which exist).
        node: Spanned<i64>,
    },
    /// The node sends nothing.
    Silent {
        /// Node id (the robot's bus says which exist).
        node: Spanned<i64>,
    },
    /// The actuator's drive goes to fault.
    DriveFault {
        /// The actuator.
        actuator: crate::scenario::Actuator,
        /// The error code the drive reports (the robot's bus says the range and the
        /// default).
        #[serde(default)]
        emcy: Option<Spanned<i64>>,
    },
}

/// A scenario item as written. `at` is a time (`"3 s"`) or a distance (`"12 m"`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ScenarioDecl {
    /// A lateral push (impulse `"N*s"`, positive to the right, at a height).
    Push {
        /// When.
        at: Text,
        /// Impulse.
        impulse: Text,
        /// Height above the ground (default `"0.8 m"`).
        #[serde(default)]
        height: Option<Text>,
    },
    /// A side-wind roll torque.
    Wind {
        /// Mean torque.
        mean: Text,
        /// Gust standard deviation (default `"0 N*m"`).
        #[serde(default)]
        gust: Option<Text>,
        /// Start time.
        from: Text,
        /// End time (default: the end of the run).
        #[serde(default)]
        until: Option<Text>,
    },
    /// Rough ground between two distances.
    RoughGround {
        /// Bump height.
        amplitude: Text,
        /// Typical wavelength.
        wavelength: Text,
        /// Start distance.
        from: Text,
        /// End distance.
        until: Text,
    },
    /// A sensor fault.
    SensorFault {
        /// Which sensor.
        sensor: crate::scenario::Sensor,
        /// What happens.
        fault: SensorFaultDecl,
        /// When.
        at: Text,
        /// How long (default: the rest of the run).
        #[serde(default)]
        duration: Option<Text>,
    },
    /// An actuator fault.
    ActuatorFault {
        /// Which actuator.
        actuator: crate::scenario::Actuator,
        /// What happens.
        fault: ActuatorFaultDecl,
        /// When.
        at: Text,
        /// How long (default: the rest of the run).
        #[serde(default)]
        duration: Option<Text>,
    },
    /// A fault of the robot's bus (applied by `draisine run --emulate` only).
    BusFault {
        /// What happens.
        kind: Spanned<BusFaultDecl>,
        /// Start time.
        from: Text,
        /// End time (default: the end of the run).
        #[serde(default)]
        until: Option<Text>,
    },
    /// A fault of one bus node (applied by `draisine run --emulate` only).
    NodeFault {
        /// What happens.
        kind: Spanned<NodeFaultDecl>,
        /// Start time.
        from: Text,
        /// End time (default: the end of the run).
        #[serde(default)]
        until: Option<Text>,
    },
}
