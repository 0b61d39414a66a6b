//! The `draisine` crate's library half: what the CLI's subcommands share with its
//! benchmarks and tests (the binary in `src/main.rs` only parses arguments and wires).

pub mod dry_run;
pub mod emulated;
pub mod faults;
pub mod inputs;
pub mod robot;
pub mod sweep;
