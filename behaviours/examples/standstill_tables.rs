//! Tuning tables of the standstill balance on the simulator (RK4 at 1 kHz, the robot
//! file's torque limits, IMU noise and bias through the estimator): what chose the gain
//! table's output-zeroing and LQR gains. Prints, per table:
//! - `output-zeroing`: output zeroing from 1° over omega and the chi pole ratio.
//! - `lqr`: the LQR from 1° over the weights q and r.
//! - `compare`: LQR against output zeroing: settling, peak torque, region of attraction.
//!
//! `cargo run --release -p draisine-behaviours --example standstill_tables [-- TABLE]`
//! (all tables without a name).

#[path = "../tests/common/mod.rs"]
mod common;
mod support;

use common::*;
use draisine_behaviours::balance::{LqrBalance, OutputZeroingBalance};
use draisine_behaviours::closed_loop::{RunSetup, run};
use draisine_engine::Reference;
use std::process::ExitCode;

fn main() -> ExitCode {
    support::run(&[
        (
            "output-zeroing",
            "output zeroing from 1° over omega and the chi pole ratio",
            sweep_output_zeroing,
        ),
        ("lqr", "the LQR from 1° over the weights q and r", sweep_lqr),
        (
            "compare",
            "LQR against output zeroing: settling, peak torque, region of attraction",
            lqr_vs_output_zeroing,
        ),
    ])
}

/// Output zeroing from 1° over omega and the chi pole ratio.
fn sweep_output_zeroing() {
    let (r, p, geo) = design();
    let mut g = gains();
    for omega in [4.0, 5.0] {
        for ratio in [1.0, 1.5] {
            g.output_zeroing.omega = omega;
            g.output_zeroing.chi_pole_ratio = ratio;
            let mut b = OutputZeroingBalance::with_geometry(p, geo, &g.output_zeroing);
            let setup = RunSetup::standstill(&r, deg(1.0), 20.0);
            let trace =
                run(&r, &g, &setup, &mut b, &mut |_, _| Reference::default()).expect("runs");
            let l = trace.last().expect("s");
            eprintln!(
                "final alpha {:.3}° beta {:.3}° roll bias estimate {:.3}°",
                l.alpha.to_degrees(),
                l.beta.to_degrees(),
                b.roll_bias().to_degrees()
            );
            eprintln!(
                "omega {omega} ratio {ratio}: up {} settle {:.2} tau {:.1} alpha {:.2} beta {:.1}",
                trace.upright(),
                trace.settle_time(deg(0.2), |s| s.truth.alpha),
                trace.peak(0.0, |s| s.applied.tau_b),
                trace.peak(0.0, |s| s.truth.alpha).to_degrees(),
                trace.peak(0.0, |s| s.truth.beta).to_degrees()
            );
        }
    }
}

/// The LQR from 1° over the weights q and r.
fn sweep_lqr() {
    let (r, p, _) = design();
    let mut g = gains();
    for q0 in [100.0, 1000.0] {
        for rr in [0.01, 0.1, 1.0] {
            g.lqr.q = vec![q0, q0 / 10.0, 1.0, 0.1];
            g.lqr.r = rr;
            let mut b = LqrBalance::new(p, &g.lqr, &g.output_zeroing).expect("lqr");
            let setup = RunSetup::standstill(&r, deg(1.0), 10.0);
            let trace =
                run(&r, &g, &setup, &mut b, &mut |_, _| Reference::default()).expect("runs");
            let l = trace.last().expect("s");
            eprintln!(
                "q0 {q0} r {rr}: K {:?} up {} settle {:.2} tau {:.1} alpha {:.2} beta {:.1} final {:.3} {:.3}",
                b.gain(),
                trace.upright(),
                trace.settle_time(deg(0.2), |s| s.truth.alpha),
                trace.peak(0.0, |s| s.applied.tau_b),
                trace.peak(0.0, |s| s.truth.alpha).to_degrees(),
                trace.peak(0.0, |s| s.truth.beta).to_degrees(),
                l.alpha.to_degrees(),
                l.beta.to_degrees()
            );
        }
    }
}

/// LQR against output zeroing (issue 3's comparison): settling into 0.2° and peak torque
/// from 1°, and the region of attraction (0.1° steps).
fn lqr_vs_output_zeroing() {
    use draisine_behaviours::closed_loop::region_of_attraction;
    let (r, p, geo) = design();
    let g = gains();
    let base = RunSetup::standstill(&r, 0.0, 8.0);
    let mut make_oz = || {
        Box::new(OutputZeroingBalance::with_geometry(
            p,
            geo,
            &g.output_zeroing,
        )) as Box<dyn draisine_engine::Behaviour>
    };
    let mut make_lqr = || {
        Box::new(LqrBalance::new(p, &g.lqr, &g.output_zeroing).expect("lqr"))
            as Box<dyn draisine_engine::Behaviour>
    };
    for (name, make) in [
        (
            "output zeroing",
            &mut make_oz as &mut dyn FnMut() -> Box<dyn draisine_engine::Behaviour>,
        ),
        ("lqr", &mut make_lqr),
    ] {
        let mut b = make();
        let setup = RunSetup::standstill(&r, deg(1.0), 6.0);
        let t = run(&r, &g, &setup, b.as_mut(), &mut |_, _| Reference::default()).expect("runs");
        let roa = region_of_attraction(&r, &g, &base, make, deg(0.1), deg(0.1), deg(20.0));
        eprintln!(
            "{name}: from 1° settles into 0.2° at {:.2} s, peak tau_b {:.1} N·m, peak beta {:.1}°; region of attraction {:.1}°",
            t.settle_time(deg(0.2), |s| s.truth.alpha),
            t.peak(0.0, |s| s.applied.tau_b),
            t.peak(0.0, |s| s.truth.beta).to_degrees(),
            roa.to_degrees()
        );
    }
}
