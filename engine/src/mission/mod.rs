//! The mission language: what an operator writes, and the stages that turn it into an
//! [`crate::automaton::Automaton`]: `parse → check → compile` (the runtime runs it).
//!
//! - [`units`]: quantities with units, converted to SI on reading;
//! - [`signals`]: the named signals guards read;
//! - [`guard`]: the guard expression language, its checker and flat compiled form;
//! - [`path`]: segment geometry and speed profiles.

pub mod guard;
pub mod path;
pub mod signals;
pub mod units;
