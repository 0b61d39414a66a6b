//! The graph: reachability and a way to the safe stop.

use crate::automaton::Terminal;
use crate::mission::check::{Ctx, Loc, PlanFailsafe, PlanMode};
use crate::mission::expand::Raw;
use petgraph::graph::{DiGraph, NodeIndex};

pub(crate) fn graph_checks(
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
