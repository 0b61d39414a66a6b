//! Fault campaigns (`draisine sweep MISSION --faults FILE`): a file of named fault cases,
//! each a list of scenario items in the mission language, run on a mission many times
//! (seeds, drawn parameters) like any sweep, so a campaign shards and runs on a cluster.
//!
//! ```ron
//! FaultCampaign(
//!     faults: [
//!         Fault(name: "imu-dropout", scenario: [
//!             SensorFault(sensor: Imu, fault: Dropout, at: "4 s"),
//!         ]),
//!     ],
//! )
//! ```
//!
//! A case's items are checked as the mission's own scenario is (units, times, the bus and
//! node faults against the robot's bus), every problem located in the campaign file, and
//! are added to the mission's scenario for the case's runs.

use draisine_drivers::bus::BusNodes;
use draisine_engine::mission::ast::{ScenarioDecl, Text};
use draisine_engine::mission::check;
use draisine_engine::mission::parse;
use draisine_engine::scenario::Scenario;
use draisine_engine::source::{Diagnostic, Diagnostics, SourceFile, Spanned};
use serde::Deserialize;

use crate::inputs::Inputs;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename = "FaultCampaign")]
struct CampaignDecl {
    faults: Vec<FaultDecl>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename = "Fault")]
struct FaultDecl {
    name: Text,
    scenario: Vec<Spanned<ScenarioDecl>>,
}

/// One case of a campaign: its name and the scenario its runs have (the mission's items,
/// then the case's).
#[derive(Debug, Clone)]
pub struct FaultCase {
    /// The case's name (unique in its campaign).
    pub name: String,
    /// The mission's scenario with the case's items added.
    pub scenario: Scenario,
    /// The case injects a bus or node fault (applied on the emulated robot only).
    pub on_bus: bool,
}

/// The cases of a fault campaign, in the order written.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// The cases.
    pub cases: Vec<FaultCase>,
}

impl Campaign {
    /// Read the campaign `file` for the checked mission of `inputs`. Every problem is
    /// located in the file: syntax, an unknown field, an empty list, a name given twice or
    /// empty, a case with no item, an item the mission's scenario would refuse.
    pub fn load(file: &SourceFile, inputs: &Inputs) -> Result<Campaign, Diagnostics> {
        let one = |d: Diagnostic| -> Diagnostics { std::iter::once(d).collect() };
        let decl: CampaignDecl = parse::read(file).map_err(one)?;
        let mut diags = Diagnostics::new();
        if decl.faults.is_empty() {
            diags.push(Diagnostic::at(
                file,
                0..file.text().len().min(1),
                "the campaign lists no fault (write `FaultCampaign(faults: [Fault(name: ..., scenario: [...])])`)",
            ));
        }
        let nodes = inputs.bus.as_ref().map_or(BusNodes::every(), BusNodes::of);
        let mut cases: Vec<FaultCase> = Vec::with_capacity(decl.faults.len());
        for f in &decl.faults {
            let name = f.name.get().trim().to_string();
            if name.is_empty() || name.contains(char::is_whitespace) {
                diags.push(Diagnostic::at(
                    file,
                    f.name.span(),
                    format!(
                        "`{}`: a fault's name is one word (`imu-dropout`)",
                        f.name.get()
                    ),
                ));
                continue;
            }
            if cases.iter().any(|c| c.name == name) {
                diags.push(Diagnostic::at(
                    file,
                    f.name.span(),
                    format!("fault `{name}` is named twice"),
                ));
                continue;
            }
            if f.scenario.is_empty() {
                diags.push(Diagnostic::at(
                    file,
                    f.name.span(),
                    format!("fault `{name}` has no scenario item"),
                ));
                continue;
            }
            match check::fault_scenario(&inputs.loaded, &inputs.limits, &nodes, file, &f.scenario) {
                Ok(items) => {
                    let on_bus = items.items.iter().any(|i| i.is_bus_fault());
                    let mut scenario = inputs.checked.scenario.clone();
                    scenario.items.extend(items.items);
                    cases.push(FaultCase {
                        name,
                        scenario,
                        on_bus,
                    });
                }
                Err(ds) => diags.extend(ds),
            }
        }
        if diags.is_empty() {
            Ok(Campaign { cases })
        } else {
            Err(diags)
        }
    }

    /// The cases' names, in order.
    pub fn names(&self) -> Vec<String> {
        self.cases.iter().map(|c| c.name.clone()).collect()
    }
}

/// Where a sweep's runs are carried out.
pub enum Target<'a> {
    /// The simulator (`draisine sim`'s plant).
    Sim(Box<crate::dry_run::DryRun>),
    /// The emulated robot (`draisine run --emulate`'s plant), where bus and node faults
    /// apply.
    Emulated {
        /// The checked mission and its robot.
        inputs: &'a Inputs,
        /// The robot's bus.
        wiring: crate::emulated::Wiring,
        /// The runner's settings.
        config: draisine_engine::runner::RunConfig,
    },
}

/// Runs each spec of a sweep with its case's scenario ([`crate::sweep::RunSpec::fault`];
/// case 0, the mission's own scenario, in a sweep without cases).
pub struct CaseRunner<'a> {
    /// Where.
    pub target: Target<'a>,
    /// Each case's scenario, by case index.
    pub scenarios: Vec<Scenario>,
}

impl CaseRunner<'_> {
    /// Run `spec`, also recording into `recorder` (a log for a re-run).
    pub fn run_spec(
        &self,
        spec: &crate::sweep::RunSpec,
        recorder: &mut dyn draisine_engine::record::Recorder,
    ) -> crate::sweep::RunResult {
        let case = spec.fault.unwrap_or(0) as usize;
        let Some(scenario) = self.scenarios.get(case) else {
            return not_run(case);
        };
        match &self.target {
            Target::Sim(dry) => dry.run_spec_in(scenario, spec, recorder),
            Target::Emulated {
                inputs,
                wiring,
                config,
            } => crate::dry_run::spec_result(
                &inputs.checked.automaton,
                inputs.dt(),
                recorder,
                &mut |rec| {
                    crate::emulated::simulate(
                        inputs,
                        wiring,
                        scenario,
                        spec.seed,
                        &spec.parameters,
                        rec,
                        config,
                    )
                },
            ),
        }
    }
}

fn not_run(case: usize) -> crate::sweep::RunResult {
    crate::sweep::RunResult::not_run(format!("the sweep has no fault case {case}"))
}

impl crate::sweep::SweepRunner for CaseRunner<'_> {
    fn run(&self, spec: &crate::sweep::RunSpec) -> crate::sweep::RunResult {
        self.run_spec(spec, &mut draisine_engine::record::NullRecorder)
    }
}

/// One case's runs in a campaign's table.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FaultRow {
    /// The case.
    pub name: String,
    /// Each run's outcome, in run order ([`outcome_code`]).
    pub outcomes: Vec<String>,
    /// The first failsafes that fired, distinct, in run order.
    pub first_failsafes: Vec<String>,
    /// What fired first in the case's first run with a failsafe (the event's text).
    pub cause: String,
    /// Largest true |roll| over the runs, degrees.
    pub max_abs_roll_deg: f64,
    /// Largest |roll| of the estimate over the runs, degrees.
    pub max_abs_roll_est_deg: f64,
    /// Longest distance travelled after the first failsafe, m (`None`: none fired).
    pub stop_distance_max_m: Option<f64>,
    /// Runs in which a failsafe fired.
    pub failsafes_fired: u64,
    /// Of those, the runs that then fell.
    pub fell_after_failsafe: u64,
}

/// What a fault campaign must never show, by run index.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct CampaignChecks {
    /// Runs reported `completed` or a held safe stop whose true |roll| passed the fall
    /// angle.
    pub fell_reported_upright: Vec<u64>,
    /// Runs that fell with no failsafe fired before (a fall without a named cause).
    pub fell_without_failsafe: Vec<u64>,
    /// Runs that ended at the runner's time limit.
    pub time_limit: Vec<u64>,
    /// Runs that could not be set up.
    pub not_run: Vec<u64>,
}

impl CampaignChecks {
    /// No run broke a rule.
    pub fn pass(&self) -> bool {
        self.fell_reported_upright.is_empty()
            && self.fell_without_failsafe.is_empty()
            && self.time_limit.is_empty()
            && self.not_run.is_empty()
    }
}

/// The table of a fault campaign: a row per case, and the checks over every run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FaultTable {
    /// The mission.
    pub mission: String,
    /// The plant (`sim`, `emulated robot`).
    pub plant: String,
    /// The master seed.
    pub master_seed: u64,
    /// The rows, in the campaign's order.
    pub rows: Vec<FaultRow>,
    /// The checks.
    pub checks: CampaignChecks,
}

/// A run's outcome in one letter: `C` completed, `S` a held safe stop (`failsafe`), `A`
/// aborted, `Q` a safe stop past its timeout, escalated to a quick stop (`quick_stop`),
/// `F` fell, `N` not run.
pub fn outcome_code(outcome: &str) -> &'static str {
    match outcome {
        "completed" => "C",
        "failsafe" => "S",
        "aborted" => "A",
        "fell" => "F",
        "quick_stop" => "Q",
        _ => "N",
    }
}

/// The table of the campaign `results` (a sweep run with `--faults`).
pub fn table(results: &crate::sweep::SweepResults) -> FaultTable {
    let fall = results.fall_angle_deg.unwrap_or(f64::INFINITY);
    let mut rows: Vec<FaultRow> = results
        .faults
        .iter()
        .map(|name| FaultRow {
            name: name.clone(),
            outcomes: Vec::new(),
            first_failsafes: Vec::new(),
            cause: String::new(),
            max_abs_roll_deg: 0.0,
            max_abs_roll_est_deg: 0.0,
            stop_distance_max_m: None,
            failsafes_fired: 0,
            fell_after_failsafe: 0,
        })
        .collect();
    let mut checks = CampaignChecks::default();
    for r in &results.records {
        let (i, res) = (r.spec.index, &r.result);
        let fell = res.outcome == "fell";
        if !fell && res.outcome != "not run" && res.max_abs_roll_deg > fall {
            checks.fell_reported_upright.push(i);
        }
        if fell && res.failsafe.is_none() {
            checks.fell_without_failsafe.push(i);
        }
        if res.time_limit {
            checks.time_limit.push(i);
        }
        if res.outcome == "not run" {
            checks.not_run.push(i);
        }
        let Some(row) = r.spec.fault.and_then(|k| rows.get_mut(k as usize)) else {
            continue;
        };
        row.outcomes.push(outcome_code(&res.outcome).to_string());
        row.max_abs_roll_deg = row.max_abs_roll_deg.max(res.max_abs_roll_deg);
        row.max_abs_roll_est_deg = row.max_abs_roll_est_deg.max(res.max_abs_roll_est_deg);
        if let Some(f) = &res.failsafe {
            row.failsafes_fired += 1;
            row.fell_after_failsafe += u64::from(fell);
            if !row.first_failsafes.contains(&f.name) {
                row.first_failsafes.push(f.name.clone());
            }
            if row.cause.is_empty() {
                row.cause = f.detail.clone();
            }
            let d = row.stop_distance_max_m.unwrap_or(0.0);
            row.stop_distance_max_m = Some(d.max(f.stop_distance_m));
        }
    }
    FaultTable {
        mission: results.mission.clone(),
        plant: results.plant.clone(),
        master_seed: results.master_seed,
        rows,
        checks,
    }
}

impl FaultTable {
    /// The table in Markdown (the form `docs/faults.md` keeps).
    pub fn to_markdown(&self) -> String {
        let runs = self.rows.first().map_or(0, |r| r.outcomes.len());
        let mut s = format!(
            "### {} on the {} ({} runs per fault, seed {})\n\n\
             | fault | outcome per run | first failsafe | what fired (first run) | max true \\|roll\\| | max est. \\|roll\\| | stop distance | fell after a failsafe |\n\
             |---|---|---|---|---:|---:|---:|---:|\n",
            self.mission, self.plant, runs, self.master_seed
        );
        for r in &self.rows {
            s += &format!(
                "| {} | {} | {} | {} | {:.1}° | {:.1}° | {} | {} |\n",
                r.name,
                r.outcomes.join(" "),
                if r.first_failsafes.is_empty() {
                    "—".to_string()
                } else {
                    r.first_failsafes.join(", ")
                },
                if r.cause.is_empty() {
                    "—".to_string()
                } else {
                    format!("`{}`", r.cause.replace('|', "\\|").replace('`', "'"))
                },
                r.max_abs_roll_deg,
                r.max_abs_roll_est_deg,
                r.stop_distance_max_m
                    .map_or("—".to_string(), |d| format!("{d:.2} m")),
                if r.failsafes_fired == 0 {
                    "—".to_string()
                } else {
                    format!("{}/{}", r.fell_after_failsafe, r.failsafes_fired)
                },
            );
        }
        s += "\n";
        s += &self.checks_text();
        s
    }

    /// The table as people read it in a terminal.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "fault campaign {} on the {} (seed {}): outcome per run (C completed, S safe stop, A aborted, Q quick stop, F fell, N not run)\n",
            self.mission, self.plant, self.master_seed
        );
        let w = self.rows.iter().map(|r| r.name.len()).max().unwrap_or(5);
        for r in &self.rows {
            s += &format!(
                "  {:<w$}  {}  max |roll| {:6.1}° (est. {:6.1}°)  first failsafe {}{}\n",
                r.name,
                r.outcomes.join(""),
                r.max_abs_roll_deg,
                r.max_abs_roll_est_deg,
                if r.first_failsafes.is_empty() {
                    "none".to_string()
                } else {
                    r.first_failsafes.join(", ")
                },
                r.stop_distance_max_m
                    .map_or(String::new(), |d| format!(", stopped within {d:.2} m")),
            );
        }
        s += &self.checks_text();
        s
    }

    fn checks_text(&self) -> String {
        let list = |v: &[u64]| -> String {
            if v.is_empty() {
                "0".into()
            } else {
                let shown: Vec<String> = v.iter().take(10).map(u64::to_string).collect();
                format!(
                    "{} (runs {}{})",
                    v.len(),
                    shown.join(", "),
                    if v.len() > 10 { ", ..." } else { "" }
                )
            }
        };
        let c = &self.checks;
        let runs: usize = self.rows.iter().map(|r| r.outcomes.len()).sum();
        let falls: usize = self
            .rows
            .iter()
            .map(|r| r.outcomes.iter().filter(|o| *o == "F").count())
            .sum();
        let fired: u64 = self.rows.iter().map(|r| r.failsafes_fired).sum();
        let fell_after: u64 = self.rows.iter().map(|r| r.fell_after_failsafe).sum();
        let mut s = format!(
            "- {runs} runs, {falls} fell; a failsafe fired in {fired}, of which {fell_after} then fell\n\
             - falls reported `completed` or as a held safe stop: {}\n\
             - falls with no failsafe fired before: {}\n\
             - runs ended at the time limit: {}\n",
            list(&c.fell_reported_upright),
            list(&c.fell_without_failsafe),
            list(&c.time_limit)
        );
        if !c.not_run.is_empty() {
            s += &format!("- runs that could not be set up: {}\n", list(&c.not_run));
        }
        s
    }
}
