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

use petgraph::graph::{DiGraph, NodeIndex};

use crate::automaton::{GuardCode, Reset, Terminal, TransitionKind};
use crate::limits::Limits;
use crate::mission::ast::{self, BalanceChoice, Step, Target, Text};
use crate::mission::guard::Guard;
use crate::mission::parse::Loaded;
use crate::mission::path::{Path, Pose, Shape, SpeedProfile, Turn};
use crate::mission::signals::Signal;
use crate::mission::units::{self, Dim};
use crate::registry::{BalanceKind, BalanceSpec, BehaviourSpec, Controller, WheeliePhase};
use crate::scenario::{self, Scenario, ScenarioItem, Trigger};
use crate::source::{Diagnostic, Diagnostics, SourceFile};

/// Standard gravity for the lean-step check, m/s².
const G: f64 = 9.81;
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

/// A value of text after `$param` substitution, with where it came from.
#[derive(Debug, Clone)]
struct Val {
    text: String,
    loc: Loc,
    /// The text is the file's text verbatim (offsets inside it can be mapped).
    verbatim: bool,
}

struct Ctx<'a> {
    loaded: &'a Loaded,
    limits: &'a Limits,
    faults: &'a dyn scenario::FaultTarget,
    diags: Vec<Diagnostic>,
    subs: BTreeMap<String, (usize, &'a ast::SubDecl)>,
    balance: BalanceSpec,
    accel: f64,
}

/// Arguments in scope during expansion: name → value.
type Args = BTreeMap<String, Val>;

/// A step after expansion: one per mode to build.
struct Raw<'a> {
    name: String,
    name_loc: Loc,
    step: &'a Step,
    file: usize,
    args: Args,
    /// Names of the same sub-mission scope, for resolving local targets.
    scope: String,
    local_names: Arc<BTreeSet<String>>,
    in_sequence: bool,
    /// For wheelie turns: which phase this raw entry is.
    phase: Option<WheeliePhase>,
}

impl<'a> Ctx<'a> {
    fn file(&self, i: usize) -> &SourceFile {
        &self.loaded.files[i]
    }

    fn error(&mut self, loc: &Loc, msg: impl Into<String>, help: impl Into<String>) {
        let help = help.into();
        let mut d = Diagnostic::at(self.file(loc.file), loc.span.clone(), msg);
        if !help.is_empty() {
            d = d.with_help(help);
        }
        self.diags.push(d);
    }

    fn loc(&self, file: usize, t: &Text) -> Loc {
        Loc {
            file,
            span: t.span(),
        }
    }

    /// Substitute `$param`s of the scope into a text.
    fn val(&mut self, file: usize, t: &Text, args: &Args) -> Option<Val> {
        let loc = self.loc(file, t);
        if !t.contains('$') {
            return Some(Val {
                text: t.get().clone(),
                loc,
                verbatim: true,
            });
        }
        let mut out = String::new();
        let mut rest = t.as_str();
        while let Some(i) = rest.find('$') {
            out.push_str(&rest[..i]);
            let name: String = rest[i + 1..]
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            match args.get(&name) {
                Some(v) => out.push_str(&v.text),
                None => {
                    let known: Vec<&str> = args.keys().map(String::as_str).collect();
                    self.error(
                        &loc,
                        format!("unknown parameter `${name}`"),
                        if known.is_empty() {
                            "`$name` refers to a sub-mission's parameter; this text is not inside a sub-mission with parameters".to_string()
                        } else {
                            format!("the parameters in scope are: {}", known.join(", "))
                        },
                    );
                    return None;
                }
            }
            rest = &rest[i + 1 + name.len()..];
        }
        out.push_str(rest);
        Some(Val {
            text: out,
            loc,
            verbatim: false,
        })
    }

    /// A quantity of one dimension.
    fn qty(&mut self, file: usize, t: &Text, dim: Dim, args: &Args) -> Option<f64> {
        let v = self.val(file, t, args)?;
        match units::parse_dim(&v.text, dim) {
            Ok(x) => Some(x),
            Err(e) => {
                let via = if v.verbatim {
                    String::new()
                } else {
                    format!(" (after substitution: `{}`)", v.text)
                };
                self.error(
                    &v.loc,
                    format!("{e}{via}"),
                    format!(
                        "expected {dim}, e.g. `\"1.5 {}\"`",
                        units::example_unit(dim)
                    ),
                );
                None
            }
        }
    }

    fn positive(
        &mut self,
        file: usize,
        t: &Text,
        dim: Dim,
        args: &Args,
        what: &str,
    ) -> Option<f64> {
        let x = self.qty(file, t, dim, args)?;
        if x > 0.0 {
            Some(x)
        } else {
            self.error(
                &self.loc(file, t),
                format!("{what} must be positive, found `{}`", t.get()),
                "",
            );
            None
        }
    }

    /// A guard, parsed, checked and compiled.
    fn guard(&mut self, file: usize, t: &Text, args: &Args) -> Option<GuardCode> {
        let v = self.val(file, t, args)?;
        let g = match Guard::parse(&v.text).and_then(|g| {
            let code = g.compile()?;
            Ok(GuardCode { guard: g, code })
        }) {
            Ok(g) => g,
            Err(e) => {
                let loc = if v.verbatim {
                    // Skip the opening quote of the string literal.
                    let start = v.loc.span.start + 1;
                    Loc {
                        file,
                        span: start + e.span.start..start + e.span.end.max(e.span.start + 1),
                    }
                } else {
                    v.loc.clone()
                };
                let via = if v.verbatim {
                    String::new()
                } else {
                    format!(" (in `{}`)", v.text)
                };
                self.error(&loc, format!("{}{via}", e.message), "guards are conditions over named signals, e.g. \"abs(roll) > 8 deg for 50 ms\"");
                return None;
            }
        };
        let bounds = |s: Signal| s.range();
        if !g.guard.can_hold(&bounds) {
            self.error(
                &v.loc,
                format!("the guard `{}` can never hold", v.text),
                "its bounds contradict each other or the signal's physical range (e.g. an absolute value below zero, a time before the start)",
            );
            return None;
        }
        Some(g)
    }

    fn balance_of(
        &mut self,
        file: usize,
        b: &Option<crate::source::Spanned<BalanceChoice>>,
    ) -> BalanceSpec {
        let Some(b) = b else { return self.balance };
        match resolve_balance(b.get(), self.balance.controller) {
            Ok(s) => s,
            Err(m) => {
                self.error(
                    &Loc {
                        file,
                        span: b.span(),
                    },
                    m,
                    "γ is a weighting gain ≥ 0 (the thesis' experiments used 1 and 2)",
                );
                self.balance
            }
        }
    }
}

fn resolve_balance(b: &BalanceChoice, controller: Controller) -> Result<BalanceSpec, String> {
    Ok(match *b {
        BalanceChoice::Balancer => BalanceSpec {
            kind: BalanceKind::Balancer,
            controller,
            gamma: 0.0,
        },
        BalanceChoice::Flywheel => BalanceSpec {
            kind: BalanceKind::Flywheel,
            controller,
            gamma: 0.0,
        },
        BalanceChoice::Switching => BalanceSpec {
            kind: BalanceKind::Switching,
            controller,
            gamma: 0.0,
        },
        BalanceChoice::Cooperative { gamma } => {
            if !(gamma.is_finite() && (0.0..=10.0).contains(&gamma)) {
                return Err(format!("γ must lie in [0, 10], found {gamma}"));
            }
            BalanceSpec {
                kind: BalanceKind::Balancer,
                controller,
                gamma,
            }
        }
    })
}

/// Check a loaded mission against the limits (the robot's, narrowed by the controllers'
/// envelope), its bus and node faults unchecked ([`check_with`]). Returns the checked
/// plan or every problem found.
pub fn check(loaded: &Loaded, limits: &Limits) -> Result<Checked, Diagnostics> {
    check_with(loaded, limits, &scenario::AnyTarget)
}

/// [`check`], with the bus and node faults checked against what `faults` (the plant
/// side) can inject.
pub fn check_with(
    loaded: &Loaded,
    limits: &Limits,
    faults: &dyn scenario::FaultTarget,
) -> Result<Checked, Diagnostics> {
    let m = &loaded.mission;
    let mut ctx = Ctx {
        loaded,
        limits,
        faults,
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

fn names_list(index: &BTreeMap<String, usize>) -> String {
    index
        .keys()
        .map(String::as_str)
        .collect::<Vec<_>>()
        .join(", ")
}

fn mode_shell(r: &Raw<'_>, spec: BehaviourSpec) -> PlanMode {
    PlanMode {
        name: r.name.clone(),
        spec,
        invariant: None,
        edges: Vec::new(),
        terminal: Terminal::No,
        hold_s: 0.0,
        loc: r.name_loc.clone(),
    }
}

fn step_span(step: &Step) -> Option<Range<usize>> {
    let c = step.common();
    c.name.map(|n| n.span())
}

#[allow(clippy::too_many_arguments)]
fn expand<'a>(
    ctx: &mut Ctx<'a>,
    steps: &'a [Step],
    file: usize,
    prefix: &str,
    args: &Args,
    parent_names: &Arc<BTreeSet<String>>,
    stack: &mut Vec<String>,
    in_sequence: bool,
    out: &mut Vec<Raw<'a>>,
) {
    // Names of this scope (for resolving local goto targets).
    let mut local = BTreeSet::new();
    for (k, s) in steps.iter().enumerate() {
        local.insert(default_name(s, k));
    }
    let local = if prefix.is_empty() {
        parent_names.clone()
    } else {
        Arc::new(local)
    };
    for (k, s) in steps.iter().enumerate() {
        let c = s.common();
        let base = default_name(s, k);
        let name = format!("{prefix}{base}");
        let name_loc = Loc {
            file,
            span: step_span(s).unwrap_or_else(|| first_span(s)),
        };
        if let Step::Use(u) = s {
            let Some(&(sf, sub)) = ctx.subs.get(u.sub.as_str()) else {
                let known: Vec<&str> = ctx.subs.keys().map(String::as_str).collect();
                ctx.error(
                    &Loc {
                        file,
                        span: u.sub.span(),
                    },
                    format!("no sub-mission named `{}`", u.sub.get()),
                    if known.is_empty() {
                        "define it in `subs: [...]` here or in an included file".to_string()
                    } else {
                        format!("sub-missions are: {}", known.join(", "))
                    },
                );
                continue;
            };
            if stack.iter().any(|x| x == u.sub.get()) {
                ctx.error(
                    &Loc {
                        file,
                        span: u.sub.span(),
                    },
                    format!(
                        "sub-mission `{}` uses itself: {} → {}",
                        u.sub.get(),
                        stack.join(" → "),
                        u.sub.get()
                    ),
                    "sub-missions cannot recurse",
                );
                continue;
            }
            // Arguments: each must be a parameter; missing ones take their default.
            let mut sub_args = Args::new();
            for (k2, v) in &u.args {
                if !sub.params.iter().any(|p| p.name.get() == k2) {
                    let known: Vec<&str> = sub.params.iter().map(|p| p.name.as_str()).collect();
                    ctx.error(
                        &Loc {
                            file,
                            span: v.span(),
                        },
                        format!("sub-mission `{}` has no parameter `{k2}`", u.sub.get()),
                        if known.is_empty() {
                            "it takes no parameters".to_string()
                        } else {
                            format!("its parameters are: {}", known.join(", "))
                        },
                    );
                    continue;
                }
                if let Some(val) = ctx.val(file, v, args) {
                    sub_args.insert(k2.clone(), val);
                }
            }
            let mut complete = true;
            for p in &sub.params {
                if sub_args.contains_key(p.name.get()) {
                    continue;
                }
                match &p.default {
                    Some(d) => {
                        let val = Val {
                            text: d.get().clone(),
                            loc: Loc {
                                file: sf,
                                span: d.span(),
                            },
                            verbatim: true,
                        };
                        sub_args.insert(p.name.get().clone(), val);
                    }
                    None => {
                        complete = false;
                        ctx.error(
                            &Loc {
                                file,
                                span: u.sub.span(),
                            },
                            format!(
                                "sub-mission `{}` needs its parameter `{}`",
                                u.sub.get(),
                                p.name.get()
                            ),
                            format!("pass it: `args: {{\"{}\": \"...\"}}`", p.name.get()),
                        );
                    }
                }
            }
            if !complete {
                continue;
            }
            stack.push(u.sub.get().clone());
            let sub_prefix = format!("{name}.");
            let _ = c;
            expand(
                ctx,
                &sub.steps,
                sf,
                &sub_prefix,
                &sub_args,
                &Arc::new(BTreeSet::new()),
                stack,
                in_sequence,
                out,
            );
            stack.pop();
            continue;
        }
        let phases: &[Option<WheeliePhase>] = if matches!(s, Step::WheelieTurn(_)) {
            &[
                Some(WheeliePhase::Lift),
                Some(WheeliePhase::Turn),
                Some(WheeliePhase::Land),
            ]
        } else {
            &[None]
        };
        for ph in phases {
            let pname = match ph {
                Some(WheeliePhase::Lift) => format!("{name}.lift"),
                Some(WheeliePhase::Turn) => format!("{name}.turn"),
                Some(WheeliePhase::Land) => format!("{name}.land"),
                None => name.clone(),
            };
            out.push(Raw {
                name: pname,
                name_loc: name_loc.clone(),
                step: s,
                file,
                args: args.clone(),
                scope: prefix.to_string(),
                local_names: local.clone(),
                in_sequence,
                phase: *ph,
            });
        }
    }
}

fn first_span(s: &Step) -> Range<usize> {
    let t = match s {
        Step::Straight(x) => Some(&x.length),
        Step::Arc(x) => Some(&x.radius),
        Step::Circle(x) => Some(&x.radius),
        Step::Sinusoid(x) => Some(&x.length),
        Step::FigureEight(x) => Some(&x.size),
        Step::Polyline(x) => Some(&x.corner_radius),
        Step::Balance(x) => x.duration.as_ref(),
        Step::Stop(x) => x.decel.as_ref(),
        Step::WheelieTurn(x) => Some(&x.angle),
        Step::Use(x) => Some(&x.sub),
    };
    if let Some(t) = t {
        return t.span();
    }
    let c = s.common();
    c.until
        .map(|u| u.span())
        .or_else(|| c.on.first().map(|o| o.when.span()))
        .unwrap_or(0..0)
}

fn default_name(s: &Step, k: usize) -> String {
    match s.common().name {
        Some(n) => n.get().clone(),
        None => match s {
            Step::Use(u) => format!("{}-{}", u.sub.get(), k + 1),
            _ => format!("{}-{}", s.kind(), k + 1),
        },
    }
}

fn cruise_of(ctx: &mut Ctx<'_>, r: &Raw<'_>) -> Option<f64> {
    let (f, a) = (r.file, &r.args);
    let speed = match r.step {
        Step::Straight(s) => &s.speed,
        Step::Arc(s) => &s.speed,
        Step::Circle(s) => &s.speed,
        Step::Sinusoid(s) => &s.speed,
        Step::FigureEight(s) => &s.speed,
        Step::Polyline(s) => &s.speed,
        Step::WheelieTurn(s) => {
            if r.phase != Some(WheeliePhase::Turn) {
                return Some(0.0)
                    .filter(|_| false)
                    .or(Some(quiet_speed(ctx, f, &s.speed, a)));
            }
            let v = ctx.positive(f, &s.speed, Dim::SPEED, a, "the wheelie-turn speed")?;
            let lim = ctx.limits.max_wheelie_speed_m_s;
            if v > lim {
                ctx.error(
                    &Loc {
                        file: f,
                        span: s.speed.span(),
                    },
                    format!("wheelie-turn speed {v} m/s exceeds the limit of {lim} m/s"),
                    "the robot file and the wheelie controller bound the speed of a wheelie turn",
                );
            }
            let min = ctx.limits.min_wheelie_speed_m_s;
            if v < min {
                ctx.error(
                        &Loc { file: f, span: s.speed.span() },
                        format!(
                            "wheelie-turn speed {v} m/s is below the slowest tested approach speed of {min} m/s"
                        ),
                        "the lift-off was tested only over the wheelie controller's envelope of approach speeds",
                    );
            }
            return Some(v);
        }
        _ => return Some(0.0),
    };
    let v = ctx.positive(f, speed, Dim::SPEED, a, "the speed")?;
    let lim = ctx.limits.max_speed_m_s;
    if v > lim {
        ctx.error(
            &Loc {
                file: f,
                span: speed.span(),
            },
            format!("speed {v} m/s exceeds the limit of {lim} m/s"),
            "the robot file's `v_max`, narrowed by the controllers' envelope",
        );
    }
    Some(v)
}

/// The speed of a wheelie step without reporting (the turn phase reports).
fn quiet_speed(_ctx: &mut Ctx<'_>, _f: usize, t: &Text, a: &Args) -> f64 {
    let mut s = t.get().clone();
    for (k, v) in a {
        s = s.replace(&format!("${k}"), &v.text);
    }
    units::parse_dim(&s, Dim::SPEED).unwrap_or(0.0)
}

#[allow(clippy::too_many_arguments)]
fn build_spec(
    ctx: &mut Ctx<'_>,
    r: &Raw<'_>,
    pose: &mut Pose,
    v_in: f64,
    v_out: f64,
    prev_track: &mut Option<(usize, f64, f64)>,
    index: usize,
) -> BehaviourSpec {
    let (f, a) = (r.file, &r.args);
    let balance = ctx.balance_of(f, &r.step.common().balance);
    let track = |ctx: &mut Ctx<'_>,
                 shape: Option<Shape>,
                 speed: &Text,
                 accel: &Option<Text>,
                 span: Range<usize>,
                 pose: &mut Pose,
                 prev: &mut Option<(usize, f64, f64)>| {
        let cruise = units::parse_dim(&subst_quiet(speed, a), Dim::SPEED).unwrap_or(0.0);
        let accel = match accel {
            Some(t) => {
                let x = ctx
                    .positive(f, t, Dim::ACCEL, a, "the acceleration")
                    .unwrap_or(ctx.accel);
                if x > ctx.limits.max_accel_m_s2 {
                    ctx.error(
                        &Loc {
                            file: f,
                            span: t.span(),
                        },
                        format!(
                            "acceleration {x} m/s² exceeds the limit of {} m/s²",
                            ctx.limits.max_accel_m_s2
                        ),
                        "the robot file's `a_max`",
                    );
                }
                x
            }
            None => ctx.accel,
        };
        let Some(shape) = shape else {
            return BehaviourSpec::Stationary { balance };
        };
        if !r.in_sequence {
            ctx.error(
                &Loc { file: f, span: span.clone() },
                format!("mode `{}` follows a path but is outside the sequence", r.name),
                "a mode in `modes: [...]` is entered from anywhere, so its path has no known start; such modes balance, stop or wheelie-turn",
            );
        }
        let path = match Path::new(&shape, *pose) {
            Ok(p) => p,
            Err(e) => {
                ctx.error(
                    &Loc {
                        file: f,
                        span: span.clone(),
                    },
                    e.to_string(),
                    "",
                );
                return BehaviourSpec::Stationary { balance };
            }
        };
        let lim = ctx.limits.max_curvature_per_m;
        let k = path.max_abs_sigma();
        if k > lim * (1.0 + 1e-6) {
            ctx.error(
                &Loc { file: f, span: span.clone() },
                format!("the path's curvature reaches {k:.3} 1/m (radius {:.2} m), beyond the limit of {lim} 1/m (radius {:.2} m)", 1.0 / k, 1.0 / lim),
                "the robot file's `sigma_max`, narrowed by the controllers' envelope",
            );
        }
        // Heading continuity: the path must leave along the incoming heading.
        let dth = path.points.get(1).map_or(0.0, |p| p.theta) - pose.theta;
        if dth.abs() > 1f64.to_radians() {
            ctx.error(
                &Loc { file: f, span: span.clone() },
                format!("discontinuous join: the path leaves at {:.1}° to the incoming heading", dth.to_degrees()),
                "segments must join with a continuous heading; make the first leg point straight ahead (along +x of the step's frame)",
            );
        }
        let lean_lim = ctx.limits.max_lean_step_rad;
        let start_sigma = path.start().sigma;
        if let Some((pm, end_sigma, v)) = *prev {
            let step = (v * v * (start_sigma - end_sigma).abs() / G).atan();
            if step > lean_lim {
                ctx.error(
                    &Loc { file: f, span: span.clone() },
                    format!(
                        "discontinuous join after mode {}: the curvature steps from {end_sigma:.3} to {start_sigma:.3} 1/m at {v:.2} m/s, a jump of {:.1}° in the equilibrium lean (limit {:.1}°)",
                        pm + 1,
                        step.to_degrees(),
                        lean_lim.to_degrees()
                    ),
                    "join with continuous curvature: add a transition segment, or slow down at the join",
                );
            }
        }
        let (jump, at) = path.max_sigma_step();
        let step = (cruise * cruise * jump / G).atan();
        if step > lean_lim {
            ctx.error(
                &Loc { file: f, span: span.clone() },
                format!(
                    "the curvature steps by {jump:.3} 1/m at {at:.1} m into the segment at up to {cruise:.2} m/s, a jump of {:.1}° in the equilibrium lean (limit {:.1}°)",
                    step.to_degrees(),
                    lean_lim.to_degrees()
                ),
                "use a larger corner radius or a lower speed",
            );
        }
        let profile = SpeedProfile {
            v_start: v_in,
            v_cruise: cruise,
            v_end: v_out,
            accel,
            length: path.length(),
        };
        if !profile.feasible() {
            let need = (v_out * v_out - v_in * v_in).abs() / (2.0 * accel);
            ctx.error(
                &Loc { file: f, span: speed.span() },
                format!(
                    "the segment is {:.2} m long, but going from {v_in} to {v_out} m/s at {accel} m/s² takes {need:.2} m",
                    path.length()
                ),
                "lengthen the segment, raise `accel`, or change the speeds around it",
            );
        }
        *prev = Some((index, path.end().sigma, v_out));
        *pose = path.end_pose();
        BehaviourSpec::Track {
            balance,
            path: Arc::new(path),
            profile,
        }
    };
    match r.step {
        Step::Straight(s) => {
            let shape = ctx
                .positive(f, &s.length, Dim::LENGTH, a, "the length")
                .map(|length| Shape::Straight { length });
            track(
                ctx,
                shape,
                &s.speed,
                &s.accel,
                s.length.span(),
                pose,
                prev_track,
            )
        }
        Step::Arc(s) => {
            let radius = ctx.positive(f, &s.radius, Dim::LENGTH, a, "the radius");
            let angle = ctx.positive(f, &s.angle, Dim::ANGLE, a, "the angle");
            let shape = radius.zip(angle).map(|(radius, angle)| Shape::Arc {
                radius,
                angle,
                turn: s.turn,
            });
            track(
                ctx,
                shape,
                &s.speed,
                &s.accel,
                s.radius.span(),
                pose,
                prev_track,
            )
        }
        Step::Circle(s) => {
            let radius = ctx.positive(f, &s.radius, Dim::LENGTH, a, "the radius");
            let laps = s.laps.as_ref().map_or(1.0, |l| *l.get());
            if !(laps > 0.0 && laps.is_finite()) {
                let span = s.laps.as_ref().map_or(s.radius.span(), |l| l.span());
                ctx.error(
                    &Loc { file: f, span },
                    format!("laps must be positive, found {laps}"),
                    "",
                );
            }
            let shape = radius.map(|radius| Shape::Arc {
                radius,
                angle: std::f64::consts::TAU * laps.max(1e-3),
                turn: s.turn,
            });
            track(
                ctx,
                shape,
                &s.speed,
                &s.accel,
                s.radius.span(),
                pose,
                prev_track,
            )
        }
        Step::Sinusoid(s) => {
            let l = ctx.positive(f, &s.length, Dim::LENGTH, a, "the length");
            let amp = ctx.positive(f, &s.amplitude, Dim::LENGTH, a, "the amplitude");
            let wl = ctx.positive(f, &s.wavelength, Dim::LENGTH, a, "the wavelength");
            let shape = match (l, amp, wl) {
                (Some(length), Some(amplitude), Some(wavelength)) => Some(Shape::Sinusoid {
                    amplitude,
                    wavelength,
                    length,
                }),
                _ => None,
            };
            track(
                ctx,
                shape,
                &s.speed,
                &s.accel,
                s.amplitude.span(),
                pose,
                prev_track,
            )
        }
        Step::FigureEight(s) => {
            let shape = ctx
                .positive(f, &s.size, Dim::LENGTH, a, "the size")
                .map(|half_width| Shape::FigureEight {
                    half_width,
                    turn: s.turn,
                });
            track(
                ctx,
                shape,
                &s.speed,
                &s.accel,
                s.size.span(),
                pose,
                prev_track,
            )
        }
        Step::Polyline(s) => {
            let shape = ctx
                .positive(f, &s.corner_radius, Dim::LENGTH, a, "the corner radius")
                .map(|corner_radius| Shape::Polyline {
                    points: s.points_m.get().clone(),
                    corner_radius,
                });
            track(
                ctx,
                shape,
                &s.speed,
                &s.accel,
                s.points_m.span(),
                pose,
                prev_track,
            )
        }
        Step::Balance(s) => {
            if let Some(d) = &s.duration {
                ctx.positive(f, d, Dim::TIME, a, "the duration");
            }
            *prev_track = None;
            BehaviourSpec::Stationary { balance }
        }
        Step::Stop(s) => {
            let decel = match &s.decel {
                Some(d) => ctx
                    .positive(f, d, Dim::ACCEL, a, "the deceleration")
                    .unwrap_or(ctx.accel),
                None => ctx.accel,
            };
            if decel > ctx.limits.max_accel_m_s2 {
                let span = s.decel.as_ref().map_or(0..0, |d| d.span());
                ctx.error(
                    &Loc { file: f, span },
                    format!(
                        "deceleration {decel} m/s² exceeds the limit of {} m/s²",
                        ctx.limits.max_accel_m_s2
                    ),
                    "the robot file's `a_max`",
                );
            }
            *prev_track = None;
            BehaviourSpec::Stop {
                balance,
                decel_m_s2: decel,
            }
        }
        Step::WheelieTurn(s) => {
            let angle = if r.phase == Some(WheeliePhase::Turn) {
                let angle = ctx
                    .positive(f, &s.angle, Dim::ANGLE, a, "the turn angle")
                    .unwrap_or(0.0);
                let lim = ctx.limits.max_wheelie_angle_rad;
                let (gap_lo, gap_hi) = ctx.limits.wheelie_angle_gap_rad;
                let deg = angle.to_degrees();
                let untested = if angle > gap_lo && angle < gap_hi && angle <= lim {
                    Some(format!(
                        "wheelie turn of {deg:.0}° is outside the tested envelope: turns of up \
                         to {:.0}° and from {:.0}° to {:.0}° are tested, not between",
                        gap_lo.to_degrees(),
                        gap_hi.to_degrees(),
                        lim.to_degrees()
                    ))
                } else if angle > lim && lim == 0.0 {
                    Some(format!(
                        "wheelie turn of {deg:.0}°: no wheelie turn is inside the wheelie \
                         controller's tested envelope"
                    ))
                } else if angle > lim {
                    Some(format!(
                        "wheelie turn of {deg:.0}° exceeds the largest tested turn, {:.0}°",
                        lim.to_degrees()
                    ))
                } else {
                    None
                };
                if let Some(message) = untested {
                    ctx.error(
                        &Loc {
                            file: f,
                            span: s.angle.span(),
                        },
                        message,
                        "the registry's envelope holds the turns its closed-loop tests \
                         validate (lift, turn, landing and ride on); docs/wheelie.md says \
                         what works and what does not",
                    );
                }
                angle
            } else {
                units::parse_dim(&subst_quiet(&s.angle, a), Dim::ANGLE).unwrap_or(0.0)
            };
            let speed = quiet_speed(ctx, f, &s.speed, a);
            if r.phase == Some(WheeliePhase::Land) {
                // The lift carries the robot on along its heading before it turns on the
                // rear wheel (the controller's measured roll-out): the turn, and the path
                // after it, are planned there.
                let run_out = ctx.limits.wheelie_run_out_m;
                pose.x += run_out * pose.theta.cos();
                pose.y += run_out * pose.theta.sin();
                pose.theta += s.direction.sign() * angle;
            }
            *prev_track = None;
            let _ = Turn::Left;
            BehaviourSpec::Wheelie {
                balance,
                phase: r.phase.unwrap_or(WheeliePhase::Turn),
                angle_rad: angle,
                turn: s.direction,
                speed_m_s: speed,
            }
        }
        Step::Use(_) => BehaviourSpec::Stationary { balance },
    }
}

fn subst_quiet(t: &Text, a: &Args) -> String {
    let mut s = t.get().clone();
    for (k, v) in a {
        s = s.replace(&format!("${k}"), &v.text);
    }
    s
}

fn resolve_target(
    ctx: &mut Ctx<'_>,
    r: &Raw<'_>,
    t: &Text,
    index: &BTreeMap<String, usize>,
) -> Option<usize> {
    let name = t.get();
    let local = format!("{}{name}", r.scope);
    if !r.scope.is_empty()
        && r.local_names.contains(name.as_str())
        && let Some(i) = index.get(&local)
    {
        return Some(*i);
    }
    match index.get(name.as_str()) {
        Some(i) => Some(*i),
        None => {
            let known = names_list(index);
            ctx.error(
                &Loc {
                    file: r.file,
                    span: t.span(),
                },
                format!("no mode named `{name}`"),
                format!("modes are: {known}"),
            );
            None
        }
    }
}

fn add_edges(
    ctx: &mut Ctx<'_>,
    r: &Raw<'_>,
    index: &BTreeMap<String, usize>,
    default_next: Option<usize>,
    mode: &mut PlanMode,
) {
    let (f, a) = (r.file, &r.args);
    let c = r.step.common();
    let last_phase = !matches!(r.phase, Some(WheeliePhase::Lift | WheeliePhase::Turn));
    let first_phase = !matches!(r.phase, Some(WheeliePhase::Turn | WheeliePhase::Land));
    if first_phase {
        if let Some(inv) = &c.invariant {
            mode.invariant = ctx.guard(f, inv, a);
        }
    } else if let Some(inv) = &c.invariant {
        mode.invariant = ctx.guard(f, inv, a);
    }
    // Written transitions (on every phase of a wheelie turn).
    for on in &c.on {
        let guard = ctx.guard(f, &on.when, a);
        let target = resolve_target(ctx, r, &on.goto, index);
        if let (Some(guard), Some(target)) = (guard, target) {
            mode.edges.push(PlanEdge {
                guard,
                target,
                priority: on.priority,
                reset: on.reset,
                kind: TransitionKind::Mission,
                loc: Loc {
                    file: f,
                    span: on.when.span(),
                },
            });
        }
    }
    // The step's own end.
    let next = if !last_phase {
        index.get(&phase_successor(&r.name)).copied()
    } else {
        match &c.next {
            Some(t) => resolve_target(ctx, r, t, index),
            None => default_next,
        }
    };
    let (guard_text, loc): (Option<String>, Loc) = match (r.phase, &c.until) {
        (Some(WheeliePhase::Lift), _) => (Some("front_wheel_lifted".into()), r.name_loc.clone()),
        (Some(WheeliePhase::Turn), _) => (Some("segment_done".into()), r.name_loc.clone()),
        (Some(WheeliePhase::Land), None) => (Some("landed".into()), r.name_loc.clone()),
        (_, Some(u)) => {
            if let Some(g) = ctx.guard(f, u, a)
                && let Some(next) = next
            {
                mode.edges.push(PlanEdge {
                    guard: g,
                    target: next,
                    priority: SEQUENCE_PRIORITY,
                    reset: Reset::Restart,
                    kind: TransitionKind::Sequence,
                    loc: Loc {
                        file: f,
                        span: u.span(),
                    },
                });
            }
            (None, Loc::default())
        }
        (None, None) => match r.step {
            Step::Balance(b) => match &b.duration {
                Some(d) => (
                    Some(format!("time_in_mode >= {}", subst_quiet(d, a))),
                    Loc {
                        file: f,
                        span: d.span(),
                    },
                ),
                None => {
                    if c.on.is_empty() {
                        ctx.error(&r.name_loc, format!("step `{}` never ends", r.name), "give a `Balance` step a `duration`, an `until` guard, or an `on` transition");
                    }
                    (None, Loc::default())
                }
            },
            _ => (Some("segment_done".into()), r.name_loc.clone()),
        },
    };
    if let (Some(text), Some(next)) = (guard_text, next) {
        match GuardCode::new(&text) {
            Ok(g) => mode.edges.push(PlanEdge {
                guard: g,
                target: next,
                priority: SEQUENCE_PRIORITY,
                reset: Reset::Restart,
                kind: TransitionKind::Sequence,
                loc,
            }),
            Err(e) => ctx.error(&loc, e.message, ""),
        }
    }
    if next.is_none() && r.in_sequence && default_next.is_none() && c.on.is_empty() {
        ctx.error(
            &r.name_loc,
            format!("mode `{}` has no way out", r.name),
            "give it `next` or an `on` transition",
        );
    }
    if !r.in_sequence && last_phase && c.next.is_none() && c.on.is_empty() && c.until.is_none() {
        ctx.error(
            &r.name_loc,
            format!("mode `{}` (outside the sequence) has no way out", r.name),
            "give it `next: \"...\"` (where it goes when it ends) or an `on` transition",
        );
    }
}

fn phase_successor(name: &str) -> String {
    if let Some(base) = name.strip_suffix(".lift") {
        format!("{base}.turn")
    } else if let Some(base) = name.strip_suffix(".turn") {
        format!("{base}.land")
    } else {
        name.to_string()
    }
}

fn safe_stop_params(ctx: &mut Ctx<'_>) -> (f64, f64) {
    let none = Args::new();
    let mut decel = ctx.limits.max_accel_m_s2;
    let mut hold = 1.0;
    if let Some(s) = &ctx.loaded.mission.safe_stop {
        if let Some(d) = &s.decel
            && let Some(x) = ctx.positive(0, d, Dim::ACCEL, &none, "the safe stop's deceleration")
        {
            if x > ctx.limits.max_accel_m_s2 {
                ctx.error(
                    &Loc {
                        file: 0,
                        span: d.span(),
                    },
                    format!(
                        "deceleration {x} m/s² exceeds the limit of {} m/s²",
                        ctx.limits.max_accel_m_s2
                    ),
                    "the robot file's `a_max`",
                );
            }
            decel = x;
        }
        if let Some(h) = &s.hold
            && let Some(x) = ctx.qty(0, h, Dim::TIME, &none)
        {
            if x < 0.0 {
                ctx.error(
                    &Loc {
                        file: 0,
                        span: h.span(),
                    },
                    "the hold time must not be negative",
                    "",
                );
            }
            hold = x.max(0.0);
        }
    }
    (decel, hold)
}

fn graph_checks(
    ctx: &mut Ctx<'_>,
    raws: &[Raw<'_>],
    modes: &[PlanMode],
    failsafes: &[PlanFailsafe],
    done: usize,
    safe_stop: usize,
) {
    let mut g: DiGraph<usize, ()> = DiGraph::new();
    let nodes: Vec<NodeIndex> = (0..modes.len()).map(|i| g.add_node(i)).collect();
    for (i, m) in modes.iter().enumerate() {
        for e in &m.edges {
            g.add_edge(nodes[i], nodes[e.target], ());
        }
        if m.terminal != Terminal::No {
            continue;
        }
        if m.invariant.is_some() {
            g.add_edge(nodes[i], nodes[safe_stop], ());
        }
    }
    // Reachability from the start: failsafe targets are reachable from every mode.
    let mut reach = vec![false; modes.len()];
    let mut stack = vec![0usize];
    while let Some(i) = stack.pop() {
        if std::mem::replace(&mut reach[i], true) {
            continue;
        }
        for n in g.neighbors(nodes[i]) {
            stack.push(g[n]);
        }
        if modes[i].terminal == Terminal::No {
            for f in failsafes {
                stack.push(f.target);
            }
        }
    }
    for (i, r) in raws.iter().enumerate() {
        if !reach[i] {
            ctx.error(
                &r.name_loc,
                format!("mode `{}` can never be reached", r.name),
                "nothing leads to it: no step ends into it, no transition or failsafe goes to it",
            );
        }
    }
    // A way to the safe stop (the built-in abort does not count).
    let mut to_stop = vec![false; modes.len()];
    to_stop[safe_stop] = true;
    let mut changed = true;
    while changed {
        changed = false;
        for i in 0..modes.len() {
            if to_stop[i] || modes[i].terminal != Terminal::No {
                continue;
            }
            let via_edge = g.neighbors(nodes[i]).any(|n| to_stop[g[n]]);
            let via_fs = failsafes
                .iter()
                .any(|f| !f.is_abort && f.target != i && to_stop[f.target]);
            if via_edge || via_fs {
                to_stop[i] = true;
                changed = true;
            }
        }
    }
    let _ = done;
    let stuck: Vec<usize> = (0..raws.len())
        .filter(|i| reach[*i] && !to_stop[*i])
        .collect();
    if !stuck.is_empty() && stuck.len() == raws.len() {
        let m = &ctx.loaded.mission;
        ctx.error(
            &Loc { file: 0, span: m.name.span() },
            "no mode can reach the safe stop",
            "declare a failsafe, e.g. `failsafes: [Failsafe(name: \"tilt\", when: \"abs(roll) > 15 deg for 50 ms\", then: SafeStop)]`",
        );
    } else {
        for i in stuck {
            ctx.error(&raws[i].name_loc, format!("mode `{}` has no path to the safe stop", raws[i].name), "every failsafe that could leave it leads back to it; add a transition or failsafe to the safe stop");
        }
    }
}

fn resolve_scenario(ctx: &mut Ctx<'_>) -> Scenario {
    let none = Args::new();
    let mut items = Vec::new();
    let decls = ctx.loaded.mission.scenario.clone();
    for d in &decls {
        let trig = |ctx: &mut Ctx<'_>, t: &Text| -> Option<Trigger> {
            let loc = Loc {
                file: 0,
                span: t.span(),
            };
            match units::parse_quantity(t) {
                Ok(q) if q.dim == Dim::TIME && q.si >= 0.0 => Some(Trigger::AtTime(q.si)),
                Ok(q) if q.dim == Dim::LENGTH && q.si >= 0.0 => Some(Trigger::AtDistance(q.si)),
                Ok(_) => {
                    ctx.error(&loc, format!("`{}` is neither a time nor a distance ≥ 0", t.get()), "a scenario item starts at a time (`\"3 s\"`) or a distance travelled (`\"12 m\"`)");
                    None
                }
                Err(e) => {
                    ctx.error(&loc, e.to_string(), "");
                    None
                }
            }
        };
        let opt = |ctx: &mut Ctx<'_>, t: &Option<Text>, dim: Dim, default: f64| -> Option<f64> {
            match t {
                Some(t) => ctx.qty(0, t, dim, &none),
                None => Some(default),
            }
        };
        let impulse_dim = Dim::IMPULSE;
        let item = match d.get() {
            ast::ScenarioDecl::Push {
                at,
                impulse,
                height,
            } => {
                let at = trig(ctx, at);
                let imp = ctx.qty(0, impulse, impulse_dim, &none);
                let h = opt(ctx, height, Dim::LENGTH, 0.8);
                match (at, imp, h) {
                    (Some(at), Some(impulse_n_s), Some(height_m)) => Some(ScenarioItem::Push {
                        at,
                        impulse_n_s,
                        height_m,
                    }),
                    _ => None,
                }
            }
            ast::ScenarioDecl::Wind {
                mean,
                gust,
                from,
                until,
            } => {
                let mean = ctx.qty(0, mean, Dim::TORQUE, &none);
                let gust = opt(ctx, gust, Dim::TORQUE, 0.0);
                let from = ctx.qty(0, from, Dim::TIME, &none);
                let until = opt(ctx, until, Dim::TIME, f64::INFINITY);
                match (mean, gust, from, until) {
                    (Some(mean_nm), Some(gust_std_nm), Some(from_s), Some(until_s)) => {
                        Some(ScenarioItem::Wind {
                            mean_nm,
                            gust_std_nm,
                            from_s,
                            until_s,
                        })
                    }
                    _ => None,
                }
            }
            ast::ScenarioDecl::RoughGround {
                amplitude,
                wavelength,
                from,
                until,
            } => {
                let a = ctx.qty(0, amplitude, Dim::LENGTH, &none);
                let w = ctx.positive(0, wavelength, Dim::LENGTH, &none, "the wavelength");
                let f = ctx.qty(0, from, Dim::LENGTH, &none);
                let u = ctx.qty(0, until, Dim::LENGTH, &none);
                if let (Some(f), Some(u)) = (f, u)
                    && u <= f
                {
                    ctx.error(
                        &Loc {
                            file: 0,
                            span: until.span(),
                        },
                        "rough ground must end after it starts",
                        "",
                    );
                }
                match (a, w, f, u) {
                    (Some(amplitude_m), Some(wavelength_m), Some(from_m), Some(until_m)) => {
                        Some(ScenarioItem::RoughGround {
                            amplitude_m,
                            wavelength_m,
                            from_m,
                            until_m,
                        })
                    }
                    _ => None,
                }
            }
            ast::ScenarioDecl::SensorFault {
                sensor,
                fault,
                at,
                duration,
            } => {
                let dim = match sensor {
                    scenario::Sensor::WheelEncoder => Dim::SPEED,
                    _ => Dim::ANGLE,
                };
                let fault = match fault {
                    ast::SensorFaultDecl::Dropout => Some(scenario::SensorFault::Dropout),
                    ast::SensorFaultDecl::Freeze => Some(scenario::SensorFault::Freeze),
                    ast::SensorFaultDecl::Bias(t) => {
                        ctx.qty(0, t, dim, &none).map(scenario::SensorFault::Bias)
                    }
                    ast::SensorFaultDecl::Noise(t) => {
                        ctx.qty(0, t, dim, &none).map(scenario::SensorFault::Noise)
                    }
                };
                let at = trig(ctx, at);
                let dur = opt(ctx, duration, Dim::TIME, f64::INFINITY);
                match (fault, at, dur) {
                    (Some(fault), Some(at), Some(duration_s)) => Some(ScenarioItem::Sensor {
                        sensor: *sensor,
                        fault,
                        at,
                        duration_s,
                    }),
                    _ => None,
                }
            }
            ast::ScenarioDecl::ActuatorFault {
                actuator,
                fault,
                at,
                duration,
            } => {
                let dim = match actuator {
                    scenario::Actuator::RearWheel => Dim::FORCE,
                    scenario::Actuator::Shift => Dim::LENGTH,
                    _ => Dim::TORQUE,
                };
                let fault = match fault {
                    ast::ActuatorFaultDecl::Stuck => Some(scenario::ActuatorFault::Stuck),
                    ast::ActuatorFaultDecl::DriveFault => Some(scenario::ActuatorFault::DriveFault),
                    ast::ActuatorFaultDecl::Weak(k) => {
                        let v = *k.get();
                        if v > 0.0 && v < 1.0 {
                            Some(scenario::ActuatorFault::Weak(v))
                        } else {
                            ctx.error(
                                &Loc {
                                    file: 0,
                                    span: k.span(),
                                },
                                format!("a weak actuator's factor must lie in (0, 1), found {v}"),
                                "",
                            );
                            None
                        }
                    }
                    ast::ActuatorFaultDecl::Saturated(t) => ctx
                        .qty(0, t, dim, &none)
                        .map(scenario::ActuatorFault::Saturated),
                };
                let at = trig(ctx, at);
                let dur = opt(ctx, duration, Dim::TIME, f64::INFINITY);
                match (fault, at, dur) {
                    (Some(fault), Some(at), Some(duration_s)) => Some(ScenarioItem::Actuator {
                        actuator: *actuator,
                        fault,
                        at,
                        duration_s,
                    }),
                    _ => None,
                }
            }
            ast::ScenarioDecl::BusFault { kind, from, until } => {
                let kind = match kind.get() {
                    ast::BusFaultDecl::Loss { probability, node } => {
                        let p = probability_in(ctx, probability, "a frame loss");
                        let node = match node {
                            Some(n) => node_id(ctx, n).map(Some),
                            None => Some(None),
                        };
                        match (p, node) {
                            (Some(probability), Some(node)) => {
                                Some(scenario::BusFaultKind::Loss { probability, node })
                            }
                            _ => None,
                        }
                    }
                    ast::BusFaultDecl::Malformed { probability } => {
                        probability_in(ctx, probability, "a malformed-frame fault")
                            .map(|probability| scenario::BusFaultKind::Malformed { probability })
                    }
                    ast::BusFaultDecl::Delay { by } => ctx
                        .positive(0, by, Dim::TIME, &none, "a bus delay")
                        .map(|delay_s| scenario::BusFaultKind::Delay { delay_s }),
                    ast::BusFaultDecl::BusOff => Some(scenario::BusFaultKind::BusOff),
                };
                let window = fault_window(ctx, from, until);
                match (kind, window) {
                    (Some(kind), Some((from_s, until_s))) => Some(ScenarioItem::BusFault {
                        kind,
                        from_s,
                        until_s,
                    }),
                    _ => None,
                }
            }
            ast::ScenarioDecl::NodeFault { kind, from, until } => {
                let kind = match kind.get() {
                    ast::NodeFaultDecl::NoHeartbeat { node } => {
                        node_id(ctx, node).map(|node| scenario::NodeFaultKind::NoHeartbeat { node })
                    }
                    ast::NodeFaultDecl::Silent { node } => {
                        node_id(ctx, node).map(|node| scenario::NodeFaultKind::Silent { node })
                    }
                    ast::NodeFaultDecl::DriveFault { actuator, emcy } => {
                        if let Err(reason) = ctx.faults.check_drive(*actuator) {
                            ctx.error(
                                &Loc { file: 0, span: kind.span() },
                                reason,
                                "a drive fault names an actuator with a drive in the robot file's `bus` section",
                            );
                        }
                        let code = match emcy {
                            None => Some(0x1000),
                            Some(c) => match u16::try_from(*c.get()) {
                                Ok(v) if v != 0 => Some(v),
                                _ => {
                                    ctx.error(
                                        &Loc { file: 0, span: c.span() },
                                        format!("an EMCY error code is a non-zero 16-bit number, found {}", c.get()),
                                        "CiA 301 §7.2.7.1, e.g. `0x2310` (continuous over-current); 0x0000 means \"no error\"",
                                    );
                                    None
                                }
                            },
                        };
                        code.map(|emcy_code| scenario::NodeFaultKind::DriveFault {
                            actuator: *actuator,
                            emcy_code,
                        })
                    }
                };
                let window = fault_window(ctx, from, until);
                match (kind, window) {
                    (Some(kind), Some((from_s, until_s))) => Some(ScenarioItem::NodeFault {
                        kind,
                        from_s,
                        until_s,
                    }),
                    _ => None,
                }
            }
        };
        items.extend(item);
    }
    Scenario { items }
}

/// A probability in [0, 1] of a bus fault.
fn probability_in(ctx: &mut Ctx<'_>, p: &crate::source::Spanned<f64>, what: &str) -> Option<f64> {
    let v = *p.get();
    if (0.0..=1.0).contains(&v) {
        Some(v)
    } else {
        ctx.error(
            &Loc {
                file: 0,
                span: p.span(),
            },
            format!("the probability of {what} must lie in [0, 1], found {v}"),
            "a probability per frame, e.g. `0.3`",
        );
        None
    }
}

/// A CANopen node id, 1..=127 (CiA 301 §7.2.8.2).
fn node_id(ctx: &mut Ctx<'_>, n: &crate::source::Spanned<i64>) -> Option<u8> {
    match u8::try_from(*n.get()) {
        Ok(v) if (1..=127).contains(&v) => {
            if let Err(reason) = ctx.faults.check_node(v) {
                ctx.error(
                    &Loc {
                        file: 0,
                        span: n.span(),
                    },
                    reason,
                    "the node ids are in the robot file's `bus` section",
                );
                return None;
            }
            Some(v)
        }
        _ => {
            ctx.error(
                &Loc {
                    file: 0,
                    span: n.span(),
                },
                format!("a CANopen node id lies in 1..=127, found {}", n.get()),
                "the node ids are in the robot file's `bus` section",
            );
            None
        }
    }
}

/// The `from`/`until` times of a bus or node fault: times ≥ 0, `until` after `from`
/// (default: the rest of the run).
fn fault_window(ctx: &mut Ctx<'_>, from: &Text, until: &Option<Text>) -> Option<(f64, f64)> {
    let none = Args::new();
    let f = ctx.qty(0, from, Dim::TIME, &none);
    if let Some(v) = f
        && v < 0.0
    {
        ctx.error(
            &Loc {
                file: 0,
                span: from.span(),
            },
            format!("a fault starts at a time ≥ 0, found `{}`", from.get()),
            "",
        );
        return None;
    }
    let u = match until {
        Some(t) => {
            let u = ctx.qty(0, t, Dim::TIME, &none)?;
            if let Some(f) = f
                && u <= f
            {
                ctx.error(
                    &Loc {
                        file: 0,
                        span: t.span(),
                    },
                    format!(
                        "a fault must end after it starts (from `{}`, until `{}`)",
                        from.get(),
                        t.get()
                    ),
                    "",
                );
                return None;
            }
            u
        }
        None => f64::INFINITY,
    };
    Some((f?, u))
}
