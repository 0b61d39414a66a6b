//! The emulated robot: the simulator behind emulated CiA 402 drives, IMU and wheel encoder
//! on an emulated CAN bus, driven through the same drivers as the robot. Shared by
//! `draisine run --emulate` (one run, with its bus log) and the fault campaigns of
//! `draisine sweep --emulate` (many runs, the bus and node faults applied).

use std::collections::BTreeMap;

use draisine_behaviours::estimator::StateEstimator;
use draisine_drivers::emulator::RobotEmulator;
use draisine_drivers::sim_physics::SimPhysics;
use draisine_drivers::transport::emulated::EmulatedBus;
use draisine_drivers::{BusConfig, CanBus, RobotPlant, SteeringGeometry};
use draisine_engine::record::{EventKind, Recorder};
use draisine_engine::runner::{self, EventEntry, RunConfig, Summary};
use draisine_engine::scenario::Scenario;
use draisine_engine::{Actuator, Command, Plant};
use draisine_sim::robot::Robot;

use crate::inputs::Inputs;

/// Cycles allowed for the drives to reach "operation enabled" after arming.
pub const ENABLE_CYCLES: usize = 200;

/// The emulated bus of `robot` (the physics' parameters; the robot file's nominal ones
/// unless a sweep drew others), its scenario's physical disturbances and sensor faults in
/// the physics, sensor noise and frame timing drawn from `seed`.
pub type Bus = EmulatedBus<RobotEmulator<SimPhysics>>;

/// Everything about the robot's bus a run needs, from the robot file.
#[derive(Debug, Clone)]
pub struct Wiring {
    /// The bus, compiled from the robot file's `bus` section.
    pub config: BusConfig,
    /// How steering angles map to the model's.
    pub geometry: SteeringGeometry,
}

impl Wiring {
    /// The wiring of `inputs`' robot: an error names the robot file when it has no `bus`
    /// section or the section does not compile.
    pub fn of(inputs: &Inputs) -> Result<Wiring, String> {
        let path = inputs.robot_path.display();
        let section = inputs.bus.as_ref().ok_or_else(|| {
            format!(
                "the robot file {path} has no `bus` section: the drivers need it to reach the \
                 robot (see missions/robots/passol-bus.md)"
            )
        })?;
        let config =
            BusConfig::compile(section).map_err(|e| format!("the robot file {path}: {e}"))?;
        let robot = &inputs.robot;
        Ok(Wiring {
            config,
            geometry: SteeringGeometry {
                wheelbase_m: robot.params.b.value,
                head_angle_rad: robot.eta_rad(),
                nominal_shift_m: robot.params.h_b.value,
            },
        })
    }

    /// The emulated robot's bus: the physics of `robot` with `scenario`, drawn from `seed`.
    pub fn bus(&self, robot: &Robot, scenario: &Scenario, seed: u64) -> Bus {
        let physics = SimPhysics::new(robot, scenario, seed);
        let emulator = RobotEmulator::new(&self.config, self.geometry, physics);
        EmulatedBus::new(emulator, self.config.bitrate_bps, seed)
    }

    /// The robot plant on `bus`, observing through the estimator designed for the nominal
    /// robot of `inputs`.
    pub fn plant<B: CanBus>(&self, inputs: &Inputs, bus: B) -> RobotPlant<B> {
        let estimator = Box::new(StateEstimator::new(
            inputs.robot.params.b.value,
            &inputs.gains.estimator,
        ));
        RobotPlant::new(bus, self.config.clone(), self.geometry, estimator)
    }
}

/// Arm the drives and run cycles until all are "operation enabled"; if they are not after
/// [`ENABLE_CYCLES`], disarm and say each drive's state.
pub fn enable<B: CanBus>(plant: &mut RobotPlant<B>) -> Result<(), String> {
    plant.arm();
    for _ in 0..ENABLE_CYCLES {
        if plant.all_enabled() {
            return Ok(());
        }
        plant.actuate(&Command::default());
        plant
            .advance(plant.config().sync_period_s)
            .map_err(|e| e.to_string())?;
    }
    if plant.all_enabled() {
        return Ok(());
    }
    let states: Vec<String> = Actuator::ALL
        .iter()
        .filter_map(|a| {
            plant
                .drive_state(a.index())
                .map(|st| format!("{}: {st:?}", a.name()))
        })
        .collect();
    stand_down(plant);
    Err(format!(
        "the drives did not all reach \"operation enabled\" after arming ({})",
        states.join(", ")
    ))
}

/// Disarm the drives and run the disarming cycles (the drives are told "shutdown"; a
/// failure here changes nothing).
pub fn stand_down<B: CanBus>(plant: &mut RobotPlant<B>) {
    plant.disarm();
    for _ in 0..10 {
        plant.actuate(&Command::default());
        let _ = plant.advance(plant.config().sync_period_s);
    }
}

/// Run `inputs`' mission (its runtime fresh) on the armed `plant`, its watchdog's changes
/// recorded as `drivers` events, the verdict and figures from the emulated robot's true
/// state; the drives are stood down after. The summary's `wall_time_s` is empty.
pub fn run_armed<B: CanBus>(
    runtime: &mut draisine_engine::runtime::Runtime,
    plant: &mut RobotPlant<B>,
    recorder: &mut dyn Recorder,
    config: &RunConfig,
) -> Summary {
    let mut summary = {
        let (mut watched, mut recorder) = draisine_drivers::watch::watch(plant, recorder);
        runner::run(runtime, &mut watched, &|w| w.truth(), &mut recorder, config)
    };
    add_driver_events(&mut summary, plant);
    stand_down(plant);
    summary
}

/// One whole run of the emulated robot, as a sweep does it: bus up, the scenario's bus
/// and node faults injected, armed, run, stood down. `overrides` are model parameters
/// (robot-file names) of the emulated physics; the controllers stay nominal.
pub fn simulate(
    inputs: &Inputs,
    wiring: &Wiring,
    scenario: &Scenario,
    seed: u64,
    overrides: &BTreeMap<String, f64>,
    recorder: &mut dyn Recorder,
    config: &RunConfig,
) -> Result<Summary, String> {
    let robot = crate::dry_run::robot_with(&inputs.robot, overrides).map_err(|e| e.to_string())?;
    let mut plant = wiring.plant(inputs, wiring.bus(&robot, scenario, seed));
    plant
        .start()
        .map_err(|e| format!("bringing up the emulated bus: {e}"))?;
    plant
        .inject_scenario(scenario)
        .map_err(|e| format!("applying the bus and node faults: {e}"))?;
    enable(&mut plant)?;
    let mut runtime = inputs.runtime().map_err(|e| e.to_string())?;
    Ok(run_armed(&mut runtime, &mut plant, recorder, config))
}

/// The drivers' side of the run in its summary: a `drivers` event at every change of what
/// the watchdog saw wrong (before the failsafe it caused, at the same tick), and last the
/// cause of the first failsafe (or what was still wrong at the end), which the log's end
/// record repeats.
pub fn add_driver_events<B: CanBus>(summary: &mut Summary, plant: &RobotPlant<B>) {
    for c in plant.trouble_log() {
        let at = summary.events.partition_point(|e| e.t_s < c.t_s);
        summary.events.insert(
            at,
            EventEntry {
                t_s: c.t_s,
                kind: EventKind::Drivers,
                detail: c.describe(),
                cause: None,
            },
        );
    }
    if plant.trouble_dropped() > 0 {
        summary.events.push(EventEntry {
            t_s: summary.sim_time_s,
            kind: EventKind::Drivers,
            detail: format!(
                "{} later changes of the bus health not listed",
                plant.trouble_dropped()
            ),
            cause: None,
        });
    }
    let failsafe = summary
        .events
        .iter()
        .find(|e| e.kind == EventKind::Failsafe)
        .map(|e| (e.t_s, e.cause.clone().unwrap_or_default()));
    let last = match failsafe {
        Some((t, name)) => plant.cause_at(t).map(|c| {
            (
                summary.sim_time_s,
                format!("cause of failsafe {name} at {t:.3} s: {c}"),
            )
        }),
        None => plant
            .cause()
            .map(|c| (summary.sim_time_s, format!("at the end: {c}"))),
    };
    if let Some((t_s, detail)) = last {
        summary.events.push(EventEntry {
            t_s,
            kind: EventKind::Drivers,
            detail,
            cause: None,
        });
    }
}
