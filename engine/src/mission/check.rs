//! The check: a loaded mission goes down the stages after parsing, each handing the next
//! a typed value, and comes out as the automaton to run or as every problem found:
//!
//! [`expand`](super::expand) → `Expanded` → [`analyze`](super::analyze) → [`Plan`] →
//! [`lower`](super::lower) → [`Automaton`] → the graph's and the behaviours' checks on
//! that automaton → [`Checked`].
//!
//! Every problem is a located [`Diagnostic`]; all are collected, sorted by place, and
//! returned together. The checks (each has a mission in `tests/missions/bad/`): units;
//! guards; names; sub-missions; limits (the robot file's, narrowed by the controllers'
//! envelope); joins; the graph (every step can end, every mode reachable and with a way
//! to the safe stop); and what the registry's behaviours check of each mode. The graph is
//! checked once everything else passed, the behaviours once the graph did.

use petgraph::graph::NodeIndex;

use crate::automaton::Automaton;
use crate::limits::Limits;
use crate::mission::analyze::{self, Plan};
use crate::mission::ctx::Ctx;
use crate::mission::expand;
use crate::mission::lower;
use crate::mission::parse::Loaded;
use crate::registry::BehaviourRegistry;
use crate::scenario::{AnyTarget, FaultTarget, Scenario};
use crate::source::{Diagnostic, Diagnostics, SourceFile};

pub use crate::mission::analyze::SEQUENCE_PRIORITY;
pub use crate::mission::ctx::Loc;

/// A mission that passed every check: its automaton, ready for a runtime.
#[derive(Debug, Clone)]
pub struct Checked {
    /// The compiled mission.
    pub automaton: Automaton,
    /// The resolved scenario.
    pub scenario: Scenario,
    /// The loaded files (for locating later diagnostics).
    pub files: Vec<SourceFile>,
    /// What the registry noted of the modes (a line each: the room a wheelie turn needs).
    pub notes: Vec<String>,
}

/// Check a loaded mission against the limits (the robot's, narrowed by the controllers'
/// envelope) and what `registry`'s behaviours check of each mode, its bus and node faults
/// unchecked ([`check_with`]). Returns the checked mission or every problem found.
pub fn check(
    loaded: &Loaded,
    limits: &Limits,
    registry: &dyn BehaviourRegistry,
) -> Result<Checked, Diagnostics> {
    check_with(loaded, limits, registry, &AnyTarget)
}

/// [`check`], with the bus and node faults checked against what `faults` (the plant
/// side) can inject.
pub fn check_with(
    loaded: &Loaded,
    limits: &Limits,
    registry: &dyn BehaviourRegistry,
    faults: &dyn FaultTarget,
) -> Result<Checked, Diagnostics> {
    let mut ctx = Ctx::new(loaded, limits, faults);
    let expanded = expand::expand_mission(&mut ctx);
    let plan: Plan = analyze::analyze(&mut ctx, &expanded);
    if !ctx.diags.is_empty() {
        return Err(collect(ctx.diags));
    }
    let automaton = lower::lower(&plan, &loaded.files);
    let at = |n: NodeIndex, message: String, help: &str| {
        let origin = &automaton.graph[n].origin;
        let file = loaded
            .files
            .iter()
            .find(|f| f.name() == origin.file)
            .unwrap_or(&loaded.files[0]);
        let d = Diagnostic::at(file, origin.span.clone(), message);
        if help.is_empty() {
            d
        } else {
            d.with_help(help)
        }
    };
    let diags = analyze::graph::check(&automaton, &at);
    if !diags.is_empty() {
        return Err(collect(diags));
    }
    let (diags, notes) = analyze::behaviours::check(&automaton, registry, limits, &at);
    if !diags.is_empty() {
        return Err(collect(diags));
    }
    Ok(Checked {
        automaton,
        scenario: plan.scenario,
        files: loaded.files.clone(),
        notes,
    })
}

/// The scenario items `decls`, written in `file` (a fault campaign's, not the mission's),
/// resolved as the mission's own scenario is (units, times, the bus and node faults
/// against `faults`), with every problem located in `file`.
pub fn fault_scenario(
    loaded: &Loaded,
    limits: &Limits,
    faults: &dyn FaultTarget,
    file: &SourceFile,
    decls: &[crate::source::Spanned<crate::mission::ast::ScenarioDecl>],
) -> Result<Scenario, Diagnostics> {
    let mut with = loaded.clone();
    with.files.push(file.clone());
    with.mission.scenario = decls.to_vec();
    let mut ctx = Ctx::new(&with, limits, faults);
    ctx.scenario_file = with.files.len() - 1;
    let scenario = analyze::scenario::resolve_scenario(&mut ctx);
    if ctx.diags.is_empty() {
        Ok(scenario)
    } else {
        Err(collect(ctx.diags))
    }
}

fn collect(diags: Vec<Diagnostic>) -> Diagnostics {
    let mut ds = Diagnostics::new();
    ds.extend(diags);
    ds
}
