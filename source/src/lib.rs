//! # draisine-source
//!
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
//! use draisine_source::{self as source, Diagnostic, Spanned};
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
//! # Checks after loading
//!
//! A validation pass locates its findings with [`Spanned::span`], with
//! [`Diagnostic::at_path`] (a dotted path such as `params.m.value`; a value the file
//! leaves to its default is reported at its nearest written parent), or with
//! [`Node::find`]; it gathers them in a [`Diagnostics`], which keeps them sorted.
//! A `DeserializeSeed` (one carrying a registry, say) reads through
//! [`seed_from_node`] or a [`NodeDeserializer`].
//!
//! # What is accepted
//!
//! Everything `ron` 0.10 reads (comments, nested block comments, named and unnamed
//! structs, tuples, lists, maps, enum variants, `Some`/`None`, every string, char and
//! number form with suffixes, and the extensions `implicit_some`, `unwrap_newtypes`,
//! `unwrap_variant_newtypes` and `explicit_struct_names`), read to the same values: a
//! property test mutates documents written by `ron` and checks that whatever `ron`
//! reads, this module reads identically. A little more is accepted: a byte order mark,
//! `( )` with space as unit, and integers in any base where a float is expected. The
//! parser never panics (property tests feed it random bytes, tokens and mutations);
//! nesting deeper than [`MAX_DEPTH`] is an error.
//!
//! # Limits
//!
//! - Inside `#[serde(flatten)]` and `#[serde(untagged)]` values serde buffers the data,
//!   so an error found there is located at the enclosing value rather than the exact
//!   one, and [`Spanned`] cannot be used there.
//! - Internally tagged enums work; their errors are located at the tagged value.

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
