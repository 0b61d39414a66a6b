//! `draisine model ...` (not built yet: see its issue).

use std::process::ExitCode;

/// Model tools.
#[derive(Debug, clap::Subcommand)]
pub enum ModelCommand {
    /// Linearise the model about an equilibrium (not built yet).
    Linearize,
}

/// Run the command.
pub fn run(_cmd: ModelCommand) -> miette::Result<ExitCode> {
    Err(miette::miette!("`draisine model` is not built yet"))
}
