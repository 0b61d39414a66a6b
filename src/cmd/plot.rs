//! `draisine plot MISSION --out FILE.png [--svg]`: the planned path in the plane before any
//! run, for authoring: equal axis scales, each segment labelled with its name and speed and
//! coloured by how it balances, mode changes (balancer, flywheel, cooperative, switching),
//! holds and wheelie turns marked, start and end marked. The mission is loaded and checked
//! as for a run ([`super::setup::prepare`]); a mission that fails its checks is not drawn.

use std::path::PathBuf;
use std::process::ExitCode;

use draisine_review::figures::{plan_of, write_plan};
use miette::{IntoDiagnostic, WrapErr};

use super::setup;

/// Arguments of `draisine plot`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The mission file (.ron).
    pub mission: PathBuf,
    /// Write the figure here (PNG).
    #[arg(long, value_name = "FILE.png")]
    pub out: PathBuf,
    /// Also write it as SVG beside the PNG (`FILE.svg`).
    #[arg(long)]
    pub svg: bool,
    /// Use this robot file instead of the one the mission names.
    #[arg(long, value_name = "FILE")]
    pub robot: Option<PathBuf>,
    /// Gain table (default: `<robot name>-gains.ron` beside the robot file).
    #[arg(long, value_name = "FILE")]
    pub gains: Option<PathBuf>,
}

/// Run the command.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    let overrides = draisine::inputs::Overrides {
        robot: args.robot.clone(),
        gains: args.gains.clone(),
        untested_wheelie: false,
    };
    let prepared = match setup::prepare(&args.mission, &overrides) {
        Ok(p) => p?,
        Err(code) => return Ok(code),
    };
    let plan = plan_of(prepared.runtime.automaton());
    let written = write_plan(&plan, &args.out, args.svg)
        .into_diagnostic()
        .wrap_err_with(|| format!("drawing the plan of {}", args.mission.display()))?;
    for path in written {
        println!("{}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}
