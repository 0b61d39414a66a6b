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
use draisine::emulated::{self, Wiring};
use draisine_drivers::transport::candump::Recording;
use draisine_drivers::{CanBus, RobotPlant};
use draisine_engine::runner::RunConfig;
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
    let wiring = Wiring::of(&prepared.inputs).map_err(|e| miette!(e))?;
    let (bus, iface): (Box<dyn CanBus>, String) = match (&args.can, args.emulate) {
        (Some(iface), _) => (open_can(iface)?, iface.clone()),
        (None, _) => (
            Box::new(wiring.bus(
                &prepared.inputs.robot,
                &prepared.inputs.checked.scenario,
                args.seed,
            )),
            "emu0".to_string(),
        ),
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
    let mut plant = wiring.plant(&prepared.inputs, recording);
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
    if let Err(e) = emulated::enable(&mut plant) {
        finish_bus(plant, candump_path.as_deref())?;
        bus_log.commit(candump_path.as_deref())?;
        return Err(miette!(e));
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
                    emulated::stand_down(&mut plant);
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
        // The drivers' trouble changes go into the log as events of the ticks that see
        // them; the emulated robot's physics knows the true state: the verdict, the summary
        // and the log's /state come from it, as in `sim`; a real bus has none.
        let summary = emulated::run_armed(&mut runtime, &mut plant, &mut progress, &config);
        progress.finish();
        summary
    };
    summary.wall_time_s = Some(wall.elapsed().as_secs_f64());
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
