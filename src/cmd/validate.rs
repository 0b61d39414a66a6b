//! `draisine validate MISSION [--robot FILE]`: load a mission and run every check
//! (syntax, units, guards, names, sub-missions, limits, joins, reachability, safe stop)
//! without running it. Exit 0 when the mission is valid, 1 otherwise, with every problem
//! printed as `file:line:col: message`, the source line and what was expected.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use draisine_engine::limits::{Envelope, Limits};
use draisine_engine::mission::check::{self, Checked};
use draisine_engine::mission::parse::{self, Loaded};
use draisine_engine::robot::Robot;
use draisine_engine::source::Diagnostics;

/// Arguments of `draisine validate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The mission file (`missions/disaster-area.ron`).
    pub mission: PathBuf,
    /// Use this robot file instead of the one the mission names.
    #[arg(long)]
    pub robot: Option<PathBuf>,
}

/// A mission that passed its checks, with its robot.
#[allow(dead_code)] // `sim` uses the robot and the limits; `graph` only the plan.
pub struct Valid {
    /// The files as loaded.
    pub loaded: Loaded,
    /// The robot file.
    pub robot: Robot,
    /// The limits the mission was checked against (and commands are clamped to).
    pub limits: Limits,
    /// The checked mission.
    pub checked: Checked,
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

/// Load and check a mission against its robot (or `robot`) and the controllers'
/// envelope; on failure the diagnostics are printed and `Err` holds the exit code.
pub fn load_checked(
    mission: &Path,
    robot: Option<&Path>,
    envelope: &Envelope,
) -> Result<Valid, ExitCode> {
    let fail = |d: Diagnostics| {
        report(&d);
        ExitCode::FAILURE
    };
    let loaded = parse::load_file(mission).map_err(fail)?;
    let robot = parse::load_robot(&loaded, robot).map_err(fail)?;
    let limits = Limits::from_robot(&robot).within(envelope);
    let checked = check::check(&loaded, &limits).map_err(fail)?;
    Ok(Valid {
        loaded,
        robot,
        limits,
        checked,
    })
}

/// Run the command.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    let envelope = super::sim::registry_envelope();
    match load_checked(&args.mission, args.robot.as_deref(), &envelope) {
        Ok(v) => {
            let a = draisine_engine::mission::compile::compile(&v.checked);
            println!(
                "{}: valid: {} modes, {} transitions, {} failsafes, {} scenario items",
                args.mission.display(),
                a.graph.node_count(),
                a.graph.edge_count(),
                a.failsafes.len(),
                v.checked.scenario.items.len()
            );
            Ok(ExitCode::SUCCESS)
        }
        Err(code) => Ok(code),
    }
}
