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
//! 3. **Order.** At each tick: the failsafes first, in the order written (a failsafe never
//!    fires in its own target mode, and none fire in a terminal mode); then the active
//!    mode's invariant (a failed invariant takes the robot to the safe stop: it is a
//!    failsafe); then the mode's transitions by priority (lower first, ties in the order
//!    written). The first guard that holds (for its dwell) is taken.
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
//!    observation ([`Behaviour::reset`]) unless the transition says `Resume`. The tick
//!    that enters a mode (the initial mode at the first tick) also returns the mode's
//!    plant configuration ([`TickOutput::entered`]), for the plant before the tick's
//!    command ([`crate::plant::Plant::enter_mode`]).
//! 7. **One clamp.** The command of the active behaviour (only the channels it drives)
//!    goes through [`Limits::clamp`] — the single place where commands meet the robot's
//!    limits; a mission cannot bypass it.
//! 8. **Recording.** Each tick ends by handing a [`TickRecord`] (observation, reference,
//!    command before and after the clamp, mode, events) to the recorder (`record::Recorder`).
//! 9. **Ends.** Entering the `done` mode ends the run `completed`. In the safe stop the
//!    run ends once the stop behaviour reports `segment_done` and `hold_s` has passed
//!    (`failsafe`, or `aborted` if the abort failsafe led there). `|roll|` beyond the
//!    robot's fall angle ends it `fell`, in any mode, the safe stop too
//!    ([`Event::Fell`] names the failsafe or invariant whose mode was active). The roll
//!    judged is the **true** one where the plant knows it (the `truth` of
//!    [`Runtime::tick`]: the simulator, the emulated robot), so a run whose estimate
//!    stays upright while the frame falls (a frozen IMU) ends `fell`; on the robot,
//!    which knows only its estimate, the estimate's.

use petgraph::graph::NodeIndex;

use crate::automaton::{Automaton, Outcome, Reset, Terminal};
use crate::behaviour::{Behaviour, BehaviourStatus, Reference, merge_channels};
use crate::limits::Limits;
use crate::mission::signals::{Signal, SignalValues};
use crate::mission::spec::BehaviourSpec;
use crate::plant::{Command, Observation, PlantConfig};
use crate::record::{self, EventKind, Recorder, TickRecord};
use crate::registry::{BehaviourRegistry, BuildContext};
use crate::residual::Residuals;

/// Most transitions taken in one tick before the runtime reports chattering.
pub const MAX_TRANSITIONS_PER_TICK: usize = 4;
/// Most events one tick can report.
pub const MAX_EVENTS_PER_TICK: usize = 16;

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
    /// The run ended.
    Finished(Outcome),
    /// The run ended `fell`: |roll| passed the fall angle (the true roll where the plant
    /// knows it, `truth`; else the estimate's).
    Fell {
        /// The true state judged the fall (else the estimate).
        truth: bool,
        /// The failsafe or invariant whose mode was active (`None`: no failsafe had fired,
        /// or a mission transition left its mode).
        during: Option<Cause>,
        /// The mode that failsafe or invariant fired from.
        from: u16,
    },
}

/// Why a mode was entered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cause {
    /// A transition of the mode (its edge index).
    Transition(u16),
    /// A failsafe (its index in [`Automaton::failsafes`]).
    Failsafe(u16),
    /// The mode's invariant failed.
    Invariant,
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
    since_failsafe: Vec<f64>,
    failsafe_targets: Vec<u16>,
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

/// The text of every event the runtime can report, written once at construction: the log,
/// the run's summary and the review all show these.
struct Messages {
    transition: Vec<String>,
    /// Per failsafe, per mode it can fire from.
    failsafe: Vec<Vec<String>>,
    invariant: Vec<String>,
    segment_done: Vec<String>,
    chattering: Vec<String>,
    finished: [String; 4],
    /// `fell` texts: by judge (estimate, truth), then none / per failsafe / per invariant
    /// (mode) (see [`Messages::fell_index`]).
    fell: [Vec<String>; 2],
    failsafes: usize,
}

impl Messages {
    /// Where the `fell` text of a fall `during` a failsafe's or invariant's mode is.
    fn fell_index(&self, during: Option<Cause>, from: u16) -> usize {
        match during {
            Some(Cause::Failsafe(i)) => 1 + i as usize,
            Some(Cause::Invariant) => 1 + self.failsafes + from as usize,
            _ => 0,
        }
    }

    fn of(&self, e: &Event) -> (EventKind, &str) {
        let pick =
            |v: &'_ [String], i: u16| -> usize { (i as usize).min(v.len().saturating_sub(1)) };
        match *e {
            Event::ModeChange {
                via: Cause::Transition(i),
                ..
            } => (
                EventKind::Transition,
                &self.transition[pick(&self.transition, i)],
            ),
            Event::ModeChange {
                from,
                via: Cause::Failsafe(i),
                ..
            } => (
                EventKind::Failsafe,
                self.failsafe
                    .get(i as usize)
                    .and_then(|of| of.get(from as usize))
                    .map_or("failsafe", String::as_str),
            ),
            Event::ModeChange {
                from,
                via: Cause::Invariant,
                ..
            } => (
                EventKind::Invariant,
                &self.invariant[pick(&self.invariant, from)],
            ),
            Event::SegmentDone { mode } => (
                EventKind::SegmentDone,
                &self.segment_done[pick(&self.segment_done, mode)],
            ),
            Event::FrontWheelLifted => (EventKind::FrontWheelLifted, "front wheel lifted"),
            Event::Landed => (EventKind::Landed, "landed"),
            Event::AbortRequested => (EventKind::Abort, "abort requested"),
            Event::Chattering { mode } => (
                EventKind::Chattering,
                &self.chattering[pick(&self.chattering, mode)],
            ),
            Event::Clamped => (EventKind::Clamped, "command clamped to the robot's limits"),
            Event::Fell {
                truth,
                during,
                from,
            } => {
                let v = &self.fell[usize::from(truth)];
                (
                    EventKind::Finished,
                    &v[self.fell_index(during, from).min(v.len() - 1)],
                )
            }
            Event::Finished(o) => (
                EventKind::Finished,
                &self.finished[match o {
                    Outcome::Completed => 0,
                    Outcome::Failsafe => 1,
                    Outcome::Aborted => 2,
                    Outcome::Fell | Outcome::Incomplete => 3,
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
        let failsafe = automaton
            .failsafes
            .iter()
            .map(|f| {
                names
                    .iter()
                    .map(|from| {
                        format!(
                            "{}: {from} -> {}: {}",
                            f.name, g[f.target].name, f.guard.guard.text
                        )
                    })
                    .collect()
            })
            .collect();
        let invariant = g
            .node_indices()
            .map(|n| {
                let text = g[n]
                    .invariant
                    .as_ref()
                    .map_or("", |i| i.guard.text.as_str());
                format!("invariant of {} failed: {} -> safe_stop", g[n].name, text)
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
        let finished = [
            Outcome::Completed,
            Outcome::Failsafe,
            Outcome::Aborted,
            Outcome::Fell,
        ]
        .map(|o| o.name().to_string());
        let fall_deg = limits.fall_roll_rad.to_degrees();
        let fell = [false, true].map(|truth| {
            let judge = if truth { "true" } else { "estimated" };
            let head =
                format!("fell: the {judge} |roll| passed the fall angle ({fall_deg:.0} deg)");
            let mut v = Vec::with_capacity(1 + automaton.failsafes.len() + names.len());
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
                    g[automaton.safe_stop].name
                ));
            }
            v
        });
        let messages = Messages {
            transition,
            failsafe,
            invariant,
            segment_done,
            chattering,
            finished,
            fell,
            failsafes: automaton.failsafes.len(),
        };
        let failsafe_targets = automaton
            .failsafes
            .iter()
            .map(|f| f.target.index() as u16)
            .collect();
        Ok(Runtime {
            since_transition: vec![f64::NAN; g.edge_count()],
            since_failsafe: vec![f64::NAN; automaton.failsafes.len()],
            failsafe_targets,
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
            entered: false,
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

    /// The distance travelled so far, m.
    pub fn distance(&self) -> f64 {
        self.distance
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

    /// Dwell: has the condition held for its dwell? Updates the clock.
    fn dwell(since: &mut f64, holds: bool, t: f64, dwell_s: f64) -> bool {
        if !holds {
            *since = f64::NAN;
            return false;
        }
        if since.is_nan() {
            *since = t;
        }
        t - *since >= dwell_s - 1e-9
    }

    fn enter(&mut self, to: u16, via: Cause, reset: Reset, o: &Observation) {
        let from = self.mode;
        // Clear the dwell clocks of the mode being left.
        for &(e, _) in &self.out[from as usize] {
            self.since_transition[e as usize] = f64::NAN;
        }
        self.mode = to;
        self.stop_cause = match via {
            Cause::Failsafe(_) | Cause::Invariant => Some((via, from)),
            Cause::Transition(_) => None,
        };
        self.entered_t = o.t_s;
        self.distance_at_entry = self.distance;
        self.segment_done = false;
        self.needs_reset = reset == Reset::Restart;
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

    /// One decision step; returns true if a transition was taken.
    fn step(&mut self, o: &Observation) -> bool {
        let t = o.t_s;
        let node = NodeIndex::new(self.mode as usize);
        let terminal = self.automaton.graph[node].terminal;
        if terminal != Terminal::No {
            return false;
        }
        for i in 0..self.automaton.failsafes.len() {
            let f = &self.automaton.failsafes[i];
            let holds = f.guard.code.holds(&self.signals);
            let (dwell_s, is_abort) = (f.guard.code.dwell_s, f.is_abort);
            let fire = Self::dwell(&mut self.since_failsafe[i], holds, t, dwell_s);
            let target = self.failsafe_targets[i];
            if fire && target != self.mode {
                if is_abort {
                    self.end_cause = Outcome::Aborted;
                } else if target as usize == self.automaton.safe_stop.index() {
                    self.end_cause = Outcome::Failsafe;
                }
                self.enter(target, Cause::Failsafe(i as u16), Reset::Restart, o);
                return true;
            }
        }
        let m = &self.automaton.graph[node];
        if let Some(inv) = &m.invariant
            && !inv.code.holds(&self.signals)
        {
            self.end_cause = Outcome::Failsafe;
            let to = self.automaton.safe_stop.index() as u16;
            self.enter(to, Cause::Invariant, Reset::Restart, o);
            return true;
        }
        let mode = self.mode as usize;
        for k in 0..self.out[mode].len() {
            let (e, to) = self.out[mode][k];
            let tr = &self.automaton.graph[petgraph::graph::EdgeIndex::new(e as usize)];
            let holds = tr.guard.code.holds(&self.signals);
            let (dwell_s, reset) = (tr.guard.code.dwell_s, tr.reset);
            if Self::dwell(&mut self.since_transition[e as usize], holds, t, dwell_s) {
                if to as usize == self.automaton.safe_stop.index() {
                    self.end_cause = Outcome::Failsafe;
                }
                self.enter(to, Cause::Transition(e), reset, o);
                return true;
            }
        }
        false
    }

    /// One tick: signals, failsafes, invariant, transitions, the behaviour, the clamp, the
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
            let mut taken = 0;
            while self.step(o) {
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
        }
        let spec = &self.automaton.graph[node].spec;
        let time_in_mode = (o.t_s - self.entered_t).max(0.0);
        let reference = Reference {
            time_in_mode_s: time_in_mode,
            speed: match spec {
                BehaviourSpec::Track { profile, .. } => profile.at(self.status.progress_m),
                BehaviourSpec::Wheelie { speed_m_s, .. } => *speed_m_s,
                _ => 0.0,
            },
            alpha_ref: 0.0,
            gamma: spec.balance().gamma,
        };
        let raw = b.update(o, &reference, self.dt);
        let mut owned = Command::default();
        merge_channels(&mut owned, &raw, b.drives());
        let (command, clamped) = self.limits.clamp(&owned);
        self.residuals.commanded(&command);
        if clamped && !self.was_clamped {
            self.events.push(Event::Clamped);
        }
        self.was_clamped = clamped;
        self.status = b.status();
        if self.status.segment_done && !self.segment_done {
            self.segment_done = true;
            self.events.push(Event::SegmentDone { mode: self.mode });
        }

        if self.finished.is_none() {
            let m = &self.automaton.graph[node];
            let alpha = truth.as_ref().map_or(o.alpha, |t| t.alpha);
            if alpha.abs() > self.limits.fall_roll_rad || !alpha.is_finite() {
                self.finished = Some(Outcome::Fell);
                let (during, from) = self.stop_cause.map_or((None, 0), |(c, f)| (Some(c), f));
                self.events.push(Event::Fell {
                    truth: truth.is_some(),
                    during,
                    from,
                });
            } else {
                match m.terminal {
                    Terminal::Done => self.finished = Some(Outcome::Completed),
                    Terminal::SafeStop if self.segment_done && time_in_mode >= m.hold_s => {
                        self.finished = Some(self.end_cause);
                    }
                    _ => {}
                }
            }
            match self.finished {
                Some(Outcome::Fell) | None => {}
                Some(outcome) => self.events.push(Event::Finished(outcome)),
            }
        }

        let mut logged = [record::Event {
            kind: EventKind::Finished,
            message: "",
        }; MAX_EVENTS_PER_TICK];
        for (slot, e) in logged.iter_mut().zip(&self.events.items[..self.events.len]) {
            let (kind, message) = self.messages.of(e);
            *slot = record::Event { kind, message };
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

    /// The kind and text of `event` (one of [`Runtime::events`]), as the log, the summary
    /// and the review show it.
    pub fn describe(&self, event: &Event) -> (EventKind, &str) {
        self.messages.of(event)
    }
}
