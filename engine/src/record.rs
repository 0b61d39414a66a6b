//! The record of one tick and the [`Recorder`] hook.
//!
//! The runtime fills one [`TickRecord`] per tick, after the command has been clamped and
//! handed to the plant, and passes it to its recorder. The record borrows the mode name and
//! the tick's events from the runtime (they live in the compiled automaton), so building
//! it allocates nothing.

use crate::behaviour::{BehaviourStatus, Reference};
use crate::plant::{Command, Observation};

/// What kind of thing an [`Event`] reports: the one event vocabulary of a run, shared by
/// the runtime, the log, the run's summary and the review (each kind's [`EventKind::name`]
/// is what they all print).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum EventKind {
    /// A mission transition was taken (the new mode is the record's `mode`).
    Transition,
    /// A failsafe fired; the message says its cause.
    Failsafe,
    /// A mode's invariant failed (a failsafe of that mode alone).
    Invariant,
    /// A path segment, stop or turn finished.
    SegmentDone,
    /// The front wheel left the ground.
    FrontWheelLifted,
    /// The front wheel came back to the ground.
    Landed,
    /// An abort was asked for (the operator, or the runner at the time limit).
    Abort,
    /// The guards chattered: more transitions were due than one tick allows.
    Chattering,
    /// The robot's limits changed a command (the first tick of a run of clamped ticks).
    Clamped,
    /// The run ended (the message names the outcome).
    Finished,
    /// The run passed its time limit: the failsafe policy takes the robot to its safe stop
    /// (the message names the mode left; the cause is `time_limit`).
    TimeLimit,
    /// The plant failed (the simulation diverged, the bus failed).
    PlantError,
    /// The drivers' watchdog saw the bus or a node change (on the robot or its emulator).
    Drivers,
    /// A scenario item (push, wind, fault) began or ended (dry runs only).
    Scenario,
    /// Anything else worth a line, informational (and the kind of a log's event whose
    /// name this version does not know).
    Info,
    /// A warning (a limit held for long, a stale sensor that recovered, ...).
    Warning,
    /// An error that ended the run.
    Error,
}

impl EventKind {
    /// Every kind, in declaration order.
    pub const ALL: [EventKind; 17] = [
        EventKind::Transition,
        EventKind::Failsafe,
        EventKind::Invariant,
        EventKind::SegmentDone,
        EventKind::FrontWheelLifted,
        EventKind::Landed,
        EventKind::Abort,
        EventKind::Chattering,
        EventKind::Clamped,
        EventKind::Finished,
        EventKind::TimeLimit,
        EventKind::PlantError,
        EventKind::Drivers,
        EventKind::Scenario,
        EventKind::Info,
        EventKind::Warning,
        EventKind::Error,
    ];

    /// The name used in logs, summaries and reviews (`"failsafe"`, ...).
    pub const fn name(self) -> &'static str {
        match self {
            EventKind::Transition => "transition",
            EventKind::Failsafe => "failsafe",
            EventKind::Invariant => "invariant",
            EventKind::SegmentDone => "segment_done",
            EventKind::FrontWheelLifted => "front_wheel_lifted",
            EventKind::Landed => "landed",
            EventKind::Abort => "abort",
            EventKind::Chattering => "chattering",
            EventKind::Clamped => "clamped",
            EventKind::Finished => "finished",
            EventKind::TimeLimit => "time_limit",
            EventKind::PlantError => "plant_error",
            EventKind::Drivers => "drivers",
            EventKind::Scenario => "scenario",
            EventKind::Info => "info",
            EventKind::Warning => "warning",
            EventKind::Error => "error",
        }
    }

    /// The kind with this [`EventKind::name`].
    pub fn from_name(name: &str) -> Option<EventKind> {
        EventKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// A failsafe of the mission, a mode's invariant or the run's time limit: what the
    /// failsafe policy brings the robot to its safe stop (or a recovery mode) for.
    pub const fn is_failsafe(self) -> bool {
        matches!(
            self,
            EventKind::Failsafe | EventKind::Invariant | EventKind::TimeLimit
        )
    }
}

impl std::fmt::Display for EventKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

/// Compares the kind's [`EventKind::name`] (`kind == "failsafe"`).
impl PartialEq<&str> for EventKind {
    fn eq(&self, name: &&str) -> bool {
        self.name() == *name
    }
}

impl serde::Serialize for EventKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// Something that happened during a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Event<'a> {
    /// What kind of event.
    pub kind: EventKind,
    /// What happened, for a person: a failsafe's cause, the guard that fired, the values
    /// that fired it.
    pub message: &'a str,
    /// The name of its cause, typed data beside the text: a failsafe event's failsafe
    /// (`sensor_stale`), `invariant of MODE`, `time_limit`; for a run's end in a safe stop
    /// (`fell`, `quick_stop`) the cause that led there. `None` for every other event.
    pub cause: Option<&'a str>,
}

/// What the plant's true state says of a run's distance and path error (the simulator,
/// the emulated robot): the figures of its summary, the estimate's beside them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TruthTrack {
    /// Distance travelled by the true rear contact since the start, m.
    pub distance_m: f64,
    /// The active mode tracks a path.
    pub tracks_path: bool,
    /// Signed distance of the true rear contact from that path, m (0 when not tracking).
    pub lateral_error_m: f64,
}

/// Everything one tick of a run leaves in the log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickRecord<'a> {
    /// Time of the tick (the observation's time), s.
    pub t_s: f64,
    /// Name of the active mode after this tick's transitions.
    pub mode: &'a str,
    /// The estimate the behaviours used.
    pub observation: Observation,
    /// The plant's true state, when the plant knows it (the simulator; `None` on the robot).
    pub truth: Option<Observation>,
    /// The mode's set-points for this tick.
    pub reference: Reference,
    /// The command the behaviours asked for, before the robot's limits.
    pub command_requested: Command,
    /// The command handed to the plant, after clamping to the robot's limits.
    pub command_applied: Command,
    /// The active path behaviour's status (progress, lateral error, segment done).
    pub status: BehaviourStatus,
    /// Distance travelled by the rear contact since the start, m (from the estimate's speed,
    /// as the guards see it).
    pub distance_m: f64,
    /// The distance and path error of the true state, where the plant knows it.
    pub truth_track: Option<TruthTrack>,
    /// Events of this tick (transitions, failsafes, ...), in the order they happened.
    pub events: &'a [Event<'a>],
}

/// The runtime's logging hook, called once per tick with that tick's record.
///
/// A recorder must not fail the run: one that cannot write keeps its first error and
/// reports it when it is finished (see `McapRecorder::finish`).
pub trait Recorder {
    /// Record one tick.
    fn record(&mut self, tick: &TickRecord<'_>);
}

/// A recorder that keeps nothing (runs without `--log`, sweeps).
#[derive(Debug, Clone, Copy, Default)]
pub struct NullRecorder;

impl Recorder for NullRecorder {
    fn record(&mut self, _tick: &TickRecord<'_>) {}
}

impl<R: Recorder + ?Sized> Recorder for &mut R {
    fn record(&mut self, tick: &TickRecord<'_>) {
        (**self).record(tick);
    }
}

impl<R: Recorder + ?Sized> Recorder for Box<R> {
    fn record(&mut self, tick: &TickRecord<'_>) {
        (**self).record(tick);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn event_kind_names_round_trip() {
        for kind in EventKind::ALL {
            assert_eq!(EventKind::from_name(kind.name()), Some(kind));
        }
        assert_eq!(EventKind::from_name("nonsense"), None);
    }
}
