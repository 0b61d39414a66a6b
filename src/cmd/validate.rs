//! `draisine validate MISSION [--robot FILE]`: load a mission and run every check
//! (syntax, units, guards, names, sub-missions, limits, joins, reachability, safe stop)
//! without running it. Exit 0 when the mission is valid, 1 otherwise, with every problem
//! printed as `file:line:col: message`, the source line and what was expected.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use draisine::inputs::{Inputs, LoadError, Overrides};
use draisine_engine::source::Diagnostics;

/// Arguments of `draisine validate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The mission file (`missions/disaster-area.ron`).
    pub mission: PathBuf,
    /// Use this robot file instead of the one the mission names.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Gain table (default: `<robot name>-gains.ron` beside the robot file): the
    /// controllers' envelope the mission is checked against comes from it.
    #[arg(long, value_name = "FILE")]
    pub gains: Option<PathBuf>,
}

/// Print diagnostics as miette reports, each headed `file:line:col: message` on one line
/// (not wrapped, so tools can grep it), then the source line and what was expected.
pub fn report(diags: &Diagnostics) {
    use std::io::IsTerminal;
    let theme = if std::io::stderr().is_terminal() {
        miette::GraphicalTheme::unicode()
    } else {
        miette::GraphicalTheme::unicode_nocolor()
    };
    let handler = miette::GraphicalReportHandler::new_themed(theme).with_wrap_lines(false);
    for d in diags {
        let mut out = String::new();
        if handler.render_report(&mut out, d).is_err() {
            out = d.to_string();
        }
        eprintln!("{out}");
    }
    let n = diags.len();
    eprintln!("{n} problem{} found", if n == 1 { "" } else { "s" });
}

/// Load and check a mission ([`Inputs::load`]) for a command: the overrides' warnings
/// are printed first, then, on failure, the diagnostics or the error, and `Err` holds the
/// exit code.
pub fn load(mission: &Path, overrides: &Overrides) -> Result<Inputs, ExitCode> {
    let warn = || {
        for w in overrides.warnings() {
            eprintln!("warning: {w}");
        }
    };
    match Inputs::load(mission, overrides) {
        Ok(inputs) => {
            warn();
            Ok(inputs)
        }
        Err(LoadError::Files(d)) => {
            report(&d);
            Err(ExitCode::FAILURE)
        }
        Err(LoadError::Beside(e)) => {
            eprintln!("error: {e}");
            Err(ExitCode::FAILURE)
        }
        Err(LoadError::Check(d)) => {
            warn();
            report(&d);
            Err(ExitCode::FAILURE)
        }
    }
}

/// Run the command.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    let overrides = Overrides {
        robot: args.robot.clone(),
        gains: args.gains.clone(),
        untested_wheelie: false,
    };
    match load(&args.mission, &overrides) {
        Ok(v) => {
            // The bus section as `run` compiles it: a robot file `run` would refuse is
            // not valid. (A robot file without one is: `sim` needs none, `run` says so.)
            if let Some(bus) = &v.bus
                && let Err(e) = draisine_drivers::BusConfig::compile(bus)
            {
                eprintln!("error: {}: {e}", v.robot_path.display());
                return Ok(ExitCode::FAILURE);
            }
            let a = &v.checked.automaton;
            println!(
                "{}: valid: {} modes, {} transitions, {} failsafes, {} scenario items",
                args.mission.display(),
                a.graph.node_count(),
                a.graph.edge_count(),
                a.failsafes.len(),
                v.checked.scenario.items.len()
            );
            for line in &v.checked.notes {
                println!("  {line}");
            }
            Ok(ExitCode::SUCCESS)
        }
        Err(code) => Ok(code),
    }
}
