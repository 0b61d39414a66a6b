//! `draisine graph MISSION [--dot] [--robot FILE]`: print a mission's compiled automaton:
//! its modes, their transitions by priority, and the failsafes; `--dot` prints Graphviz
//! DOT (`draisine graph m.ron --dot | dot -Tsvg > m.svg`).

use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `draisine graph`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The mission file.
    pub mission: PathBuf,
    /// Print Graphviz DOT instead of text.
    #[arg(long)]
    pub dot: bool,
    /// Use this robot file instead of the one the mission names.
    #[arg(long)]
    pub robot: Option<PathBuf>,
}

/// Run the command.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    let overrides = draisine::inputs::Overrides {
        robot: args.robot.clone(),
        ..Default::default()
    };
    let v = match super::validate::load(&args.mission, &overrides) {
        Ok(v) => v,
        Err(code) => return Ok(code),
    };
    let a = &v.checked.automaton;
    if args.dot {
        print!("{}", a.to_dot());
    } else {
        print!("{}", a.to_text());
    }
    Ok(ExitCode::SUCCESS)
}
