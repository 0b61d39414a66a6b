//! Stage 3, **compile**: a [`Checked`] mission becomes an [`Automaton`] (petgraph).
//!
//! Modes keep their order (the initial mode is node 0; `done` and `safe_stop` are the
//! last two nodes); transitions keep their written order within a priority.

use petgraph::graph::{DiGraph, NodeIndex};

use crate::automaton::{Automaton, Failsafe, Mode, Origin, Transition};
use crate::mission::check::{Checked, Loc};

/// Build the automaton of a checked mission.
pub fn compile(checked: &Checked) -> Automaton {
    let origin = |loc: &Loc| Origin {
        file: checked
            .files
            .get(loc.file)
            .map(|f| f.name().to_string())
            .unwrap_or_default(),
        span: loc.span.clone(),
    };
    let mut graph: DiGraph<Mode, Transition> = DiGraph::with_capacity(checked.modes.len(), 0);
    let nodes: Vec<NodeIndex> = checked
        .modes
        .iter()
        .map(|m| {
            graph.add_node(Mode {
                name: m.name.clone(),
                spec: m.spec.clone(),
                invariant: m.invariant.clone(),
                terminal: m.terminal,
                hold_s: m.hold_s,
                origin: origin(&m.loc),
            })
        })
        .collect();
    for (i, m) in checked.modes.iter().enumerate() {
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
    let failsafes = checked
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
        name: checked.name.clone(),
        graph,
        initial: nodes[0],
        done: nodes[checked.done],
        safe_stop: nodes[checked.safe_stop],
        failsafes,
        expect_safe_stop: checked.expect_safe_stop,
    }
}
