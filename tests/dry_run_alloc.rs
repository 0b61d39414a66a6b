//! A dry run's ticks allocate nothing: with a counting global allocator, a sweep run of the
//! standstill (a 10 s checkpoint, 10 000 ticks at 1 kHz) allocates exactly as often as the
//! same run cut to 2 s (2 000 ticks). Every allocation is then in building the run (the
//! runtime, the plant, the summary's and segment statistics' buffers), none per tick.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::Ordering;

use draisine::dry_run::DryRun;
use draisine::inputs::{Inputs, Overrides};
use draisine::sweep::{RunSpec, SweepRunner};
use draisine_engine::runner::RunConfig;

#[path = "../engine/tests/common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::{ALLOCATIONS, ARMED};

/// Allocations of one sweep run of the standstill with its checkpoint this long.
fn allocations(duration: &str) -> usize {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("missions");
    let text = std::fs::read_to_string(dir.join("standstill.ron"))
        .expect("standstill")
        .replace("duration: \"10 s\"", &format!("duration: \"{duration}\""));
    let robot = dir.join("robots/passol.ron");
    let text = text.replace(
        "\"robots/passol.ron\"",
        &format!("{:?}", robot.display().to_string()),
    );
    let path = std::env::temp_dir().join(format!(
        "draisine-alloc-{}-{duration}.ron",
        std::process::id()
    ));
    std::fs::write(&path, text).expect("writes the mission");
    let inputs = Inputs::load(&path, &Overrides::default()).expect("loads");
    let dry = DryRun::new(&inputs, RunConfig::default());
    // The nominal mass drawn: a run that completes, so both lengths see the same events.
    let spec = RunSpec {
        index: 0,
        seed: 7,
        parameters: BTreeMap::from([("m".to_string(), 51.2)]),
        fault: None,
    };
    ALLOCATIONS.store(0, Ordering::Relaxed);
    ARMED.with(|a| a.set(true));
    let result = dry.run(&spec);
    ARMED.with(|a| a.set(false));
    assert!(result.success, "{result:?}");
    assert!(
        result.sim_time_s > 0.9 * duration.trim_end_matches(" s").parse::<f64>().expect("s"),
        "{result:?}"
    );
    ALLOCATIONS.load(Ordering::Relaxed)
}

#[test]
fn sweep_run_ticks_do_not_allocate() {
    let short = allocations("2 s");
    let long = allocations("10 s");
    assert!(short > 0, "building a run allocates: the counter works");
    assert_eq!(long, short, "8000 more ticks, no more allocations");
}
