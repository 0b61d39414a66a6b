//! Nothing allocates in the robot cycle: a counting global allocator around 500 cycles
//! of the armed robot on the emulated bus (the driver, the emulated bus and the emulated
//! nodes together), after start-up.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use draisine_engine::Plant;

struct Counting;
static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn the_cycle_does_not_allocate() {
    let mut plant = common::emulated_plant(common::LinearPhysics::at_roll(0.0), 21);
    plant.arm();
    let k = common::balance_gain();
    for _ in 0..20 {
        let o = plant.observe();
        plant.actuate(&common::balance(&k, &o));
        plant.advance(0.002).unwrap();
    }
    plant.bus_mut().nodes_mut().physics_mut().x[0] = 0.02;
    COUNTING.store(true, Ordering::SeqCst);
    for _ in 0..500 {
        let o = plant.observe();
        plant.actuate(&common::balance(&k, &o));
        plant.advance(0.002).unwrap();
    }
    COUNTING.store(false, Ordering::SeqCst);
    assert!(plant.all_enabled());
    assert_eq!(
        ALLOCS.load(Ordering::SeqCst),
        0,
        "allocations in 500 cycles"
    );
}
