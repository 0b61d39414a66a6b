//! [`McapRecorder`] as the runtime's [`crate::runtime::Recorder`]: the engine's tick
//! record (mode numbers, event enums) translated into the log's ([`TickRecord`], with
//! mode names and event texts from the run header).

use std::io::{Seek, Write};

use crate::log::record::{Event, EventKind, TickRecord};
use crate::log::writer::{McapRecorder, RunEnd};
use crate::mission::signals::Signal;
use crate::runtime::{self, Cause, RunHeader};

/// The names the runtime's header gives, kept for the whole run.
#[derive(Debug, Clone, Default)]
pub struct Names {
    modes: Vec<String>,
    failsafes: Vec<String>,
    transitions: Vec<String>,
}

impl Names {
    fn mode(&self, m: u16) -> &str {
        self.modes.get(usize::from(m)).map_or("?", String::as_str)
    }
}

/// The log's kind and text of one runtime event.
fn describe(names: &Names, event: &runtime::Event) -> (EventKind, String) {
    use runtime::Event as E;
    match *event {
        E::ModeChange { from, to, via } => {
            let (f, t) = (names.mode(from), names.mode(to));
            match via {
                Cause::Transition(edge) => {
                    let guard = names
                        .transitions
                        .get(usize::from(edge))
                        .map_or("", String::as_str);
                    (EventKind::Transition, format!("{f} -> {t}: {guard}"))
                }
                Cause::Failsafe(i) => {
                    let name = names
                        .failsafes
                        .get(usize::from(i))
                        .map_or("?", String::as_str);
                    (EventKind::Failsafe, format!("{name}: {f} -> {t}"))
                }
                Cause::Invariant => (
                    EventKind::Failsafe,
                    format!("invariant of {f} failed: {f} -> {t}"),
                ),
            }
        }
        E::SegmentDone { mode } => (EventKind::SegmentDone, names.mode(mode).to_string()),
        E::FrontWheelLifted => (EventKind::Info, "front wheel lifted".into()),
        E::Landed => (EventKind::Info, "landed".into()),
        E::AbortRequested => (EventKind::Warning, "abort requested".into()),
        E::Chattering { mode } => (
            EventKind::Chattering,
            format!(
                "too many transitions in one tick; stayed in {}",
                names.mode(mode)
            ),
        ),
        E::Clamped => (
            EventKind::Info,
            "a command was clamped to the robot's limits".into(),
        ),
        E::Finished(o) => (EventKind::Info, format!("finished: {}", o.name())),
    }
}

impl<W: Write + Seek> runtime::Recorder for McapRecorder<W> {
    fn start(&mut self, header: &RunHeader<'_>) {
        self.names = Names {
            modes: header.modes.to_vec(),
            failsafes: header.failsafes.to_vec(),
            transitions: header.transitions.to_vec(),
        };
    }

    fn record(&mut self, tick: &runtime::TickRecord<'_>) {
        // Event texts are built only on ticks that have events.
        let texts: Vec<(EventKind, String)> = tick
            .events
            .iter()
            .map(|e| describe(&self.names, e))
            .collect();
        let events: Vec<Event<'_>> = texts
            .iter()
            .map(|(kind, message)| Event {
                kind: *kind,
                message,
            })
            .collect();
        let names = std::mem::take(&mut self.names);
        let record = TickRecord {
            t_s: tick.observation.t_s,
            mode: names.mode(tick.mode),
            observation: *tick.observation,
            truth: None,
            reference: *tick.reference,
            command_requested: *tick.command_raw,
            command_applied: *tick.command,
            status: *tick.status,
            distance_m: tick.signals.get(Signal::Distance),
            events: &events,
        };
        self.record_tick(&record);
        self.names = names;
    }

    fn finish(&mut self, outcome: crate::automaton::Outcome, _t_s: f64) {
        let result = self.close(&RunEnd {
            outcome: outcome.name().to_string(),
            reason: String::new(),
            wall_time_s: f64::NAN,
        });
        self.keep_error(result);
    }
}

#[cfg(test)]
mod tests {
    use std::io::Cursor;

    use super::*;
    use crate::automaton::Outcome;
    use crate::behaviour::{BehaviourStatus, Reference};
    use crate::log::reader::LogReader;
    use crate::log::review::Summary;
    use crate::log::writer::{LogOptions, RunInfo};
    use crate::mission::signals::SignalValues;
    use crate::plant::{Command, Observation};
    use crate::runtime::Recorder as _;

    #[test]
    fn the_runtime_recorder_names_modes_and_failsafes_and_closes_on_finish() {
        let mut rec = McapRecorder::new(
            Cursor::new(Vec::new()),
            &RunInfo::default(),
            LogOptions::default(),
        )
        .expect("starts");
        let modes = vec!["go".to_string(), "safe_stop".to_string()];
        let failsafes = vec!["roll_too_large".to_string()];
        let transitions = vec!["distance > 2 m".to_string()];
        rec.start(&RunHeader {
            mission: "m",
            modes: &modes,
            failsafes: &failsafes,
            transitions: &transitions,
            dt: 1e-3,
        });
        let (reference, command, status) = (
            Reference::default(),
            Command::default(),
            BehaviourStatus::default(),
        );
        let signals = SignalValues::default();
        for i in 0..500u16 {
            let observation = Observation {
                t_s: f64::from(i) * 1e-3,
                ..Default::default()
            };
            let failsafe = [runtime::Event::ModeChange {
                from: 0,
                to: 1,
                via: Cause::Failsafe(0),
            }];
            let events: &[runtime::Event] = if i == 300 { &failsafe } else { &[] };
            rec.record(&runtime::TickRecord {
                observation: &observation,
                reference: &reference,
                command_raw: &command,
                command: &command,
                mode: u16::from(i >= 300),
                status: &status,
                signals: &signals,
                events,
            });
        }
        runtime::Recorder::finish(&mut rec, Outcome::Failsafe, 0.499);
        assert!(rec.is_closed());
        let (_, cursor) = rec
            .finish_into_inner(&RunEnd::default())
            .expect("already closed: nothing more to write");
        let log = LogReader::from_bytes(cursor.get_ref()).expect("reads");
        assert!(log.recovery.complete);
        let s = Summary::of(&log);
        assert_eq!(s.outcome, "failsafe");
        let names: Vec<&str> = s.modes.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, ["go", "safe_stop"]);
        assert_eq!(s.failsafes.len(), 1);
        assert_eq!(s.failsafes[0].message, "roll_too_large: go -> safe_stop");
        assert_eq!(log.signals("/estimate").expect("estimate").len(), 500);
    }
}
