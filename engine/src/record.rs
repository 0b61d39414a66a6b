//! The record of one tick and the [`Recorder`] hook.
//!
//! The runtime fills one [`TickRecord`] per tick, after the command has been clamped and
//! handed to the plant, and passes it to its recorder. The record borrows the mode name and
//! the tick's events from the runtime (they live in the compiled automaton), so building
//! it allocates nothing.

use crate::behaviour::{BehaviourStatus, Reference};
use crate::plant::{Command, Observation};

/// What kind of thing an [`Event`] reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum EventKind {
    /// A mission transition was taken (the new mode is the record's `mode`).
    Transition,
    /// A failsafe fired; the message says its cause.
    Failsafe,
    /// A path segment or turn finished.
    SegmentDone,
    /// A scenario item (push, wind, fault) began or ended (dry runs only).
    Scenario,
    /// The guards chattered: more transitions were due than one tick allows.
    Chattering,
    /// Anything else worth a line in the log, informational.
    Info,
    /// A warning (a limit held for long, a stale sensor that recovered, ...).
    Warning,
    /// An error that ended the run (plant diverged, bus failure).
    Error,
}

impl EventKind {
    /// Every kind, in declaration order.
    pub const ALL: [EventKind; 8] = [
        EventKind::Transition,
        EventKind::Failsafe,
        EventKind::SegmentDone,
        EventKind::Scenario,
        EventKind::Chattering,
        EventKind::Info,
        EventKind::Warning,
        EventKind::Error,
    ];

    /// The name used in logs and summaries (`"failsafe"`, ...).
    pub const fn name(self) -> &'static str {
        match self {
            EventKind::Transition => "transition",
            EventKind::Failsafe => "failsafe",
            EventKind::SegmentDone => "segment_done",
            EventKind::Scenario => "scenario",
            EventKind::Chattering => "chattering",
            EventKind::Info => "info",
            EventKind::Warning => "warning",
            EventKind::Error => "error",
        }
    }

    /// The kind with this [`EventKind::name`].
    pub fn from_name(name: &str) -> Option<EventKind> {
        EventKind::ALL.into_iter().find(|k| k.name() == name)
    }
}

/// Something that happened during a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Event<'a> {
    /// What kind of event.
    pub kind: EventKind,
    /// What happened, for a person: a failsafe's cause, the guard that fired.
    pub message: &'a str,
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
    /// Distance travelled by the rear contact since the start, m.
    pub distance_m: f64,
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
