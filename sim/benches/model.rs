//! Speed of the plant (issue 2's targets on this machine: case-1 RK4 step ≤ 100 ns, full
//! model RK4 step ≤ 300 ns, no heap allocation per step) and of `draisine model response`
//! (issue 17: 2,000,000 case-1 steps in ≤ 0.2 s of CPU, the sampling nearly free beside
//! the steps). `cargo bench -p draisine-sim`.
//!
//! Each benchmark is measured twice: in wall time (criterion's default) and, on Linux, in
//! the thread's CPU time (`clock_gettime(CLOCK_THREAD_CPUTIME_ID)`, group `cpu/`), because
//! the machine is shared by several builds at once and wall time then counts the time the
//! benchmark waits for a core. (No allocation per step is tested in `tests/plant.rs`.)

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use draisine_engine::scenario::Scenario;
use draisine_engine::{Command, Plant};
use draisine_sim::case1::BalancerOnly;
use draisine_sim::flywheel::{FlywheelBalancer, ShiftParams};
use draisine_sim::full::{FullModel, ix};
use draisine_sim::ode::{OdeSystem, rk4_step};
use draisine_sim::response::{Integrator, ResponseModel, Setup};
use draisine_sim::robot::load_str;
use draisine_sim::{ModelParams, ObservationSource, SimOptions, SimPlant};

/// The calling thread's CPU time, as a criterion measurement.
#[cfg(target_os = "linux")]
#[allow(dead_code)] // every bench uses a part of it
#[path = "common/cpu.rs"]
mod cpu;

fn bench_all<M: criterion::measurement::Measurement + 'static>(c: &mut Criterion<M>, prefix: &str) {
    let p = ModelParams::thesis();
    // The Fig. 2.10 start: a bounded swing, so stepping on and on stays representative.
    let x1 = [170f64.to_radians(), -10f64.to_radians(), 0.0, 0.0];
    let case1 = BalancerOnly::new(p);
    c.bench_function(&format!("{prefix}case1 rhs"), |b| {
        b.iter(|| case1.rhs(0.0, black_box(&x1)))
    });
    c.bench_function(&format!("{prefix}case1 rk4 step"), |b| {
        let mut x = x1;
        b.iter(|| rk4_step(&case1, 0.0, black_box(&mut x), 1e-3))
    });

    // `draisine model response`'s computation (Fig. 2.10's start, 10 s at 1 ms) beside the
    // same 10,000 RK4 steps alone: the difference is what sampling (energy, extrema) costs.
    let setup = Setup {
        model: ResponseModel::BalancerOnly,
        init: &[(0, x1[0]), (1, x1[1])],
        speed: 0.0,
        duration: 10.0,
        dt: 1e-3,
        integrator: Integrator::Rk4,
    };
    c.bench_function(
        &format!("{prefix}case1 response 10 s (10,000 RK4 steps)"),
        |b| {
            b.iter(|| {
                setup
                    .run(&p, |t, x| {
                        black_box((t, x));
                    })
                    .unwrap()
            })
        },
    );
    c.bench_function(&format!("{prefix}case1 10,000 RK4 steps alone"), |b| {
        b.iter(|| {
            let mut x = x1;
            for k in 0..10_000 {
                rk4_step(&case1, k as f64 * 1e-3, &mut x, 1e-3);
            }
            black_box(x)
        })
    });

    let mut xf = [0.0; 10];
    xf[ix::ALPHA] = 0.05;
    xf[ix::BETA] = -0.1;
    xf[ix::SIGMA] = 0.05;
    xf[ix::V_R] = 3.0;
    let full = FullModel::new(p);
    c.bench_function(&format!("{prefix}full rhs"), |b| {
        b.iter(|| full.rhs(0.0, black_box(&xf)))
    });
    c.bench_function(&format!("{prefix}full rk4 step"), |b| {
        b.iter(|| {
            // From the same state each time (the unforced bicycle falls): copy, then step.
            let mut x = black_box(xf);
            rk4_step(&full, 0.0, &mut x, 1e-3);
            x
        })
    });

    let fw = FlywheelBalancer::new(p, ShiftParams::thesis());
    c.bench_function(&format!("{prefix}flywheel rk4 step"), |b| {
        let mut x = [x1[0], x1[1], 0.0, 0.0, 0.25, 0.0];
        b.iter(|| rk4_step(&fw, 0.0, black_box(&mut x), 1e-3))
    });

    let robot = load_str(
        include_str!("../../missions/robots/passol.ron"),
        "passol.ron",
    )
    .unwrap();
    let mut plant = SimPlant::new(
        &robot,
        &Scenario::default(),
        SimOptions::default(),
        ObservationSource::PerfectState,
    );
    let mut x0 = [0.0; 10];
    x0[ix::ALPHA] = std::f64::consts::PI;
    // The hanging bicycle: no ground under it.
    plant.set_ground(false);
    plant.set_state(x0, 0.25);
    let mut ticks = 0u64;
    c.bench_function(
        &format!("{prefix}SimPlant tick (full model, sensors, 1 ms)"),
        |b| {
            b.iter(|| {
                // Restart every simulated second: the free steering of the hanging bicycle
                // drifts off over thousands of seconds.
                ticks += 1;
                if ticks.is_multiple_of(1000) {
                    plant.set_state(x0, 0.25);
                }
                let o = plant.observe();
                plant.actuate(&Command {
                    tau_b: black_box(0.0 * o.alpha),
                    shift_target: 0.25,
                    ..Command::default()
                });
                plant.advance(1e-3).unwrap();
            })
        },
    );
}

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(std::time::Duration::from_secs(1))
        .measurement_time(std::time::Duration::from_secs(3))
}

fn wall_bench(c: &mut Criterion) {
    bench_all(c, "");
}

criterion_group! {
    name = wall;
    config = config();
    targets = wall_bench
}

#[cfg(target_os = "linux")]
fn cpu_bench(c: &mut Criterion<cpu::ThreadCpuTime>) {
    bench_all(c, "cpu/");
}

#[cfg(target_os = "linux")]
criterion_group! {
    name = cpu_time;
    config = config().with_measurement(cpu::ThreadCpuTime);
    targets = cpu_bench
}

#[cfg(target_os = "linux")]
criterion_main!(wall, cpu_time);
#[cfg(not(target_os = "linux"))]
criterion_main!(wall);
