//! The closed loop: a [`Plant`] (simulator or robot), the [`Runtime`], a [`Recorder`],
//! and the [`Summary`] of a run.
//!
//! Each step of the loop observes the plant, ticks the runtime (which records), tells the
//! plant the configuration of a mode the tick entered, applies the clamped command and
//! advances the plant by the tick period. A run ends when the runtime says so; a plant
//! failure ends it as `fell`. Past `max_time_s` the runtime's failsafe policy takes the
//! robot to its safe stop (outcome `aborted`), which ends within its timeout, in a quick
//! stop if need be (outcome `quick_stop`, whose command the plant is given last); the
//! runner gives up only past the time limit, the safe stop's timeout and
//! `ABORT_GRACE_S`, which a run cannot reach.
//!
//! The runner never reads a clock: the summary's `wall_time_s` is left empty for the
//! caller (the CLI) to fill, so two runs of the same inputs give byte-identical
//! summaries apart from that one field.

use crate::automaton::Outcome;
use crate::plant::Observation;
use crate::plant::{Plant, PlantError};
use crate::record::{EventKind, Recorder};
use crate::runtime::{Event, Runtime};

/// Time given to the safe stop after a time-limit abort beyond its own timeout, s (the
/// runner's last resort: the safe stop's timeout ends a run before).
pub const ABORT_GRACE_S: f64 = 30.0;

/// `t_s` at the resolution of a log's timestamps (MCAP nanoseconds, as `draisine-log`
/// writes and reads them: `round(t 1e9)` ns, read back as `ns 1e-9` s). The summary's times
/// are given so, and a review of the run's log gives the same numbers.
pub fn log_time(t_s: f64) -> f64 {
    if t_s.is_finite() && t_s > 0.0 {
        ((t_s * 1e9).round() as u64) as f64 * 1e-9
    } else {
        0.0
    }
}

/// Settings of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunConfig {
    /// Simulated (or robot) time after which the runner aborts, s.
    pub max_time_s: f64,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig { max_time_s: 600.0 }
    }
}

/// When a mode was active (in a run's summary and in a review of its log).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ModeSpan {
    /// Mode name.
    pub name: String,
    /// Entry time, s.
    pub enter_s: f64,
    /// Exit time, s (the run's end for the last mode).
    pub exit_s: f64,
}

impl ModeSpan {
    /// How long the mode was active, s.
    pub fn duration_s(&self) -> f64 {
        self.exit_s - self.enter_s
    }
}

/// One event of a run, in its summary and in a review of its log.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EventEntry {
    /// Time, s.
    pub t_s: f64,
    /// What kind of event (its name in the JSON: `transition`, `failsafe`, ...).
    pub kind: EventKind,
    /// What happened, for a person: the text the log carries.
    pub detail: String,
    /// The name of its cause (typed data, not parsed from `detail`): a failsafe event's
    /// failsafe, `invariant of MODE` or `time_limit`; for a run that ended `fell` or
    /// `quick_stop` in a safe stop, the cause that led there ([`crate::record::Event::cause`]).
    /// Absent from the JSON when there is none (and from the events of older logs).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cause: Option<String>,
}

/// The outcome summary of a run (the keys of `draisine sim --summary-json`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Mission name.
    pub mission: String,
    /// `completed`, `failsafe`, `aborted` or `fell` (`incomplete` for a log cut short).
    pub outcome: Outcome,
    /// The run ended as the mission declares: outcome `failsafe` for a mission with
    /// `expect: SafeStop`, else outcome `completed`.
    pub expected: bool,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Wall time, s (filled by the caller; none from the engine, nor from a log whose
    /// end record does not carry it).
    pub wall_time_s: Option<f64>,
    /// Distance travelled by the rear contact, m: the true contact's where the plant knows
    /// it, else the estimate's.
    pub distance_m: f64,
    /// Distance travelled by the estimate's rear contact (what `distance` guards saw), m.
    pub distance_est_m: f64,
    /// Largest |roll|, degrees: the true roll where the plant knows it (the simulator, the
    /// emulated robot), else the estimate's.
    pub max_abs_roll_deg: f64,
    /// Largest |roll| of the estimate the behaviours used, degrees.
    pub max_abs_roll_est_deg: f64,
    /// RMS of the path error over ticks that track a path, m: the true contact's distance
    /// from the path where the plant knows it, else the estimate's.
    pub path_error_rms_m: f64,
    /// Largest path error, m (as `path_error_rms_m`).
    pub path_error_max_m: f64,
    /// RMS of the estimate's path error (what the tracker and `path_error` guards saw), m.
    pub path_error_rms_est_m: f64,
    /// Largest path error of the estimate, m.
    pub path_error_max_est_m: f64,
    /// Modes in the order entered.
    pub modes: Vec<ModeSpan>,
    /// Events in order.
    pub events: Vec<EventEntry>,
}

/// RMS and largest path error over the ticks that track a path.
#[derive(Debug, Clone, Copy, Default)]
struct PathError {
    sq_sum: f64,
    ticks: u64,
    max: f64,
}

impl PathError {
    fn add(&mut self, e: f64) {
        let e = e.abs();
        self.sq_sum += e * e;
        self.ticks += 1;
        self.max = self.max.max(e);
    }

    fn rms(&self) -> f64 {
        if self.ticks > 0 {
            (self.sq_sum / self.ticks as f64).sqrt()
        } else {
            0.0
        }
    }
}

/// Builds a [`Summary`] from the runtime after each tick.
pub struct SummaryBuilder {
    modes: Vec<String>,
    summary: Summary,
    /// Path error of the truth (else the estimate) and of the estimate.
    path_error: [PathError; 2],
    last_t: f64,
}

impl SummaryBuilder {
    /// Start a summary of a run of `runtime`.
    pub fn new(runtime: &Runtime) -> Self {
        SummaryBuilder {
            modes: runtime.mode_names().to_vec(),
            summary: Summary {
                mission: runtime.automaton().name.clone(),
                outcome: Outcome::Aborted,
                expected: false,
                sim_time_s: 0.0,
                wall_time_s: None,
                distance_m: 0.0,
                distance_est_m: 0.0,
                max_abs_roll_deg: 0.0,
                max_abs_roll_est_deg: 0.0,
                path_error_rms_m: 0.0,
                path_error_max_m: 0.0,
                path_error_rms_est_m: 0.0,
                path_error_max_est_m: 0.0,
                modes: Vec::with_capacity(64),
                events: Vec::with_capacity(256),
            },
            path_error: [PathError::default(); 2],
            last_t: 0.0,
        }
    }

    fn event(&mut self, t_s: f64, kind: EventKind, detail: String, cause: Option<String>) {
        let t_s = log_time(t_s);
        self.summary.events.push(EventEntry {
            t_s,
            kind,
            detail,
            cause,
        });
    }

    fn mode_name(&self, m: u16) -> String {
        self.modes
            .get(m as usize)
            .cloned()
            .unwrap_or_else(|| format!("#{m}"))
    }

    /// Note something the runner saw (time limit, plant error).
    pub fn note(&mut self, t_s: f64, kind: EventKind, detail: String) {
        self.event(t_s, kind, detail, None);
    }

    /// Fold in the tick the runtime just did on `obs` (`truth`: the plant's true state,
    /// when it knows it).
    pub fn update(&mut self, obs: &Observation, truth: Option<&Observation>, runtime: &Runtime) {
        let t = log_time(obs.t_s);
        self.last_t = t;
        let events = runtime.events();
        if self.summary.modes.is_empty() {
            // The first mode is the one entered at the first tick, before its transitions.
            let first = events
                .iter()
                .find_map(|e| match e {
                    Event::ModeChange { from, .. } => Some(*from),
                    _ => None,
                })
                .unwrap_or(runtime.mode());
            let name = self.mode_name(first);
            self.summary.modes.push(ModeSpan {
                name,
                enter_s: t,
                exit_s: t,
            });
        }
        let est = obs.alpha.abs().to_degrees();
        let roll = truth.map_or(est, |t| t.alpha.abs().to_degrees());
        let s = &mut self.summary;
        if roll > s.max_abs_roll_deg {
            s.max_abs_roll_deg = roll;
        }
        if est > s.max_abs_roll_est_deg {
            s.max_abs_roll_est_deg = est;
        }
        let status = runtime.status();
        if status.tracks_path {
            self.path_error[1].add(status.lateral_error_m);
        }
        match runtime.truth_track() {
            Some(t) if t.tracks_path => self.path_error[0].add(t.lateral_error_m),
            Some(_) => {}
            None if status.tracks_path => self.path_error[0].add(status.lateral_error_m),
            None => {}
        }
        for ev in events {
            if let Event::ModeChange { to, .. } = *ev {
                if let Some(m) = self.summary.modes.last_mut() {
                    m.exit_s = t;
                }
                let name = self.mode_name(to);
                self.summary.modes.push(ModeSpan {
                    name,
                    enter_s: t,
                    exit_s: t,
                });
            }
            let e = runtime.describe(ev);
            self.event(
                t,
                e.kind,
                e.message.to_string(),
                e.cause.map(str::to_string),
            );
        }
    }

    /// The finished summary of the run `runtime` ended.
    pub fn finish(
        mut self,
        outcome: Outcome,
        expect_safe_stop: bool,
        runtime: &Runtime,
    ) -> Summary {
        let s = &mut self.summary;
        s.outcome = outcome;
        // A mission that declares its safe stop as its end (fault injection) has not met
        // its expectation when it completes: the fault did not bring it there.
        s.expected = if expect_safe_stop {
            outcome == Outcome::Failsafe
        } else {
            outcome == Outcome::Completed
        };
        s.sim_time_s = self.last_t;
        s.distance_est_m = runtime.distance();
        s.distance_m = runtime
            .truth_track()
            .map_or(s.distance_est_m, |t| t.distance_m);
        let [truth, est] = self.path_error;
        (s.path_error_rms_m, s.path_error_max_m) = (truth.rms(), truth.max);
        (s.path_error_rms_est_m, s.path_error_max_est_m) = (est.rms(), est.max);
        if let Some(m) = s.modes.last_mut() {
            m.exit_s = self.last_t;
        }
        self.summary
    }
}

/// Run the mission to its end on `plant`, recording every tick into `recorder`.
/// `truth` gives the plant's true state when the plant knows it: for the log, the fall
/// check and the summary's figures (the estimate's stand beside them: `..._est_...`).
pub fn run<P: Plant + ?Sized>(
    runtime: &mut Runtime,
    plant: &mut P,
    truth: &dyn Fn(&P) -> Option<Observation>,
    recorder: &mut dyn Recorder,
    config: &RunConfig,
) -> Summary {
    let dt = runtime.dt();
    let expect = runtime.automaton().expect_safe_stop;
    let mut sum = SummaryBuilder::new(runtime);
    runtime.set_time_limit(config.max_time_s);
    let timeout = runtime.policy().safe_stop_timeout_s();
    let give_up_s =
        config.max_time_s + if timeout.is_finite() { timeout } else { 0.0 } + ABORT_GRACE_S;
    let outcome;
    loop {
        let obs = plant.observe();
        let true_state = truth(plant);
        let out = runtime.tick(&obs, true_state, recorder);
        sum.update(&obs, true_state.as_ref(), runtime);
        if let Some(o) = out.finished {
            if o == Outcome::QuickStop {
                // The drives' quick stop: the plant stops applying torque.
                plant.actuate(&out.command);
            }
            outcome = o;
            break;
        }
        if obs.t_s > give_up_s {
            sum.note(
                obs.t_s,
                EventKind::TimeLimit,
                "the safe stop did not finish in time".into(),
            );
            outcome = Outcome::Aborted;
            break;
        }
        // The one place the plant is told the mode: the initial one, every transition and
        // failsafe.
        if let Some(config) = &out.entered {
            plant.enter_mode(config);
        }
        plant.actuate(&out.command);
        if let Err(e) = plant.advance(dt) {
            let t = match &e {
                PlantError::Diverged { t_s, .. } | PlantError::Io { t_s, .. } => *t_s,
            };
            sum.note(t, EventKind::PlantError, e.to_string());
            runtime.end_fell();
            outcome = Outcome::Fell;
            break;
        }
    }
    sum.finish(outcome, expect, runtime)
}

impl Summary {
    /// The summary as people read it.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "mission {}: {}{}\n  simulated {:.3} s{}\n  distance {:.2} m (estimate {:.2} m), max |roll| {:.2} deg (estimate {:.2} deg)\n  path error rms {:.3} m, max {:.3} m (estimate {:.3} m, {:.3} m)\n  modes:\n",
            self.mission,
            self.outcome.name(),
            if self.expected && self.outcome != Outcome::Completed {
                " (the declared safe stop: expected)"
            } else {
                ""
            },
            self.sim_time_s,
            self.wall_time_s
                .map(|w| format!(" in {w:.3} s wall"))
                .unwrap_or_default(),
            self.distance_m,
            self.distance_est_m,
            self.max_abs_roll_deg,
            self.max_abs_roll_est_deg,
            self.path_error_rms_m,
            self.path_error_max_m,
            self.path_error_rms_est_m,
            self.path_error_max_est_m
        );
        for m in &self.modes {
            s.push_str(&format!(
                "    {:>9.3} – {:>9.3} s  {}\n",
                m.enter_s, m.exit_s, m.name
            ));
        }
        s.push_str("  events:\n");
        for e in &self.events {
            if matches!(e.kind, EventKind::SegmentDone | EventKind::Transition) {
                continue;
            }
            s.push_str(&format!("    {:>9.3} s  {} {}\n", e.t_s, e.kind, e.detail));
        }
        s
    }
}
