//! # draisine-behaviours
//!
//! The controllers of the thesis (chapters 3–6, reconstructed: see CONTROL-NOTES.md) and
//! reference paths. Each controller implements `draisine_engine::Behaviour`; the state
//! estimator implements `draisine_engine::Estimator`. Gains come from RON tables in
//! `missions/robots/` ([`gains`]).

pub mod balance;
pub mod closed_loop;
pub mod estimator;
pub mod flywheel;
pub mod gains;
pub mod lqr;
pub mod model;
