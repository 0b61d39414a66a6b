//! The mission language: what an operator writes, and the stages that turn it into an
//! [`crate::automaton::Automaton`], after statig's pipeline, one file per stage:
//! [`parse`] → [`check`] → [`compile`] (→ [`crate::runtime`] runs it).
//!
//! - [`ast`]: the types an author writes (the reference is `missions/README.md`);
//! - [`units`]: quantities with units, converted to SI on reading;
//! - [`signals`]: the named signals guards read;
//! - [`guard`]: the guard expression language, its checker and flat compiled form;
//! - [`path`]: segment geometry and speed profiles.
//!
//! ```no_run
//! use draisine_engine::{limits::Limits, mission};
//! let loaded = mission::parse::load_file("missions/standstill.ron".as_ref()).unwrap();
//! let checked = mission::check::check(&loaded, &Limits::default()).unwrap();
//! let automaton = mission::compile::compile(&checked);
//! println!("{}", automaton.to_dot());
//! ```

pub(crate) mod analyze;
pub mod ast;
pub mod check;
pub mod compile;
pub(crate) mod expand;
pub mod guard;
pub mod parse;
pub mod path;
pub mod signals;
pub mod spec;
pub mod units;
