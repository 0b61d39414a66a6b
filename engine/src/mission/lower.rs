//! Stage 4, **lower**: the analyzed [`Plan`] becomes the [`Automaton`], one petgraph
//! graph that the runtime runs and the graph checks walk.
//!
//! Modes keep their order (the initial mode is node 0; `done` and `safe_stop` are the
//! last two nodes); transitions keep their written order within a priority.

use petgraph::graph::{DiGraph, NodeIndex};

use crate::automaton::{Automaton, Failsafe, Mode, Origin, Transition};
use crate::mission::analyze::Plan;
use crate::mission::ctx::Loc;
use crate::mission::spec::BehaviourSpec;
use crate::plant::PlantConfig;
use crate::source::SourceFile;

/// Build the automaton of a plan; `files` are the loaded files its places point into.
pub fn lower(plan: &Plan, files: &[SourceFile]) -> Automaton {
    let origin = |loc: &Loc| Origin {
        file: files
            .get(loc.file)
            .map(|f| f.name().to_string())
            .unwrap_or_default(),
        span: loc.span.clone(),
    };
    let mut graph: DiGraph<Mode, Transition> = DiGraph::with_capacity(plan.modes.len(), 0);
    let nodes: Vec<NodeIndex> = plan
        .modes
        .iter()
        .map(|m| {
            graph.add_node(Mode {
                name: m.name.clone(),
                spec: m.spec.clone(),
                plant: plant_config(&m.spec),
                invariant: m.invariant.clone(),
                terminal: m.terminal,
                hold_s: m.hold_s,
                timeout_s: m.timeout_s,
                origin: origin(&m.loc),
            })
        })
        .collect();
    for (i, m) in plan.modes.iter().enumerate() {
        for e in &m.edges {
            graph.add_edge(
                nodes[i],
                nodes[e.target],
                Transition {
                    guard: e.guard.clone(),
                    priority: e.priority,
                    reset: e.reset,
                    kind: e.kind,
                    origin: origin(&e.loc),
                },
            );
        }
    }
    let failsafes = plan
        .failsafes
        .iter()
        .map(|f| Failsafe {
            name: f.name.clone(),
            guard: f.guard.clone(),
            target: nodes[f.target],
            is_abort: f.is_abort,
            origin: origin(&f.loc),
        })
        .collect();
    Automaton {
        name: plan.name.clone(),
        graph,
        initial: nodes[0],
        done: nodes[plan.done],
        safe_stop: nodes[plan.safe_stop],
        failsafes,
        expect_safe_stop: plan.expect_safe_stop,
    }
}

/// The plant configuration a mode of this spec needs: a wheelie's phases run on the
/// wheelie plant, every other mode on both wheels.
fn plant_config(spec: &BehaviourSpec) -> PlantConfig {
    PlantConfig {
        wheelie: matches!(spec, BehaviourSpec::Wheelie { .. }),
    }
}
