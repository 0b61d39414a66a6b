//! What the behaviours check of a mode: each mode's spec goes to the registry that will
//! build its behaviour ([`BehaviourRegistry::check`]), which knows what its controllers
//! can do (a wheelie turn's room and lift-off force, for one); its findings are located
//! at the mode's text.

use petgraph::graph::NodeIndex;

use crate::automaton::Automaton;
use crate::limits::Limits;
use crate::registry::{BehaviourRegistry, CheckContext, Finding};
use crate::source::Diagnostic;

/// The registry's errors, located by `at` at each mode's text, and its notes (a line
/// each, for `draisine validate`).
pub(crate) fn check(
    a: &Automaton,
    registry: &dyn BehaviourRegistry,
    limits: &Limits,
    at: &dyn Fn(NodeIndex, String, &str) -> Diagnostic,
) -> (Vec<Diagnostic>, Vec<String>) {
    let mut diags = Vec::new();
    let mut notes = Vec::new();
    for n in a.graph.node_indices() {
        let mode = &a.graph[n];
        let ctx = CheckContext {
            mode: &mode.name,
            limits,
        };
        for finding in registry.check(&mode.spec, &ctx) {
            match finding {
                Finding::Error(message) => diags.push(at(n, message, "")),
                Finding::Note(line) => notes.push(line),
            }
        }
    }
    (diags, notes)
}
