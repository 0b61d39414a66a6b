//! `draisine validate MISSION [--robot FILE]`: load a mission and run every check
//! (syntax, units, guards, names, sub-missions, limits, joins, reachability, safe stop)
//! without running it. Exit 0 when the mission is valid, 1 otherwise, with every problem
//! printed as `file:line:col: message`, the source line and what was expected.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use draisine_behaviours::gains::GainTable;
use draisine_behaviours::registry::envelope_of;
use draisine_behaviours::wheelie::check::{TurnEnvelope, check_wheelie_turn_in, lift_off_force};
use draisine_engine::limits::Limits;
use draisine_engine::mission::check::{self, Checked};
use draisine_engine::mission::parse::{self, Loaded};
use draisine_engine::mission::path::Turn;
use draisine_engine::mission::spec::{BehaviourSpec, WheeliePhase};
use draisine_engine::robot::Robot;
use draisine_engine::source::{Diagnostic, Diagnostics};
use draisine_sim::params::ModelParams;
use draisine_sim::wheelie::{WheelieModel, WheelieParams};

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

/// A mission that passed its checks, with its robot.
pub struct Valid {
    /// The files as loaded.
    pub loaded: Loaded,
    /// The robot file.
    pub robot: Robot,
    /// Where the robot file was read from.
    pub robot_path: PathBuf,
    /// The gain table of the behaviours.
    pub gains: GainTable,
    /// The limits the mission was checked against (and commands are clamped to).
    pub limits: Limits,
    /// The checked mission.
    pub checked: Checked,
    /// The robot's wheelie section (`<robot name>-wheelie.ron` beside the robot file),
    /// when there is one: the simulator's wheelie plant is built from it.
    pub wheelie: Option<WheelieParams>,
    /// What the checks let through only because the operator asked for it (printed when
    /// it is, and recorded in the run's log).
    pub warnings: Vec<String>,
    /// The room and force each wheelie turn needs, a sentence per turn (`validate`
    /// prints them; see [`check_wheelie_turns`]).
    pub wheelie_turns: Vec<String>,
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
    gains: Option<&Path>,
) -> Result<Valid, ExitCode> {
    load_checked_in(mission, robot, gains, false)
}

/// [`load_checked`]; with `untested_wheelie` (only `draisine sim --untested-wheelie`) the
/// wheelie turn's angle is held to what passes on the bare wheelie plant
/// ([`TurnEnvelope::ON_THE_WHEELIE_PLANT`]) instead of the tested envelope, with a
/// warning: a dry run to work on the turn, never a mission for the robot.
pub fn load_checked_in(
    mission: &Path,
    robot: Option<&Path>,
    gains: Option<&Path>,
    untested_wheelie: bool,
) -> Result<Valid, ExitCode> {
    let fail = |d: Diagnostics| {
        report(&d);
        ExitCode::FAILURE
    };
    let loaded = parse::load_file(mission).map_err(fail)?;
    let robot_file = parse::load_robot(&loaded, robot).map_err(fail)?;
    let robot_path = robot.map_or_else(|| parse::robot_path(&loaded), Path::to_path_buf);
    let gains_path = gains.map_or_else(
        || {
            robot_path
                .parent()
                .unwrap_or(Path::new("."))
                .join(format!("{}-gains.ron", robot_file.name))
        },
        Path::to_path_buf,
    );
    let gain_table = GainTable::load(&gains_path).map_err(|e| {
        eprintln!(
            "error: loading the gain table {}: {e}",
            gains_path.display()
        );
        ExitCode::FAILURE
    })?;
    let wheelie = draisine::dry_run::wheelie_section(&robot_path, &robot_file).map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::FAILURE
    })?;
    let mut envelope = envelope_of(&gain_table);
    let mut warnings = Vec::new();
    let turn_envelope = if untested_wheelie {
        TurnEnvelope::ON_THE_WHEELIE_PLANT
    } else {
        TurnEnvelope::TESTED
    };
    if untested_wheelie {
        let wide = TurnEnvelope::ON_THE_WHEELIE_PLANT.angle_max_rad;
        let (lo, hi) = envelope.wheelie_angle_gap_rad;
        let warning = format!(
            "--untested-wheelie: wheelie turns of any angle up to {:.0}° are accepted, also \
             those the tested envelope leaves out ({:.0}° to {:.0}°, and beyond {:.0}°; \
             docs/wheelie.md §5.1): a dry run only",
            wide.to_degrees(),
            lo.to_degrees(),
            hi.to_degrees(),
            envelope.max_wheelie_angle_rad.to_degrees()
        );
        eprintln!("warning: {warning}");
        warnings.push(warning);
        envelope.max_wheelie_angle_rad = wide;
        envelope.wheelie_angle_gap_rad = TurnEnvelope::ON_THE_WHEELIE_PLANT.angle_gap_rad;
    }
    let limits = Limits::from_robot(&robot_file).within(&envelope);
    let checked = check::check(&loaded, &limits).map_err(fail)?;
    let wheelie_turns =
        check_wheelie_turns(&checked, &robot_file, wheelie.as_ref(), &turn_envelope)
            .map_err(fail)?;
    Ok(Valid {
        loaded,
        robot: robot_file,
        robot_path,
        gains: gain_table,
        limits,
        checked,
        wheelie,
        warnings,
        wheelie_turns,
    })
}

/// The wheelie turns' own feasibility, beyond the mission check's speed and angle: the
/// robot must have a wheelie section (the simulator's wheelie plant and the controller
/// are built from it), its rear wheel must be allowed the force that lifts the front
/// wheel, and the turn must fit the wheelie controller's envelope
/// ([`check_wheelie_turn_in`], the behaviours' check). A turn that passes gets a sentence
/// with the room it needs: the disc it sweeps about the rear contact against the circle a
/// riding U-turn at that speed needs. A turn that fails is an error at its step.
pub fn check_wheelie_turns(
    checked: &Checked,
    robot: &Robot,
    wheelie: Option<&WheelieParams>,
    envelope: &TurnEnvelope,
) -> Result<Vec<String>, Diagnostics> {
    let mut lines = Vec::new();
    let mut diags = Diagnostics::new();
    let envelope = TurnEnvelope {
        steer_max_rad: robot.limits.phi_max_deg.to_radians(),
        ..*envelope
    };
    for mode in &checked.modes {
        let BehaviourSpec::Wheelie {
            phase: WheeliePhase::Turn,
            angle_rad,
            turn,
            speed_m_s,
            ..
        } = mode.spec
        else {
            continue;
        };
        let Some(file) = checked.files.get(mode.loc.file) else {
            continue;
        };
        let at = |message: String| Diagnostic::at(file, mode.loc.span.clone(), message);
        let Some(wheelie) = wheelie else {
            diags.push(at(format!(
                "wheelie turn `{}`: the robot `{}` has no wheelie section \
                 (`{}-wheelie.ron` beside the robot file)",
                mode.name, robot.name, robot.name
            )));
            continue;
        };
        let model = WheelieModel::new(&ModelParams::from_robot(robot), wheelie);
        let f_r_max = robot.limits.f_r_max.min(wheelie.rear_force_max_n);
        match check_wheelie_turn_in(&model, &envelope, f_r_max, angle_rad, speed_m_s) {
            Ok(fp) => lines.push(format!(
                "{}: wheelie turn of {:.0}° {} at {} m/s sweeps a disc of {:.2} m about the \
                 rear contact (a riding U-turn at that speed needs a circle of {:.2} m); the \
                 lift-off needs {:.0} N of the rear wheel's {:.0} N",
                mode.name,
                angle_rad.to_degrees(),
                match turn {
                    Turn::Left => "left",
                    Turn::Right => "right",
                },
                speed_m_s,
                fp.radius_m,
                fp.turning_circle_radius_m,
                lift_off_force(&model),
                f_r_max
            )),
            Err(why) => diags.push(at(format!("wheelie turn `{}`: {why}", mode.name))),
        }
    }
    if diags.is_empty() {
        Ok(lines)
    } else {
        Err(diags)
    }
}

/// Run the command.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    match load_checked(&args.mission, args.robot.as_deref(), args.gains.as_deref()) {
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
            for line in &v.wheelie_turns {
                println!("  {line}");
            }
            Ok(ExitCode::SUCCESS)
        }
        Err(code) => Ok(code),
    }
}
