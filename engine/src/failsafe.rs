//! The failsafe policy: the one place that decides, at each decision step of a tick,
//! whether the run goes on, and if not, what the robot does and why.
//!
//! After PX4's failsafe framework: [`Policy::update`] takes the time, the plant's
//! [`Health`], the tick's [`SignalValues`] and the runtime's [`State`], and returns a
//! [`Decision`]: an [`Action`], ordered by precedence, with its [`Cause`] and how it
//! clears ([`Action::clears`]). Its inputs, from the mildest action to the most severe:
//!
//! | condition | action | cause |
//! |---|---|---|
//! | the drivers' watchdog (a drive in fault, a lost heartbeat) | [`Action::Warn`] | [`Cause::Watchdog`] |
//! | a mission failsafe to a recovery mode | [`Action::Hold`] | [`Cause::Failsafe`] |
//! | a mission failsafe to the safe stop (the abort too) | [`Action::SafeStop`] | [`Cause::Failsafe`] |
//! | the active mode's invariant fails | [`Action::SafeStop`] | [`Cause::Invariant`] |
//! | the run passed its time limit | [`Action::SafeStop`] | [`Cause::TimeLimit`] |
//! | the safe stop passed its timeout | [`Action::QuickStop`] | [`Cause::SafeStopTimeout`] |
//! | the judged `|roll|` passed the fall angle | [`Action::Disarm`] | [`Cause::Fall`] |
//!
//! The most severe action wins; between causes of one action, the order of the table
//! (mission failsafes in the order written). A failsafe's guard holds for its dwell
//! before it fires (its clock runs in every non-terminal mode); it never fires in its own
//! target mode; no mission failsafe, invariant or time limit acts in a terminal mode. The
//! watchdog's warning changes nothing in the run: the drivers' own `drivers` events report
//! it (`draisine_drivers::watch`), and a mission failsafe on `drive_fault` or
//! `heartbeat_lost` turns it into a stop.
//!
//! The policy allocates nothing in [`Policy::update`]; its only state is the failsafes'
//! dwell clocks.

use crate::automaton::{Automaton, GuardCode, Terminal};
use crate::mission::signals::SignalValues;
use crate::plant::{Command, Health};

/// What the robot does, mildest first: a later action outranks an earlier one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Action {
    /// All is well: the mission goes on.
    Continue,
    /// Something is wrong that no failsafe acts on yet: the mission goes on.
    Warn,
    /// Leave the mission for a recovery mode (a failsafe's `then: Goto(..)`).
    Hold,
    /// Stop and balance in the safe stop; the run ends once stopped and held.
    SafeStop,
    /// The safe stop did not end: every torque to zero, the rear wheel braked
    /// ([`Action::quick_stop_command`]); the run ends at once, outcome `quick_stop`. The
    /// runner hands the plant this last command: on the robot the brake is the rear
    /// drive's CiA 402 quick stop (`draisine-drivers`), and `draisine run` then disarms
    /// every drive; the simulator is not advanced past it.
    QuickStop,
    /// The robot fell: the run ends at once, outcome `fell`.
    Disarm,
}

/// How an action clears.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clear {
    /// Nothing to clear.
    Nothing,
    /// When its condition no longer holds.
    ConditionGone,
    /// When the recovery mode's own transitions leave it.
    ModeLeft,
    /// Never: the run ends (the safe stop once it has stopped and held).
    RunEnds,
}

impl Action {
    /// How the action clears.
    pub const fn clears(self) -> Clear {
        match self {
            Action::Continue => Clear::Nothing,
            Action::Warn => Clear::ConditionGone,
            Action::Hold => Clear::ModeLeft,
            Action::SafeStop | Action::QuickStop | Action::Disarm => Clear::RunEnds,
        }
    }

    /// The action's name in messages (`safe_stop`).
    pub const fn name(self) -> &'static str {
        match self {
            Action::Continue => "continue",
            Action::Warn => "warn",
            Action::Hold => "hold",
            Action::SafeStop => "safe_stop",
            Action::QuickStop => "quick_stop",
            Action::Disarm => "disarm",
        }
    }

    /// The command of a [`Action::QuickStop`]: no torque on any channel, the rear wheel
    /// braked.
    pub fn quick_stop_command() -> Command {
        Command {
            brake: true,
            ..Command::default()
        }
    }
}

/// Why a mode was entered or the run ended: a transition of the mission, or a cause of the
/// policy's [`Decision`]. One vocabulary from the runtime to the summary, the log and the
/// review ([`crate::runtime::Event`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Cause {
    /// A transition of the mode (its edge index): not a failsafe.
    Transition(u16),
    /// A mission failsafe (its index in [`Automaton::failsafes`]).
    Failsafe(u16),
    /// The active mode's invariant failed (the mode is the event's `from`).
    Invariant,
    /// The run passed the runner's time limit.
    TimeLimit,
    /// The safe stop passed its timeout.
    SafeStopTimeout,
    /// The judged `|roll|` passed the robot's fall angle.
    Fall,
    /// The drivers' watchdog saw a drive in fault or a lost heartbeat.
    Watchdog,
}

impl Cause {
    /// The name of a cause that is not a mission failsafe (`time_limit`); a failsafe's
    /// name is its own, in [`Automaton::failsafes`].
    pub const fn name(self) -> &'static str {
        match self {
            Cause::Transition(_) => "transition",
            Cause::Failsafe(_) => "failsafe",
            Cause::Invariant => "invariant",
            Cause::TimeLimit => "time_limit",
            Cause::SafeStopTimeout => "safe_stop_timeout",
            Cause::Fall => "fall",
            Cause::Watchdog => "watchdog",
        }
    }
}

/// What the policy decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Decision {
    /// The action.
    pub action: Action,
    /// Why (`None` for [`Action::Continue`]).
    pub cause: Option<Cause>,
    /// The mode to enter, for [`Action::Hold`] and [`Action::SafeStop`].
    pub target: Option<u16>,
}

impl Decision {
    /// Nothing to do.
    pub const CONTINUE: Decision = Decision {
        action: Action::Continue,
        cause: None,
        target: None,
    };

    fn outranks(&self, other: &Decision) -> bool {
        self.action > other.action
    }
}

/// What the policy needs of the runtime besides the signals.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// The active mode's number.
    pub mode: u16,
    /// Whether the active mode ends the run.
    pub terminal: Terminal,
    /// Time since the active mode was entered, s.
    pub time_in_mode_s: f64,
    /// The roll the fall is judged on, rad: the true one where the plant knows it, else
    /// the estimate's.
    pub roll_rad: f64,
}

struct Rule {
    guard: GuardCode,
    target: u16,
    to_safe_stop: bool,
    /// When the guard began to hold (NaN: not holding).
    since: f64,
}

/// The failsafe policy of one run: see the module docs.
pub struct Policy {
    rules: Vec<Rule>,
    /// Each mode's invariant.
    invariants: Vec<Option<GuardCode>>,
    safe_stop: u16,
    safe_stop_timeout_s: f64,
    fall_roll_rad: f64,
    time_limit_s: f64,
}

/// Dwell: has the condition held for its dwell? Updates the clock (`since`: when it began
/// to hold, NaN while it does not). The runtime's transitions share it.
pub(crate) fn dwell(since: &mut f64, holds: bool, t: f64, dwell_s: f64) -> bool {
    if !holds {
        *since = f64::NAN;
        return false;
    }
    if since.is_nan() {
        *since = t;
    }
    t - *since >= dwell_s - 1e-9
}

impl Policy {
    /// The policy of `automaton`'s failsafes, invariants and safe stop, for a robot that
    /// has fallen past `fall_roll_rad`; no time limit until [`Policy::set_time_limit`].
    pub fn new(automaton: &Automaton, fall_roll_rad: f64) -> Policy {
        let g = &automaton.graph;
        let safe_stop = automaton.safe_stop.index() as u16;
        Policy {
            rules: automaton
                .failsafes
                .iter()
                .map(|f| Rule {
                    guard: f.guard.clone(),
                    target: f.target.index() as u16,
                    to_safe_stop: f.target == automaton.safe_stop,
                    since: f64::NAN,
                })
                .collect(),
            invariants: g.node_indices().map(|n| g[n].invariant.clone()).collect(),
            safe_stop,
            safe_stop_timeout_s: g[automaton.safe_stop].timeout_s,
            fall_roll_rad,
            time_limit_s: f64::INFINITY,
        }
    }

    /// Past `t_s` the run safe-stops ([`Cause::TimeLimit`]).
    pub fn set_time_limit(&mut self, t_s: f64) {
        self.time_limit_s = t_s;
    }

    /// The time limit, s (infinite without one).
    pub fn time_limit_s(&self) -> f64 {
        self.time_limit_s
    }

    /// How long the safe stop may take before the drives are quick-stopped, s.
    pub fn safe_stop_timeout_s(&self) -> f64 {
        self.safe_stop_timeout_s
    }

    /// When failsafe `i`'s guard began to hold (NaN: it does not hold now).
    pub fn holding_since(&self, i: usize) -> f64 {
        self.rules.get(i).map_or(f64::NAN, |r| r.since)
    }

    /// Decide at time `t`: the most severe action any input calls for (module docs).
    pub fn update(
        &mut self,
        t: f64,
        health: &Health,
        signals: &SignalValues,
        state: &State,
    ) -> Decision {
        let roll = state.roll_rad;
        if roll.abs() > self.fall_roll_rad || !roll.is_finite() {
            return Decision {
                action: Action::Disarm,
                cause: Some(Cause::Fall),
                target: None,
            };
        }
        let mut best = Decision::CONTINUE;
        if health.any_drive_fault() || health.heartbeat_lost {
            best = Decision {
                action: Action::Warn,
                cause: Some(Cause::Watchdog),
                target: None,
            };
        }
        match state.terminal {
            Terminal::Done => return best,
            Terminal::SafeStop => {
                if state.time_in_mode_s > self.safe_stop_timeout_s {
                    return Decision {
                        action: Action::QuickStop,
                        cause: Some(Cause::SafeStopTimeout),
                        target: None,
                    };
                }
                return best;
            }
            Terminal::No => {}
        }
        for (i, r) in self.rules.iter_mut().enumerate() {
            let holds = r.guard.code.holds(signals);
            let fire = dwell(&mut r.since, holds, t, r.guard.code.dwell_s);
            if fire && r.target != state.mode {
                let d = Decision {
                    action: if r.to_safe_stop {
                        Action::SafeStop
                    } else {
                        Action::Hold
                    },
                    cause: Some(Cause::Failsafe(i as u16)),
                    target: Some(r.target),
                };
                if d.outranks(&best) {
                    best = d;
                }
            }
        }
        let to_stop = |cause| Decision {
            action: Action::SafeStop,
            cause: Some(cause),
            target: Some(self.safe_stop),
        };
        if let Some(Some(inv)) = self.invariants.get(state.mode as usize)
            && !inv.code.holds(signals)
        {
            let d = to_stop(Cause::Invariant);
            if d.outranks(&best) {
                best = d;
            }
        }
        if t > self.time_limit_s {
            let d = to_stop(Cause::TimeLimit);
            if d.outranks(&best) {
                best = d;
            }
        }
        best
    }
}
