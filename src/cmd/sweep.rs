//! `draisine sweep`: Monte Carlo dry runs of a mission, and `draisine sweep merge` of the
//! shard results of one sweep run on many machines.
//!
//! Run `i` of a sweep with seed `S` draws its own seed and the robot's parameters from
//! `(S, i)` alone ([`sweep::draw_run`]), so the table does not depend on `--jobs`, on
//! `--shard`, or on the order runs finish in, and any run is re-run alone, bit for bit,
//! with `--only i` (its log written with `--log`). The plant gets the drawn parameters;
//! the controllers stay designed for the nominal robot ([`draisine::dry_run`]).
//!
//! Exit code: 0 when every run was carried out, whatever the runs' outcomes (failed runs
//! are the sweep's findings, in its table), unless `--min-success` asks for a success
//! rate the sweep did not reach (exit 2); 1 when the sweep could not run (a bad mission,
//! variation file or shard, unreadable shard results).

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use draisine::dry_run::DryRun;
use draisine::emulated::Wiring;
use draisine::faults::{self, Campaign, CaseRunner, Target};
use draisine::sweep::{self, RunSpec, Shard, SweepResults, SweepTable, Variation};
use draisine_engine::runner::RunConfig;
use draisine_engine::source::SourceFile;
use draisine_log::{LogOptions, McapRecorder, RunEnd};
use miette::{IntoDiagnostic, WrapErr, miette};

use super::setup::{self, Prepared};

/// Arguments of `draisine sweep`.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    /// Merge shard results instead of running a sweep.
    #[command(subcommand)]
    pub merge: Option<MergeCommand>,
    /// The mission file (.ron).
    #[arg(required = true)]
    pub mission: Option<PathBuf>,
    /// Number of runs in the whole sweep (over all shards).
    #[arg(long, required = true, value_name = "N")]
    pub runs: Option<u64>,
    /// What to vary: `table` (every Table 2.1 parameter over the robot file's ranges),
    /// `none` (the nominal robot), or a RON file listing `(name: "m", min: 40.0, max:
    /// 60.0)` entries. Default: `table`; `none` with `--faults`.
    #[arg(long, value_name = "table|none|FILE")]
    pub vary: Option<String>,
    /// A fault campaign: a RON file of named fault cases (scenario items of the mission
    /// language, see `missions/faults/campaign.ron`); each case is run `--runs N` times
    /// (the same seeds for every case). Exit 2 when a run falls while reported upright,
    /// falls with no failsafe fired before, or ends at the time limit.
    #[arg(long, value_name = "FILE")]
    pub faults: Option<PathBuf>,
    /// Run on the emulated robot (the simulator behind emulated drives on an emulated
    /// bus, as `draisine run --emulate`), where bus and node faults apply.
    #[arg(long)]
    pub emulate: bool,
    /// Print a fault campaign's table in Markdown (as `docs/faults.md` keeps it).
    #[arg(long, requires = "faults", conflicts_with = "json")]
    pub markdown: bool,
    /// Master seed: run `i` draws its seed and parameters from (seed, i).
    #[arg(long, default_value_t = 0, value_name = "S")]
    pub seed: u64,
    /// Worker threads (0: one per core; at most 4 per core).
    #[arg(long, default_value_t = 0, value_name = "J", value_parser = super::setup::parse_jobs)]
    pub jobs: usize,
    /// Run only this shard of the sweep: the runs with `index % n == i`.
    #[arg(long, value_name = "i/n", conflicts_with = "only")]
    pub shard: Option<Shard>,
    /// Run only run `I` of the sweep (to re-run one alone; with `--log` to write its log).
    #[arg(long, value_name = "I")]
    pub only: Option<u64>,
    /// Write the log of the `--only` run here (MCAP).
    #[arg(long, value_name = "FILE.mcap", requires = "only")]
    pub log: Option<PathBuf>,
    /// Re-run the K worst runs after the sweep and write their logs into DIR
    /// (`run-I.mcap`).
    #[arg(long, num_args = 2, value_names = ["K", "DIR"])]
    pub log_worst: Vec<String>,
    /// Write the sweep's results (every run) as JSON, for `draisine sweep merge`.
    #[arg(long, value_name = "FILE.json")]
    pub out: Option<PathBuf>,
    /// Print the result table as JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// How many of the worst runs the table lists.
    #[arg(long, default_value_t = 5, value_name = "K")]
    pub worst: usize,
    /// Exit 2 when fewer than this fraction of the runs succeed (0 to 1).
    #[arg(long, value_name = "RATE")]
    pub min_success: Option<f64>,
    /// Use this robot file instead of the one the mission names (its nominal values are
    /// the controllers' design point; `--vary table` takes its ranges).
    #[arg(long, value_name = "FILE")]
    pub robot: Option<PathBuf>,
    /// Gain table (default: `<robot name>-gains.ron` beside the robot file).
    #[arg(long, value_name = "FILE")]
    pub gains: Option<PathBuf>,
    /// Abort each run after this much simulated time, s.
    #[arg(long, default_value_t = super::setup::DEFAULT_MAX_TIME_S, value_name = "S",
          value_parser = super::setup::parse_max_time)]
    pub max_time: f64,
}

/// `draisine sweep merge`.
#[derive(Debug, clap::Subcommand)]
pub enum MergeCommand {
    /// Merge the `--out` results of the shards of one sweep and print its table.
    Merge(MergeArgs),
}

/// Arguments of `draisine sweep merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// The shard results (`draisine sweep ... --shard i/n --out FILE.json`).
    #[arg(required = true, value_name = "FILE.json")]
    pub parts: Vec<PathBuf>,
    /// Write the merged results here.
    #[arg(long, value_name = "FILE.json")]
    pub out: Option<PathBuf>,
    /// Print the result table as JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// How many of the worst runs the table lists.
    #[arg(long, default_value_t = 5, value_name = "K")]
    pub worst: usize,
    /// Print a fault campaign's table in Markdown.
    #[arg(long, conflicts_with = "json")]
    pub markdown: bool,
}

/// Run the command.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    if let Some(MergeCommand::Merge(m)) = args.merge {
        return merge(m);
    }
    let (Some(mission), Some(runs)) = (args.mission.clone(), args.runs) else {
        return Err(miette!("draisine sweep needs MISSION and --runs N"));
    };
    if runs == 0 {
        return Err(miette!("--runs 0: a sweep needs at least one run"));
    }
    if let Some(rate) = args.min_success
        && !(0.0..=1.0).contains(&rate)
    {
        return Err(miette!(
            "--min-success {rate}: expected a fraction in [0, 1]"
        ));
    }
    let log_worst = match args.log_worst.as_slice() {
        [] => None,
        [k, dir] => Some((
            k.parse::<usize>()
                .map_err(|_| miette!("--log-worst {k} {dir}: K must be a whole number"))?,
            PathBuf::from(dir),
        )),
        _ => return Err(miette!("--log-worst takes K and DIR")),
    };
    let overrides = draisine::inputs::Overrides {
        robot: args.robot.clone(),
        gains: args.gains.clone(),
        untested_wheelie: false,
    };
    let prepared = match setup::prepare(&mission, &overrides) {
        Ok(p) => p?,
        Err(code) => return Ok(code),
    };
    let vary = args.vary.clone().unwrap_or_else(|| {
        if args.faults.is_some() {
            "none"
        } else {
            "table"
        }
        .into()
    });
    let variation = match vary.as_str() {
        "table" => Variation::from_robot(&prepared.inputs.robot),
        "none" => Variation::default(),
        file => match read_located(Path::new(file), |f| {
            Variation::from_file(f, &prepared.inputs.robot)
        }) {
            Some(v) => v,
            None => return Ok(ExitCode::FAILURE),
        },
    };
    let campaign = match &args.faults {
        None => None,
        Some(path) => match read_located(path, |f| Campaign::load(f, &prepared.inputs)) {
            Some(c) => Some(c),
            None => return Ok(ExitCode::FAILURE),
        },
    };
    if !args.emulate
        && let Some(case) = campaign.iter().flat_map(|c| &c.cases).find(|c| c.on_bus)
    {
        return Err(miette!(
            "fault `{}` injects a bus or node fault, which only the emulated robot applies: \
             add --emulate",
            case.name
        ));
    }
    variation.check().into_diagnostic()?;
    let config = RunConfig {
        max_time_s: args.max_time,
    };
    let scenarios: Vec<_> = match &campaign {
        Some(c) => c.cases.iter().map(|c| c.scenario.clone()).collect(),
        None => vec![prepared.inputs.checked.scenario.clone()],
    };
    let cases = u32::try_from(scenarios.len()).map_err(|_| miette!("too many fault cases"))?;
    let total = runs
        .checked_mul(u64::from(cases))
        .ok_or_else(|| miette!("--runs {runs} × {cases} fault cases: too many runs"))?;
    let target = if args.emulate {
        Target::Emulated {
            inputs: &prepared.inputs,
            wiring: Wiring::of(&prepared.inputs).map_err(|e| miette!(e))?,
            config,
        }
    } else {
        Target::Sim(Box::new(DryRun::new(&prepared.inputs, config)))
    };
    let runner = CaseRunner { target, scenarios };
    let rerun = Rerun::new(&args, &mission, runs);
    let shard = args.shard.unwrap_or(Shard::ALL);
    let specs = match args.only {
        Some(i) if i >= total => {
            return Err(miette!(
                "--only {i}: the sweep has runs 0 to {} (--runs {runs}{})",
                total.saturating_sub(1),
                if campaign.is_some() {
                    format!(" for each of {cases} fault cases")
                } else {
                    String::new()
                }
            ));
        }
        Some(i) if campaign.is_some() => vec![sweep::draw_case_run(&variation, args.seed, runs, i)],
        Some(i) => vec![sweep::draw_run(&variation, args.seed, i)],
        None if campaign.is_some() => sweep::plan_cases(&variation, args.seed, runs, cases, shard),
        None => sweep::plan(&variation, args.seed, runs, shard),
    };
    let plant_kind = if args.emulate {
        "emulated robot"
    } else {
        "sim"
    };
    let wall = std::time::Instant::now();
    let records = if let (Some(path), [spec]) = (&args.log, specs.as_slice()) {
        let result = logged_run(&runner, &prepared, &mission, spec, path, &rerun, plant_kind)?;
        eprintln!("log written: {}", path.display());
        vec![sweep::RunRecord {
            spec: spec.clone(),
            result,
        }]
    } else {
        let bar = progress_bar(specs.len() as u64);
        let records =
            sweep::execute(&runner, &specs, args.jobs, &|| bar.inc(1)).map_err(|e| miette!(e))?;
        bar.finish_and_clear();
        records
    };
    let wall_s = wall.elapsed().as_secs_f64();
    let results = SweepResults {
        mission: prepared.inputs.checked.automaton.name.clone(),
        master_seed: args.seed,
        runs: total,
        variation,
        shards: vec![shard],
        records,
        rerun: rerun.base.clone(),
        modes: prepared.runtime.mode_names().to_vec(),
        faults: campaign.as_ref().map_or_else(Vec::new, Campaign::names),
        plant: plant_kind.into(),
        fall_angle_deg: Some(prepared.inputs.limits.fall_roll_rad.to_degrees()),
    };
    if let Some(path) = &args.out {
        write_json(path, &results)?;
    }
    let listed = args.worst.max(log_worst.as_ref().map_or(0, |(k, _)| *k));
    let table = sweep::table(&results, listed);
    let campaign_ok = if campaign.is_some() {
        print_fault_table(&results, args.json, args.markdown)?
    } else {
        print_table(&table, args.worst, args.json, &|s| rerun.command(s, None))?;
        true
    };
    if !args.json && !args.markdown {
        let n = results.records.len();
        stdout(&format!(
            "{n} run{} in {wall_s:.2} s wall ({:.2} runs/s)\n",
            if n == 1 { "" } else { "s" },
            n as f64 / wall_s.max(1e-9)
        ))?;
    }
    if let Some((k, dir)) = log_worst {
        std::fs::create_dir_all(&dir)
            .into_diagnostic()
            .wrap_err_with(|| format!("creating {}", dir.display()))?;
        for r in table.worst.iter().take(k) {
            let path = dir.join(format!("run-{}.mcap", r.spec.index));
            let again = logged_run(
                &runner, &prepared, &mission, &r.spec, &path, &rerun, plant_kind,
            )?;
            if again != r.result {
                return Err(miette!(
                    "run {} gave another result when re-run for its log: the dry run is not deterministic (a bug)",
                    r.spec.index
                ));
            }
            eprintln!("log of run {} written: {}", r.spec.index, path.display());
        }
    }
    Ok(match args.min_success {
        _ if !campaign_ok => {
            eprintln!("the fault campaign broke a rule (listed under the table)");
            ExitCode::from(2)
        }
        Some(rate) if table.success_rate < rate => {
            eprintln!(
                "success rate {:.1} % is below --min-success {:.1} %",
                100.0 * table.success_rate,
                100.0 * rate
            );
            ExitCode::from(2)
        }
        _ => ExitCode::SUCCESS,
    })
}

/// Read the file at `path` and parse it with `parse`; `None` once the problems, located
/// in the file, have been reported.
fn read_located<T>(
    path: &Path,
    parse: impl FnOnce(&SourceFile) -> Result<T, draisine_engine::source::Diagnostics>,
) -> Option<T> {
    let loaded = SourceFile::read(path)
        .map_err(|d| std::iter::once(d).collect())
        .and_then(|file| parse(&file));
    match loaded {
        Ok(v) => Some(v),
        Err(diags) => {
            super::validate::report(&diags);
            None
        }
    }
}

/// Run one spec with its log written at `path`; the log names the command that re-runs it.
fn logged_run(
    runner: &CaseRunner<'_>,
    prepared: &Prepared,
    mission: &Path,
    spec: &RunSpec,
    path: &Path,
    rerun: &Rerun,
    plant_kind: &str,
) -> miette::Result<sweep::RunResult> {
    let mut info = prepared.run_info(mission, spec.seed, plant_kind)?;
    info.command_line = rerun.command(spec, Some(path));
    let mut log = McapRecorder::create(path, &info, LogOptions::default())
        .into_diagnostic()
        .wrap_err_with(|| format!("creating the log {}", path.display()))?;
    let result = runner.run_spec(spec, &mut log);
    let end = RunEnd {
        outcome: result.outcome.clone(),
        reason: result.cause.clone(),
        expected: result.success,
        // Not recorded, as in `sim` (see `setup::finish_run`).
        wall_time_s: f64::NAN,
    };
    log.finish(&end)
        .into_diagnostic()
        .wrap_err_with(|| format!("finishing the log {}", path.display()))?;
    Ok(result)
}

/// The command line that re-runs one run of this sweep alone.
struct Rerun {
    base: String,
}

impl Rerun {
    fn new(args: &Args, mission: &Path, runs: u64) -> Rerun {
        let mut base = format!(
            "draisine sweep {} --runs {runs} --seed {}",
            quote(&mission.display().to_string()),
            args.seed
        );
        if let Some(v) = &args.vary {
            base += &format!(" --vary {}", quote(v));
        }
        if let Some(f) = &args.faults {
            base += &format!(" --faults {}", quote(&f.display().to_string()));
        }
        if args.emulate {
            base += " --emulate";
        }
        if let Some(r) = &args.robot {
            base += &format!(" --robot {}", quote(&r.display().to_string()));
        }
        if let Some(g) = &args.gains {
            base += &format!(" --gains {}", quote(&g.display().to_string()));
        }
        if args.max_time != super::setup::DEFAULT_MAX_TIME_S {
            base += &format!(" --max-time {}", args.max_time);
        }
        Rerun { base }
    }

    fn command(&self, spec: &RunSpec, log: Option<&Path>) -> String {
        let log = log.map_or_else(
            || format!("run-{}.mcap", spec.index),
            |p| p.display().to_string(),
        );
        format!("{} --only {} --log {}", self.base, spec.index, quote(&log))
    }
}

/// Quote a word for a POSIX shell when it needs it.
fn quote(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:,+@%".contains(c));
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// A progress bar with ETA on stderr when it is a terminal; hidden otherwise.
fn progress_bar(len: u64) -> indicatif::ProgressBar {
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} runs ({per_sec}, ETA {eta})",
    ) {
        bar.set_style(style);
    }
    bar
}

fn print_table(
    table: &SweepTable,
    worst: usize,
    json: bool,
    rerun: &dyn Fn(&RunSpec) -> String,
) -> miette::Result<()> {
    let mut shown = table.clone();
    shown.worst.truncate(worst);
    if json {
        stdout(&(serde_json::to_string_pretty(&shown).into_diagnostic()? + "\n"))
    } else {
        stdout(&shown.to_text(rerun))
    }
}

/// Print a fault campaign's table (text, Markdown or JSON); true when no run broke the
/// campaign's rules.
fn print_fault_table(results: &SweepResults, json: bool, markdown: bool) -> miette::Result<bool> {
    let table = faults::table(results);
    if json {
        stdout(&(serde_json::to_string_pretty(&table).into_diagnostic()? + "\n"))?;
    } else if markdown {
        stdout(&table.to_markdown())?;
    } else {
        stdout(&table.to_text())?;
    }
    Ok(table.checks.pass())
}

/// Print to stdout; a reader that went away (`| head`) ends the output, not the sweep.
fn stdout(text: &str) -> miette::Result<()> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(e).into_diagnostic().wrap_err("writing the table")
        }
        _ => Ok(()),
    }
}

fn write_json(path: &Path, results: &SweepResults) -> miette::Result<()> {
    let text = serde_json::to_string_pretty(results).into_diagnostic()?;
    std::fs::write(path, text + "\n")
        .into_diagnostic()
        .wrap_err_with(|| format!("writing {}", path.display()))
}

fn merge(args: MergeArgs) -> miette::Result<ExitCode> {
    let mut parts = Vec::with_capacity(args.parts.len());
    for path in &args.parts {
        let text = std::fs::read_to_string(path)
            .into_diagnostic()
            .wrap_err_with(|| format!("reading {}", path.display()))?;
        let part: SweepResults = serde_json::from_str(&text)
            .into_diagnostic()
            .wrap_err_with(|| format!("{}: not the results of a sweep", path.display()))?;
        parts.push(part);
    }
    let merged = sweep::merge(parts).into_diagnostic()?;
    if !merged.is_complete() {
        eprintln!(
            "warning: the merged shards hold {} of the sweep's {} runs (shards {})",
            merged.records.len(),
            merged.runs,
            merged
                .shards
                .iter()
                .map(|s| format!("{}/{}", s.index, s.count))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if let Some(path) = &args.out {
        write_json(path, &merged)?;
    }
    if !merged.faults.is_empty() {
        let ok = print_fault_table(&merged, args.json, args.markdown)?;
        return Ok(if ok {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(2)
        });
    }
    let table = sweep::table(&merged, args.worst);
    let base = merged.rerun.clone();
    print_table(&table, args.worst, args.json, &|s| {
        format!("{base} --only {} --log run-{}.mcap", s.index, s.index)
    })?;
    Ok(ExitCode::SUCCESS)
}
