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

#[test]
fn ticks_that_fire_failsafes_do_not_allocate() {
    // A recovery failsafe, then the safe stop's failsafe with several signals in its text
    // (written at the firing tick, into the buffer sized when the runtime was built), then
    // the safe stop's timeout and its quick stop: none allocates.
    let text = mission(
        r#"Balance(name: "ride", duration: "10 s")"#,
        r#"safe_stop: SafeStop(hold: "1 s", timeout: "2 s"),
           modes: [Balance(name: "steady", duration: "1 s", next: "ride")],"#,
    )
    .replace(
        "failsafes: [",
        r#"failsafes: [
            Failsafe(name: "early", when: "time > 0.5 s and time < 0.6 s", then: Goto("steady")),
            Failsafe(name: "late", when: "time > 2 s and abs(roll) < 10 deg and speed < 5 m/s and not drive_fault for 10 ms", then: SafeStop), "#,
    );
    let mut rt = runtime_for(&text, &TestRegistry::default());
    let mut plant = ToyPlant::new();
    let mut ticks = 0u64;
    let mut events = Vec::with_capacity(16);
    while rt.finished().is_none() && ticks < 20_000 {
        // The toy's wheel never stops: the safe stop runs to its timeout.
        plant.o.v_r = 1.0;
        let o = plant.observe();
        ARMED.with(|a| a.set(ticks > 0));
        let out = rt.tick(&o, None, &mut NullRecorder);
        ARMED.with(|a| a.set(false));
        for e in rt.events() {
            if events.len() < events.capacity() {
                events.push(*e);
            }
        }
        plant.actuate(&out.command);
        plant.advance(1e-3).unwrap();
        ticks += 1;
    }
    use draisine_engine::record::EventKind;
    let fired: Vec<&str> = events
        .iter()
        .map(|e| rt.describe(e))
        .filter(|e| e.kind == EventKind::Failsafe)
        .map(|e| e.message)
        .collect();
    assert_eq!(fired.len(), 2, "{fired:?}");
    // The whole text fitted its buffer: every signal the guard reads, then the dwell.
    assert!(
        fired[1].starts_with("late: ride -> safe_stop: ")
            && fired[1].contains("(time = 2.0")
            && fired[1].contains(", roll = ")
            && fired[1].contains(" deg, speed = 1.000 m/s, drive_fault = false; held 10 ms)"),
        "{}",
        fired[1]
    );
    assert_eq!(rt.finished().map(|o| o.name()), Some("quick_stop"));
    assert_eq!(
        ALLOCATIONS.load(Ordering::Relaxed),
        0,
        "allocations in {ticks} ticks"
    );
}
