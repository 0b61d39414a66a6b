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

/// Builds behaviours from specs. The caller (the CLI) passes one to the compiler.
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
}
