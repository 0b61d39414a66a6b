//! # draisine-behaviours
//!
//! The controllers of the thesis (chapters 3–6, reconstructed: see CONTROL-NOTES.md) and
//! reference paths. Each controller implements `draisine_engine::Behaviour`; the state
//! estimator implements `draisine_engine::Estimator`. Gains come from RON tables in
//! `missions/robots/` ([`gains`]).
//!
//! What the engine's `sim` and `run` commands use:
//! - [`Registry::new`]`(&robot, GainTable::load(path)?)`: the `BehaviourRegistry` for the
//!   compiler ([`registry`]).
//! - [`StateEstimator::new`]`(robot.params.b.value, &gains.estimator)`: the `Estimator` to
//!   hand the simulator (`ObservationSource::Estimator`) and the robot's plant.
//! - [`GainTable::load`]: `missions/robots/passol-gains.ron` (RON; sections
//!   `output_zeroing`, `lqr`, `flywheel`, `cooperative`, `tracker`, `estimator`).
//!
//! Modules: [`model`] (the design model, (2.30), (2.41)), [`lqr`] (Riccati solver),
//! [`balance`] (output zeroing, LQR), [`flywheel`] (flywheel/balancer modes and the
//! switching law), [`estimator`], [`closed_loop`] (runs on the simulator for tests and
//! searches).

pub mod balance;
pub mod closed_loop;
pub mod cooperative;
pub mod estimator;
pub mod flywheel;
pub mod gains;
pub mod lqr;
pub mod model;
pub mod registry;
pub mod track;

pub use estimator::StateEstimator;
pub use gains::GainTable;
pub use registry::Registry;
