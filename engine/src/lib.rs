//! # draisine-engine
//!
//! The engine of Draisine: the mission language and its loader, the checks, the compiler
//! to a hybrid automaton, the runtime that ticks it, and the two traits through which the
//! engine meets the world:
//!
//! - [`Plant`]: the thing being driven — the built-in simulator (`draisine-sim`) or the
//!   robot over its CAN bus (`draisine-drivers`). The engine never names either.
//! - [`Behaviour`]: a controller that turns an [`Observation`] and a [`Reference`] into a
//!   [`Command`] (`draisine-behaviours` provides them; the engine knows them only through
//!   a registry the caller hands to the compiler).
//!
//! Vocabulary (ARCHITECTURE.md): one name for one thing, everywhere — code, RON, logs and
//! plots. Units are SI inside; degrees appear only where a person reads or writes.

pub mod automaton;
pub mod behaviour;
pub mod estimate;
pub mod failsafe;
pub mod limits;
pub mod mission;
pub mod plant;
pub mod record;
pub mod registry;
pub mod residual;
pub mod robot;
pub mod runner;
pub mod runtime;
pub mod scenario;

pub use behaviour::{Behaviour, BehaviourStatus, Channels, Reference};
/// The RON span layer the mission language is read with (the `draisine-source` crate).
pub use draisine_source as source;
pub use estimate::{Estimator, Measurement};

pub use plant::{
    Actuator, Command, DriveState, Health, Observation, Plant, PlantConfig, PlantError,
};
