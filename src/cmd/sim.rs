//! `draisine sim`: dry-run a mission on the built-in simulator of the thesis robot.
//!
//! Wiring only: the mission is loaded, checked and compiled by the engine ([`super::setup`]),
//! the plant is the dry run's [`SimPlant`] ([`dry_run::plant`]: full model (2.26), sensors,
//! the mission's scenario of disturbances and faults, all drawn from `--seed`, observations
//! through the same state estimator the robot uses; with the robot's wheelie section, the
//! wheelie plant while a wheelie runs), and the engine's runner runs the loop.
//! Exit 0 when the mission completes or ends in the safe stop it declares as expected.

use std::path::PathBuf;
use std::process::ExitCode;

use draisine::dry_run;
use draisine::inputs::Overrides;
use draisine_engine::runner::{self, RunConfig, Summary};
use draisine_sim::{ModelParams, SimPlant};

use super::progress::Progress;
use super::setup;

/// Arguments of `draisine sim`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The mission file (.ron).
    pub mission: PathBuf,
    /// Use this robot file instead of the one the mission names.
    #[arg(long, value_name = "FILE")]
    pub robot: Option<PathBuf>,
    /// Gain table (default: `<robot name>-gains.ron` beside the robot file).
    #[arg(long, value_name = "FILE")]
    pub gains: Option<PathBuf>,
    /// Seed of the sensor noise and the scenario's random disturbances.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Write the MCAP log of the run here (Foxglove opens it; `draisine review` reads it).
    #[arg(long, value_name = "FILE.mcap")]
    pub log: Option<PathBuf>,
    /// How the run is logged and its progress shown.
    #[command(flatten)]
    pub record: setup::RecordArgs,
    /// Write the outcome summary as JSON.
    #[arg(long, value_name = "FILE")]
    pub summary_json: Option<PathBuf>,
    /// Abort the run after this much simulated time, s.
    #[arg(long, default_value_t = super::setup::DEFAULT_MAX_TIME_S, value_name = "S",
          value_parser = super::setup::parse_max_time)]
    pub max_time: f64,
    /// Accept wheelie turns the tested envelope leaves out (angles between the hop and the
    /// U-turn), up to what passes on the bare wheelie plant (180°), to work on the turn
    /// (docs/wheelie.md §5.1). A dry run only:
    /// `validate` and `run` never accept them.
    #[arg(long)]
    pub untested_wheelie: bool,
}

/// Run the command.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    // Every option is checked before a file is opened.
    args.record.log_options()?;
    let overrides = Overrides {
        robot: args.robot.clone(),
        gains: args.gains.clone(),
        untested_wheelie: args.untested_wheelie,
    };
    let mut prepared = match setup::prepare(&args.mission, &overrides) {
        Ok(p) => p?,
        Err(code) => return Ok(code),
    };
    let bus_faults = prepared
        .inputs
        .checked
        .scenario
        .items
        .iter()
        .filter(|i| i.is_bus_fault())
        .count();
    if bus_faults > 0 {
        eprintln!(
            "note: the mission's {bus_faults} bus/node fault(s) are ignored: the simulator has \
             no CAN bus (`draisine run MISSION --emulate --arm` applies them)"
        );
    }
    let mut plant = dry_run::plant(
        &prepared.inputs.robot,
        &prepared.inputs.gains,
        &prepared.inputs.checked.scenario,
        args.seed,
        ModelParams::from_robot(&prepared.inputs.robot),
        prepared.inputs.wheelie.as_ref(),
    );
    // The run's wall time counts opening and closing its log (the file, its metadata, the
    // writer's start; the last chunks and the summary section).
    let wall = std::time::Instant::now();
    let mut log = match &args.log {
        Some(path) => {
            Some(prepared.open_log(path, &args.mission, args.seed, "sim", &args.record)?)
        }
        None => None,
    };
    let config = RunConfig {
        max_time_s: args.max_time,
    };
    let truth = |p: &SimPlant| Some(p.truth());
    let mut summary: Summary = {
        let mut recorder = Progress::new(
            log.as_mut(),
            config.max_time_s,
            args.record.quiet,
            args.record.progress_trace,
        );
        let summary = runner::run(
            &mut prepared.runtime,
            &mut plant,
            &truth,
            &mut recorder,
            &config,
        );
        recorder.finish();
        summary
    };
    if let Some(log) = log.as_mut() {
        // Closed here to be timed; `finish_run` then collects what the writer says.
        log.close(&setup::run_end(&summary));
    }
    summary.wall_time_s = Some(wall.elapsed().as_secs_f64());
    setup::finish_run(
        &summary,
        log.zip(args.log.as_deref()),
        args.summary_json.as_deref(),
    )
}
