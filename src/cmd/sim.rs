//! `draisine sim` (wiring pending the simulator and behaviours; see the engine's runner).

use std::process::ExitCode;

use draisine_engine::limits::Envelope;

/// Arguments of `draisine sim`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Arguments (the command is not built yet).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    rest: Vec<String>,
}

/// The controllers' envelope of the behaviours registry the CLI uses.
pub fn registry_envelope() -> Envelope {
    Envelope::default()
}

/// Run the command.
pub fn run(_args: Args) -> miette::Result<ExitCode> {
    Err(miette::miette!("`draisine sim` is not built yet"))
}
