//! A counting global allocator shows that a runtime tick allocates nothing once the run
//! has started (the guard evaluation, transitions, dispatch, clamp and recording).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use common::*;
use draisine_engine::log::NullRecorder;
use draisine_engine::plant::Plant;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if ARMED.with(|a| a.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if ARMED.with(|a| a.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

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
