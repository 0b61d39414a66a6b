//! Bus faults injected during an emulated mission end in the mission's declared
//! failsafe, through the whole chain: emulated node or bus → drivers' watchdog →
//! `Observation::health` → the engine's failsafe guards. The simulator is the physics
//! (feature `emulator-sim`), the behaviours and estimator are `draisine-behaviours'`.

mod common;

use draisine_behaviours::estimator::StateEstimator;
use draisine_behaviours::gains::GainTable;
use draisine_behaviours::registry::Registry;
use draisine_drivers::emulator::{NodeFault, NodeFaultKind, RobotEmulator};
use draisine_drivers::sim_physics::SimPhysics;
use draisine_drivers::transport::emulated::{BusFault, BusFaultKind, EmulatedBus};
use draisine_drivers::{BusConfig, RobotPlant, SteeringGeometry};
use draisine_engine::limits::Limits;
use draisine_engine::log::NullRecorder;
use draisine_engine::mission::{check, compile, parse};
use draisine_engine::registry::BehaviourRegistry;
use draisine_engine::runner::{self, RunConfig, Summary};
use draisine_engine::runtime::Runtime;
use draisine_engine::scenario::Actuator;
use draisine_engine::{Command, Plant};

enum Fault {
    Node(NodeFault),
    Bus(BusFault),
}

fn run_standstill(fault: Fault) -> Summary {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let loaded = parse::load_file(&root.join("missions/standstill.ron")).unwrap();
    let robot = parse::load_robot(&loaded, None).unwrap();
    let gains = GainTable::load(&root.join("missions/robots/passol-gains.ron")).unwrap();
    let registry = Registry::new(&robot, gains.clone());
    let limits = Limits::from_robot(&robot).within(&registry.envelope());
    let checked = check::check(&loaded, &limits).unwrap();
    let mut runtime = Runtime::new(
        compile::compile(&checked),
        &registry,
        limits,
        1.0 / robot.control_rate_hz,
    )
    .unwrap();
    let config = BusConfig::compile(&common::bus_section()).unwrap();
    let geometry = SteeringGeometry {
        wheelbase_m: robot.params.b.value,
        head_angle_rad: robot.eta_rad(),
        nominal_shift_m: robot.params.h_b.value,
    };
    let physics = SimPhysics::new(&robot, &checked.scenario, 1);
    let emulator = RobotEmulator::new(&config, geometry, physics);
    let bus = EmulatedBus::new(emulator, config.bitrate_bps, 1);
    let estimator = Box::new(StateEstimator::new(robot.params.b.value, &gains.estimator));
    let mut plant = RobotPlant::new(bus, config, geometry, estimator);
    plant.start().unwrap();
    plant.arm();
    while !plant.all_enabled() {
        plant.actuate(&Command::default());
        plant.advance(0.002).unwrap();
    }
    // Half a second into the mission (the bus clock started before the mission did).
    let t = draisine_drivers::CanBus::now_s(plant.bus()) + 0.5;
    match fault {
        Fault::Node(mut f) => {
            f.from_s += t;
            plant.bus_mut().nodes_mut().inject(f);
        }
        Fault::Bus(mut f) => {
            f.from_s += t;
            plant.bus_mut().inject(f);
        }
    }
    runner::run(
        &mut runtime,
        &mut plant,
        &|_| None,
        &mut NullRecorder,
        &RunConfig { max_time_s: 20.0 },
    )
}

fn first_failsafe(s: &Summary) -> String {
    s.events
        .iter()
        .find(|e| e.kind == "failsafe")
        .map(|e| e.detail.clone())
        .unwrap_or_else(|| format!("no failsafe: {}", s.to_text()))
}

#[test]
fn a_drive_fault_ends_in_the_drive_fault_failsafe() {
    let s = run_standstill(Fault::Node(NodeFault {
        from_s: 0.0,
        until_s: f64::INFINITY,
        kind: NodeFaultKind::DriveFault {
            actuator: Actuator::Balancer,
            emcy_code: 0x2310,
        },
    }));
    // standstill.ron: Failsafe(name: "drive_fault", when: "drive_fault", then: SafeStop).
    assert!(
        first_failsafe(&s).starts_with("drive_fault"),
        "{}",
        s.to_text()
    );
}

#[test]
fn a_silent_imu_ends_in_the_sensor_stale_failsafe() {
    let s = run_standstill(Fault::Node(NodeFault {
        from_s: 0.0,
        until_s: f64::INFINITY,
        kind: NodeFaultKind::Silent { node: 10 },
    }));
    // standstill.ron: Failsafe(name: "sensor_stale", when: "sensor_age > 50 ms", …).
    assert!(
        first_failsafe(&s).starts_with("sensor_stale"),
        "{}",
        s.to_text()
    );
}

#[test]
fn bus_off_ends_in_the_sensor_stale_failsafe() {
    let s = run_standstill(Fault::Bus(BusFault {
        from_s: 0.0,
        until_s: f64::INFINITY,
        kind: BusFaultKind::BusOff,
    }));
    assert!(
        first_failsafe(&s).starts_with("sensor_stale"),
        "{}",
        s.to_text()
    );
}
