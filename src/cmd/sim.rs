//! `draisine sim`: dry-run a mission on the built-in simulator of the thesis robot.
//!
//! Wiring only: the mission is loaded, checked and compiled by the engine ([`super::setup`]),
//! the plant is `draisine-sim`'s [`SimPlant`] (full model (2.26), sensors, the mission's
//! scenario of disturbances and faults, all drawn from `--seed`), its observations come
//! through the same state estimator the robot uses, and the engine's runner runs the loop.
//! Exit 0 when the mission completes or ends in the safe stop it declares as expected.

use std::path::PathBuf;
use std::process::ExitCode;

use draisine_behaviours::estimator::StateEstimator;
use draisine_engine::log::{NullRecorder, Recorder};
use draisine_engine::runner::{self, RunConfig, Summary};
use draisine_sim::{Configuration, ObservationSource, SimOptions, SimPlant};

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
    /// Write every N-th tick's numeric channels to the log (1: the full control rate).
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub decimation: u32,
    /// Write the outcome summary as JSON.
    #[arg(long, value_name = "FILE")]
    pub summary_json: Option<PathBuf>,
    /// Abort the run after this much simulated time, s.
    #[arg(long, default_value_t = 600.0, value_name = "S")]
    pub max_time: f64,
}

/// Run the command.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    let mut prepared =
        match setup::prepare(&args.mission, args.robot.as_deref(), args.gains.as_deref()) {
            Ok(p) => p?,
            Err(code) => return Ok(code),
        };
    let bus_faults = prepared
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
    let estimator = StateEstimator::new(prepared.robot.params.b.value, &prepared.gains.estimator);
    let options = SimOptions {
        seed: args.seed,
        configuration: Configuration::Full(Default::default()),
        ..SimOptions::default()
    };
    let mut plant = SimPlant::new(
        &prepared.robot,
        &prepared.checked.scenario,
        options,
        ObservationSource::Estimator(Box::new(estimator)),
    );
    let mut log = match &args.log {
        Some(path) => {
            Some(prepared.open_log(path, &args.mission, args.seed, "sim", args.decimation)?)
        }
        None => None,
    };
    let config = RunConfig {
        max_time_s: args.max_time,
    };
    let wall = std::time::Instant::now();
    let truth = |p: &SimPlant| Some(p.truth());
    let mut summary: Summary = {
        let recorder: &mut dyn Recorder = match log.as_mut() {
            Some(l) => l,
            None => &mut NullRecorder,
        };
        runner::run(&mut prepared.runtime, &mut plant, &truth, recorder, &config)
    };
    summary.wall_time_s = wall.elapsed().as_secs_f64();
    setup::finish_run(
        &summary,
        log.zip(args.log.as_deref()),
        args.summary_json.as_deref(),
    )
}
