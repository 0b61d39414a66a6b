//! One `update` of each controller and of the estimator (issue 3: ≤ 1 µs each).

use criterion::{Criterion, criterion_group, criterion_main};
use draisine_behaviours::balance::{LqrBalance, OutputZeroingBalance};
use draisine_behaviours::flywheel::{FlywheelBalance, ShiftPolicy};
use draisine_behaviours::model::{BalancerGeometry, DesignParams};
use draisine_behaviours::{GainTable, StateEstimator};
use draisine_engine::{Behaviour, Estimator, Measurement, Observation, Reference};
use std::hint::black_box;

fn obs() -> Observation {
    Observation {
        alpha: 0.02,
        alpha_dot: -0.1,
        beta: 0.3,
        beta_dot: 1.2,
        shift: 0.25,
        ..Observation::default()
    }
}

fn bench(c: &mut Criterion) {
    let g = match GainTable::passol() {
        Ok(g) => g,
        Err(e) => panic!("{e}"),
    };
    let p = DesignParams::thesis();
    let geo = BalancerGeometry::passol();
    let o = obs();
    let r = Reference::default();
    let mut oz = OutputZeroingBalance::with_geometry(p, geo, &g.output_zeroing);
    c.bench_function("output_zeroing update", |b| {
        b.iter(|| oz.update(black_box(&o), black_box(&r), 1e-3))
    });
    let mut lqr = match LqrBalance::new(p, &g.lqr, &g.output_zeroing) {
        Ok(l) => l,
        Err(e) => panic!("{e}"),
    };
    c.bench_function("lqr update", |b| {
        b.iter(|| lqr.update(black_box(&o), black_box(&r), 1e-3))
    });
    for policy in [
        ShiftPolicy::Balancer,
        ShiftPolicy::Flywheel,
        ShiftPolicy::Switching,
    ] {
        let mut fw = FlywheelBalance::new(p, geo, &g.output_zeroing, &g.flywheel, policy);
        c.bench_function(&format!("flywheel {policy:?} update"), |b| {
            b.iter(|| fw.update(black_box(&o), black_box(&r), 1e-3))
        });
    }
    let mut est = StateEstimator::new(p.b, &g.estimator);
    let m = Measurement {
        imu_roll: 0.01,
        imu_roll_rate: 0.02,
        phi: 0.05,
        wheel_speed: 2.0,
        beta: 0.1,
        ..Measurement::default()
    };
    est.reset(&m);
    c.bench_function("estimator update", |b| {
        b.iter(|| est.update(black_box(&m), 1e-3))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
