//! How the engine gets its behaviours: the caller hands the compiler a
//! [`BehaviourRegistry`], which builds one [`Behaviour`] for each mode from the mode's
//! [`BehaviourSpec`] — what the mission asks for, never how a controller does it (as
//! BehaviorTree.CPP's factory maps the names of a tree file to node types).
//!
//! `draisine-behaviours` provides the registry the CLI uses; the engine's tests use a
//! small one of their own.

use crate::behaviour::Behaviour;
use crate::limits::{Envelope, Limits};
use crate::mission::spec::BehaviourSpec;

/// What the registry knows of the run when it builds a behaviour.
#[derive(Debug, Clone, Copy)]
pub struct BuildContext<'a> {
    /// The mode the behaviour is for.
    pub mode: &'a str,
    /// Tick period, s.
    pub dt: f64,
    /// The robot's limits (narrowed by the registry's envelope).
    pub limits: &'a Limits,
}

/// A registry that builds no behaviour and checks nothing: for checking a mission
/// against its limits alone (the fuzzer, tests of the check stage).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoBehaviours;

impl BehaviourRegistry for NoBehaviours {
    fn build(
        &self,
        spec: &BehaviourSpec,
        _ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Behaviour>, String> {
        Err(format!(
            "no behaviour for `{}`: this registry only checks",
            spec.kind_name()
        ))
    }
}

/// What the check stage tells the registry of the mode it checks.
#[derive(Debug, Clone, Copy)]
pub struct CheckContext<'a> {
    /// The mode's name.
    pub mode: &'a str,
    /// The limits the mission is checked against (the robot's, narrowed by the
    /// registry's envelope).
    pub limits: &'a Limits,
}

/// One finding of a registry's check of a mode; the check stage locates it at the mode's
/// text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Finding {
    /// The registry's behaviours cannot do what the mode asks: the mission is rejected.
    Error(String),
    /// What the mode needs, for the operator (`draisine validate` prints it).
    Note(String),
}

/// Builds behaviours from specs. The caller (the CLI) passes one to the check stage and
/// to the runtime.
pub trait BehaviourRegistry {
    /// A behaviour for `spec`, or a message saying why this registry cannot build one
    /// (the compiler reports it against the mode).
    fn build(
        &self,
        spec: &BehaviourSpec,
        ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Behaviour>, String>;

    /// What the registry's controllers can handle; the checks hold missions to it.
    fn envelope(&self) -> Envelope {
        Envelope::default()
    }

    /// What this registry's behaviours check of `spec` beyond the envelope, run by the
    /// check stage once the mission passes every other check. None by default.
    fn check(&self, spec: &BehaviourSpec, ctx: &CheckContext<'_>) -> Vec<Finding> {
        let _ = (spec, ctx);
        Vec::new()
    }
}
