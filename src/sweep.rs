//! Monte Carlo dry runs: what a sweep varies ([`Variation`]: Table 2.1's ranges from the
//! robot file, or a variation file), the runs of a sweep (seeds and parameters drawn over
//! their ranges), their execution in parallel behind a [`SweepRunner`] (the CLI's is
//! `draisine::dry_run::DryRun`), per-segment statistics of a run ([`SegmentRecorder`]),
//! sharding over machines, merging shard results, and the result table.
//!
//! Reproducibility: run `i` of a sweep with master seed `S` draws its seed and parameters
//! from a ChaCha8 generator seeded with `S` on stream `i`, so a run's draw depends only on
//! `(S, i)`: not on the number of jobs, the shard, or the order the runs finish in. Shard
//! `k/n` holds the runs with `i % n == k`; merging all `n` shards gives back exactly the
//! records of the unsharded sweep, and the table is computed from records sorted by `i`.

use std::collections::BTreeMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use draisine_engine::record::{Recorder, TickRecord};
use draisine_engine::source::{self, Diagnostic, Diagnostics, SourceFile};
use draisine_sim::robot::{Params, Range, Robot};

/// One parameter drawn in a sweep, uniformly in `[min, max]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParameterRange {
    /// The parameter's name, as the robot file spells it (`"m"`, `"h_b"`, `"eta_deg"`).
    pub name: String,
    /// Its nominal value.
    pub nominal: f64,
    /// Lower bound.
    pub min: f64,
    /// Upper bound.
    pub max: f64,
}

/// The parameters a sweep varies.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Variation {
    /// The parameters, in the order they are drawn.
    pub parameters: Vec<ParameterRange>,
}

/// A sweep's inputs could not be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SweepError {
    /// A parameter range is empty or not finite.
    #[error("parameter `{name}`: range [{min}, {max}] is not a finite interval with min <= max")]
    BadRange {
        /// The parameter.
        name: String,
        /// Lower bound.
        min: f64,
        /// Upper bound.
        max: f64,
    },
    /// A parameter is named twice.
    #[error("parameter `{0}` is varied twice")]
    Duplicate(String),
    /// A shard was written `i/n` wrongly.
    #[error("shard `{0}`: expected `i/n` with 0 <= i < n (for example `0/4`)")]
    BadShard(String),
    /// Shard results that do not belong to one sweep.
    #[error("cannot merge: {0}")]
    Merge(String),
}

impl Variation {
    /// Check every range.
    pub fn check(&self) -> Result<(), SweepError> {
        let mut seen = std::collections::BTreeSet::new();
        for p in &self.parameters {
            if !(p.min.is_finite() && p.max.is_finite() && p.min <= p.max) {
                return Err(SweepError::BadRange {
                    name: p.name.clone(),
                    min: p.min,
                    max: p.max,
                });
            }
            if !seen.insert(p.name.as_str()) {
                return Err(SweepError::Duplicate(p.name.clone()));
            }
        }
        Ok(())
    }
}

/// One line of a variation file: a parameter and the interval to draw it from.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct VaryEntry {
    name: String,
    min: f64,
    max: f64,
}

impl Variation {
    /// `--vary table`: every Table 2.1 parameter over the adjustable range the robot file
    /// gives it (`Rel(0.3)` is ±30 % of the value).
    pub fn from_robot(robot: &Robot) -> Variation {
        Variation {
            parameters: Params::NAMES
                .iter()
                .filter_map(|&name| {
                    let p = robot.params.get(name)?;
                    let (min, max) = p.bounds();
                    Some(ParameterRange {
                        name: name.to_string(),
                        nominal: p.value,
                        min,
                        max,
                    })
                })
                .collect(),
        }
    }

    /// `--vary FILE`: a RON list of `(name: "m", min: 40.0, max: 60.0)`, drawn in the
    /// order written. Every problem is located in the file: a syntax error, an unknown
    /// field, a name that is not a robot parameter ([`Params::NAMES`]), a parameter
    /// named twice, an empty or reversed interval, or one that leaves the values the
    /// robot file allows (a positive mass, a head angle in (0°, 90°], ...). The interval
    /// need not hold the nominal value (a sweep may study a heavier robot only).
    pub fn from_file(file: &SourceFile, robot: &Robot) -> Result<Variation, Diagnostics> {
        let one = |d: Diagnostic| -> Diagnostics { std::iter::once(d).collect() };
        let document = source::parse_document(file).map_err(one)?;
        let entries: Vec<VaryEntry> = source::from_document(&document, file).map_err(one)?;
        let root = &document.root;
        let at = |path: String| root.find(&path).unwrap_or_else(|| root.head_span());
        let mut diags = Diagnostics::new();
        let mut parameters: Vec<ParameterRange> = Vec::with_capacity(entries.len());
        if entries.is_empty() {
            diags.push(Diagnostic::at(
                file,
                root.head_span(),
                "the variation lists no parameter (write `[(name: \"m\", min: 40.0, max: 60.0)]`)",
            ));
        }
        for (i, e) in entries.iter().enumerate() {
            let Some(p) = robot.params.get(&e.name) else {
                diags.push(Diagnostic::at(
                    file,
                    at(format!("{i}.name")),
                    format!(
                        "`{}` is not a robot parameter (one of: {})",
                        e.name,
                        Params::NAMES.join(", ")
                    ),
                ));
                continue;
            };
            if parameters.iter().any(|q| q.name == e.name) {
                diags.push(Diagnostic::at(
                    file,
                    at(format!("{i}.name")),
                    format!("parameter `{}` is varied twice", e.name),
                ));
                continue;
            }
            if !(e.min.is_finite() && e.max.is_finite() && e.min <= e.max) {
                diags.push(Diagnostic::at(
                    file,
                    at(format!("{i}")),
                    format!(
                        "parameter `{}`: [{}, {}] is not a finite interval with min <= max",
                        e.name, e.min, e.max
                    ),
                ));
                continue;
            }
            // The robot file's own checks say which values are possible: a robot with the
            // interval as its range (and its middle as the value) must pass them.
            let mut probe = robot.clone();
            if let Some(q) = probe.params.get_mut(&e.name) {
                q.value = 0.5 * (e.min + e.max);
                q.range = Range::Abs {
                    min: e.min,
                    max: e.max,
                };
            }
            let prefix = format!("params.{}.", e.name);
            for problem in probe.validate() {
                if problem.path.starts_with(&prefix) {
                    let reason = problem.reason.replace(" the nominal value", " the value");
                    diags.push(Diagnostic::at(
                        file,
                        at(format!("{i}")),
                        format!("parameter `{}`: {reason}", e.name),
                    ));
                }
            }
            parameters.push(ParameterRange {
                name: e.name.clone(),
                nominal: p.value,
                min: e.min,
                max: e.max,
            });
        }
        if diags.is_empty() {
            Ok(Variation { parameters })
        } else {
            Err(diags)
        }
    }
}

/// One run of a sweep: its index, seed and drawn parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    /// Index in the sweep, from 0.
    pub index: u64,
    /// The run's seed (the scenario's random draws and the sensors' noise).
    pub seed: u64,
    /// Parameter values by name.
    pub parameters: BTreeMap<String, f64>,
    /// The fault campaign's case this run injects (its index in
    /// [`SweepResults::faults`]); `None` in a sweep without `--faults`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault: Option<u32>,
}

/// Draw run `index` of the sweep with master seed `master_seed`.
pub fn draw_run(variation: &Variation, master_seed: u64, index: u64) -> RunSpec {
    let mut rng = ChaCha8Rng::seed_from_u64(master_seed);
    rng.set_stream(index);
    let seed = rng.random::<u64>();
    let parameters = variation
        .parameters
        .iter()
        .map(|p| {
            let u: f64 = rng.random();
            (p.name.clone(), p.min + (p.max - p.min) * u)
        })
        .collect();
    RunSpec {
        index,
        seed,
        parameters,
        fault: None,
    }
}

/// Which part of a sweep one machine runs: the runs with `index % count == index_of_shard`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, from 0.
    pub index: u32,
    /// Number of shards.
    pub count: u32,
}

impl std::str::FromStr for Shard {
    type Err = SweepError;
    fn from_str(s: &str) -> Result<Shard, SweepError> {
        let bad = || SweepError::BadShard(s.to_string());
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: u32 = i.trim().parse().map_err(|_| bad())?;
        let count: u32 = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// The whole sweep.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// True when run `index` belongs to this shard.
    pub fn holds(&self, index: u64) -> bool {
        index % u64::from(self.count) == u64::from(self.index)
    }
}

/// The specs of the runs a shard holds, in index order.
pub fn plan(variation: &Variation, master_seed: u64, runs: u64, shard: Shard) -> Vec<RunSpec> {
    (0..runs)
        .filter(|&i| shard.holds(i))
        .map(|i| draw_run(variation, master_seed, i))
        .collect()
}

/// The specs of the runs a shard holds of a fault campaign of `cases` cases with
/// `runs_per_case` runs each, in index order: run `i` injects case `i / runs_per_case` and
/// is drawn as run `i % runs_per_case` of a plain sweep, so every case sees the same seeds
/// and parameters.
pub fn plan_cases(
    variation: &Variation,
    master_seed: u64,
    runs_per_case: u64,
    cases: u32,
    shard: Shard,
) -> Vec<RunSpec> {
    let total = runs_per_case * u64::from(cases);
    (0..total)
        .filter(|&i| shard.holds(i))
        .map(|i| draw_case_run(variation, master_seed, runs_per_case, i))
        .collect()
}

/// Run `index` of a fault campaign with `runs_per_case` runs per case ([`plan_cases`]).
pub fn draw_case_run(
    variation: &Variation,
    master_seed: u64,
    runs_per_case: u64,
    index: u64,
) -> RunSpec {
    let per = runs_per_case.max(1);
    let mut spec = draw_run(variation, master_seed, index % per);
    spec.index = index;
    spec.fault = Some((index / per) as u32);
    spec
}

/// What one path segment (a mode) of a run did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentResult {
    /// The mode's name.
    pub name: String,
    /// Time spent in it, s.
    pub duration_s: f64,
    /// RMS lateral path error in it, m.
    pub path_error_rms_m: f64,
    /// Largest |roll| in it, degrees (the true roll where the plant knows it).
    pub max_abs_roll_deg: f64,
}

/// What one run did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// The run's outcome: `"completed"`, `"failsafe"`, `"aborted"` or `"fell"`.
    pub outcome: String,
    /// The run ended as the mission declares (completed, or the safe stop a mission
    /// that expects it declares).
    pub success: bool,
    /// Why it failed: the name of the first failsafe that fired (`"tilt"`), the invariant
    /// that failed (`"invariant of approach"`), the run's time limit (`"time_limit"`),
    /// else `"plant error"`; empty on success (the summary events' typed `cause`). The table counts failures by `outcome: cause`.
    pub cause: String,
    /// Simulated time, s.
    pub sim_time_s: f64,
    /// Distance travelled, m.
    pub distance_m: f64,
    /// Largest true |roll|, degrees (the run's summary's `max_abs_roll_deg`).
    pub max_abs_roll_deg: f64,
    /// Largest |roll| of the estimate, degrees (absent from records written before it).
    #[serde(default)]
    pub max_abs_roll_est_deg: f64,
    /// RMS lateral path error, m.
    pub path_error_rms_m: f64,
    /// Largest lateral path error, m.
    pub path_error_max_m: f64,
    /// Per segment.
    pub segments: Vec<SegmentResult>,
    /// The first failsafe (or failed invariant) of the run: absent when none fired.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failsafe: Option<FailsafeRecord>,
    /// The run reached the runner's time limit (`--max-time`).
    #[serde(default)]
    pub time_limit: bool,
}

impl RunResult {
    /// The result of a run that could not be set up, with the reason.
    pub fn not_run(cause: String) -> RunResult {
        RunResult {
            outcome: "not run".into(),
            success: false,
            cause,
            sim_time_s: 0.0,
            distance_m: 0.0,
            max_abs_roll_deg: 0.0,
            max_abs_roll_est_deg: 0.0,
            path_error_rms_m: 0.0,
            path_error_max_m: 0.0,
            segments: Vec::new(),
            failsafe: None,
            time_limit: false,
        }
    }
}

/// When and where a run's first failsafe fired, and how far the robot went after it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FailsafeRecord {
    /// Its name (`sensor_stale`; `invariant of approach` for an invariant).
    pub name: String,
    /// Time it fired, s.
    pub t_s: f64,
    /// What fired, as the run's events say it (`sensor_stale: drive -> safe_stop: ...`).
    pub detail: String,
    /// Distance travelled from its firing to the end of the run, m.
    pub stop_distance_m: f64,
}

/// A run and what it did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// What was run.
    pub spec: RunSpec,
    /// What happened.
    pub result: RunResult,
}

/// Folds a run's ticks into per-segment (per-mode) statistics, for [`RunResult::segments`].
///
/// Made before the run with every mode name of the mission, so recording a tick allocates
/// nothing. Time in a mode counts ticks times the tick period; the path error is the
/// lateral error of the ticks whose behaviour tracks a path; roll is the estimate's, as
/// in the run's summary.
#[derive(Debug, Clone)]
pub struct SegmentRecorder {
    dt: f64,
    names: Vec<String>,
    acc: Vec<SegmentAcc>,
    order: Vec<usize>,
    current: usize,
    /// Distance at the first tick a failsafe or invariant fired, m.
    failsafe_distance: Option<f64>,
    last_distance: f64,
}

#[derive(Debug, Clone, Copy, Default)]
struct SegmentAcc {
    ticks: u64,
    tracked: u64,
    sq_sum: f64,
    max_abs_roll: f64,
}

impl SegmentRecorder {
    /// A recorder for a mission with these modes, ticking every `dt` seconds.
    pub fn new(mode_names: &[String], dt: f64) -> SegmentRecorder {
        let n = mode_names.len();
        SegmentRecorder {
            dt,
            names: mode_names.to_vec(),
            acc: vec![SegmentAcc::default(); n],
            order: Vec::with_capacity(n),
            current: usize::MAX,
            failsafe_distance: None,
            last_distance: 0.0,
        }
    }

    /// Distance travelled since the first failsafe or failed invariant, m (`None`: none
    /// fired).
    pub fn stop_distance_m(&self) -> Option<f64> {
        self.failsafe_distance.map(|d| self.last_distance - d)
    }

    /// The segments in the order the run first entered them.
    pub fn finish(self) -> Vec<SegmentResult> {
        self.order
            .iter()
            .map(|&k| {
                let a = &self.acc[k];
                SegmentResult {
                    name: self.names[k].clone(),
                    duration_s: a.ticks as f64 * self.dt,
                    path_error_rms_m: if a.tracked > 0 {
                        (a.sq_sum / a.tracked as f64).sqrt()
                    } else {
                        0.0
                    },
                    max_abs_roll_deg: a.max_abs_roll.to_degrees(),
                }
            })
            .collect()
    }
}

impl Recorder for SegmentRecorder {
    fn record(&mut self, tick: &TickRecord<'_>) {
        if self.names.get(self.current).map(String::as_str) != Some(tick.mode) {
            let Some(k) = self.names.iter().position(|n| n == tick.mode) else {
                return;
            };
            self.current = k;
            if self.acc[k].ticks == 0 && !self.order.contains(&k) {
                self.order.push(k);
            }
        }
        self.last_distance = tick.distance_m;
        if self.failsafe_distance.is_none() && tick.events.iter().any(|e| e.kind.is_failsafe()) {
            self.failsafe_distance = Some(tick.distance_m);
        }
        let a = &mut self.acc[self.current];
        a.ticks += 1;
        // The true roll where the plant knows it, as the run's summary.
        let alpha = tick.truth.as_ref().unwrap_or(&tick.observation).alpha;
        a.max_abs_roll = a.max_abs_roll.max(alpha.abs());
        if tick.status.tracks_path {
            a.tracked += 1;
            a.sq_sum += tick.status.lateral_error_m * tick.status.lateral_error_m;
        }
    }
}

/// Two recorders fed the same ticks (a sweep's segment statistics and a run's log).
#[derive(Debug)]
pub struct Tee<A, B>(pub A, pub B);

impl<A: Recorder, B: Recorder> Recorder for Tee<A, B> {
    fn record(&mut self, tick: &TickRecord<'_>) {
        self.0.record(tick);
        self.1.record(tick);
    }
}

/// Runs one dry run of a sweep. Implementations must be deterministic in the spec.
pub trait SweepRunner: Sync {
    /// Run it. An error that is not the run's own failure (the mission cannot be built
    /// with these parameters) is reported as a failed [`RunResult`] with its cause.
    fn run(&self, spec: &RunSpec) -> RunResult;
}

/// Run the specs on `jobs` threads (0: one per core), calling `progress` after each run
/// finishes (from any thread). The records come back in index order.
pub fn execute<R: SweepRunner>(
    runner: &R,
    specs: &[RunSpec],
    jobs: usize,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<RunRecord>, String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| format!("cannot start {jobs} worker threads: {e}"))?;
    let mut records: Vec<RunRecord> = pool.install(|| {
        specs
            .par_iter()
            .map(|spec| {
                let result = runner.run(spec);
                progress();
                RunRecord {
                    spec: spec.clone(),
                    result,
                }
            })
            .collect()
    });
    records.sort_by_key(|r| r.spec.index);
    Ok(records)
}

/// The results of a sweep or of one shard of it: what `draisine sweep` writes with
/// `--out` and `draisine sweep merge` reads.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepResults {
    /// The mission's name.
    pub mission: String,
    /// The master seed.
    pub master_seed: u64,
    /// Runs in the whole sweep.
    pub runs: u64,
    /// The parameters varied.
    pub variation: Variation,
    /// The shards merged into this result (sorted); `[0/1]` for an unsharded sweep.
    pub shards: Vec<Shard>,
    /// The records, in index order.
    pub records: Vec<RunRecord>,
    /// The command that re-runs one run of the sweep alone, without its run index
    /// (`draisine sweep MISSION --runs N --seed S`; append `--only I --log FILE.mcap`).
    #[serde(default)]
    pub rerun: String,
    /// The mission's modes in mission order (the step sequence, then recovery modes and
    /// the safe stop): the order of the table's segments.
    #[serde(default)]
    pub modes: Vec<String>,
    /// A fault campaign's cases, in order ([`RunSpec::fault`] indexes them); empty for a
    /// sweep without `--faults`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<String>,
    /// The plant the runs were carried out on: `sim` or `emulated robot`.
    #[serde(default = "default_plant")]
    pub plant: String,
    /// The robot's fall angle, degrees (a fault campaign's table checks the verdicts
    /// against it).
    #[serde(default)]
    pub fall_angle_deg: Option<f64>,
}

fn default_plant() -> String {
    "sim".into()
}

impl SweepResults {
    /// True when every run of the sweep is present.
    pub fn is_complete(&self) -> bool {
        self.records.len() as u64 == self.runs
    }
}

/// Merge shard results of one sweep. The shards must agree on mission, seed, run count
/// and variation, and hold no run twice.
pub fn merge(parts: Vec<SweepResults>) -> Result<SweepResults, SweepError> {
    let mut parts = parts.into_iter();
    let mut merged = parts
        .next()
        .ok_or_else(|| SweepError::Merge("no shard results given".into()))?;
    for part in parts {
        let same = part.mission == merged.mission
            && part.master_seed == merged.master_seed
            && part.runs == merged.runs
            && part.variation == merged.variation
            && part.faults == merged.faults
            && part.plant == merged.plant;
        if !same {
            return Err(SweepError::Merge(format!(
                "shard {:?} is from another sweep (mission `{}`, seed {}, {} runs; expected `{}`, seed {}, {} runs, same variation, fault cases and plant)",
                part.shards,
                part.mission,
                part.master_seed,
                part.runs,
                merged.mission,
                merged.master_seed,
                merged.runs
            )));
        }
        merged.shards.extend(part.shards);
        merged.records.extend(part.records);
    }
    merged.shards.sort_by_key(|s| (s.count, s.index));
    merged.records.sort_by_key(|r| r.spec.index);
    if let Some(w) = merged
        .records
        .windows(2)
        .find(|w| w[0].spec.index == w[1].spec.index)
    {
        return Err(SweepError::Merge(format!(
            "run {} appears in two shards",
            w[0].spec.index
        )));
    }
    Ok(merged)
}

/// Statistics of one quantity over runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stats {
    /// Mean.
    pub mean: f64,
    /// 95th percentile (nearest rank).
    pub p95: f64,
    /// Maximum.
    pub max: f64,
}

fn stats(values: &mut [f64]) -> Stats {
    if values.is_empty() {
        return Stats {
            mean: 0.0,
            p95: 0.0,
            max: 0.0,
        };
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    let rank = ((0.95 * n as f64).ceil() as usize).clamp(1, n);
    Stats {
        mean: values.iter().sum::<f64>() / n as f64,
        p95: values[rank - 1],
        max: values[n - 1],
    }
}

/// Per-segment statistics over the runs that reached the segment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentStats {
    /// The segment (mode).
    pub name: String,
    /// Runs that entered it.
    pub runs: u64,
    /// Time in it, s.
    pub duration_s: Stats,
    /// RMS path error in it, m.
    pub path_error_rms_m: Stats,
    /// Largest |roll| in it, degrees.
    pub max_abs_roll_deg: Stats,
}

/// The result table of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepTable {
    /// The mission.
    pub mission: String,
    /// The master seed.
    pub master_seed: u64,
    /// Runs in the table.
    pub runs: u64,
    /// Runs that succeeded.
    pub successes: u64,
    /// `successes / runs`.
    pub success_rate: f64,
    /// Failure causes and how many runs each ended.
    pub failure_causes: BTreeMap<String, u64>,
    /// Per segment, in mission order ([`SweepResults::modes`]).
    pub segments: Vec<SegmentStats>,
    /// The worst runs (failures first, then the largest path error), to re-run alone.
    pub worst: Vec<RunRecord>,
}

/// Build the table of a sweep's results, with the `worst` runs listed.
pub fn table(results: &SweepResults, worst: usize) -> SweepTable {
    let records = &results.records;
    let runs = records.len() as u64;
    let successes = records.iter().filter(|r| r.result.success).count() as u64;
    let mut failure_causes = BTreeMap::new();
    for r in records.iter().filter(|r| !r.result.success) {
        let cause = if r.result.cause.is_empty() {
            r.result.outcome.clone()
        } else {
            format!("{}: {}", r.result.outcome, r.result.cause)
        };
        *failure_causes.entry(cause).or_insert(0) += 1;
    }
    let mut order: Vec<String> = Vec::new();
    let mut per: BTreeMap<String, [Vec<f64>; 3]> = BTreeMap::new();
    for r in records {
        for s in &r.result.segments {
            if !per.contains_key(&s.name) {
                order.push(s.name.clone());
            }
            let e = per.entry(s.name.clone()).or_default();
            e[0].push(s.duration_s);
            e[1].push(s.path_error_rms_m);
            e[2].push(s.max_abs_roll_deg);
        }
    }
    // Mission order; a segment the mission does not list goes last, as first met.
    let rank = |name: &str| {
        results
            .modes
            .iter()
            .position(|m| m == name)
            .unwrap_or(usize::MAX)
    };
    order.sort_by_key(|name| rank(name));
    let segments = order
        .into_iter()
        .map(|name| {
            let [mut d, mut e, mut a] = per.remove(&name).unwrap_or_default();
            SegmentStats {
                runs: d.len() as u64,
                duration_s: stats(&mut d),
                path_error_rms_m: stats(&mut e),
                max_abs_roll_deg: stats(&mut a),
                name,
            }
        })
        .collect();
    let mut ranked: Vec<&RunRecord> = records.iter().collect();
    ranked.sort_by(|a, b| {
        a.result
            .success
            .cmp(&b.result.success)
            .then(
                b.result
                    .path_error_max_m
                    .total_cmp(&a.result.path_error_max_m),
            )
            .then(a.spec.index.cmp(&b.spec.index))
    });
    SweepTable {
        mission: results.mission.clone(),
        master_seed: results.master_seed,
        runs,
        successes,
        success_rate: if runs > 0 {
            successes as f64 / runs as f64
        } else {
            0.0
        },
        failure_causes,
        segments,
        worst: ranked.into_iter().take(worst).cloned().collect(),
    }
}

impl SweepTable {
    /// The table as text for a terminal. `rerun` turns a worst run into the command that
    /// re-runs it alone.
    pub fn to_text(&self, rerun: &dyn Fn(&RunSpec) -> String) -> String {
        let mut s = String::new();
        let mut line = |l: String| {
            s.push_str(&l);
            s.push('\n');
        };
        line(format!(
            "sweep of `{}`, seed {}: {} runs, {} succeeded ({:.1} %)",
            self.mission,
            self.master_seed,
            self.runs,
            self.successes,
            100.0 * self.success_rate
        ));
        if !self.failure_causes.is_empty() {
            line("failure causes".to_string());
            for (cause, n) in &self.failure_causes {
                line(format!("  {n:>6}  {cause}"));
            }
        }
        if !self.segments.is_empty() {
            line(format!(
                "{:<24} {:>6} {:>22} {:>26} {:>22}",
                "segment",
                "runs",
                "time s (mean/p95/max)",
                "path rms m (mean/p95/max)",
                "|roll| deg (mean/p95/max)"
            ));
            for g in &self.segments {
                line(format!(
                    "{:<24} {:>6} {:>6.2}/{:>6.2}/{:>6.2}    {:>6.3}/{:>6.3}/{:>6.3}     {:>6.2}/{:>6.2}/{:>6.2}",
                    g.name,
                    g.runs,
                    g.duration_s.mean,
                    g.duration_s.p95,
                    g.duration_s.max,
                    g.path_error_rms_m.mean,
                    g.path_error_rms_m.p95,
                    g.path_error_rms_m.max,
                    g.max_abs_roll_deg.mean,
                    g.max_abs_roll_deg.p95,
                    g.max_abs_roll_deg.max
                ));
            }
        }
        if !self.worst.is_empty() {
            line("worst runs".to_string());
            for r in &self.worst {
                let params: Vec<String> = r
                    .spec
                    .parameters
                    .iter()
                    .map(|(k, v)| format!("{k}={v:.4}"))
                    .collect();
                let what = if r.result.success {
                    format!(
                        "completed, path error max {:.3} m",
                        r.result.path_error_max_m
                    )
                } else {
                    format!("{}: {}", r.result.outcome, r.result.cause)
                };
                line(format!(
                    "  run {} seed {}  {what}\n    {}\n    re-run: {}",
                    r.spec.index,
                    r.spec.seed,
                    params.join(" "),
                    rerun(&r.spec)
                ));
            }
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn variation() -> Variation {
        Variation {
            parameters: vec![
                ParameterRange {
                    name: "m".into(),
                    nominal: 51.2,
                    min: 51.2 * 0.7,
                    max: 51.2 * 1.3,
                },
                ParameterRange {
                    name: "b".into(),
                    nominal: 1.06,
                    min: 1.06 * 0.8,
                    max: 1.06 * 1.2,
                },
            ],
        }
    }

    /// A runner whose result is a pure function of the spec: failure when the mass is in
    /// the top fifth of its range, path error growing with the wheelbase.
    struct Fake;
    impl SweepRunner for Fake {
        fn run(&self, spec: &RunSpec) -> RunResult {
            let m = spec.parameters["m"];
            let b = spec.parameters["b"];
            let fail = m > 51.2 * (0.7 + 0.6 * 0.8);
            let err = 0.01 * b + (spec.seed % 1000) as f64 * 1e-6;
            RunResult {
                outcome: if fail {
                    "failsafe".into()
                } else {
                    "completed".into()
                },
                success: !fail,
                cause: if fail {
                    "abs(roll) > 8 deg".into()
                } else {
                    String::new()
                },
                sim_time_s: 10.0,
                distance_m: 20.0 * b,
                max_abs_roll_deg: m / 10.0,
                max_abs_roll_est_deg: m / 12.0,
                path_error_rms_m: err,
                path_error_max_m: 2.0 * err,
                segments: vec![
                    SegmentResult {
                        name: "straight".into(),
                        duration_s: 5.0,
                        path_error_rms_m: err,
                        max_abs_roll_deg: m / 20.0,
                    },
                    SegmentResult {
                        name: "arc".into(),
                        duration_s: 5.0 * b,
                        path_error_rms_m: 2.0 * err,
                        max_abs_roll_deg: m / 10.0,
                    },
                ],
                failsafe: None,
                time_limit: false,
            }
        }
    }

    fn sweep(runs: u64, seed: u64, shard: Shard, jobs: usize) -> SweepResults {
        let v = variation();
        let specs = plan(&v, seed, runs, shard);
        let records = execute(&Fake, &specs, jobs, &|| {}).expect("thread pool");
        SweepResults {
            mission: "m1".into(),
            master_seed: seed,
            runs,
            variation: v,
            shards: vec![shard],
            records,
            rerun: format!("draisine sweep m1.ron --runs {runs} --seed {seed}"),
            modes: vec!["straight".into(), "arc".into()],
            faults: Vec::new(),
            plant: "sim".into(),
            fall_angle_deg: None,
        }
    }

    #[test]
    fn draws_stay_in_range_and_depend_only_on_seed_and_index() {
        let v = variation();
        for i in 0..200 {
            let a = draw_run(&v, 7, i);
            assert_eq!(a, draw_run(&v, 7, i));
            for p in &v.parameters {
                let x = a.parameters[&p.name];
                assert!(p.min <= x && x <= p.max, "{} = {x}", p.name);
            }
        }
        assert_ne!(draw_run(&v, 7, 0), draw_run(&v, 8, 0));
        assert_ne!(draw_run(&v, 7, 0).seed, draw_run(&v, 7, 1).seed);
    }

    #[test]
    fn draws_cover_the_range() {
        // 1000 uniform draws: each tenth of the range should get 100 ± a few tens (binomial
        // standard deviation sqrt(1000 · 0.1 · 0.9) ≈ 9.5; 5 sigma is ≈ 47).
        let v = variation();
        let mut bins = [0u32; 10];
        for i in 0..1000 {
            let m = draw_run(&v, 1, i).parameters["m"];
            let u = (m - v.parameters[0].min) / (v.parameters[0].max - v.parameters[0].min);
            bins[((u * 10.0) as usize).min(9)] += 1;
        }
        for b in bins {
            assert!((53..=147).contains(&b), "{bins:?}");
        }
    }

    #[test]
    fn same_seed_same_table_any_number_of_jobs() {
        let a = table(&sweep(64, 42, Shard::ALL, 1), 5);
        let b = table(&sweep(64, 42, Shard::ALL, 2), 5);
        assert_eq!(a, b);
        assert_eq!(
            serde_json::to_string(&a).expect("json"),
            serde_json::to_string(&b).expect("json")
        );
        assert!(
            a.successes > 0 && a.successes < 64,
            "the fake fails about a fifth of the runs"
        );
        assert_eq!(a.runs, 64);
        let c = table(&sweep(64, 43, Shard::ALL, 2), 5);
        assert_ne!(a, c);
    }

    #[test]
    fn shard_merge_equals_the_unsharded_sweep() {
        let whole = sweep(50, 9, Shard::ALL, 2);
        let parts: Vec<SweepResults> = (0..3)
            .map(|k| sweep(50, 9, Shard { index: k, count: 3 }, 1))
            .collect();
        assert!(parts.iter().all(|p| !p.is_complete()));
        let merged = merge(parts).expect("merges");
        assert!(merged.is_complete());
        assert_eq!(merged.records, whole.records);
        assert_eq!(table(&merged, 5), table(&whole, 5));
    }

    #[test]
    fn merge_rejects_overlap_and_foreign_shards() {
        let a = sweep(10, 1, Shard { index: 0, count: 2 }, 1);
        assert!(matches!(
            merge(vec![a.clone(), a.clone()]),
            Err(SweepError::Merge(_))
        ));
        let other = sweep(10, 2, Shard { index: 1, count: 2 }, 1);
        assert!(matches!(merge(vec![a, other]), Err(SweepError::Merge(_))));
    }

    #[test]
    fn shard_parsing() {
        assert_eq!("1/4".parse::<Shard>(), Ok(Shard { index: 1, count: 4 }));
        for bad in ["4/4", "1", "a/b", "0/0", "-1/3"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    #[test]
    fn worst_runs_are_failures_first() {
        let t = table(&sweep(40, 3, Shard::ALL, 1), 40);
        let first_success = t.worst.iter().position(|r| r.result.success).unwrap_or(40);
        assert!(t.worst[first_success..].iter().all(|r| r.result.success));
        assert_eq!(first_success as u64, t.runs - t.successes);
        assert_eq!(t.failure_causes.values().sum::<u64>(), t.runs - t.successes);
    }

    #[test]
    fn segments_are_listed_in_mission_order() {
        let mut r = sweep(8, 3, Shard::ALL, 1);
        let names =
            |t: &SweepTable| -> Vec<String> { t.segments.iter().map(|g| g.name.clone()).collect() };
        assert_eq!(names(&table(&r, 0)), ["straight", "arc"]);
        r.modes = vec!["arc".into(), "straight".into()];
        assert_eq!(names(&table(&r, 0)), ["arc", "straight"]);
        r.modes.clear();
        assert_eq!(names(&table(&r, 0)), ["straight", "arc"], "first met");
    }

    #[test]
    fn percentile_is_nearest_rank() {
        let mut v: Vec<f64> = (1..=100).map(f64::from).collect();
        let s = stats(&mut v);
        assert_eq!((s.mean, s.p95, s.max), (50.5, 95.0, 100.0));
    }

    fn passol() -> Robot {
        draisine_sim::robot::load_str(include_str!("../missions/robots/passol.ron"), "passol.ron")
            .expect("the thesis robot loads")
    }

    #[test]
    fn the_table_variation_is_table_2_1() {
        let v = Variation::from_robot(&passol());
        assert!(v.check().is_ok());
        let names: Vec<&str> = v.parameters.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, Params::NAMES);
        // Table 2.1: m = 51.2 kg ± 30 %, b = 1.06 m ± 20 %, eta = 65 deg ± 20 %.
        let get = |n: &str| v.parameters.iter().find(|p| p.name == n).expect(n);
        let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
        let m = get("m");
        assert!(close(m.nominal, 51.2) && close(m.min, 35.84) && close(m.max, 66.56));
        let b = get("b");
        assert!(close(b.min, 0.848) && close(b.max, 1.272));
        let eta = get("eta_deg");
        assert!(close(eta.min, 52.0) && close(eta.max, 78.0));
    }

    #[test]
    fn variation_files_are_read_and_their_errors_located() {
        let robot = passol();
        let file = SourceFile::new(
            "v.ron",
            "[\n  (name: \"h_b\", min: 0.2, max: 0.3),\n  (name: \"m\", min: 60.0, max: 70.0),\n]",
        );
        let v = Variation::from_file(&file, &robot).expect("valid");
        assert_eq!(v.parameters.len(), 2);
        assert_eq!(v.parameters[1].name, "m");
        assert_eq!(v.parameters[1].nominal, 51.2);
        assert_eq!((v.parameters[1].min, v.parameters[1].max), (60.0, 70.0));

        let bad = SourceFile::new(
            "v.ron",
            "[\n  (name: \"m\", min: 1.0, max: 2.0),\n  (name: \"m\", min: 1.0, max: 2.0),\n  (name: \"q\", min: 1.0, max: 2.0),\n  (name: \"i_b\", min: -1.0, max: 2.0),\n]",
        );
        let diags = Variation::from_file(&bad, &robot).expect_err("invalid");
        let lines: Vec<usize> = diags
            .iter()
            .map(|d| d.line_col().map_or(0, |(l, _)| l))
            .collect();
        assert_eq!(lines, [3, 4, 5], "{diags}");
        let msgs: Vec<&str> = diags.iter().map(|d| d.message()).collect();
        assert!(msgs[0].contains("varied twice"), "{msgs:?}");
        assert!(msgs[1].contains("not a robot parameter"), "{msgs:?}");
        assert!(msgs[2].contains("i_b"), "{msgs:?}");

        let empty = SourceFile::new("v.ron", "[]");
        assert!(Variation::from_file(&empty, &robot).is_err());
        let syntax = SourceFile::new("v.ron", "[(name: \"m\", min: 1.0 max: 2.0)]");
        assert!(Variation::from_file(&syntax, &robot).is_err());
    }

    #[test]
    fn segment_recorder_splits_a_run_by_mode() {
        use draisine_engine::behaviour::{BehaviourStatus, Reference};
        use draisine_engine::plant::{Command, Observation};
        let names = vec!["a".to_string(), "b".to_string(), "c".to_string()];
        let mut rec = SegmentRecorder::new(&names, 0.001);
        // 300 ticks in b at 2 deg roll tracking 0.1 m off, then 100 in a at 1 deg.
        for k in 0..400 {
            let (mode, roll_deg, tracks) = if k < 300 {
                ("b", 2.0, true)
            } else {
                ("a", 1.0, false)
            };
            let tick = TickRecord {
                t_s: k as f64 * 0.001,
                mode,
                observation: Observation {
                    alpha: f64::to_radians(roll_deg),
                    ..Observation::default()
                },
                truth: None,
                reference: Reference::default(),
                command_requested: Command::default(),
                command_applied: Command::default(),
                status: BehaviourStatus {
                    tracks_path: tracks,
                    lateral_error_m: 0.1,
                    ..BehaviourStatus::default()
                },
                distance_m: 0.0,
                truth_track: None,
                events: &[],
            };
            rec.record(&tick);
        }
        let segs = rec.finish();
        assert_eq!(segs.len(), 2);
        assert_eq!(segs[0].name, "b");
        assert!((segs[0].duration_s - 0.3).abs() < 1e-12);
        assert!((segs[0].path_error_rms_m - 0.1).abs() < 1e-12);
        assert!((segs[0].max_abs_roll_deg - 2.0).abs() < 1e-12);
        assert_eq!(segs[1].name, "a");
        assert!((segs[1].duration_s - 0.1).abs() < 1e-12);
        assert_eq!(segs[1].path_error_rms_m, 0.0);
    }

    #[test]
    fn variation_checks() {
        let mut v = variation();
        assert!(v.check().is_ok());
        v.parameters[0].min = 100.0;
        assert!(matches!(v.check(), Err(SweepError::BadRange { .. })));
        let mut v = variation();
        v.parameters[1].name = "m".into();
        assert!(matches!(v.check(), Err(SweepError::Duplicate(_))));
    }
}
