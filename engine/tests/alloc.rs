//! A counting global allocator shows that a runtime tick allocates nothing once the run
//! has started (the guard evaluation, transitions, dispatch, clamp and recording).

mod common;

use std::sync::atomic::Ordering;

use common::*;
use draisine_engine::plant::Plant;
use draisine_engine::record::NullRecorder;

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::{ALLOCATIONS, ARMED};

#[test]
fn ticks_do_not_allocate() {
    // disaster-area: tracking, sub-missions, a wheelie turn, failsafes with dwell.
    let text = std::fs::read_to_string(missions_dir().join("disaster-area.ron")).unwrap();
    let mut rt = runtime_for(&text, &TestRegistry::default());
    let mut plant = ToyPlant::new();
    let mut ticks = 0u64;
    let mut armed_ticks = 0u64;
    while rt.finished().is_none() && ticks < 200_000 {
        let o = plant.observe();
        // Arm the counter after the first tick (start-up may allocate).
        ARMED.with(|a| a.set(ticks > 0));
        let out = rt.tick(&o, None, &mut NullRecorder);
        ARMED.with(|a| a.set(false));
        if ticks > 0 {
            armed_ticks += 1;
        }
        plant.actuate(&out.command);
        plant.advance(1e-3).unwrap();
        ticks += 1;
    }
    assert!(armed_ticks > 100_000, "the run covered {armed_ticks} ticks");
    assert_eq!(rt.finished().map(|o| o.name()), Some("completed"));
    assert_eq!(
        ALLOCATIONS.load(Ordering::Relaxed),
        0,
        "allocations in {armed_ticks} ticks"
    );
}
