//! Located diagnostics for RON files.
//!
//! Draisine's mission files and robot parameter files are RON. This module parses them
//! keeping the byte span of every value ([`parse`] → [`Node`]), reads serde types from
//! the tree ([`from_node`], [`from_str`], [`load_file`]) so that every error — syntax,
//! wrong type, unknown or missing field, unknown variant — names file, line and column,
//! and lets later checks point at values too: through [`Spanned<T>`] fields, or by a
//! dotted path ([`Node::find`]). Errors are [`Diagnostic`]s (miette), several from one
//! check pass a [`Diagnostics`].
//!
//! ```
//! use draisine_engine::source::{self, Diagnostic, Spanned};
//!
//! #[derive(serde::Deserialize)]
//! #[serde(deny_unknown_fields)]
//! struct Robot {
//!     mass: Spanned<f64>,
//! }
//!
//! let (robot, file) = (
//!     source::from_str::<Robot>("keo.ron", "Robot(mass: -1.0)").unwrap(),
//!     source::SourceFile::new("keo.ron", "Robot(mass: -1.0)"),
//! );
//! assert_eq!(*robot.mass, -1.0);
//! let error = Diagnostic::at(&file, robot.mass.span(), "mass must be positive");
//! assert_eq!(error.to_string(), "keo.ron:1:13: mass must be positive");
//!
//! let error = source::from_str::<Robot>("keo.ron", "Robot(mas: 1.0)").err().unwrap();
//! assert!(error.to_string().starts_with("keo.ron:1:7: unknown field `mas`"));
//! ```
//!
//! The parser accepts what `ron` 0.10 reads (comments, named and unnamed structs,
//! tuples, lists, maps, enum variants, `Some`/`None`, every string, char and number
//! form, and the extensions `implicit_some`, `unwrap_newtypes`,
//! `unwrap_variant_newtypes` and `explicit_struct_names`). It never panics; nesting
//! deeper than [`MAX_DEPTH`] is an error.

mod de;
mod diag;
mod file;
mod node;
mod parse;
mod spanned;

#[cfg(test)]
mod tests;

pub use de::{
    Error, NodeDeserializer, from_document, from_file, from_node, from_node_with, from_str,
    load_file, seed_from_node,
};
pub use diag::{Diagnostic, DiagnosticKind, Diagnostics};
pub use file::SourceFile;
pub use node::{Field, Ident, Node, NodeKind};
pub use parse::{Document, Extensions, MAX_DEPTH, parse, parse_document};
pub use spanned::Spanned;
