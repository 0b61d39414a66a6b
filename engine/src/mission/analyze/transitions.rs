//! Transitions: targets resolved, a step's own end, ways out.

use std::collections::BTreeMap;

use crate::automaton::{GuardCode, Reset, Terminal, TransitionKind};
use crate::mission::analyze::units::subst_quiet;
use crate::mission::analyze::{PlanEdge, PlanMode, SEQUENCE_PRIORITY};
use crate::mission::ast::{Step, Text};
use crate::mission::ctx::{Ctx, Loc};
use crate::mission::expand::Raw;
use crate::mission::spec::{BehaviourSpec, WheeliePhase};

pub(crate) fn mode_shell(r: &Raw<'_>, spec: BehaviourSpec) -> PlanMode {
    PlanMode {
        name: r.name.clone(),
        spec,
        invariant: None,
        edges: Vec::new(),
        terminal: Terminal::No,
        hold_s: 0.0,
        timeout_s: f64::INFINITY,
        loc: r.name_loc.clone(),
    }
}

pub(crate) fn resolve_target(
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

pub(crate) fn add_edges(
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

pub(crate) fn phase_successor(name: &str) -> String {
    if let Some(base) = name.strip_suffix(".lift") {
        format!("{base}.turn")
    } else if let Some(base) = name.strip_suffix(".turn") {
        format!("{base}.land")
    } else {
        name.to_string()
    }
}

pub(crate) fn names_list(index: &BTreeMap<String, usize>) -> String {
    index
        .keys()
        .map(String::as_str)
        .collect::<Vec<_>>()
        .join(", ")
}
