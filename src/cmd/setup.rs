//! What `sim` and `run` share: the mission's [`Inputs`] (loaded and checked once, by
//! [`super::validate::load`]), the runtime built from them, and the log of the run. A
//! mission that fails a check never reaches a plant.

use std::path::Path;

use std::process::ExitCode;

use draisine::inputs::{Inputs, Overrides};
use draisine_engine::mission::spec::BehaviourSpec;
use draisine_engine::runner::Summary;
use draisine_engine::runtime::Runtime;
use draisine_log::{BicycleGeometry, LogCompression, LogOptions, McapRecorder, RunEnd, RunInfo};
use miette::{IntoDiagnostic, WrapErr};

/// A mission ready to run: its inputs, with its runtime.
pub struct Prepared {
    /// The mission, its robot, gains and registry, checked.
    pub inputs: Inputs,
    /// The runtime, at its initial mode.
    pub runtime: Runtime,
}

/// Load and check `mission` with `overrides` and build its runtime. A mission that fails
/// its checks has its diagnostics printed and gives `Err(exit code)`.
pub fn prepare(
    mission: &Path,
    overrides: &Overrides,
) -> Result<miette::Result<Prepared>, ExitCode> {
    let inputs = super::validate::load(mission, overrides)?;
    Ok(inputs
        .runtime()
        .into_diagnostic()
        .map(|runtime| Prepared { inputs, runtime }))
}

/// The default bound on a dry run's simulated time, s (`sim --max-time`, `sweep
/// --max-time`): the longest example, the narrow alley, takes 564-863 s (its wheelie turn
/// about 9-14 minutes), so 1800 s; a run that passes it is aborted.
pub const DEFAULT_MAX_TIME_S: f64 = 1800.0;

/// `--max-time`: a finite simulated time above 0 s. A NaN bound never ends a run (no time
/// compares above it), an infinite one only at the fall or the mission's end, and 0 or
/// less aborts it at its first tick.
pub fn parse_max_time(s: &str) -> Result<f64, String> {
    finite_above_zero(s, "time", "seconds", "s")
}

/// A finite number above 0 (a `what` in `unit`, written `unit_name` in the message).
fn finite_above_zero(s: &str, what: &str, unit_name: &str, unit: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(_) => Err(format!("expected a finite {what} above 0 {unit}")),
        Err(_) => Err(format!("`{s}` is not a number of {unit_name}")),
    }
}

/// Most worker threads per core `--jobs` accepts: a dry run is CPU-bound, so more threads
/// than cores gain nothing, and 4 per core leaves room for a machine shared with others;
/// far more (100000) only spend minutes starting threads.
pub const MAX_JOBS_PER_CORE: usize = 4;

/// `--jobs`: 0 (one per core) up to [`MAX_JOBS_PER_CORE`] times this machine's
/// parallelism.
pub fn parse_jobs(s: &str) -> Result<usize, String> {
    let v: usize = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number of threads"))?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let max = cores * MAX_JOBS_PER_CORE;
    if v <= max {
        Ok(v)
    } else {
        Err(format!(
            "{v} threads: at most {max} ({MAX_JOBS_PER_CORE} per core on this machine's \
             {cores}; 0 gives one per core)"
        ))
    }
}

/// How `sim` and `run` record a run in their log and show its progress.
#[derive(Debug, Clone, clap::Args)]
pub struct RecordArgs {
    /// Write every N-th tick's numeric channels to the log (1: the full control rate).
    #[arg(long, default_value_t = 1, value_name = "N",
          value_parser = clap::value_parser!(u32).range(1..))]
    pub decimation: u32,
    /// Rate of the frame transforms that move the 3D view's bicycle in the log, Hz (a
    /// display needs 30 to 50; the numeric channels keep the full rate).
    #[arg(long, default_value_t = 50.0, value_name = "HZ", value_parser = parse_rate)]
    pub scene_rate: f64,
    /// Chunk compression of the log: lz4 (fast), zstd (about 15 % smaller, slower) or none.
    #[arg(long, default_value = "lz4", value_name = "KIND",
          value_parser = clap::builder::PossibleValuesParser::new(["lz4", "zstd", "none"]))]
    pub log_compression: String,
    /// No progress bar (it is shown only when stderr is a terminal, for runs longer than
    /// a few seconds).
    #[arg(long, short = 'q')]
    pub quiet: bool,
    /// For tests: print a line to stderr each time a chunk of the log is handed to its
    /// writer (the time of its last tick), so a test that kills the run knows
    /// how far it had got.
    #[arg(long, hide = true)]
    pub progress_trace: bool,
}

/// `--scene-rate`: a finite rate above 0 Hz.
fn parse_rate(s: &str) -> Result<f64, String> {
    finite_above_zero(s, "rate", "Hz", "Hz")
}

impl RecordArgs {
    /// The log options these arguments ask for, checked: a command calls this before it
    /// opens any file, so that a bad option leaves an earlier log as it was.
    pub fn log_options(&self) -> miette::Result<LogOptions> {
        let compression = LogCompression::from_name(&self.log_compression).ok_or_else(|| {
            miette::miette!(
                "--log-compression {}: expected lz4, zstd or none",
                self.log_compression
            )
        })?;
        let options = LogOptions {
            decimation: self.decimation,
            scene_rate_hz: self.scene_rate,
            compression,
            ..LogOptions::default()
        };
        options.check().into_diagnostic()?;
        Ok(options)
    }
}

/// Spacing of the planned path's points in a log, m.
const PLANNED_PATH_STEP_M: f64 = 0.25;

impl Prepared {
    /// The planned path of the rear contact: every tracked segment, in mission order,
    /// sampled every 0.25 m.
    pub fn planned_path(&self) -> Vec<[f64; 2]> {
        let a = self.runtime.automaton();
        let mut points = Vec::new();
        for n in a.graph.node_indices() {
            if let BehaviourSpec::Track { path, .. } = &a.graph[n].spec {
                let len = path.length();
                let steps = (len / PLANNED_PATH_STEP_M).ceil().max(1.0) as usize;
                for i in 0..=steps {
                    let p = path.at(len * i as f64 / steps as f64);
                    points.push([p.x, p.y]);
                }
            }
        }
        points
    }

    /// What a log must carry to re-run this mission.
    ///
    /// The robot file is read again for its text (the loader keeps only the parsed robot):
    /// a log must not carry an empty robot attachment, so a failed read is an error.
    pub fn run_info(&self, mission: &Path, seed: u64, plant: &str) -> miette::Result<RunInfo> {
        let inputs = &self.inputs;
        let robot_source = std::fs::read_to_string(&inputs.robot_path)
            .into_diagnostic()
            .wrap_err_with(|| {
                format!(
                    "reading the robot file {} for the log",
                    inputs.robot_path.display()
                )
            })?;
        Ok(RunInfo {
            mission_name: self.runtime.automaton().name.clone(),
            mission_path: mission.display().to_string(),
            mission_source: inputs
                .loaded
                .files
                .first()
                .map(|f| f.text().to_string())
                .unwrap_or_default(),
            robot_name: inputs.robot.name.clone(),
            robot_path: inputs.robot_path.display().to_string(),
            robot_source,
            seed,
            control_rate_hz: inputs.robot.control_rate_hz,
            plant: plant.to_string(),
            command_line: std::env::args().collect::<Vec<_>>().join(" "),
            planned_path: self.planned_path(),
            geometry: BicycleGeometry {
                wheelbase_m: inputs.robot.params.b.value,
                wheel_radius_m: inputs.robot.sensors.encoders.wheel_radius_m,
                balancer_joint_height_m: inputs.robot.params.l.value,
                balancer_arm_m: inputs.robot.params.h_b.value,
            },
            warnings: inputs.warnings.clone(),
        })
    }

    /// Open the MCAP log at `path` for this run, and wait until its start (metadata,
    /// attachments) is written: a log that cannot be written stops the run before its
    /// first tick.
    pub fn open_log(
        &self,
        path: &Path,
        mission: &Path,
        seed: u64,
        plant: &str,
        record: &RecordArgs,
    ) -> miette::Result<McapRecorder> {
        let options = record.log_options()?;
        let mut log = McapRecorder::create(path, &self.run_info(mission, seed, plant)?, options)
            .into_diagnostic()
            .wrap_err_with(|| format!("creating the log {}", path.display()))?;
        log.wait_started().into_diagnostic().wrap_err_with(|| {
            format!("starting the log {}: the run did not start", path.display())
        })?;
        Ok(log)
    }
}

/// End a run: close its log (if any) with the outcome, print the summary, write it as
/// JSON on request, and give the exit code (0 when the mission ended as it declares).
///
/// The `draisine.end` record of a run that ended as `summary` says.
pub fn run_end(summary: &Summary) -> RunEnd {
    RunEnd {
        outcome: summary.outcome.name().to_string(),
        reason: summary
            .events
            .last()
            .map(|e| format!("{}: {}", e.kind, e.detail))
            .unwrap_or_default(),
        expected: summary.expected,
        // Not recorded (NaN is left out of the end record): the log stays the same bit
        // for bit, and a review does not print a wall time of zero.
        wall_time_s: f64::NAN,
    }
}

/// The log's end record carries no wall time, so the same mission, robot and seed give
/// the same log bit for bit; the printed and JSON summaries carry it.
///
/// A log that could not be written (a full disk) does not hide the run: the summary is
/// printed and written, then the log's error is returned (a non-zero exit).
pub fn finish_run(
    summary: &Summary,
    log: Option<(McapRecorder, &Path)>,
    summary_json: Option<&Path>,
) -> miette::Result<ExitCode> {
    let mut log_error = None;
    if let Some((log, path)) = log {
        let stats = log
            .finish(&run_end(summary))
            .into_diagnostic()
            .wrap_err_with(|| format!("finishing the log {}", path.display()));
        let stats = match stats {
            Ok(stats) => stats,
            Err(e) => {
                log_error = Some(e);
                Default::default()
            }
        };
        if stats.dropped_batches > 0 {
            // Only on the robot: the disk could not keep up and the control loop did not
            // wait for it (the log has gaps; its `draisine.end` record counts them).
            eprintln!(
                "warning: the log {} lost {} batches ({} ticks): the disk did not keep up",
                path.display(),
                stats.dropped_batches,
                stats.dropped_ticks
            );
        }
    }
    print!("{}", summary.to_text());
    if let Some(path) = summary_json {
        let text = serde_json::to_string_pretty(summary).into_diagnostic()?;
        std::fs::write(path, text + "\n")
            .into_diagnostic()
            .wrap_err_with(|| format!("writing {}", path.display()))?;
    }
    if let Some(e) = log_error {
        return Err(e);
    }
    Ok(if summary.expected {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
