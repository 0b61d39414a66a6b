//! # draisine-behaviours
//!
//! The controllers of the thesis (chapters 3–6, reconstructed: see CONTROL-NOTES.md) and
//! reference paths. Each controller implements `draisine_engine::Behaviour`.

pub mod wheelie;
