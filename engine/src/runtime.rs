//! The runtime: ticks an [`Automaton`] at a fixed rate.
//!
//! # Semantics (each rule has a test in `engine/tests/runtime.rs`)
//! 1. **Fixed-rate ticks, time passed in.** [`Runtime::tick`] takes the observation (which
//!    carries the time) and uses the fixed period `dt` given at construction; it never
//!    reads a clock, blocks or allocates.
//! 2. **Signals** are computed once per tick, before any guard, from the observation, the
//!    active behaviour's status as of its last update, and the runtime's clocks
//!    (`time_in_mode`, `distance`, ...). `front_wheel_lifted` and `landed` are edges of
//!    `front_contact` between two ticks; `segment_done` is latched from the behaviour's
//!    status until the mode is left; `abort` is latched once [`Runtime::request_abort`]
//!    is called.
//! 3. **Order.** At each decision step the failsafe policy decides first
//!    ([`crate::failsafe::Policy::update`]: the mission's failsafes, the active mode's
//!    invariant, the time limit, the safe stop's timeout and the fall, the most severe
//!    action winning, ties in that order and failsafes in the order written; a failsafe
//!    never fires in its own target mode, and none fire in a terminal mode; a failed
//!    invariant takes the robot to the safe stop: it is a failsafe); then the mode's
//!    transitions by priority (lower first, ties in the order written). The first guard
//!    that holds (for its dwell) is taken.
//! 4. **Dwell.** A guard with `for D` fires when its condition has held at every tick
//!    for at least `D` (measured from the first tick it held). A failsafe's dwell clock
//!    runs in every mode; a transition's clock starts when its mode is entered.
//! 5. **Bounded transitions.** After a transition, the new mode's guards are evaluated
//!    again in the same tick (with `time_in_mode = 0`, `segment_done` cleared), so a
//!    chain of instantly-true guards passes through; at most
//!    [`MAX_TRANSITIONS_PER_TICK`] are taken per tick. Reaching the bound is
//!    *chattering*: it is reported ([`Event::Chattering`]) and the runtime stays in the
//!    mode it reached.
//! 6. **Bumpless transfer.** On entry the new mode's behaviour is reset from the current
//!    observation ([`Behaviour::reset`]) unless the transition says `Resume`; a resumed
//!    path segment's speed set-point ramps from the speed at entry back to its profile at
//!    the profile's acceleration (a ride resumed after a stop does not jump). The tick
//!    that enters a mode (the initial mode at the first tick) also returns the mode's
//!    plant configuration ([`TickOutput::entered`]), for the plant before the tick's
//!    command ([`crate::plant::Plant::enter_mode`]).
//! 7. **One clamp.** The command of the active behaviour (only the channels it drives)
//!    goes through [`Limits::clamp`] — the single place where commands meet the robot's
//!    limits; a mission cannot bypass it.
//! 8. **Recording.** Each tick ends by handing a [`TickRecord`] (observation, reference,
//!    command before and after the clamp, mode, events) to the recorder (`record::Recorder`).
//! 9. **Ends.** Entering the `done` mode ends the run `completed`. In the safe stop the
//!    run ends once the stop behaviour reports `segment_done`, `hold_s` has passed and
//!    the judged roll is upright and still ([`HELD_ROLL_RAD`], [`HELD_ROLL_RATE_RAD_S`])
//!    (`failsafe`, or `aborted` if the abort failsafe or the time limit led there); a
//!    safe stop still running past its `timeout_s` ends the run `quick_stop`, its tick's
//!    command every torque zero and the rear wheel braked ([`Event::QuickStop`]).
//!    `|roll|` beyond the robot's fall angle ends it `fell`, in any mode, the safe stop
//!    too, before any transition of its tick ([`Event::Fell`] names the failsafe,
//!    invariant or time limit whose mode was active). The roll
//!    judged is the **true** one where the plant knows it (the `truth` of
//!    [`Runtime::tick`]: the simulator, the emulated robot), so a run whose estimate
//!    stays upright while the frame falls (a frozen IMU) ends `fell`; on the robot,
//!    which knows only its estimate, the estimate's.

use petgraph::graph::NodeIndex;

use std::fmt::Write as _;

use crate::automaton::{Automaton, Outcome, Reset, Terminal};
use crate::behaviour::{Behaviour, BehaviourStatus, Reference, merge_channels};
use crate::failsafe::{Action, Policy, State};
use crate::limits::Limits;
use crate::mission::signals::{Signal, SignalKind, SignalValues};
use crate::mission::spec::BehaviourSpec;
use crate::mission::units::Dim;
use crate::plant::{Command, Observation, PlantConfig};
use crate::record::{self, EventKind, Recorder, TickRecord};

pub use crate::failsafe::Cause;
use crate::registry::{BehaviourRegistry, BuildContext};
use crate::residual::Residuals;

/// Most transitions taken in one tick before the runtime reports chattering.
pub const MAX_TRANSITIONS_PER_TICK: usize = 4;
/// Most events one tick can report.
pub const MAX_EVENTS_PER_TICK: usize = 16;
/// A safe stop holds only with the judged |roll| (the true one where the plant knows it)
/// within this, rad: 5°, a third of the bundled missions' 12–15° `tilt` failsafes; a
/// nominal hold stays within 1.5° (docs/faults.md's tables).
pub const HELD_ROLL_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;
/// A safe stop holds only with the judged roll rate within this, rad/s (10°/s: a frame toppling from 5° passes
/// it within a fraction of a second).
pub const HELD_ROLL_RATE_RAD_S: f64 = 10.0 * std::f64::consts::PI / 180.0;

/// Something that happened at a tick. Mode numbers index [`Runtime::mode_names`].
/// The recorder receives each as a [`record::Event`] with a message written once, when
/// the runtime was built (so recording allocates nothing).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// A mode was entered (`via`: the transition, failsafe or invariant that caused it).
    ModeChange {
        /// Mode left.
        from: u16,
        /// Mode entered.
        to: u16,
        /// Why.
        via: Cause,
    },
    /// The active mode's segment finished.
    SegmentDone {
        /// The mode.
        mode: u16,
    },
    /// The front wheel left the ground.
    FrontWheelLifted,
    /// The front wheel came back down.
    Landed,
    /// The operator asked to abort.
    AbortRequested,
    /// The bound of transitions per tick was reached.
    Chattering {
        /// The mode the runtime stayed in.
        mode: u16,
    },
    /// The clamp changed the command (first tick of a run of clamped ticks).
    Clamped,
    /// The run ended (`completed`, `failsafe`, `aborted`).
    Finished(Outcome),
    /// The run ended `quick_stop`: the safe stop passed its timeout.
    QuickStop {
        /// The failsafe, invariant or time limit that led to the safe stop.
        during: Option<Cause>,
        /// The mode it fired from.
        from: u16,
    },
    /// The run ended `fell`: |roll| passed the fall angle (the true roll where the plant
    /// knows it, `truth`; else the estimate's).
    Fell {
        /// The true state judged the fall (else the estimate).
        truth: bool,
        /// The failsafe, invariant or time limit whose mode was active (`None`: none had
        /// fired, or a mission transition left its mode).
        during: Option<Cause>,
        /// The mode that failsafe or invariant fired from.
        from: u16,
    },
}

/// What one tick returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOutput {
    /// The clamped command for the plant.
    pub command: Command,
    /// The active mode.
    pub mode: u16,
    /// Set at the tick a mode was entered (the initial mode at the first tick, then every
    /// tick that took a transition, a failsafe or a failed invariant): the plant
    /// configuration of the mode the tick ends in, for [`crate::plant::Plant::enter_mode`].
    pub entered: Option<PlantConfig>,
    /// Set when the run has ended.
    pub finished: Option<Outcome>,
}

/// Why the runtime could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// The registry refused a spec.
    #[error("mode `{mode}`: the behaviours registry cannot build a `{kind}` behaviour: {reason}")]
    Registry {
        /// Mode.
        mode: String,
        /// Kind of spec.
        kind: &'static str,
        /// The registry's message.
        reason: String,
    },
    /// The tick period is not positive.
    #[error("tick period must be positive, found {0} s")]
    BadPeriod(f64),
    /// Too many modes or transitions for the runtime's indices.
    #[error("the automaton is too large ({0} modes or transitions; at most 65535)")]
    TooLarge(usize),
}

struct EventBuf {
    items: [Event; MAX_EVENTS_PER_TICK],
    len: usize,
}

impl EventBuf {
    fn push(&mut self, e: Event) {
        if self.len < MAX_EVENTS_PER_TICK {
            self.items[self.len] = e;
            self.len += 1;
        }
    }
}

/// Ticks an automaton: see the module docs for the semantics.
pub struct Runtime {
    automaton: Automaton,
    behaviours: Vec<Box<dyn Behaviour>>,
    /// Outgoing transitions of each mode, by priority: (edge index, target).
    out: Vec<Vec<(u16, u16)>>,
    /// Transition dwell clocks (time the condition began to hold; NaN if not holding).
    since_transition: Vec<f64>,
    /// The failsafe policy: failsafes, invariants, time limit, safe stop timeout, fall.
    policy: Policy,
    /// This tick ended the run in a quick stop: its command is the quick stop's.
    quick_stop: bool,
    limits: Limits,
    dt: f64,
    mode: u16,
    entered_t: f64,
    distance: f64,
    distance_at_entry: f64,
    front_contact_prev: Option<bool>,
    segment_done: bool,
    abort: bool,
    abort_reported: bool,
    end_cause: Outcome,
    /// The failsafe or invariant whose mode is active, and the mode it fired from.
    stop_cause: Option<(Cause, u16)>,
    needs_reset: bool,
    /// After a `Resume` entry: the speed set-point ramping (at the profile's `accel`) from
    /// the speed at entry back to the profile's, until it reaches it.
    resume_ramp: Option<f64>,
    /// The true state's distance and path error ([`record::TruthTrack`]).
    truth_track: Option<record::TruthTrack>,
    /// Progress of the true rear contact along the active path, m (the projection's hint).
    truth_s: f64,
    /// The true contact must be projected on the whole path (a mode entered afresh).
    truth_fresh: bool,
    /// This tick entered a mode (see [`TickOutput::entered`]).
    entered: bool,
    was_clamped: bool,
    started: bool,
    finished: Option<Outcome>,
    status: BehaviourStatus,
    signals: SignalValues,
    /// The actuator residual observers (`balancer_residual`, `actuator_residual`).
    residuals: Residuals,
    events: EventBuf,
    names: Vec<String>,
    messages: Messages,
}

/// The text of every event the runtime can report, written once at construction (a
/// failsafe's and an invariant's into a buffer sized then, at the tick it fires, with the
/// values that fired it): the log, the run's summary and the review all show these.
struct Messages {
    transition: Vec<String>,
    /// Per failsafe, the text of its last firing (written by [`Messages::fired`]).
    failsafe: Vec<String>,
    /// Per mode, the text of its invariant's last failure.
    invariant: Vec<String>,
    /// Per mode, the time limit's text.
    time_limit: Vec<String>,
    segment_done: Vec<String>,
    chattering: Vec<String>,
    finished: [String; 3],
    /// Ends during a safe stop: by kind (fell on the estimate, fell on the truth, quick
    /// stop), then none / per failsafe / per invariant (mode) / time limit (see
    /// [`Messages::end_index`]).
    ends: [Vec<String>; 3],
    /// The causes' names: per failsafe, then per mode (`invariant of MODE`).
    failsafe_names: Vec<String>,
    invariant_names: Vec<String>,
    /// Per failsafe, then per mode's invariant: the signals its guard reads and how each
    /// is shown (scale from SI, unit).
    failsafe_values: Vec<Vec<Shown>>,
    invariant_values: Vec<Vec<Shown>>,
    failsafes: usize,
}

/// A signal as a cause text shows it.
struct Shown {
    signal: Signal,
    scale: f64,
    unit: String,
}

impl Shown {
    /// The signals of `guard`, each with the unit a person reads (degrees for angles).
    fn of(guard: &crate::mission::guard::Guard) -> Vec<Shown> {
        guard
            .signals()
            .into_iter()
            .map(|signal| {
                let (scale, unit) = match signal.kind() {
                    SignalKind::Number(d) if d == Dim::ANGLE => (1f64.to_degrees(), "deg".into()),
                    SignalKind::Number(d) if d == Dim::ANGULAR_RATE => {
                        (1f64.to_degrees(), "deg/s".into())
                    }
                    SignalKind::Number(d) if d == Dim::NONE => (1.0, String::new()),
                    SignalKind::Number(d) => (1.0, d.si_unit()),
                    SignalKind::Flag | SignalKind::Event => (1.0, String::new()),
                };
                Shown {
                    signal,
                    scale,
                    unit,
                }
            })
            .collect()
    }

    /// Room for the values' text of these signals.
    fn room(v: &[Shown]) -> usize {
        v.iter()
            .map(|s| s.signal.name().len() + s.unit.len() + 32)
            .sum::<usize>()
            + 48
    }
}

/// Append to `buf`, after its head of `head_len` bytes, the values that fired a guard,
/// within the buffer's capacity (so it allocates nothing): ` (name = value unit, ...;
/// held D ms)`.
fn append_values(
    buf: &mut String,
    head_len: usize,
    shown: &[Shown],
    v: &SignalValues,
    held_s: f64,
) {
    buf.truncate(head_len);
    let room = buf.capacity();
    if buf.len() + 2 > room {
        return;
    }
    buf.push_str(" (");
    for (k, s) in shown.iter().enumerate() {
        if buf.len() + s.signal.name().len() + s.unit.len() + 30 > room {
            break;
        }
        let x = v.get(s.signal);
        let sep = if k == 0 { "" } else { ", " };
        let name = s.signal.name();
        let y = x * s.scale;
        let _ = if s.signal.is_boolean() {
            write!(buf, "{sep}{name} = {}", x != 0.0)
        } else if y.abs() >= 1e9 || y.is_nan() {
            write!(
                buf,
                "{sep}{name} = {y:.3e}{}{}",
                if s.unit.is_empty() { "" } else { " " },
                s.unit
            )
        } else if s.unit.is_empty() {
            write!(buf, "{sep}{name} = {y}")
        } else {
            write!(buf, "{sep}{name} = {y:.3} {}", s.unit)
        };
    }
    if held_s.is_finite() && buf.len() + 24 <= room {
        let sep = if shown.is_empty() { "" } else { "; " };
        let _ = write!(buf, "{sep}held {:.0} ms", held_s * 1e3);
    }
    if buf.len() < room {
        buf.push(')');
    }
}

impl Messages {
    /// Where the text of an end `during` a failsafe's, invariant's or time limit's mode is.
    fn end_index(&self, during: Option<Cause>, from: u16, modes: usize) -> usize {
        match during {
            Some(Cause::Failsafe(i)) => 1 + i as usize,
            Some(Cause::Invariant) => 1 + self.failsafes + from as usize,
            Some(Cause::TimeLimit) => 1 + self.failsafes + modes,
            _ => 0,
        }
    }

    /// The name of an end's or a mode change's cause, as [`record::Event::cause`] gives it.
    fn cause_name(&self, during: Option<Cause>, from: u16) -> Option<&str> {
        match during? {
            Cause::Failsafe(i) => self.failsafe_names.get(i as usize).map(String::as_str),
            Cause::Invariant => self.invariant_names.get(from as usize).map(String::as_str),
            c @ (Cause::TimeLimit | Cause::SafeStopTimeout | Cause::Fall | Cause::Watchdog) => {
                Some(c.name())
            }
            Cause::Transition(_) => None,
        }
    }

    fn of(&self, e: &Event) -> record::Event<'_> {
        let pick =
            |v: &'_ [String], i: u16| -> usize { (i as usize).min(v.len().saturating_sub(1)) };
        let ev = |kind, message| record::Event {
            kind,
            message,
            cause: None,
        };
        let modes = self.segment_done.len();
        match *e {
            Event::ModeChange {
                via: Cause::Transition(i),
                ..
            } => ev(
                EventKind::Transition,
                &self.transition[pick(&self.transition, i)],
            ),
            Event::ModeChange { from, via, .. } => {
                let (kind, message) = match via {
                    Cause::Failsafe(i) => (
                        EventKind::Failsafe,
                        self.failsafe
                            .get(i as usize)
                            .map_or("failsafe", String::as_str),
                    ),
                    Cause::TimeLimit => (
                        EventKind::TimeLimit,
                        self.time_limit
                            .get(from as usize)
                            .map_or("time limit", String::as_str),
                    ),
                    _ => (
                        EventKind::Invariant,
                        self.invariant
                            .get(from as usize)
                            .map_or("invariant", String::as_str),
                    ),
                };
                record::Event {
                    kind,
                    message,
                    cause: self.cause_name(Some(via), from),
                }
            }
            Event::SegmentDone { mode } => ev(
                EventKind::SegmentDone,
                &self.segment_done[pick(&self.segment_done, mode)],
            ),
            Event::FrontWheelLifted => ev(EventKind::FrontWheelLifted, "front wheel lifted"),
            Event::Landed => ev(EventKind::Landed, "landed"),
            Event::AbortRequested => ev(EventKind::Abort, "abort requested"),
            Event::Chattering { mode } => ev(
                EventKind::Chattering,
                &self.chattering[pick(&self.chattering, mode)],
            ),
            Event::Clamped => ev(EventKind::Clamped, "command clamped to the robot's limits"),
            Event::Fell {
                truth,
                during,
                from,
            } => {
                let v = &self.ends[usize::from(truth)];
                record::Event {
                    kind: EventKind::Finished,
                    message: &v[self.end_index(during, from, modes).min(v.len() - 1)],
                    cause: self.cause_name(during, from),
                }
            }
            Event::QuickStop { during, from } => {
                let v = &self.ends[2];
                record::Event {
                    kind: EventKind::Finished,
                    message: &v[self.end_index(during, from, modes).min(v.len() - 1)],
                    cause: self.cause_name(during, from),
                }
            }
            Event::Finished(o) => ev(
                EventKind::Finished,
                &self.finished[match o {
                    Outcome::Completed => 0,
                    Outcome::Failsafe => 1,
                    _ => 2,
                }],
            ),
        }
    }
}

impl Runtime {
    /// Build the behaviours of every mode through `registry` and prepare the run.
    pub fn new(
        automaton: Automaton,
        registry: &dyn BehaviourRegistry,
        limits: Limits,
        dt: f64,
    ) -> Result<Runtime, BuildError> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(BuildError::BadPeriod(dt));
        }
        let g = &automaton.graph;
        if g.node_count() > u16::MAX as usize || g.edge_count() > u16::MAX as usize {
            return Err(BuildError::TooLarge(g.node_count().max(g.edge_count())));
        }
        let mut behaviours = Vec::with_capacity(g.node_count());
        for n in g.node_indices() {
            let m = &g[n];
            let ctx = BuildContext {
                mode: &m.name,
                dt,
                limits: &limits,
            };
            let b = registry
                .build(&m.spec, &ctx)
                .map_err(|reason| BuildError::Registry {
                    mode: m.name.clone(),
                    kind: m.spec.kind_name(),
                    reason,
                })?;
            behaviours.push(b);
        }
        let out = g
            .node_indices()
            .map(|n| {
                automaton
                    .transitions_of(n)
                    .into_iter()
                    .map(|e| {
                        let (_, to) = g.edge_endpoints(e).unwrap_or((n, n));
                        (e.index() as u16, to.index() as u16)
                    })
                    .collect()
            })
            .collect();
        let names: Vec<String> = g.node_indices().map(|n| g[n].name.clone()).collect();
        let transition = g
            .edge_indices()
            .map(|e| {
                let (a, b) = g.edge_endpoints(e).unwrap_or_default();
                format!("{} -> {}: {}", g[a].name, g[b].name, g[e].guard.guard.text)
            })
            .collect();
        // A failsafe's text head (`name: from -> to: guard`) is the same from every mode
        // but `from`; its buffer holds the longest, with the values' room.
        let longest_name = names.iter().map(String::len).max().unwrap_or(0);
        let failsafe_values: Vec<Vec<Shown>> = automaton
            .failsafes
            .iter()
            .map(|f| Shown::of(&f.guard.guard))
            .collect();
        let failsafe = automaton
            .failsafes
            .iter()
            .zip(&failsafe_values)
            .map(|(f, v)| {
                String::with_capacity(
                    f.name.len()
                        + longest_name
                        + g[f.target].name.len()
                        + f.guard.guard.text.len()
                        + Shown::room(v),
                )
            })
            .collect();
        let invariant_values: Vec<Vec<Shown>> = g
            .node_indices()
            .map(|n| {
                g[n].invariant
                    .as_ref()
                    .map_or_else(Vec::new, |i| Shown::of(&i.guard))
            })
            .collect();
        let invariant = g
            .node_indices()
            .zip(&invariant_values)
            .map(|(n, v)| {
                let text = g[n]
                    .invariant
                    .as_ref()
                    .map_or("", |i| i.guard.text.as_str());
                let mut s =
                    String::with_capacity(64 + g[n].name.len() + text.len() + Shown::room(v));
                let _ = write!(
                    s,
                    "invariant of {} failed: {} -> safe_stop",
                    g[n].name, text
                );
                s
            })
            .collect();
        let segment_done = names.iter().map(|n| format!("{n}: segment done")).collect();
        let chattering = names
            .iter()
            .map(|n| {
                format!(
                    "chattering: {MAX_TRANSITIONS_PER_TICK} transitions in one tick; stayed in {n}"
                )
            })
            .collect();
        let finished =
            [Outcome::Completed, Outcome::Failsafe, Outcome::Aborted].map(|o| o.name().to_string());
        let fall_deg = limits.fall_roll_rad.to_degrees();
        let stop = &g[automaton.safe_stop];
        let timeout_s = stop.timeout_s;
        let ends = [0, 1, 2].map(|k| {
            let head = match k {
                0 | 1 => {
                    let judge = if k == 1 { "true" } else { "estimated" };
                    format!("fell: the {judge} |roll| passed the fall angle ({fall_deg:.0} deg)")
                }
                _ => format!(
                    "quick_stop: {} passed its timeout ({timeout_s:.1} s) without stopping and holding; drives quick-stopped",
                    stop.name
                ),
            };
            let mut v = Vec::with_capacity(2 + automaton.failsafes.len() + names.len());
            v.push(head.clone());
            for f in &automaton.failsafes {
                v.push(format!(
                    "{head} in {} after failsafe {}: {}",
                    g[f.target].name, f.name, f.guard.guard.text
                ));
            }
            for n in &names {
                v.push(format!(
                    "{head} in {} after the invariant of {n} failed",
                    stop.name
                ));
            }
            v.push(format!("{head} in {} after the time limit", stop.name));
            v
        });
        let messages = Messages {
            transition,
            failsafe,
            invariant,
            time_limit: Vec::new(),
            segment_done,
            chattering,
            finished,
            ends,
            failsafe_names: automaton.failsafes.iter().map(|f| f.name.clone()).collect(),
            invariant_names: names.iter().map(|n| format!("invariant of {n}")).collect(),
            failsafe_values,
            invariant_values,
            failsafes: automaton.failsafes.len(),
        };
        let policy = Policy::new(&automaton, limits.fall_roll_rad);
        Ok(Runtime {
            since_transition: vec![f64::NAN; g.edge_count()],
            policy,
            mode: automaton.initial.index() as u16,
            behaviours,
            out,
            limits,
            dt,
            entered_t: 0.0,
            distance: 0.0,
            distance_at_entry: 0.0,
            front_contact_prev: None,
            segment_done: false,
            abort: false,
            abort_reported: false,
            end_cause: Outcome::Failsafe,
            stop_cause: None,
            needs_reset: true,
            resume_ramp: None,
            truth_track: None,
            truth_s: 0.0,
            truth_fresh: true,
            entered: false,
            quick_stop: false,
            was_clamped: false,
            started: false,
            finished: None,
            status: BehaviourStatus::default(),
            signals: SignalValues::default(),
            residuals: Residuals::new(limits.residual),
            events: EventBuf {
                items: [Event::Clamped; MAX_EVENTS_PER_TICK],
                len: 0,
            },
            names,
            messages,
            automaton,
        })
    }

    /// The automaton being run.
    pub fn automaton(&self) -> &Automaton {
        &self.automaton
    }

    /// Mode names by mode number.
    pub fn mode_names(&self) -> &[String] {
        &self.names
    }

    /// The active behaviour's status as of its last update.
    pub fn status(&self) -> &BehaviourStatus {
        &self.status
    }

    /// The tick period, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The active mode's number.
    pub fn mode(&self) -> u16 {
        self.mode
    }

    /// The distance travelled so far, m (from the estimate's speed, as the guards see it).
    pub fn distance(&self) -> f64 {
        self.distance
    }

    /// The true state's distance and path error as of the last tick, where the plant knows
    /// its true state.
    pub fn truth_track(&self) -> Option<record::TruthTrack> {
        self.truth_track
    }

    /// Set when the run has ended.
    pub fn finished(&self) -> Option<Outcome> {
        self.finished
    }

    /// The limits commands are clamped to.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// Ask for an abort: the `abort` signal holds from the next tick on.
    pub fn request_abort(&mut self) {
        self.abort = true;
    }

    /// End the run from outside (the plant failed): outcome `fell`.
    pub fn end_fell(&mut self) {
        self.finished = Some(Outcome::Fell);
    }

    /// Past `t_s` the run leaves any mode that is not terminal for the safe stop (outcome
    /// `aborted`; [`Cause::TimeLimit`]).
    pub fn set_time_limit(&mut self, t_s: f64) {
        self.policy.set_time_limit(t_s);
        self.messages.time_limit = self
            .names
            .iter()
            .map(|n| {
                format!(
                    "time limit: {n} -> {}: the run passed {t_s} s",
                    self.names[self.automaton.safe_stop.index()]
                )
            })
            .collect();
    }

    /// The failsafe policy the runtime asks at every decision step.
    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    fn compute_signals(&mut self, o: &Observation) {
        let v = &mut self.signals;
        let h = &o.health;
        v.set(Signal::Time, o.t_s);
        v.set(Signal::TimeInMode, (o.t_s - self.entered_t).max(0.0));
        v.set(Signal::Roll, o.alpha);
        v.set(Signal::RollRate, o.alpha_dot);
        v.set(Signal::Balancer, o.beta);
        v.set(Signal::BalancerRate, o.beta_dot);
        v.set(Signal::Steering, o.sigma);
        v.set(Signal::Speed, o.v_r);
        v.set(Signal::Yaw, o.theta);
        v.set(Signal::X, o.x);
        v.set(Signal::Y, o.y);
        v.set(Signal::Pitch, o.pitch);
        v.set(Signal::PitchRate, o.pitch_dot);
        v.set(Signal::Balancer2, o.beta2);
        v.set(Signal::Shift, o.shift);
        v.set(Signal::Distance, self.distance);
        v.set(
            Signal::DistanceInMode,
            self.distance - self.distance_at_entry,
        );
        v.set(Signal::Progress, self.status.progress_m);
        v.set(
            Signal::PathError,
            if self.status.tracks_path {
                self.status.lateral_error_m.abs()
            } else {
                0.0
            },
        );
        v.set(Signal::SensorAge, h.imu_age_s.max(h.encoder_age_s));
        v.set(Signal::ImuAge, h.imu_age_s);
        v.set(Signal::EncoderAge, h.encoder_age_s);
        v.set(Signal::BalancerEncoderAge, h.balancer_encoder_age_s);
        v.set(Signal::SteeringEncoderAge, h.steering_encoder_age_s);
        v.set(Signal::WheelEncoderAge, h.wheel_encoder_age_s);
        // The command of the last tick acted until this observation; a wheelie's plant
        // has another balancer row (crate::residual).
        let wheelie = self.automaton.graph[NodeIndex::new(self.mode as usize)]
            .plant
            .wheelie;
        self.residuals
            .update(o, self.dt, !wheelie && o.front_contact);
        v.set(Signal::BalancerResidual, self.residuals.balancer_nm().abs());
        v.set(Signal::DriveResidual, self.residuals.drive_n().abs());
        v.set(Signal::ActuatorResidual, self.residuals.normalized());
        v.set(Signal::GyroBias, h.imu_gyro_bias_rad_s.abs());
        v.set_bool(Signal::DriveFault, h.any_drive_fault());
        v.set_bool(Signal::HeartbeatLost, h.heartbeat_lost);
        v.set(Signal::BusErrors, f64::from(h.bus_errors));
        v.set(Signal::MalformedFrames, f64::from(h.malformed_frames));
        v.set_bool(Signal::FrontContact, o.front_contact);
        v.set_bool(Signal::SegmentDone, self.segment_done);
        let prev = self.front_contact_prev.unwrap_or(o.front_contact);
        v.set_bool(Signal::FrontWheelLifted, prev && !o.front_contact);
        v.set_bool(Signal::Landed, !prev && o.front_contact);
        v.set_bool(Signal::Abort, self.abort);
    }

    fn enter(&mut self, to: u16, via: Cause, reset: Reset, o: &Observation) {
        let from = self.mode;
        // Clear the dwell clocks of the mode being left.
        for &(e, _) in &self.out[from as usize] {
            self.since_transition[e as usize] = f64::NAN;
        }
        self.mode = to;
        self.stop_cause = match via {
            Cause::Transition(_) => None,
            _ => Some((via, from)),
        };
        self.entered_t = o.t_s;
        self.distance_at_entry = self.distance;
        self.segment_done = false;
        self.needs_reset = reset == Reset::Restart;
        self.resume_ramp = (reset == Reset::Resume).then_some(o.v_r.abs());
        self.entered = true;
        if reset == Reset::Restart {
            self.status = BehaviourStatus::default();
        }
        self.events.push(Event::ModeChange { from, to, via });
        self.signals.set(Signal::TimeInMode, 0.0);
        self.signals.set(Signal::DistanceInMode, 0.0);
        self.signals.set_bool(Signal::SegmentDone, false);
        if reset == Reset::Restart {
            self.signals.set(Signal::Progress, 0.0);
            self.signals.set(Signal::PathError, 0.0);
        }
    }

    /// The end of the run this tick, by the policy: a fall or a quick stop.
    fn end(&mut self, action: Action, truth: bool) {
        let (during, from) = self.stop_cause.map_or((None, 0), |(c, f)| (Some(c), f));
        if action == Action::QuickStop {
            self.finished = Some(Outcome::QuickStop);
            self.quick_stop = true;
            self.events.push(Event::QuickStop { during, from });
        } else {
            self.finished = Some(Outcome::Fell);
            self.events.push(Event::Fell {
                truth,
                during,
                from,
            });
        }
    }

    /// Write the text of failsafe `i`'s (or, `None`, the invariant's) firing from `from`,
    /// with the values that fired it.
    fn write_fired(&mut self, failsafe: Option<usize>, from: u16, t: f64) {
        let m = &mut self.messages;
        match failsafe {
            Some(i) => {
                let f = &self.automaton.failsafes[i];
                let g = &self.automaton.graph;
                let held = t - self.policy.holding_since(i);
                // The head goes first into the buffer, the values after it.
                let buf = &mut m.failsafe[i];
                buf.clear();
                let _ = write!(
                    buf,
                    "{}: {} -> {}: {}",
                    f.name, self.names[from as usize], g[f.target].name, f.guard.guard.text
                );
                let head_len = buf.len();
                append_values(buf, head_len, &m.failsafe_values[i], &self.signals, held);
            }
            None => {
                let n = &self.automaton.graph[NodeIndex::new(from as usize)];
                let text = n.invariant.as_ref().map_or("", |i| i.guard.text.as_str());
                let buf = &mut m.invariant[from as usize];
                buf.clear();
                let _ = write!(buf, "invariant of {} failed: {text} -> safe_stop", n.name);
                let head_len = buf.len();
                append_values(
                    buf,
                    head_len,
                    &m.invariant_values[from as usize],
                    &self.signals,
                    f64::NAN,
                );
            }
        }
    }

    /// One decision step; returns true if a transition was taken.
    fn step(&mut self, o: &Observation, roll_rad: f64, truth: bool) -> bool {
        let t = o.t_s;
        let node = NodeIndex::new(self.mode as usize);
        let terminal = self.automaton.graph[node].terminal;
        let state = State {
            mode: self.mode,
            terminal,
            time_in_mode_s: (t - self.entered_t).max(0.0),
            roll_rad,
        };
        let d = self.policy.update(t, &o.health, &self.signals, &state);
        match (d.action, d.cause, d.target) {
            (Action::Disarm | Action::QuickStop, _, _) => {
                self.end(d.action, truth);
                return false;
            }
            (Action::Hold | Action::SafeStop, Some(cause), Some(target)) => {
                let from = self.mode;
                match cause {
                    Cause::Failsafe(i) => {
                        if self.automaton.failsafes[i as usize].is_abort {
                            self.end_cause = Outcome::Aborted;
                        } else if target as usize == self.automaton.safe_stop.index() {
                            self.end_cause = Outcome::Failsafe;
                        }
                        self.write_fired(Some(i as usize), from, t);
                    }
                    Cause::Invariant => {
                        self.end_cause = Outcome::Failsafe;
                        self.write_fired(None, from, t);
                    }
                    _ => self.end_cause = Outcome::Aborted,
                }
                self.enter(target, cause, Reset::Restart, o);
                return true;
            }
            _ => {}
        }
        if terminal != Terminal::No {
            return false;
        }
        let mode = self.mode as usize;
        for k in 0..self.out[mode].len() {
            let (e, to) = self.out[mode][k];
            let tr = &self.automaton.graph[petgraph::graph::EdgeIndex::new(e as usize)];
            let holds = tr.guard.code.holds(&self.signals);
            let (dwell_s, reset) = (tr.guard.code.dwell_s, tr.reset);
            if crate::failsafe::dwell(&mut self.since_transition[e as usize], holds, t, dwell_s) {
                if to as usize == self.automaton.safe_stop.index() {
                    self.end_cause = Outcome::Failsafe;
                }
                self.enter(to, Cause::Transition(e), reset, o);
                return true;
            }
        }
        false
    }

    /// One tick: signals, the failsafe policy, transitions, the behaviour, the clamp, the
    /// recorder. Does not allocate, block or read a clock.
    ///
    /// `truth` is the plant's true state when it knows it (the simulator), for the log and
    /// the fall check (module docs, rule 9).
    pub fn tick(
        &mut self,
        o: &Observation,
        truth: Option<Observation>,
        recorder: &mut dyn Recorder,
    ) -> TickOutput {
        self.events.len = 0;
        // The initial mode is entered at the first tick.
        self.entered = !self.started;
        if !self.started {
            self.started = true;
            self.entered_t = o.t_s;
        } else {
            self.distance += o.v_r.abs() * self.dt;
        }
        if self.abort && !self.abort_reported {
            self.abort_reported = true;
            self.events.push(Event::AbortRequested);
        }
        self.compute_signals(o);
        if self.signals.is_set(Signal::FrontWheelLifted) {
            self.events.push(Event::FrontWheelLifted);
        }
        if self.signals.is_set(Signal::Landed) {
            self.events.push(Event::Landed);
        }
        self.front_contact_prev = Some(o.front_contact);

        if self.finished.is_none() {
            let roll = truth.as_ref().map_or(o.alpha, |t| t.alpha);
            let mut taken = 0;
            while self.step(o, roll, truth.is_some()) {
                taken += 1;
                if taken >= MAX_TRANSITIONS_PER_TICK {
                    self.events.push(Event::Chattering { mode: self.mode });
                    break;
                }
            }
        }

        let mode = self.mode as usize;
        let node = NodeIndex::new(mode);
        let b = &mut self.behaviours[mode];
        if self.needs_reset {
            b.reset(o);
            self.needs_reset = false;
            self.truth_fresh = true;
        }
        let spec = &self.automaton.graph[node].spec;
        let time_in_mode = (o.t_s - self.entered_t).max(0.0);
        let ramping = self.resume_ramp.is_some();
        let reference = Reference {
            time_in_mode_s: time_in_mode,
            speed: match spec {
                BehaviourSpec::Track { profile, .. } => {
                    let target = profile.at(self.status.progress_m);
                    match self.resume_ramp {
                        // Resumed: back to the profile within its acceleration (rule 6).
                        // At the entry tick the status is still the left mode's: the ramp
                        // holds the speed at entry.
                        Some(v) if self.entered => v,
                        Some(v) => {
                            let step = profile.accel * self.dt;
                            let next = v + (target - v).clamp(-step, step);
                            self.resume_ramp = ((target - next).abs() > 1e-9).then_some(next);
                            next
                        }
                        None => target,
                    }
                }
                BehaviourSpec::Wheelie { speed_m_s, .. } => *speed_m_s,
                _ => 0.0,
            },
            ramping: ramping && matches!(spec, BehaviourSpec::Track { .. }),
            alpha_ref: 0.0,
            gamma: spec.balance().gamma,
        };
        let raw = b.update(o, &reference, self.dt);
        let mut owned = Command::default();
        merge_channels(&mut owned, &raw, b.drives());
        let (mut command, clamped) = self.limits.clamp(&owned);
        if self.quick_stop {
            command = Action::quick_stop_command();
        }
        self.residuals.commanded(&command);
        if clamped && !self.was_clamped {
            self.events.push(Event::Clamped);
        }
        self.was_clamped = clamped;
        self.status = b.status();
        if let Some(t) = &truth {
            // The true contact on the active path, as the tracker projects the estimate.
            let prev = self.truth_track.map_or(0.0, |k| k.distance_m);
            let distance_m = if self.truth_track.is_some() {
                prev + t.v_r.abs() * self.dt
            } else {
                0.0
            };
            let lateral = match spec {
                BehaviourSpec::Track { path, .. } if self.status.tracks_path => {
                    let (s, lat) = if self.truth_fresh {
                        path.project(t.x, t.y, 0.0, 5.0)
                    } else {
                        path.project(t.x, t.y, self.truth_s, 0.25)
                    };
                    self.truth_s = s;
                    self.truth_fresh = false;
                    Some(lat)
                }
                _ => None,
            };
            self.truth_track = Some(record::TruthTrack {
                distance_m,
                tracks_path: lateral.is_some(),
                lateral_error_m: lateral.unwrap_or(0.0),
            });
        }
        if self.status.segment_done && !self.segment_done {
            self.segment_done = true;
            self.events.push(Event::SegmentDone { mode: self.mode });
        }

        // The fall and the quick stop ended the run in the decision steps (the policy).
        if self.finished.is_none() {
            let m = &self.automaton.graph[node];
            match m.terminal {
                Terminal::Done => self.finished = Some(Outcome::Completed),
                // Stopped, held for `hold`, and upright: judged on the true state where
                // the plant knows it, so a safe stop balancing blind on a lost IMU is not
                // reported held while its frame topples (it goes on to `fell` or to its
                // timeout).
                Terminal::SafeStop if self.segment_done && time_in_mode >= m.hold_s => {
                    let judged = truth.as_ref().unwrap_or(o);
                    if judged.alpha.abs() <= HELD_ROLL_RAD
                        && judged.alpha_dot.abs() <= HELD_ROLL_RATE_RAD_S
                    {
                        self.finished = Some(self.end_cause);
                    }
                }
                _ => {}
            }
            if let Some(outcome) = self.finished {
                self.events.push(Event::Finished(outcome));
            }
        }

        let mut logged = [record::Event {
            kind: EventKind::Finished,
            message: "",
            cause: None,
        }; MAX_EVENTS_PER_TICK];
        for (slot, e) in logged.iter_mut().zip(&self.events.items[..self.events.len]) {
            *slot = self.messages.of(e);
        }
        recorder.record(&TickRecord {
            t_s: o.t_s,
            mode: &self.names[self.mode as usize],
            observation: *o,
            truth,
            reference,
            command_requested: owned,
            command_applied: command,
            status: self.status,
            distance_m: self.distance,
            truth_track: self.truth_track,
            events: &logged[..self.events.len],
        });
        TickOutput {
            command,
            mode: self.mode,
            entered: self.entered.then_some(self.automaton.graph[node].plant),
            finished: self.finished,
        }
    }

    /// The signal values the guards saw at the start of this tick.
    pub fn signals(&self) -> &SignalValues {
        &self.signals
    }

    /// This tick's events (valid until the next tick).
    pub fn events(&self) -> &[Event] {
        &self.events.items[..self.events.len]
    }

    /// `event` (one of [`Runtime::events`]) as the log, the summary and the review show
    /// it: its kind, its text and its cause's name. A failsafe's or invariant's text holds
    /// the values that fired it until the same one fires again.
    pub fn describe(&self, event: &Event) -> record::Event<'_> {
        self.messages.of(event)
    }
}
