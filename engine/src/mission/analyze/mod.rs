//! Stage 3, **analyze**: every quantity, guard, path and target of an [`Expanded`]
//! mission resolved and checked, giving the [`Plan`] the lower stage turns into the
//! automaton; then, on that automaton, the checks of the whole graph and those the
//! behaviours provide. One file per concern:
//! - [`units`]: every quantity has a known unit of the expected kind; speeds and
//!   accelerations within the limits;
//! - [`guards`]: known signals, consistent units, and a condition that can hold at all;
//! - [`paths`]: segments, curvature and wheelie-turn limits, continuous joins, ramps
//!   that fit their segment;
//! - [`transitions`]: `goto`, `next` and failsafe targets exist; every step can end;
//! - [`scenario`]: the scenario of disturbances and faults;
//! - [`graph`]: on the lowered automaton, every mode reachable and with a way to the
//!   safe stop;
//! - [`behaviours`]: on the lowered automaton, what the registry checks of each mode
//!   ([`crate::registry::BehaviourRegistry::check`]).
//!
//! Every problem is a located diagnostic, collected in the shared [`Ctx`].
//!
//! # Speed planning
//! A step's `speed` is its cruise speed. At a join of two steps of the sequence the
//! speed is the lower of their cruise speeds (0 next to `Balance`, `Stop`, and at the
//! end); each path segment ramps between its join speeds at its `accel` (default: the
//! mission's, else half the robot's `a_max`).

use std::collections::BTreeSet;

use crate::automaton::{GuardCode, Reset, Terminal, TransitionKind};
use crate::mission::ast::{self, Target};
use crate::mission::ctx::{Ctx, Loc};
use crate::mission::expand::{Args, Expanded};
use crate::mission::path::Pose;
use crate::mission::signals::Signal;
use crate::mission::spec::BehaviourSpec;
use crate::mission::units::Dim;
use crate::scenario::Scenario;

use paths::build_spec;
use scenario::resolve_scenario;
use transitions::{add_edges, mode_shell, names_list};
use units::{cruise_of, safe_stop_params};

pub(crate) mod behaviours;
pub(crate) mod graph;
pub(crate) mod guards;
pub(crate) mod paths;
pub(crate) mod scenario;
pub(crate) mod transitions;
pub(crate) mod units;

/// Priority of a step's own end (written transitions default to 0, so they come first).
pub const SEQUENCE_PRIORITY: i32 = 100;

/// A transition of the plan.
#[derive(Debug, Clone)]
pub struct PlanEdge {
    /// The guard.
    pub guard: GuardCode,
    /// Target mode index.
    pub target: usize,
    /// Priority.
    pub priority: i32,
    /// Reset on entry.
    pub reset: Reset,
    /// Sequence or written.
    pub kind: TransitionKind,
    /// Where.
    pub loc: Loc,
}

/// The safe stop's timeout when the mission gives none, s: twice the time to stop from
/// the robot's top speed `v_max_m_s` at `decel_m_s2` (the rear force's clamp and the
/// balancing lean make a real stop slower than the ideal ramp), then the `hold_s`, then
/// 5 s to settle. The thesis robot (5 m/s, 1.5 m/s², 1 s): 12.7 s.
pub fn default_safe_stop_timeout_s(v_max_m_s: f64, decel_m_s2: f64, hold_s: f64) -> f64 {
    2.0 * v_max_m_s / decel_m_s2 + hold_s + 5.0
}

/// A mode of the plan.
#[derive(Debug, Clone)]
pub struct PlanMode {
    /// Unique name.
    pub name: String,
    /// What it asks of its behaviour.
    pub spec: BehaviourSpec,
    /// Its invariant.
    pub invariant: Option<GuardCode>,
    /// Its transitions.
    pub edges: Vec<PlanEdge>,
    /// Terminal or not.
    pub terminal: Terminal,
    /// Hold time (safe stop).
    pub hold_s: f64,
    /// Timeout (safe stop; infinite elsewhere).
    pub timeout_s: f64,
    /// Where it was written.
    pub loc: Loc,
}

/// A failsafe of the plan.
#[derive(Debug, Clone)]
pub struct PlanFailsafe {
    /// Name.
    pub name: String,
    /// Guard.
    pub guard: GuardCode,
    /// Target mode index.
    pub target: usize,
    /// The built-in abort.
    pub is_abort: bool,
    /// Where.
    pub loc: Loc,
}

/// A mission resolved and checked mode by mode: what the lower stage builds the
/// automaton from.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Mission name.
    pub name: String,
    /// Modes; the initial one first, the `done` and `safe_stop` modes last.
    pub modes: Vec<PlanMode>,
    /// Index of `done`.
    pub done: usize,
    /// Index of `safe_stop`.
    pub safe_stop: usize,
    /// Failsafes in priority order (the mission's, the includes', then the built-in abort).
    pub failsafes: Vec<PlanFailsafe>,
    /// The resolved scenario.
    pub scenario: Scenario,
    /// The mission expects its safe stop.
    pub expect_safe_stop: bool,
}

/// Resolve and check every mode, transition and failsafe of `expanded`, and the
/// scenario; problems go to `ctx`.
pub(crate) fn analyze(ctx: &mut Ctx<'_>, expanded: &Expanded<'_>) -> Plan {
    let loaded = ctx.loaded;
    let limits = ctx.limits;
    let m = &loaded.mission;
    let Expanded {
        raws,
        index,
        done,
        safe_stop,
    } = expanded;
    let (raws, index, done, safe_stop) = (raws.as_slice(), index, *done, *safe_stop);
    let n = raws.len();
    let none = Args::new();
    if let Some(b) = &m.balance {
        ctx.balance = ctx.balance_of(0, &Some(b.clone()));
    }
    if let Some(a) = &m.accel
        && let Some(x) = ctx.positive(0, a, Dim::ACCEL, &none, "the acceleration")
    {
        if x > limits.max_accel_m_s2 {
            ctx.error(
                &Loc {
                    file: 0,
                    span: a.span(),
                },
                format!(
                    "acceleration {x} m/s² exceeds the limit of {} m/s²",
                    limits.max_accel_m_s2
                ),
                "the robot file's `a_max`",
            );
        }
        ctx.accel = x.min(limits.max_accel_m_s2);
    }
    let mut modes: Vec<PlanMode> = Vec::with_capacity(n + 2);
    // Cruise speeds, for the join speeds of the sequence.
    let mut cruise: Vec<f64> = Vec::with_capacity(n);
    for r in raws {
        cruise.push(cruise_of(ctx, r).unwrap_or(0.0));
    }
    let seq: Vec<usize> = (0..n).filter(|i| raws[*i].in_sequence).collect();
    let mut pose = Pose::default();
    let mut prev_track: Option<(usize, f64, f64)> = None; // (mode, end curvature, end speed)
    for (k, &i) in seq.iter().enumerate() {
        let v_in = if k == 0 {
            0.0
        } else {
            cruise[seq[k - 1]].min(cruise[i])
        };
        let v_out = if k + 1 == seq.len() {
            0.0
        } else {
            cruise[seq[k + 1]].min(cruise[i])
        };
        let spec = build_spec(ctx, &raws[i], &mut pose, v_in, v_out, &mut prev_track, i);
        modes.push(mode_shell(&raws[i], spec));
    }
    for (i, r) in raws.iter().enumerate() {
        if r.in_sequence {
            continue;
        }
        let mut p = Pose::default();
        let mut pt = None;
        let spec = build_spec(ctx, r, &mut p, 0.0, 0.0, &mut pt, i);
        modes.push(mode_shell(r, spec));
    }
    // `modes` is in sequence-then-detached order, which is the order of `raws` too
    // (expand pushes the sequence first).

    // The ends.
    let (decel, hold_s, timeout_s) = safe_stop_params(ctx);
    let balance = ctx.balance;
    modes.push(PlanMode {
        name: "done".into(),
        spec: BehaviourSpec::Stationary { balance },
        invariant: None,
        edges: Vec::new(),
        terminal: Terminal::Done,
        hold_s: 0.0,
        timeout_s: f64::INFINITY,
        loc: Loc {
            file: 0,
            span: m.steps.span(),
        },
    });
    modes.push(PlanMode {
        name: "safe_stop".into(),
        spec: BehaviourSpec::Stop {
            balance,
            decel_m_s2: decel,
        },
        invariant: None,
        edges: Vec::new(),
        terminal: Terminal::SafeStop,
        hold_s,
        timeout_s,
        loc: Loc {
            file: 0,
            span: m.name.span(),
        },
    });

    // Transitions.
    for k in 0..seq.len() {
        let i = seq[k];
        let default_next = if k + 1 < seq.len() {
            Some(seq[k + 1])
        } else {
            Some(done)
        };
        add_edges(ctx, &raws[i], index, default_next, &mut modes[i]);
    }
    for i in 0..n {
        if !raws[i].in_sequence {
            add_edges(ctx, &raws[i], index, None, &mut modes[i]);
        }
    }
    // Wheelie phases chain to each other whatever `next` says (only the last phase
    // honours the step's `next`): add_edges handled it through `phase`.

    // Failsafes.
    let mut failsafes = Vec::new();
    let mut fs_decls: Vec<(usize, &ast::FailsafeDecl)> =
        m.failsafes.iter().map(|f| (0, f)).collect();
    for (f, lib) in &loaded.libraries {
        fs_decls.extend(lib.failsafes.iter().map(|x| (*f, x)));
    }
    let mut fs_names = BTreeSet::new();
    for (f, d) in fs_decls {
        let loc = Loc {
            file: f,
            span: d.name.span(),
        };
        if !fs_names.insert(d.name.get().clone()) {
            ctx.error(
                &loc,
                format!("two failsafes are named `{}`", d.name.get()),
                "",
            );
        }
        let guard = ctx.guard(f, &d.when, &none);
        let target = match d.then.get() {
            Target::SafeStop => Some(safe_stop),
            Target::Goto(name) => match index.get(name) {
                Some(t) => Some(*t),
                None => {
                    let known = names_list(index);
                    ctx.error(
                        &Loc {
                            file: f,
                            span: d.then.span(),
                        },
                        format!(
                            "failsafe `{}` goes to `{name}`, but there is no such mode",
                            d.name.get()
                        ),
                        format!("modes are: {known}"),
                    );
                    None
                }
            },
        };
        if let (Some(guard), Some(target)) = (guard, target) {
            if modes[target].terminal == Terminal::Done {
                ctx.error(
                    &Loc {
                        file: f,
                        span: d.then.span(),
                    },
                    "a failsafe cannot go to `done`",
                    "a failsafe leads to the safe stop or to a recovery mode",
                );
            }
            failsafes.push(PlanFailsafe {
                name: d.name.get().clone(),
                guard,
                target,
                is_abort: false,
                loc,
            });
        }
    }
    if !failsafes
        .iter()
        .any(|f| f.guard.guard.signals().contains(&Signal::Abort))
    {
        if let Ok(guard) = GuardCode::new("abort") {
            failsafes.push(PlanFailsafe {
                name: "abort".into(),
                guard,
                target: safe_stop,
                is_abort: true,
                loc: Loc::default(),
            });
        }
    } else if let Some(f) = failsafes
        .iter_mut()
        .find(|f| f.guard.guard.signals().contains(&Signal::Abort))
    {
        f.is_abort = true;
    }

    let scenario = resolve_scenario(ctx);

    Plan {
        name: m.name.get().clone(),
        modes,
        done,
        safe_stop,
        failsafes,
        scenario,
        expect_safe_stop: m.expect == ast::Expect::SafeStop,
    }
}
