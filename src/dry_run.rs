//! One dry run of a mission on the simulator, shared by `draisine sim` and `draisine sweep`.
//!
//! The plant is `draisine-sim`'s [`SimPlant`]: the full model (2.26), the sensor models and
//! the mission's scenario of disturbances and faults, all drawn from the run's seed, with
//! observations through the same state estimator the robot uses. Its model parameters are
//! the robot file's nominal ones or a sweep's draw ([`model_params`]); the controllers
//! (the behaviours, the estimator) are always designed for the nominal robot, as they
//! would be on the real one: that is what a robustness sweep tests.

use std::collections::BTreeMap;

use crate::sweep::{RunResult, RunSpec, SegmentRecorder, SweepRunner, Tee};
use draisine_behaviours::estimator::StateEstimator;
use draisine_behaviours::gains::GainTable;
use draisine_behaviours::registry::Registry;

use crate::inputs::Inputs;
use draisine_engine::automaton::Automaton;
use draisine_engine::limits::Limits;
use draisine_engine::record::{EventKind, Recorder};
use draisine_engine::runner::{self, RunConfig, Summary};
use draisine_engine::runtime::Runtime;
use draisine_engine::scenario::Scenario;
use draisine_sim::robot::{Params, Robot};
use draisine_sim::wheelie::WheelieParams;
use draisine_sim::{Configuration, ModelParams, ObservationSource, SimOptions, SimPlant};

/// A dry run could not be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DryRunError {
    /// A parameter override names no model parameter.
    #[error("`{0}` is not a model parameter ({names})", names = Params::NAMES.join(", "))]
    UnknownParameter(String),
    /// The runtime could not build the mission's behaviours.
    #[error("building the runtime: {0}")]
    Build(String),
}

/// The model parameters of the robot file with `overrides` (robot-file names and units:
/// `eta_deg` in degrees) put in place of the nominal values.
pub fn model_params(
    robot: &Robot,
    overrides: &BTreeMap<String, f64>,
) -> Result<ModelParams, DryRunError> {
    let params = params_with(robot.params, overrides)?;
    Ok(ModelParams::from_params(&params, robot.g))
}

/// The robot file with `overrides` (robot-file names and units) put in place of the
/// nominal values of its model parameters.
pub fn robot_with(robot: &Robot, overrides: &BTreeMap<String, f64>) -> Result<Robot, DryRunError> {
    let params = params_with(robot.params, overrides)?;
    Ok(Robot {
        params,
        ..robot.clone()
    })
}

fn params_with(
    mut params: Params,
    overrides: &BTreeMap<String, f64>,
) -> Result<Params, DryRunError> {
    for (name, &v) in overrides {
        let p = params
            .get_mut(name)
            .ok_or_else(|| DryRunError::UnknownParameter(name.clone()))?;
        p.value = v;
    }
    Ok(params)
}

/// The simulated robot of a dry run: model parameters `params` (the robot file's limits,
/// sensors and flywheel), the full model, the scenario and sensor noise drawn from `seed`,
/// observations through the estimator designed for the nominal robot; with the robot's
/// wheelie section, the wheelie plant (built with `params`) while a wheelie runs.
pub fn plant(
    robot: &Robot,
    gains: &GainTable,
    scenario: &Scenario,
    seed: u64,
    params: ModelParams,
    wheelie: Option<&WheelieParams>,
) -> SimPlant {
    let estimator = StateEstimator::new(robot.params.b.value, &gains.estimator);
    let options = SimOptions {
        seed,
        configuration: Configuration::Full(Default::default()),
        ..SimOptions::default()
    };
    let plant = SimPlant::with_params(
        robot,
        params,
        scenario,
        options,
        ObservationSource::Estimator(Box::new(estimator)),
    );
    match wheelie {
        Some(w) => plant.with_wheelie(w),
        None => plant,
    }
}

/// A checked mission ready for any number of dry runs (it is `Sync`: one serves every
/// worker of a sweep).
pub struct DryRun {
    robot: Robot,
    gains: GainTable,
    registry: Registry,
    automaton: Automaton,
    limits: Limits,
    scenario: Scenario,
    config: RunConfig,
    wheelie: Option<WheelieParams>,
}

impl DryRun {
    /// Runs of the checked mission of `inputs` on its robot (nominal), with its
    /// behaviours and commands clamped to its limits (the robot's, within the
    /// controllers' envelope); with the robot's wheelie section, the simulator's wheelie
    /// plant.
    pub fn new(inputs: &Inputs, config: RunConfig) -> DryRun {
        DryRun {
            robot: inputs.robot.clone(),
            gains: inputs.gains.clone(),
            registry: inputs.registry.clone(),
            automaton: inputs.checked.automaton.clone(),
            limits: inputs.limits,
            scenario: inputs.checked.scenario.clone(),
            config,
            wheelie: inputs.wheelie,
        }
    }

    /// The mission's runtime, at its initial mode.
    pub fn runtime(&self) -> Result<Runtime, DryRunError> {
        Runtime::new(
            self.automaton.clone(),
            &self.registry,
            self.limits,
            1.0 / self.robot.control_rate_hz,
        )
        .map_err(|e| DryRunError::Build(e.to_string()))
    }

    /// The plant of a run with `seed` and the parameter `overrides` ([`plant`]).
    pub fn plant(
        &self,
        seed: u64,
        overrides: &BTreeMap<String, f64>,
    ) -> Result<SimPlant, DryRunError> {
        self.plant_in(&self.scenario, seed, overrides)
    }

    /// [`DryRun::plant`] with `scenario` in place of the mission's.
    fn plant_in(
        &self,
        scenario: &Scenario,
        seed: u64,
        overrides: &BTreeMap<String, f64>,
    ) -> Result<SimPlant, DryRunError> {
        let params = model_params(&self.robot, overrides)?;
        Ok(plant(
            &self.robot,
            &self.gains,
            scenario,
            seed,
            params,
            self.wheelie.as_ref(),
        ))
    }

    /// The compiled mission.
    pub fn automaton(&self) -> &Automaton {
        &self.automaton
    }

    /// One run with `seed` and the parameter `overrides`, every tick recorded into
    /// `recorder`. The summary's `wall_time_s` is empty (the caller's to fill).
    pub fn simulate(
        &self,
        seed: u64,
        overrides: &BTreeMap<String, f64>,
        recorder: &mut dyn Recorder,
    ) -> Result<Summary, DryRunError> {
        self.simulate_in(&self.scenario, seed, overrides, recorder)
    }

    /// [`DryRun::simulate`] with `scenario` in place of the mission's (a fault
    /// campaign's case: the mission's own items and the fault's).
    pub fn simulate_in(
        &self,
        scenario: &Scenario,
        seed: u64,
        overrides: &BTreeMap<String, f64>,
        recorder: &mut dyn Recorder,
    ) -> Result<Summary, DryRunError> {
        let mut runtime = self.runtime()?;
        let mut plant = self.plant_in(scenario, seed, overrides)?;
        let truth = |p: &SimPlant| Some(p.truth());
        Ok(runner::run(
            &mut runtime,
            &mut plant,
            &truth,
            recorder,
            &self.config,
        ))
    }

    /// Run `spec` as a sweep does, also recording into `recorder` (a log for a re-run).
    pub fn run_spec(&self, spec: &RunSpec, recorder: &mut dyn Recorder) -> RunResult {
        self.run_spec_in(&self.scenario, spec, recorder)
    }

    /// [`DryRun::run_spec`] with `scenario` in place of the mission's.
    pub fn run_spec_in(
        &self,
        scenario: &Scenario,
        spec: &RunSpec,
        recorder: &mut dyn Recorder,
    ) -> RunResult {
        let dt = 1.0 / self.robot.control_rate_hz;
        spec_result(&self.automaton, dt, recorder, &mut |rec| {
            self.simulate_in(scenario, spec.seed, &spec.parameters, rec)
                .map_err(|e| e.to_string())
        })
    }
}

/// A sweep's result of one run of `automaton` (ticking every `dt`) that `run` carries out
/// into the recorder it is given: the summary's figures, the per-segment statistics and
/// the first failsafe's stop distance, also recorded into `recorder`. A run that could
/// not be set up is a failed result with its reason.
pub fn spec_result(
    automaton: &Automaton,
    dt: f64,
    recorder: &mut dyn Recorder,
    run: &mut dyn FnMut(&mut dyn Recorder) -> Result<Summary, String>,
) -> RunResult {
    let names: Vec<String> = automaton
        .graph
        .node_indices()
        .map(|n| automaton.graph[n].name.clone())
        .collect();
    let mut segments = SegmentRecorder::new(&names, dt);
    let summary = {
        let mut tee = Tee(&mut segments, recorder);
        run(&mut tee)
    };
    match summary {
        Ok(s) => {
            // The `done` mode only marks the end: no time is spent in it.
            let done = &automaton.graph[automaton.done].name;
            let stop = segments.stop_distance_m();
            let mut segs = segments.finish();
            segs.retain(|g| &g.name != done);
            result_of(&s, segs, stop)
        }
        Err(e) => RunResult::not_run(e),
    }
}

impl SweepRunner for DryRun {
    fn run(&self, spec: &RunSpec) -> RunResult {
        self.run_spec(spec, &mut draisine_engine::record::NullRecorder)
    }
}

/// Why a run that did not end as declared failed: the cause of the first failsafe,
/// invariant or time limit that took it to its safe stop (the events' typed `cause`), else
/// what the runner noted (a plant error).
fn cause_of(s: &Summary) -> String {
    let stop = s.events.iter().find(|e| e.kind.is_failsafe());
    if let Some(cause) = stop.and_then(|e| e.cause.as_deref()) {
        return cause.to_string();
    }
    if s.events.iter().any(|e| e.kind == EventKind::PlantError) {
        "plant error".into()
    } else if s.events.iter().any(|e| e.kind == EventKind::TimeLimit) {
        "time_limit".into()
    } else {
        String::new()
    }
}

/// A run's result from its summary and segment statistics.
fn result_of(
    s: &Summary,
    segments: Vec<crate::sweep::SegmentResult>,
    stop_distance_m: Option<f64>,
) -> RunResult {
    let failsafe =
        s.events
            .iter()
            .find(|e| e.kind.is_failsafe())
            .map(|e| crate::sweep::FailsafeRecord {
                name: e.cause.clone().unwrap_or_else(|| cause_of(s)),
                t_s: e.t_s,
                detail: e.detail.clone(),
                stop_distance_m: stop_distance_m.unwrap_or(0.0),
            });
    RunResult {
        outcome: s.outcome.name().to_string(),
        success: s.expected,
        cause: if s.expected {
            String::new()
        } else {
            cause_of(s)
        },
        sim_time_s: s.sim_time_s,
        distance_m: s.distance_m,
        max_abs_roll_deg: s.max_abs_roll_deg,
        max_abs_roll_est_deg: s.max_abs_roll_est_deg,
        path_error_rms_m: s.path_error_rms_m,
        path_error_max_m: s.path_error_max_m,
        segments,
        failsafe,
        time_limit: s.events.iter().any(|e| e.kind == EventKind::TimeLimit),
    }
}
