//! The graph, on the lowered automaton's one petgraph graph: every mode can be reached
//! from the start, and every mode can reach the safe stop (through the mission's
//! transitions, failsafes and invariants; the built-in abort does not count).
//!
//! A failsafe holds in every mode and an invariant that fails leads to the safe stop, so
//! neither is an edge of the graph: the traversals add them as they go (a failsafe's
//! target is reached from the first ordinary mode reached; a mode reaches the safe stop
//! through a failsafe whose target reaches it, unless the target is the mode itself).
//!
//! A wheelie turn's lift needs the balancer's moving mass at the centre (docs/wheelie.md
//! §3.2: the wheelie is balanced with shift 0): every mode the mission leads into a lift
//! from must balance as a flywheel (`balance: Flywheel`, which draws the mass in), and a
//! lift is neither the first mode (the robot starts with the mass out) nor a failsafe's
//! target (a failsafe comes from any mode).

use petgraph::graph::NodeIndex;
use petgraph::visit::{Dfs, Reversed};

use crate::automaton::{Automaton, Terminal};
use crate::mission::spec::{BalanceKind, BehaviourSpec, WheeliePhase};
use crate::source::Diagnostic;

/// The graph's problems, each located by `at` at a mode's (or the mission's) text.
pub(crate) fn check(
    a: &Automaton,
    at: &dyn Fn(NodeIndex, String, &str) -> Diagnostic,
) -> Vec<Diagnostic> {
    let g = &a.graph;
    let ordinary = |n: NodeIndex| g[n].terminal == Terminal::No;
    let mut diags = Vec::new();

    // Reachability from the start: failsafe targets are reachable from every mode, an
    // invariant leads to the safe stop.
    let mut reach = Dfs::new(g, a.initial);
    let mut reached = vec![false; g.node_count()];
    let mut failsafes_in = false;
    while let Some(n) = reach.next(g) {
        reached[n.index()] = true;
        if !ordinary(n) {
            continue;
        }
        if g[n].invariant.is_some() {
            reach.stack.push(a.safe_stop);
        }
        if !failsafes_in {
            failsafes_in = true;
            reach.stack.extend(a.failsafes.iter().map(|f| f.target));
        }
    }
    for n in g
        .node_indices()
        .filter(|n| ordinary(*n) && !reached[n.index()])
    {
        diags.push(at(
            n,
            format!("mode `{}` can never be reached", g[n].name),
            "nothing leads to it: no step ends into it, no transition or failsafe goes to it",
        ));
    }

    // A way to the safe stop, walking the transitions backwards from it (the built-in
    // abort does not count).
    let back = Reversed(g);
    let mut to_stop = Dfs::new(back, a.safe_stop);
    to_stop.stack.extend(
        g.node_indices()
            .filter(|n| ordinary(*n) && g[*n].invariant.is_some()),
    );
    let mut stops = vec![false; g.node_count()];
    let mut taken = vec![false; a.failsafes.len()];
    while let Some(n) = to_stop.next(back) {
        stops[n.index()] = true;
        for (k, f) in a.failsafes.iter().enumerate() {
            if !f.is_abort && f.target == n && !taken[k] {
                taken[k] = true;
                to_stop
                    .stack
                    .extend(g.node_indices().filter(|m| ordinary(*m) && *m != n));
            }
        }
    }
    let modes: Vec<NodeIndex> = g.node_indices().filter(|n| ordinary(*n)).collect();
    let stuck: Vec<NodeIndex> = modes
        .iter()
        .copied()
        .filter(|n| reached[n.index()] && !stops[n.index()])
        .collect();
    if !stuck.is_empty() && stuck.len() == modes.len() {
        diags.push(at(
            a.safe_stop,
            "no mode can reach the safe stop".into(),
            "declare a failsafe, e.g. `failsafes: [Failsafe(name: \"tilt\", when: \"abs(roll) > 15 deg for 50 ms\", then: SafeStop)]`",
        ));
    } else {
        for n in stuck {
            diags.push(at(n, format!("mode `{}` has no path to the safe stop", g[n].name), "every failsafe that could leave it leads back to it; add a transition or failsafe to the safe stop"));
        }
    }
    diags.extend(wheelie_entries(a, at));
    diags
}

/// Every way into a wheelie turn's lift comes from a mode that draws the mass in.
fn wheelie_entries(
    a: &Automaton,
    at: &dyn Fn(NodeIndex, String, &str) -> Diagnostic,
) -> Vec<Diagnostic> {
    let g = &a.graph;
    let help = "put `Balance(name: \"draw_in\", duration: \"12 s\", balance: Flywheel)` before the \
                WheelieTurn: the lift needs the balancer's mass at the centre (docs/wheelie.md §3.2)";
    let mut diags = Vec::new();
    let lifts = g.node_indices().filter(|&n| {
        matches!(
            g[n].spec,
            BehaviourSpec::Wheelie {
                phase: WheeliePhase::Lift,
                ..
            }
        )
    });
    for n in lifts {
        let name = &g[n].name;
        if n == a.initial {
            diags.push(at(
                n,
                format!("wheelie turn `{name}` is the first mode: the robot starts with the balancer's mass out"),
                help,
            ));
        }
        if a.failsafes.iter().any(|f| f.target == n) {
            diags.push(at(
                n,
                format!("wheelie turn `{name}` is a failsafe's target: a failsafe can come from a mode with the mass out"),
                help,
            ));
        }
        for from in g.neighbors_directed(n, petgraph::Direction::Incoming) {
            let spec = &g[from].spec;
            let in_wheelie = matches!(spec, BehaviourSpec::Wheelie { .. });
            if !in_wheelie && spec.balance().kind != BalanceKind::Flywheel {
                diags.push(at(
                    n,
                    format!(
                        "wheelie turn `{name}` is entered from `{}`, which does not draw the balancer's mass to the centre",
                        g[from].name
                    ),
                    help,
                ));
            }
        }
    }
    diags
}
