//! Stage 2, **check**: expand sub-missions, resolve units, guards and names, lay out the
//! path, plan the speeds, and prove what can be proved before anything moves.
//!
//! Every problem is a located [`Diagnostic`]; all are collected, sorted by place, and
//! returned together. The checks (each has a mission in `tests/missions/bad/`):
//! - units: every quantity has a known unit of the expected kind;
//! - guards: known signals, consistent units, and a condition that can hold at all;
//! - names: unique modes; `goto`, `next` and failsafe targets exist;
//! - sub-missions: known, with known and complete arguments, no `$param` left unbound,
//!   no recursion;
//! - limits: speeds, accelerations, curvatures and wheelie-turn speeds within the robot
//!   file's limits narrowed by the controllers' envelope; a speed ramp fits its segment;
//! - joins: the heading is continuous, and a curvature step at a join (or a polyline
//!   corner) changes the equilibrium lean `atan(v² Δσ / g)` by no more than the limit;
//! - the graph: every step can end; every mode can be reached from the start and can
//!   reach the safe stop (through the mission's transitions, failsafes and invariants;
//!   the built-in abort does not count).
//!
//! # Speed planning
//! A step's `speed` is its cruise speed. At a join of two steps of the sequence the
//! speed is the lower of their cruise speeds (0 next to `Balance`, `Stop`, and at the
//! end); each path segment ramps between its join speeds at its `accel` (default: the
//! mission's, else half the robot's `a_max`).

use std::collections::{BTreeMap, BTreeSet};
use std::ops::Range;
use std::sync::Arc;

use crate::automaton::{GuardCode, Reset, Terminal, TransitionKind};
use crate::limits::Limits;
use crate::mission::ast::{self, Target, Text};
use crate::mission::parse::Loaded;
use crate::mission::path::Pose;
use crate::mission::signals::Signal;
use crate::mission::spec::{BalanceSpec, BehaviourSpec};
use crate::mission::units::Dim;
use crate::scenario::Scenario;
use crate::source::{Diagnostic, Diagnostics, SourceFile};

use crate::mission::analyze::graph::*;
use crate::mission::analyze::paths::*;
use crate::mission::analyze::scenario::*;
use crate::mission::analyze::transitions::*;
use crate::mission::analyze::units::*;
use crate::mission::expand::*;

/// Priority of a step's own end (written transitions default to 0, so they come first).
pub const SEQUENCE_PRIORITY: i32 = 100;

/// A place in one of the loaded files.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Loc {
    /// Index into [`Loaded::files`].
    pub file: usize,
    /// Byte range.
    pub span: Range<usize>,
}

/// A checked transition.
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

/// A checked mode.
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
    /// Where it was written.
    pub loc: Loc,
}

/// A checked failsafe.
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

/// A mission that passed every check.
#[derive(Debug, Clone)]
pub struct Checked {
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
    /// The loaded files (for locating later diagnostics).
    pub files: Vec<SourceFile>,
}

pub(crate) struct Ctx<'a> {
    pub(crate) loaded: &'a Loaded,
    pub(crate) limits: &'a Limits,
    pub(crate) diags: Vec<Diagnostic>,
    pub(crate) subs: BTreeMap<String, (usize, &'a ast::SubDecl)>,
    pub(crate) balance: BalanceSpec,
    pub(crate) accel: f64,
}

impl<'a> Ctx<'a> {
    pub(crate) fn file(&self, i: usize) -> &SourceFile {
        &self.loaded.files[i]
    }

    pub(crate) fn error(&mut self, loc: &Loc, msg: impl Into<String>, help: impl Into<String>) {
        let help = help.into();
        let mut d = Diagnostic::at(self.file(loc.file), loc.span.clone(), msg);
        if !help.is_empty() {
            d = d.with_help(help);
        }
        self.diags.push(d);
    }

    pub(crate) fn loc(&self, file: usize, t: &Text) -> Loc {
        Loc {
            file,
            span: t.span(),
        }
    }
}

/// Check a loaded mission against the limits (the robot's, narrowed by the controllers'
/// envelope). Returns the checked plan or every problem found.
pub fn check(loaded: &Loaded, limits: &Limits) -> Result<Checked, Diagnostics> {
    let m = &loaded.mission;
    let mut ctx = Ctx {
        loaded,
        limits,
        diags: Vec::new(),
        subs: BTreeMap::new(),
        balance: BalanceSpec {
            controller: m.controller.unwrap_or_default(),
            ..BalanceSpec::default()
        },
        accel: limits.default_accel_m_s2,
    };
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
    // Sub-missions, from the mission and its includes.
    let mut all_subs: Vec<(usize, &ast::SubDecl)> = m.subs.iter().map(|s| (0, s)).collect();
    for (f, lib) in &loaded.libraries {
        all_subs.extend(lib.subs.iter().map(|s| (*f, s)));
    }
    for (f, s) in all_subs {
        if ctx.subs.contains_key(s.name.as_str()) {
            ctx.error(
                &Loc {
                    file: f,
                    span: s.name.span(),
                },
                format!("sub-mission `{}` is defined twice", s.name.get()),
                "",
            );
            continue;
        }
        let mut seen = BTreeSet::new();
        for p in &s.params {
            if !seen.insert(p.name.get().clone()) {
                ctx.error(
                    &Loc {
                        file: f,
                        span: p.name.span(),
                    },
                    format!("parameter `{}` is declared twice", p.name.get()),
                    "",
                );
            }
        }
        ctx.subs.insert(s.name.get().clone(), (f, s));
    }

    // Expand the sequence and the detached modes.
    let mut raws: Vec<Raw<'_>> = Vec::new();
    if m.steps.is_empty() {
        ctx.error(
            &Loc {
                file: 0,
                span: m.steps.span(),
            },
            "the mission has no steps",
            "a mission needs at least one step, e.g. `steps: [Balance(duration: \"5 s\")]`",
        );
    }
    let top_names = Arc::new(BTreeSet::new());
    let mut stack = Vec::new();
    expand(
        &mut ctx, &m.steps, 0, "", &none, &top_names, &mut stack, true, &mut raws,
    );
    expand(
        &mut ctx, &m.modes, 0, "", &none, &top_names, &mut stack, false, &mut raws,
    );

    // Unique names.
    let mut index: BTreeMap<String, usize> = BTreeMap::new();
    for (i, r) in raws.iter().enumerate() {
        if matches!(r.name.as_str(), "done" | "safe_stop") {
            ctx.error(
                &r.name_loc,
                format!("`{}` is a reserved mode name", r.name),
                "`done` is the mission's end and `safe_stop` its safe stop; choose another name",
            );
        } else if index.insert(r.name.clone(), i).is_some() {
            ctx.error(
                &r.name_loc,
                format!("two modes are named `{}`", r.name),
                "mode names must be unique",
            );
        }
    }
    let n = raws.len();
    let (done, safe_stop) = (n, n + 1);
    index.insert("done".into(), done);
    index.insert("safe_stop".into(), safe_stop);

    let mut modes: Vec<PlanMode> = Vec::with_capacity(n + 2);
    // Cruise speeds, for the join speeds of the sequence.
    let mut cruise: Vec<f64> = Vec::with_capacity(n);
    for r in &raws {
        cruise.push(cruise_of(&mut ctx, r).unwrap_or(0.0));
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
        let spec = build_spec(
            &mut ctx,
            &raws[i],
            &mut pose,
            v_in,
            v_out,
            &mut prev_track,
            i,
        );
        modes.push(mode_shell(&raws[i], spec));
    }
    for (i, r) in raws.iter().enumerate() {
        if r.in_sequence {
            continue;
        }
        let mut p = Pose::default();
        let mut pt = None;
        let spec = build_spec(&mut ctx, r, &mut p, 0.0, 0.0, &mut pt, i);
        modes.push(mode_shell(r, spec));
    }
    // `modes` is in sequence-then-detached order, which is the order of `raws` too
    // (expand pushes the sequence first).

    // The ends.
    let (decel, hold_s) = safe_stop_params(&mut ctx);
    let balance = ctx.balance;
    modes.push(PlanMode {
        name: "done".into(),
        spec: BehaviourSpec::Stationary { balance },
        invariant: None,
        edges: Vec::new(),
        terminal: Terminal::Done,
        hold_s: 0.0,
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
        add_edges(&mut ctx, &raws[i], &index, default_next, &mut modes[i]);
    }
    for i in 0..n {
        if !raws[i].in_sequence {
            add_edges(&mut ctx, &raws[i], &index, None, &mut modes[i]);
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
                    let known = names_list(&index);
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

    let scenario = resolve_scenario(&mut ctx);

    if ctx.diags.is_empty() {
        graph_checks(&mut ctx, &raws, &modes, &failsafes, done, safe_stop);
    }

    if !ctx.diags.is_empty() {
        let mut ds = Diagnostics::new();
        ds.extend(ctx.diags);
        return Err(ds);
    }
    Ok(Checked {
        name: m.name.get().clone(),
        modes,
        done,
        safe_stop,
        failsafes,
        scenario,
        expect_safe_stop: m.expect == ast::Expect::SafeStop,
        files: loaded.files.clone(),
    })
}

pub(crate) fn names_list(index: &BTreeMap<String, usize>) -> String {
    index
        .keys()
        .map(String::as_str)
        .collect::<Vec<_>>()
        .join(", ")
}
