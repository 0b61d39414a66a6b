//! Bus faults injected during an emulated mission end in the mission's declared
//! failsafe, through the whole chain: emulated node or bus → drivers' watchdog →
//! `Observation::health` → the engine's failsafe guards; and the drivers say what was
//! wrong when the failsafe fired ([`RobotPlant::cause_at`]). The simulator is the physics
//! (feature `emulator-sim`), the behaviours and estimator are `draisine-behaviours'`,
//! the bus section is `missions/robots/passol.ron`'s.
//!
//! Bounds used below: standstill.ron's failsafes (`sensor_age > 50 ms`, `drive_fault`;
//! tilt at 12°), bus-fault.ron's `heartbeat_lost`; passol.ron's bus: 2 ms SYNC period,
//! heartbeats every 50 ms, consumer time 150 ms, IMU node 10 with two frames a cycle.

use draisine_behaviours::estimator::StateEstimator;
use draisine_behaviours::gains::GainTable;
use draisine_behaviours::registry::Registry;
use draisine_drivers::emulator::RobotEmulator;
use draisine_drivers::fault::{BusFault, BusFaultKind, NodeFault, NodeFaultKind};
use draisine_drivers::sim_physics::SimPhysics;
use draisine_drivers::transport::emulated::EmulatedBus;
use draisine_drivers::{BusConfig, RobotPlant, SteeringGeometry};
use draisine_engine::automaton::Outcome;
use draisine_engine::limits::Limits;
use draisine_engine::mission::{check, parse};
use draisine_engine::record::NullRecorder;
use draisine_engine::registry::BehaviourRegistry;
use draisine_engine::runner::{self, RunConfig, Summary};
use draisine_engine::runtime::Runtime;
use draisine_engine::scenario::Actuator;
use draisine_engine::{Command, Plant};

enum Fault {
    Node(NodeFault),
    Bus(BusFault),
}

/// How an emulated run ended: the summary, the first failsafe and what the drivers'
/// watchdog said was wrong when it fired.
struct Run {
    summary: Summary,
    failsafe: Option<(f64, String)>,
    cause: Option<String>,
    malformed_frames: u32,
    trouble_log: Vec<String>,
}

impl Run {
    /// The first failsafe's name (the event's typed cause), `"none"` without one.
    fn failsafe_name(&self) -> &str {
        self.summary
            .events
            .iter()
            .find(|e| e.kind == "failsafe")
            .and_then(|e| e.cause.as_deref())
            .unwrap_or("none")
    }
    fn cause(&self) -> &str {
        self.cause.as_deref().unwrap_or("")
    }
    fn text(&self) -> String {
        format!(
            "{}\ncause: {:?}\ntrouble log:\n  {}",
            self.summary.to_text(),
            self.cause,
            self.trouble_log.join("\n  ")
        )
    }
}

/// Run `mission` (under missions/) on the emulated robot with its own scenario (bus and
/// node faults applied by the drivers) and `faults`, whose times count from half a
/// second into the mission.
fn run_mission(mission: &str, faults: Vec<Fault>, seed: u64) -> Run {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    run_mission_file(&root.join("missions").join(mission), faults, seed)
}

/// [`run_mission`] for a mission file anywhere.
fn run_mission_file(path: &std::path::Path, faults: Vec<Fault>, seed: u64) -> Run {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let loaded = parse::load_file(path).unwrap();
    let robot = parse::load_robot(&loaded, None, draisine_sim::robot::load_file).unwrap();
    let gains = GainTable::load(&root.join("missions/robots/passol-gains.ron")).unwrap();
    let registry = Registry::new(&robot, gains.clone());
    let limits = Limits::from_section(&robot.limits).within(&registry.envelope());
    let section = draisine_drivers::bus::load_file(&parse::robot_path(&loaded))
        .unwrap()
        .expect("passol.ron has a bus section");
    let nodes = draisine_drivers::bus::BusNodes::of(&section);
    let checked = check::check_with(&loaded, &limits, &registry, &nodes).unwrap();
    let mut runtime = Runtime::new(
        checked.automaton,
        &registry,
        limits,
        1.0 / robot.control_rate_hz,
    )
    .unwrap();
    let config = BusConfig::compile(&section).unwrap();
    let geometry = SteeringGeometry {
        wheelbase_m: robot.params.b.value,
        head_angle_rad: robot.eta_rad(),
        nominal_shift_m: robot.params.h_b.value,
    };
    let physics = SimPhysics::new(&robot, &checked.scenario, seed);
    let emulator = RobotEmulator::new(&config, geometry, physics);
    let bus = EmulatedBus::new(emulator, config.bitrate_bps, seed);
    let estimator = Box::new(StateEstimator::new(robot.params.b.value, &gains.estimator));
    let mut plant = RobotPlant::new(bus, config, geometry, estimator);
    plant.start().unwrap();
    plant.inject_scenario(&checked.scenario).unwrap();
    plant.arm();
    while !plant.all_enabled() {
        plant.actuate(&Command::default());
        plant.advance(0.002).unwrap();
    }
    // Half a second into the mission (the bus clock started before the mission did).
    let t = draisine_drivers::CanBus::now_s(plant.bus()) + 0.5;
    for fault in faults {
        match fault {
            Fault::Node(mut f) => {
                f.from_s += t;
                f.until_s += t;
                plant.bus_mut().nodes_mut().inject(f);
            }
            Fault::Bus(mut f) => {
                f.from_s += t;
                f.until_s += t;
                plant.bus_mut().inject(f);
            }
        }
    }
    let summary = runner::run(
        &mut runtime,
        &mut plant,
        &|_| None,
        &mut NullRecorder,
        &RunConfig { max_time_s: 20.0 },
    );
    let failsafe = summary
        .events
        .iter()
        .find(|e| e.kind == "failsafe")
        .map(|e| (e.t_s, e.detail.clone()));
    let cause = failsafe.as_ref().and_then(|(t, _)| plant.cause_at(*t));
    Run {
        malformed_frames: plant.observe().health.malformed_frames,
        trouble_log: plant
            .trouble_log()
            .iter()
            .map(|c| format!("{:.3} s: {}", c.t_s, c.describe()))
            .collect(),
        summary,
        failsafe,
        cause,
    }
}

fn run_standstill(fault: Fault) -> Run {
    run_mission("standstill.ron", vec![fault], 1)
}

/// A bus fault for the rest of the run.
fn bus(kind: BusFaultKind) -> Fault {
    Fault::Bus(BusFault {
        from_s: 0.0,
        until_s: f64::INFINITY,
        kind,
    })
}

/// Assert the run ended in its safe stop through failsafe `name`, with `cause` in what
/// the drivers said was wrong when it fired.
fn assert_failsafe(r: &Run, name: &str, cause: &str) {
    assert_eq!(r.failsafe_name(), name, "{}", r.text());
    assert_eq!(r.summary.outcome, Outcome::Failsafe, "{}", r.text());
    assert!(r.cause().contains(cause), "{}", r.text());
}

#[test]
fn a_drive_fault_ends_in_the_drive_fault_failsafe() {
    let r = run_standstill(Fault::Node(NodeFault {
        from_s: 0.0,
        until_s: f64::INFINITY,
        kind: NodeFaultKind::DriveFault {
            actuator: Actuator::Balancer,
            code: 0x2310,
        },
    }));
    // standstill.ron: Failsafe(name: "drive_fault", when: "drive_fault", then: SafeStop).
    // At zero speed the balancer is the only thing holding the robot up: with its drive in
    // fault the safe stop cannot balance and the run ends `fell`, after the failsafe.
    assert_eq!(r.failsafe_name(), "drive_fault", "{}", r.text());
    assert!(
        r.cause()
            .contains("balancer drive in fault, last EMCY 0x2310"),
        "{}",
        r.text()
    );
}

#[test]
fn a_rear_drive_fault_ends_in_the_drive_fault_failsafe_and_its_safe_stop() {
    let r = run_standstill(Fault::Node(NodeFault {
        from_s: 0.0,
        until_s: f64::INFINITY,
        kind: NodeFaultKind::DriveFault {
            actuator: Actuator::RearWheel,
            code: 0x3210,
        },
    }));
    // The balancer still holds the robot up: the safe stop finishes.
    assert_failsafe(
        &r,
        "drive_fault",
        "rear_wheel drive in fault, last EMCY 0x3210",
    );
}

#[test]
fn a_silent_imu_ends_in_the_sensor_stale_failsafe() {
    let r = run_standstill(Fault::Node(NodeFault {
        from_s: 0.0,
        until_s: f64::INFINITY,
        kind: NodeFaultKind::Silent { node: 10 },
    }));
    // standstill.ron: Failsafe(name: "sensor_stale", when: "sensor_age > 50 ms", …).
    assert_failsafe(&r, "sensor_stale", "IMU stale");
}

#[test]
fn bus_off_ends_in_the_sensor_stale_failsafe() {
    let r = run_standstill(bus(BusFaultKind::BusOff));
    assert_failsafe(&r, "sensor_stale", "CAN controller bus-off");
}

#[test]
fn a_lost_heartbeat_ends_in_the_heartbeat_failsafe() {
    // bus-fault.ron: NodeFault(kind: NoHeartbeat(node: 3), from: "2 s") from its own
    // scenario, and Failsafe(name: "node_lost", when: "heartbeat_lost", then: SafeStop).
    let r = run_mission("bus-fault.ron", vec![], 1);
    assert_failsafe(&r, "node_lost", "heartbeat lost (node 3)");
    // Within the consumer time (150 ms) after the last heartbeat, which came at most one
    // heartbeat period (50 ms) before the fault began at 2 s; plus one 2 ms cycle.
    let (t, _) = r.failsafe.clone().unwrap_or_default();
    assert!(
        t > 2.0 + 0.150 - 0.050 && t <= 2.0 + 0.150 + 0.002,
        "{}",
        r.text()
    );
    assert!(r.summary.expected, "{}", r.text());
}

#[test]
fn a_lost_imu_heartbeat_ends_in_the_heartbeat_failsafe() {
    // The IMU (node 10) stops its heartbeat but keeps sending its frames: only the
    // heartbeat consumer can see it.
    let r = run_mission(
        "bus-fault.ron",
        vec![Fault::Node(NodeFault {
            from_s: 0.0,
            until_s: f64::INFINITY,
            kind: NodeFaultKind::NoHeartbeat { node: 10 },
        })],
        2,
    );
    assert_failsafe(&r, "node_lost", "heartbeat lost (node 10)");
    let (t, _) = r.failsafe.clone().unwrap_or_default();
    // The fault began 0.5 s into the mission, before the scenario's node 3 fault at 2 s.
    assert!(t < 2.0, "{}", r.text());
}

#[test]
fn heavy_loss_of_the_imu_frames_ends_in_the_sensor_stale_failsafe() {
    // 95% of the frames the IMU (node 10) sends lost: from any cycle, one of its frames is
    // lost 25 cycles running (the 50 ms bound) with probability 0.95^25 = 0.28, so the
    // stale bound is crossed within a few tenths of a second. The safe stop then balances
    // on a roll estimate that 5 % of the IMU's frames barely correct, and the emulated
    // frame falls (judged on its true roll; issue 18: it used to be reported held after
    // its `hold` while toppling).
    let r = run_standstill(bus(BusFaultKind::LossFrom {
        probability: 0.95,
        node: 10,
    }));
    assert_eq!(r.failsafe_name(), "sensor_stale", "{}", r.text());
    assert_eq!(r.summary.outcome, Outcome::Fell, "{}", r.text());
    assert!(r.cause().contains("IMU stale"), "{}", r.text());
}

#[test]
fn light_frame_loss_does_not_end_the_mission() {
    // 5% of every frame lost for the whole 10 s balance: a sample older than 50 ms needs
    // one frame missing 25 cycles in a row (it or the SYNC lost: 0.0975^25 = 5e-26), and
    // a drive's SYNC monitor 10 lost SYNCs in a row (0.05^10 = 1e-13 a cycle).
    let r = run_standstill(bus(BusFaultKind::Loss {
        probability: 0.05,
        cob_ids: (0, 0x7FF),
    }));
    assert_eq!(r.summary.outcome, Outcome::Completed, "{}", r.text());
    assert_eq!(r.failsafe_name(), "none", "{}", r.text());
}

#[test]
fn a_delay_beyond_the_stale_bound_ends_in_the_sensor_stale_failsafe() {
    // Every frame to the computer 80 ms late: when the delay begins no frame comes for
    // 80 ms, more than standstill.ron's 50 ms bound.
    let r = run_standstill(bus(BusFaultKind::Delay { delay_s: 0.080 }));
    assert_failsafe(&r, "sensor_stale", "stale");
}

#[test]
fn malformed_frames_are_counted_and_ignored_and_the_mission_completes() {
    // 20% of the frames to the computer cut or garbled for 2 s of the balance.
    let r = run_standstill(Fault::Bus(BusFault {
        from_s: 0.0,
        until_s: 2.0,
        kind: BusFaultKind::Malformed { probability: 0.2 },
    }));
    assert_eq!(r.summary.outcome, Outcome::Completed, "{}", r.text());
    // About 0.2 × 9 frames a cycle (6 TPDOs, 2 IMU, 1 encoder) × 1000 cycles were
    // corrupted; one whose random length (0..=8) happens to fit passes as a good one, so
    // 8/9 of them are caught: ask for a tenth at least.
    assert!(r.malformed_frames > 180, "{}", r.malformed_frames);
    assert!(
        r.trouble_log
            .iter()
            .any(|l| l.contains("malformed frames ignored")),
        "{}",
        r.text()
    );
}

#[test]
fn a_bus_error_failsafe_fires_on_bus_off_before_the_samples_go_stale() {
    // A mission with a failsafe on the `bus_errors` count: bus-off is reported as a bus
    // error at once, 50 ms before the stale bound would fire.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let text = std::fs::read_to_string(root.join("missions/standstill.ron"))
        .unwrap()
        .replace(
            "robots/passol.ron",
            &root.join("missions/robots/passol.ron").display().to_string(),
        )
        .replace(
            "    failsafes: [\n",
            "    failsafes: [\n        Failsafe(name: \"bus\", when: \"bus_errors > 0\", then: SafeStop),\n",
        );
    let dir = std::env::temp_dir().join(format!("draisine-mission-faults-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bus-errors.ron");
    std::fs::write(&path, text).unwrap();
    let r = run_mission_file(&path, vec![bus(BusFaultKind::BusOff)], 1);
    assert_failsafe(&r, "bus", "CAN controller bus-off");
}

/// Issue 18: the emulator's IMU sends a frame only for a sample its sensor model took, so
/// sensor-fault.ron's `SensorFault(sensor: Imu, fault: Dropout, at: "6 s")` stops the IMU's
/// frames and the drivers see the stream age (before, the emulated IMU kept sending frozen
/// values, no failsafe fired and the run "completed"). `sensor_stale` is
/// `sensor_age > 50 ms`; the emulator withholds frames once the sample is 5 SYNC periods
/// (10 ms) old, so the failsafe fires within 6 s + 60 ms and a cycle.
#[test]
fn an_imu_dropout_on_the_emulated_robot_ends_in_sensor_stale() {
    let r = run_mission("sensor-fault.ron", vec![], 1);
    assert_eq!(r.failsafe_name(), "sensor_stale", "{}", r.text());
    assert!(r.cause().contains("IMU stale"), "{}", r.text());
    let (t, _) = r.failsafe.clone().unwrap_or_default();
    assert!(t > 6.0 && t <= 6.0 + 0.060 + 0.002, "{}", r.text());
}

/// Issue 18: a dropout of any encoder ages `sensor_age` on the emulated robot as in
/// `sim`: the emulator stops that encoder's frames (a joint encoder's drive TPDOs, the
/// wheel encoder node's frame) while the simulated stream takes no sample, the drivers'
/// per-stream age grows and sensor-fault.ron's `sensor_age > 50 ms` fires. Before, the
/// emulator kept sending the held values and the encoders never aged. The fault is
/// sensor-fault.ron's own, at 6 s for 80 ms, with the encoder in place of the IMU; the
/// bound is the IMU test's: 50 ms, the 10 ms the emulator waits, a 2 ms cycle.
#[test]
fn an_encoder_dropout_on_the_emulated_robot_ends_in_sensor_stale() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = std::env::temp_dir().join(format!("draisine-encoder-dropout-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for encoder in ["BalancerEncoder", "SteeringEncoder", "WheelEncoder"] {
        let text = std::fs::read_to_string(root.join("missions/sensor-fault.ron"))
            .unwrap()
            .replace(
                "robots/passol.ron",
                &root
                    .join("missions/robots/passol.ron")
                    .display()
                    .to_string(),
            )
            .replace("sensor: Imu", &format!("sensor: {encoder}"));
        let path = dir.join(format!("{encoder}.ron"));
        std::fs::write(&path, text).unwrap();
        let r = run_mission_file(&path, vec![], 1);
        assert_eq!(r.failsafe_name(), "sensor_stale", "{encoder}: {}", r.text());
        assert!(
            r.cause().contains("encoders stale"),
            "{encoder}: {}",
            r.text()
        );
        let (t, _) = r.failsafe.clone().unwrap_or_default();
        assert!(
            t > 6.0 && t <= 6.0 + 0.060 + 0.002,
            "{encoder}: {}",
            r.text()
        );
    }
}
