//! `update` never allocates (STYLE: no allocation on the real-time path): a counting
//! global allocator around every behaviour's and the estimator's `update`.

mod common;
use common::*;
use draisine_behaviours::StateEstimator;
use draisine_behaviours::balance::{LqrBalance, OutputZeroingBalance};
use draisine_behaviours::cooperative::CooperativeBalance;
use draisine_behaviours::flywheel::{FlywheelBalance, ShiftPolicy};
use draisine_behaviours::model::{BalancerGeometry, DesignParams};
use draisine_behaviours::track::{Tracker, figure_eight};
use draisine_engine::mission::path::{Pose, SpeedProfile};
use draisine_engine::{Behaviour, Estimator, Measurement, Observation, Reference};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn updates_do_not_allocate() {
    let r = robot();
    let g = gains();
    let p = DesignParams::from_robot(&r);
    let geo = BalancerGeometry::from_robot(&r, &p);
    let chain = OutputZeroingBalance::with_geometry(p, geo, &g.output_zeroing);
    let coop =
        CooperativeBalance::new(p, &g.cooperative, chain.clone(), geo.shift_out).expect("lqr");
    let path = Arc::new(figure_eight(6.0, 8.0, 1, Pose::default()));
    let len = path.length();
    let mut behaviours: Vec<Box<dyn Behaviour>> = vec![
        Box::new(chain),
        Box::new(LqrBalance::new(p, &g.lqr, &g.output_zeroing).expect("lqr")),
        Box::new(FlywheelBalance::new(
            p,
            geo,
            &g.output_zeroing,
            &g.flywheel,
            ShiftPolicy::Switching,
        )),
        Box::new(coop.clone()),
        Box::new(Tracker::new(
            path,
            SpeedProfile::constant(2.0, len),
            coop,
            &g.tracker,
            1.0,
            p.m + p.m_b,
        )),
    ];
    let mut est = StateEstimator::new(p.b, &g.estimator);
    let m0 = Measurement {
        imu_roll: 0.01,
        wheel_speed: 2.0,
        shift: 0.25,
        ..Measurement::default()
    };
    est.reset(&m0);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for k in 0..2000 {
        let t = k as f64 * 1e-3;
        let m = Measurement {
            t_s: t,
            imu_roll: 0.05 * (3.0 * t).sin(),
            imu_roll_rate: 0.15 * (3.0 * t).cos(),
            beta: 0.3 * (2.0 * t).sin(),
            phi: 0.1 * t.sin(),
            wheel_speed: 2.0,
            ..m0
        };
        let o: Observation = est.update(&m, 1e-3);
        for b in behaviours.iter_mut() {
            let _ = b.update(
                &o,
                &Reference {
                    gamma: 1.0,
                    ..Reference::default()
                },
                1e-3,
            );
            let _ = b.status();
        }
    }
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    assert_eq!(after - before, 0, "allocations in update");
}
