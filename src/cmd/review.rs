//! `draisine review` (not built yet: see its issue).

use std::process::ExitCode;

/// Arguments of `draisine review`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Arguments (the command is not built yet).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    rest: Vec<String>,
}

/// Run the command.
pub fn run(_args: Args) -> miette::Result<ExitCode> {
    Err(miette::miette!("`draisine review` is not built yet"))
}
