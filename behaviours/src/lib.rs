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
//! Modules: [`model`] (the design model, (2.30), (2.41), (2.29) at speed), [`lqr`]
//! (Riccati solver), [`balance`] (output zeroing, LQR), [`flywheel`] (flywheel/balancer
//! modes and the switching law), [`cooperative`] (steering and balancer weighted by γ),
//! [`track`] (the trajectory tracker, clothoid paths), [`estimator`], [`closed_loop`]
//! (runs on the simulator for tests and searches). Reference paths and speed profiles are
//! the engine's (`draisine_engine::mission::path`).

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
