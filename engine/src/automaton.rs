//! The compiled mission: a hybrid automaton in a petgraph graph.
//!
//! Nodes are [`Mode`]s (a behaviour spec, the plant configuration it needs, an invariant,
//! whether the mode ends the run); edges are [`Transition`]s (a guard with its dwell, a
//! priority, a reset). Failsafes hold in every mode, so they are kept beside the graph
//! ([`Automaton::failsafes`]) rather than as an edge out of every node;
//! [`Automaton::edges_with_failsafes`] gives both for analyses. Two modes always exist:
//! the mission's end (`done`, outcome `completed`) and the safe stop (`safe_stop`).

use petgraph::graph::{DiGraph, EdgeIndex, NodeIndex};
use petgraph::visit::EdgeRef;

use crate::mission::guard::{CompiledGuard, Guard};
use crate::mission::spec::BehaviourSpec;
use crate::plant::PlantConfig;

/// How a run ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The mission reached its end.
    Completed,
    /// A failsafe (or a failed invariant) brought the robot to its safe stop.
    Failsafe,
    /// The operator aborted; the robot came to its safe stop.
    Aborted,
    /// The robot fell (roll beyond the robot's fall angle), or the plant failed.
    Fell,
    /// The safe stop passed its timeout (it never stopped and held): the drives were
    /// quick-stopped, every torque to zero and the rear wheel braked. Never expected.
    QuickStop,
    /// The log ended before the run did (a killed run's log): only a review says this.
    Incomplete,
}

impl Outcome {
    /// The name used in summaries (`completed`, `failsafe`, `aborted`, `fell`,
    /// `quick_stop`, `incomplete`).
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Completed => "completed",
            Outcome::Failsafe => "failsafe",
            Outcome::Aborted => "aborted",
            Outcome::Fell => "fell",
            Outcome::QuickStop => "quick_stop",
            Outcome::Incomplete => "incomplete",
        }
    }

    /// The outcome with this [`Outcome::name`].
    pub fn from_name(name: &str) -> Option<Outcome> {
        [
            Outcome::Completed,
            Outcome::Failsafe,
            Outcome::Aborted,
            Outcome::Fell,
            Outcome::QuickStop,
            Outcome::Incomplete,
        ]
        .into_iter()
        .find(|o| o.name() == name)
    }
}

/// Whether and how a mode ends the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Terminal {
    /// Not terminal.
    No,
    /// Entering it completes the mission.
    Done,
    /// The safe stop: the run ends once the robot has stopped and held for `hold_s`.
    SafeStop,
}

/// Where a mode or transition came from in the mission's text.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Origin {
    /// File.
    pub file: String,
    /// Byte range in that file.
    pub span: std::ops::Range<usize>,
}

/// A guard, parsed and compiled.
#[derive(Debug, Clone, PartialEq)]
pub struct GuardCode {
    /// The checked expression (for analyses and display).
    pub guard: Guard,
    /// The flat program the runtime evaluates.
    pub code: CompiledGuard,
}

impl GuardCode {
    /// Parse and compile a guard text.
    pub fn new(text: &str) -> Result<GuardCode, crate::mission::guard::GuardError> {
        let guard = Guard::parse(text)?;
        let code = guard.compile()?;
        Ok(GuardCode { guard, code })
    }
}

/// A mode of the automaton.
#[derive(Debug, Clone)]
pub struct Mode {
    /// Unique name (the step's name or one the compiler derived).
    pub name: String,
    /// What its behaviour must do.
    pub spec: BehaviourSpec,
    /// What the plant must be set up as while the mode runs (the wheelie plant for a
    /// wheelie's phases), from `spec`; the runner hands it to the plant on entry.
    pub plant: PlantConfig,
    /// A condition that must hold while in the mode; if it fails, the robot goes to the
    /// safe stop (a failed invariant is a failsafe).
    pub invariant: Option<GuardCode>,
    /// Whether it ends the run.
    pub terminal: Terminal,
    /// How long the safe stop holds before the run ends, s (safe stop only).
    pub hold_s: f64,
    /// How long the safe stop may take before its escalation to a quick stop, s (safe
    /// stop only; infinite elsewhere): [`crate::failsafe::Cause::SafeStopTimeout`].
    pub timeout_s: f64,
    /// Where it was written.
    pub origin: Origin,
}

/// What the target mode's behaviour does on entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Reset {
    /// Re-initialise the behaviour from the current observation (bumpless transfer) and
    /// start its segment over. The default.
    #[default]
    Restart,
    /// Keep the behaviour's state (its progress along its segment, its integrators): for
    /// a return to an interrupted mode. The mode's clocks (`time_in_mode`,
    /// `distance_in_mode`) restart either way.
    Resume,
}

/// Why a transition exists.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TransitionKind {
    /// The step sequence (`segment_done` or the step's `until`).
    Sequence,
    /// Written by the author (`on: [...]`).
    Mission,
}

/// A guarded transition.
#[derive(Debug, Clone)]
pub struct Transition {
    /// The guard and its dwell.
    pub guard: GuardCode,
    /// Lower numbers are tried first; ties keep the order written.
    pub priority: i32,
    /// What the target does on entry.
    pub reset: Reset,
    /// Sequence or written.
    pub kind: TransitionKind,
    /// Where it was written.
    pub origin: Origin,
}

/// A failsafe: holds in every mode and outranks the modes' transitions.
#[derive(Debug, Clone)]
pub struct Failsafe {
    /// Name (for logs and summaries).
    pub name: String,
    /// The guard and its dwell.
    pub guard: GuardCode,
    /// Where it takes the robot (the safe stop, or a recovery mode).
    pub target: NodeIndex,
    /// True for the built-in abort failsafe (outcome `aborted`).
    pub is_abort: bool,
    /// Where it was written.
    pub origin: Origin,
}

/// The compiled mission.
#[derive(Debug, Clone)]
pub struct Automaton {
    /// Mission name.
    pub name: String,
    /// Modes and transitions.
    pub graph: DiGraph<Mode, Transition>,
    /// The first mode.
    pub initial: NodeIndex,
    /// The mission's end.
    pub done: NodeIndex,
    /// The safe stop.
    pub safe_stop: NodeIndex,
    /// Failsafes, in priority order (the first listed wins).
    pub failsafes: Vec<Failsafe>,
    /// Whether the mission declares its safe stop as its expected end.
    pub expect_safe_stop: bool,
}

impl Automaton {
    /// The mode named `name`.
    pub fn mode(&self, name: &str) -> Option<NodeIndex> {
        self.graph
            .node_indices()
            .find(|n| self.graph[*n].name == name)
    }

    /// The outgoing transitions of a mode, by priority (ties in written order).
    pub fn transitions_of(&self, n: NodeIndex) -> Vec<EdgeIndex> {
        let mut v: Vec<EdgeIndex> = self.graph.edges(n).map(|e| e.id()).collect();
        v.sort_by_key(|e| (self.graph[*e].priority, e.index()));
        v
    }

    /// Every way out of every mode: transitions and failsafes (a failsafe leaves every
    /// non-terminal mode except its own target).
    pub fn edges_with_failsafes(&self) -> Vec<(NodeIndex, NodeIndex)> {
        let mut v: Vec<(NodeIndex, NodeIndex)> = self
            .graph
            .edge_references()
            .map(|e| (e.source(), e.target()))
            .collect();
        for n in self.graph.node_indices() {
            if self.graph[n].terminal != Terminal::No {
                continue;
            }
            for f in &self.failsafes {
                if f.target != n {
                    v.push((n, f.target));
                }
            }
            if self.graph[n].invariant.is_some() {
                v.push((n, self.safe_stop));
            }
        }
        v
    }

    /// The automaton in Graphviz DOT.
    pub fn to_dot(&self) -> String {
        let mut s = format!(
            "digraph \"{}\" {{\n  rankdir=LR;\n  node [shape=box, style=rounded];\n",
            esc(&self.name)
        );
        for n in self.graph.node_indices() {
            let m = &self.graph[n];
            let shape = match m.terminal {
                Terminal::No => "",
                Terminal::Done => ", peripheries=2",
                Terminal::SafeStop => ", peripheries=2, color=red",
            };
            let inv = m
                .invariant
                .as_ref()
                .map(|g| format!("\\ninvariant: {}", esc(&g.guard.text)))
                .unwrap_or_default();
            s.push_str(&format!(
                "  n{} [label=\"{}\\n({}){}\"{}];\n",
                n.index(),
                esc(&m.name),
                m.spec.kind_name(),
                inv,
                shape
            ));
        }
        s.push_str(&format!(
            "  start [shape=point];\n  start -> n{};\n",
            self.initial.index()
        ));
        for e in self.graph.edge_references() {
            let t = e.weight();
            s.push_str(&format!(
                "  n{} -> n{} [label=\"{} [{}]{}\"];\n",
                e.source().index(),
                e.target().index(),
                esc(&t.guard.guard.text),
                t.priority,
                if t.reset == Reset::Resume {
                    " resume"
                } else {
                    ""
                }
            ));
        }
        if !self.failsafes.is_empty() {
            s.push_str("  any [label=\"any mode\", shape=plaintext];\n");
            for f in &self.failsafes {
                s.push_str(&format!(
                    "  any -> n{} [style=dashed, color=red, label=\"{}: {}\"];\n",
                    f.target.index(),
                    esc(&f.name),
                    esc(&f.guard.guard.text)
                ));
            }
        }
        s.push_str("}\n");
        s
    }

    /// The automaton as readable text, one mode per paragraph.
    pub fn to_text(&self) -> String {
        let mut s = format!("mission {}\n", self.name);
        s.push_str("failsafes (in every mode, before transitions):\n");
        for f in &self.failsafes {
            s.push_str(&format!(
                "  {}: {} -> {}\n",
                f.name, f.guard.guard.text, self.graph[f.target].name
            ));
        }
        for n in self.graph.node_indices() {
            let m = &self.graph[n];
            let mark = if n == self.initial { " (initial)" } else { "" };
            let term = match m.terminal {
                Terminal::No => "",
                Terminal::Done => " [end: completed]",
                Terminal::SafeStop => " [safe stop]",
            };
            s.push_str(&format!(
                "mode {}{mark}{term}: {}\n",
                m.name,
                m.spec.kind_name()
            ));
            if let Some(i) = &m.invariant {
                s.push_str(&format!("  invariant {}\n", i.guard.text));
            }
            for e in self.transitions_of(n) {
                let t = &self.graph[e];
                let (_, to) = self.graph.edge_endpoints(e).unwrap_or((n, n));
                s.push_str(&format!(
                    "  [{}] {} -> {}{}\n",
                    t.priority,
                    t.guard.guard.text,
                    self.graph[to].name,
                    if t.reset == Reset::Resume {
                        " (resume)"
                    } else {
                        ""
                    }
                ));
            }
        }
        s
    }
}

fn esc(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"")
}
