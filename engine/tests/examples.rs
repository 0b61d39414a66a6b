//! The example missions in `missions/` load, check, compile and run on the toy plant.

mod common;

use common::*;
use draisine_engine::mission::{check, parse};
use draisine_engine::record::NullRecorder;
use draisine_engine::runner::{self, RunConfig};
use draisine_engine::runtime::Runtime;
use draisine_engine::scenario::{ScenarioItem, SensorFault, Trigger};

fn run_example(name: &str) -> draisine_engine::runner::Summary {
    run_example_with(name, ToyPlant::new())
}

fn run_example_with(name: &str, plant: ToyPlant) -> draisine_engine::runner::Summary {
    let path = missions_dir().join(name);
    let loaded = parse::load_file(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
    let robot = parse::load_robot(&loaded, None, draisine_engine::robot::load_file)
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let limits = draisine_engine::limits::Limits::from_section(&robot.limits);
    let checked = check::check(&loaded, &limits, &TestRegistry::default())
        .unwrap_or_else(|e| panic!("{name}: {e:?}"));
    let automaton = checked.automaton;
    let mut rt = Runtime::new(automaton, &TestRegistry::default(), toy_limits(), 1e-3).unwrap();
    let mut plant = plant;
    // The toy plant applies the scenario's sensor dropouts (the only item it models).
    for item in &checked.scenario.items {
        if let ScenarioItem::Sensor {
            fault: SensorFault::Dropout,
            at: Trigger::AtTime(t),
            ..
        } = item
        {
            plant.stale_from = Some(*t);
        }
    }
    runner::run(
        &mut rt,
        &mut plant,
        &|_| None,
        &mut NullRecorder,
        &RunConfig { max_time_s: 300.0 },
    )
}

#[test]
fn standstill_completes() {
    let s = run_example("standstill.ron");
    println!("{}", s.to_text());
    assert_eq!(s.outcome.name(), "completed");
}

#[test]
fn path_tour_completes() {
    let s = run_example("path-tour.ron");
    println!("{}", s.to_text());
    assert_eq!(s.outcome.name(), "completed");
}

#[test]
fn rubble_crossing_completes() {
    let s = run_example("rubble-crossing.ron");
    assert_eq!(s.outcome.name(), "completed", "{}", s.to_text());
}

#[test]
fn disaster_area_completes() {
    let s = run_example("disaster-area.ron");
    println!("{}", s.to_text());
    assert_eq!(s.outcome.name(), "completed", "{}", s.to_text());
}

#[test]
fn sensor_fault_ends_in_its_declared_safe_stop() {
    let s = run_example("sensor-fault.ron");
    assert_eq!(s.outcome.name(), "failsafe", "{}", s.to_text());
    assert!(s.expected, "the mission declares `expect: SafeStop`");
    // The IMU stops at 6 s; `sensor_age > 50 ms` fires one tick after 6.05 s (the toy
    // reports the age exactly), so the failsafe event lies in (6.05, 6.052] s.
    let f = s
        .events
        .iter()
        .find(|e| e.kind == "failsafe")
        .expect("a failsafe fired");
    assert!(
        f.detail.starts_with("sensor_stale: drive -> safe_stop"),
        "{}",
        f.detail
    );
    assert!(f.t_s > 6.05 && f.t_s <= 6.052, "{}", f.t_s);
    // The safe stop holds 2 s after stopping (`hold: "2 s"`).
    let stop = s.modes.last().unwrap();
    assert_eq!(stop.name, "safe_stop");
    assert!(stop.exit_s - stop.enter_s >= 2.0);
}
