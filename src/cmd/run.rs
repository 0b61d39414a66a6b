//! `draisine run`: a mission on the robot over SocketCAN, or on the emulated robot (the
//! simulator behind emulated CiA 402 drives and sensors on an emulated bus).
//!
//! Wiring only: the mission is loaded and checked by the engine, the behaviours and the
//! estimator come from `draisine-behaviours`, the robot plant and the emulator from
//! `draisine-drivers`, and the engine's runner runs the loop. Unarmed, the command brings
//! the bus up, reports it, and refuses to move.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use super::progress::Progress;
use draisine_behaviours::estimator::StateEstimator;
use draisine_drivers::emulator::RobotEmulator;
use draisine_drivers::sim_physics::SimPhysics;
use draisine_drivers::transport::candump::Recording;
use draisine_drivers::transport::emulated::EmulatedBus;
use draisine_drivers::{BusConfig, CanBus, RobotPlant, SteeringGeometry};
use draisine_engine::Plant;
use draisine_engine::record::EventKind;
use draisine_engine::runner::{self, EventEntry, RunConfig, Summary};
use miette::{IntoDiagnostic, WrapErr, miette};

/// Arguments of `draisine run`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("target").required(true).args(["can", "emulate"])))]
pub struct Args {
    /// The mission file (.ron).
    pub mission: PathBuf,
    /// Run on the robot over this SocketCAN interface (`can0`).
    #[arg(long, value_name = "IFACE")]
    pub can: Option<String>,
    /// Run on the emulated robot (the simulator behind emulated drives on an emulated bus).
    #[arg(long)]
    pub emulate: bool,
    /// Enable the drives. Without it the bus is brought up and checked, and nothing moves.
    #[arg(long)]
    pub arm: bool,
    /// Log file (.mcap); the raw bus is logged beside it, as FILE.candump (candump -L).
    #[arg(long, value_name = "FILE.mcap")]
    pub log: Option<PathBuf>,
    /// Seed of the emulator's simulator (sensor noise, disturbances).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Write the run's summary as JSON (the keys of `draisine sim --summary-json`).
    #[arg(long, value_name = "FILE")]
    pub summary_json: Option<PathBuf>,
    /// Use this robot file instead of the one the mission names.
    #[arg(long, value_name = "FILE")]
    pub robot: Option<PathBuf>,
    /// Gain table (default: `<robot name>-gains.ron` beside the robot file).
    #[arg(long, value_name = "FILE")]
    pub gains: Option<PathBuf>,
    /// How the run is logged and its progress shown.
    #[command(flatten)]
    pub record: super::setup::RecordArgs,
}

/// Cycles allowed for the drives to reach "operation enabled" after arming.
const ENABLE_CYCLES: usize = 200;

/// Run the command.
pub fn run(args: Args) -> miette::Result<ExitCode> {
    // Every option is checked before a file is opened (the bus log is opened before the
    // bus is brought up, the run's log once the drives are enabled).
    args.record.log_options()?;
    let prepared = match super::setup::prepare(
        &args.mission,
        &draisine::inputs::Overrides {
            robot: args.robot.clone(),
            gains: args.gains.clone(),
            untested_wheelie: false,
        },
    ) {
        Ok(p) => p?,
        Err(code) => return Ok(code),
    };
    let robot = prepared.inputs.robot.clone();
    let robot_path = prepared.inputs.robot_path.clone();
    let bus_section = prepared.inputs.bus.as_ref().ok_or_else(|| {
        miette!(
            "the robot file {} has no `bus` section: the drivers need it to reach the robot \
             (see missions/robots/passol-bus.md)",
            robot_path.display()
        )
    })?;
    let bus_config = BusConfig::compile(bus_section)
        .into_diagnostic()
        .wrap_err_with(|| format!("the robot file {}", robot_path.display()))?;
    let geometry = SteeringGeometry {
        wheelbase_m: robot.params.b.value,
        head_angle_rad: robot.eta_rad(),
        nominal_shift_m: robot.params.h_b.value,
    };
    let estimator = Box::new(StateEstimator::new(
        robot.params.b.value,
        &prepared.inputs.gains.estimator,
    ));

    let (bus, iface): (Box<dyn CanBus>, String) = match (&args.can, args.emulate) {
        (Some(iface), _) => (open_can(iface)?, iface.clone()),
        (None, _) => {
            let physics = SimPhysics::new(&robot, &prepared.inputs.checked.scenario, args.seed);
            let emulator = RobotEmulator::new(&bus_config, geometry, physics);
            (
                Box::new(EmulatedBus::new(
                    emulator,
                    bus_config.bitrate_bps,
                    args.seed,
                )),
                "emu0".to_string(),
            )
        }
    };
    let candump_path = args.log.as_ref().map(|p| p.with_extension("candump"));
    // Written beside its name and renamed over it once whole, after an armed run
    // (`draisine_log::partial`): an unarmed check or a failure leaves an earlier run's bus
    // log as it was.
    let mut bus_log = BusLog::default();
    let writer: Box<dyn Write> = match &candump_path {
        Some(p) => {
            let (file, partial) = draisine_log::partial::create(p)
                .into_diagnostic()
                .wrap_err_with(|| format!("creating the bus log {}", p.display()))?;
            bus_log.0 = partial;
            Box::new(BufWriter::new(file))
        }
        None => Box::new(std::io::sink()),
    };
    // A robot's bus log carries wall-clock times; an emulated one starts at 0 so the same
    // seed gives the same file.
    let epoch = if args.can.is_some() {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64())
    } else {
        0.0
    };
    // The recording names the interface in every line; the name lives for the run.
    let iface_name: &'static str = Box::leak(iface.clone().into_boxed_str());
    let recording = Recording::new(bus, writer, iface_name, epoch);
    let mut plant = RobotPlant::new(recording, bus_config, geometry, estimator);
    plant
        .start()
        .into_diagnostic()
        .wrap_err_with(|| format!("bringing up the robot's bus on {iface}"))?;
    eprintln!(
        "bus up on {iface}: {} drives, IMU and wheel encoder configured by SDO; bus load {:.0}%",
        plant.config().drives.len(),
        100.0 * plant.config().bus_load()
    );
    apply_bus_faults(&mut plant, &prepared.inputs.checked.scenario, args.emulate)?;
    if !args.arm {
        finish_bus(plant, candump_path.as_deref())?;
        // Nothing moved: an earlier run's bus log stays.
        bus_log.discard();
        return Err(miette!(
            "not armed: the drives were left disabled and nothing moved. Pass --arm to run \
             the mission (on the robot: with the robot secured and the stop switch at hand)"
        ));
    }
    plant.arm();
    for _ in 0..ENABLE_CYCLES {
        if plant.all_enabled() {
            break;
        }
        plant.actuate(&draisine_engine::Command::default());
        plant
            .advance(plant.config().sync_period_s)
            .into_diagnostic()?;
    }
    if !plant.all_enabled() {
        let states: Vec<String> = draisine_engine::Actuator::ALL
            .iter()
            .filter_map(|a| {
                plant
                    .drive_state(a.index())
                    .map(|st| format!("{}: {st:?}", a.name()))
            })
            .collect();
        plant.disarm();
        finish_bus(plant, candump_path.as_deref())?;
        bus_log.commit(candump_path.as_deref())?;
        return Err(miette!(
            "the drives did not all reach \"operation enabled\" after arming ({})",
            states.join(", ")
        ));
    }
    let plant_kind = if args.can.is_some() {
        "robot"
    } else {
        "emulated robot"
    };
    let mut log = match &args.log {
        Some(path) => {
            match prepared.open_log(path, &args.mission, args.seed, plant_kind, &args.record) {
                Ok(log) => Some(log),
                Err(e) => {
                    // A log that cannot be written stops the run before its first tick,
                    // with the drives disabled again.
                    stand_down(&mut plant);
                    finish_bus(plant, candump_path.as_deref())?;
                    bus_log.commit(candump_path.as_deref())?;
                    return Err(e);
                }
            }
        }
        None => None,
    };
    let mut runtime = prepared.runtime;
    let wall = std::time::Instant::now();
    let config = RunConfig::default();
    let mut summary = {
        // On the robot the loop is real time: no bar (nothing but the log in a tick).
        let quiet = args.record.quiet || args.can.is_some();
        let mut progress = Progress::new(
            log.as_mut(),
            config.max_time_s,
            quiet,
            args.record.progress_trace,
        );
        // The drivers' trouble changes go into the log as events of the ticks that see them.
        let summary = {
            let (mut watched, mut recorder) =
                draisine_drivers::watch::watch(&mut plant, &mut progress);
            // The emulated robot's physics knows the true state: the verdict, the summary
            // and the log's /state come from it, as in `sim`; a real bus has none.
            runner::run(
                &mut runtime,
                &mut watched,
                &|w| w.truth(),
                &mut recorder,
                &config,
            )
        };
        progress.finish();
        summary
    };
    summary.wall_time_s = Some(wall.elapsed().as_secs_f64());
    add_driver_events(&mut summary, &plant);
    stand_down(&mut plant);
    // A bus log that could not be written (a full disk) does not hide the summary.
    let bus = finish_bus(plant, candump_path.as_deref())
        .and_then(|()| bus_log.commit(candump_path.as_deref()));
    let code = super::setup::finish_run(
        &summary,
        log.zip(args.log.as_deref()),
        args.summary_json.as_deref(),
    )?;
    bus?;
    Ok(code)
}

/// Disarm the drives and run the disarming cycles (the drives are told "shutdown"; a
/// failure here changes nothing).
fn stand_down<B: CanBus>(plant: &mut RobotPlant<B>) {
    plant.disarm();
    for _ in 0..10 {
        plant.actuate(&draisine_engine::Command::default());
        let _ = plant.advance(plant.config().sync_period_s);
    }
}

/// Apply the mission's bus and node faults on the emulated robot; on the robot, say they
/// are ignored.
fn apply_bus_faults<B: CanBus>(
    plant: &mut RobotPlant<B>,
    scenario: &draisine_engine::scenario::Scenario,
    emulate: bool,
) -> miette::Result<()> {
    let n = scenario.items.iter().filter(|i| i.is_bus_fault()).count();
    if n == 0 {
        return Ok(());
    }
    if !emulate {
        eprintln!(
            "note: the mission's {n} bus/node fault(s) are ignored: only the emulated robot \
             (--emulate) applies them"
        );
        return Ok(());
    }
    let applied = plant
        .inject_scenario(scenario)
        .into_diagnostic()
        .wrap_err("applying the mission's bus and node faults to the emulated robot")?;
    eprintln!("emulated robot: {applied} bus/node fault(s) from the mission's scenario");
    Ok(())
}

/// The drivers' side of the run in its summary: a `drivers` event at every change of what
/// the watchdog saw wrong (before the failsafe it caused, at the same tick), and last the
/// cause of the first failsafe (or what was still wrong at the end), which the log's end
/// record repeats.
fn add_driver_events<B: CanBus>(summary: &mut Summary, plant: &RobotPlant<B>) {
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

/// The bus log's partial file ([`draisine_log::partial`]), discarded when dropped before
/// it is committed: a run stopped by an error before it was armed leaves no bus log.
#[derive(Default)]
struct BusLog(Option<draisine_log::partial::Partial>);

impl BusLog {
    /// Give the whole bus log its name.
    fn commit(&mut self, path: Option<&Path>) -> miette::Result<()> {
        match self.0.take() {
            Some(p) => p
                .commit()
                .map(|replaced| {
                    if let Some(replaced) = replaced {
                        let _ = std::fs::remove_file(replaced);
                    }
                })
                .into_diagnostic()
                .wrap_err_with(|| {
                    format!(
                        "renaming the bus log {} to {}",
                        p.temp.display(),
                        path.map_or_else(
                            || p.target.display().to_string(),
                            |t| t.display().to_string()
                        )
                    )
                }),
            None => Ok(()),
        }
    }

    fn discard(&mut self) {
        if let Some(p) = self.0.take() {
            p.discard();
        }
    }
}

impl Drop for BusLog {
    fn drop(&mut self) {
        self.discard();
    }
}

fn finish_bus<B: CanBus, W: Write>(
    plant: RobotPlant<Recording<B, W>>,
    path: Option<&Path>,
) -> miette::Result<()> {
    let (_, _, result) = plant.into_bus().finish();
    result.into_diagnostic().wrap_err_with(|| match path {
        Some(p) => format!("writing the bus log {}", p.display()),
        None => "writing the bus log".into(),
    })
}

#[cfg(target_os = "linux")]
fn open_can(iface: &str) -> miette::Result<Box<dyn CanBus>> {
    let bus =
        draisine_drivers::transport::socketcan::SocketCanBus::open(iface).into_diagnostic()?;
    Ok(Box::new(bus))
}

#[cfg(not(target_os = "linux"))]
fn open_can(iface: &str) -> miette::Result<Box<dyn CanBus>> {
    Err(miette!(
        "--can {iface}: SocketCAN exists on Linux only; use --emulate here"
    ))
}
