//! The example missions in `missions/` load, check, compile and run on the toy plant.

mod common;

use common::*;
use draisine_engine::mission::{check, compile, parse};
use draisine_engine::runner::{self, RunConfig};
use draisine_engine::runtime::{NullRecorder, Runtime};

fn run_example(name: &str) -> draisine_engine::runner::Summary {
    let path = missions_dir().join(name);
    let loaded = parse::load_file(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
    let robot = parse::load_robot(&loaded, None).unwrap_or_else(|e| panic!("{name}: {e}"));
    let limits = draisine_engine::limits::Limits::from_robot(&robot);
    let checked = check::check(&loaded, &limits).unwrap_or_else(|e| panic!("{name}: {e:?}"));
    let automaton = compile::compile(&checked);
    let mut rt = Runtime::new(automaton, &TestRegistry::default(), toy_limits(), 1e-3).unwrap();
    let mut plant = ToyPlant::new();
    runner::run(
        &mut rt,
        &mut plant,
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
