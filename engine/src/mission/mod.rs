//! The mission language: what an operator writes, and the stages that turn it into an
//! [`crate::automaton::Automaton`], after statig's pipeline, one file per stage:
//! [`parse`] → [`expand`] → [`analyze`] → [`lower`] (→ [`crate::runtime`] runs it);
//! [`check`] runs the stages after parsing. `docs/pipeline.md` follows a mission through
//! them.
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
//! # struct Idle;
//! # impl draisine_engine::registry::BehaviourRegistry for Idle {
//! #     fn build(&self, _: &mission::spec::BehaviourSpec, _: &draisine_engine::registry::BuildContext<'_>)
//! #         -> Result<Box<dyn draisine_engine::Behaviour>, String> { Err("none".into()) }
//! # }
//! let checked = mission::check::check(&loaded, &Limits::default(), &Idle).unwrap();
//! println!("{}", checked.automaton.to_dot());
//! ```

pub mod analyze;
pub mod ast;
pub mod check;
pub(crate) mod ctx;
pub(crate) mod expand;
pub mod guard;
pub mod lower;
pub mod parse;
pub mod path;
pub mod signals;
pub mod spec;
pub mod units;
