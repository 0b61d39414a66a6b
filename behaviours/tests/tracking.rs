//! Cooperative balance and trajectory tracking on the full model (2.26) (issue 3): RK4 at
//! 1 kHz, torque limits, IMU noise and bias through the estimator.

mod common;
use common::*;
use draisine_behaviours::closed_loop::{RunSetup, Trace, run};
use draisine_behaviours::cooperative::CooperativeBalance;
use draisine_behaviours::model::DesignParams;
use draisine_behaviours::track::{Tracker, figure_eight};
use draisine_engine::Reference;
use draisine_engine::mission::path::{Path, Pose, Shape, SpeedProfile, Turn};
use draisine_sim::Configuration;
use draisine_sim::full::{Locks, ix};
use draisine_sim::robot::Robot;
use std::sync::Arc;

fn tracker(r: &Robot, path: Arc<Path>, profile: SpeedProfile, gamma: f64) -> Tracker {
    let g = gains();
    let p = DesignParams::from_robot(r);
    let geo = draisine_behaviours::model::BalancerGeometry::from_robot(r, &p);
    let chain = draisine_behaviours::balance::OutputZeroingBalance::with_geometry(
        p,
        geo,
        &g.output_zeroing,
    );
    let balance = match CooperativeBalance::new(p, &g.cooperative, chain, r.flywheel.shift_out_m) {
        Ok(b) => b,
        Err(e) => panic!("{e}"),
    };
    Tracker::new(path, profile, balance, &g.tracker, gamma, p.m + p.m_b)
}

fn at_speed(r: &Robot, v0: f64, alpha0: f64, seconds: f64) -> RunSetup {
    let mut s = RunSetup::standstill(r, alpha0, seconds);
    s.configuration = Configuration::Full(Locks::default());
    s.x0[ix::V_R] = v0;
    s
}

fn follow(
    r: &Robot,
    path: Arc<Path>,
    profile: SpeedProfile,
    gamma: f64,
    v0: f64,
    alpha0: f64,
    seconds: f64,
) -> Trace {
    let g = gains();
    let mut t = tracker(r, path, profile, gamma);
    let setup = at_speed(r, v0, alpha0, seconds);
    match run(r, &g, &setup, &mut t, &mut |_, _| Reference {
        gamma,
        ..Reference::default()
    }) {
        Ok(trace) => trace,
        Err(e) => panic!("{e}"),
    }
}

/// Lateral error of the true rear contact from the path: (rms, max) after `from_s`.
fn lateral(trace: &Trace, path: &Path, from_s: f64) -> (f64, f64) {
    let mut hint = 0.0;
    let mut sum = 0.0;
    let mut n = 0usize;
    let mut max: f64 = 0.0;
    for s in &trace.samples {
        let (sp, d) = path.project(s.truth.x, s.truth.y, hint, 2.0);
        hint = sp;
        if s.truth.t_s >= from_s {
            sum += d * d;
            n += 1;
            max = max.max(d.abs());
        }
    }
    ((sum / n.max(1) as f64).sqrt(), max)
}

/// Issue 3: at 2 m/s on a straight line from 2°, the balancer's peak torque and travel fall
/// as γ goes 0 → 1 → 2.
#[test]
fn cooperative_gamma_ordering() {
    let r = robot();
    let path =
        Arc::new(Path::new(&Shape::Straight { length: 40.0 }, Pose::default()).expect("path"));
    let profile = SpeedProfile::constant(2.0, 40.0);
    let mut peaks = Vec::new();
    for gamma in [0.0, 1.0, 2.0] {
        let t = follow(&r, path.clone(), profile, gamma, 2.0, deg(2.0), 8.0);
        assert!(t.upright(), "γ = {gamma} fell at {:?}", t.fell_at_s);
        // From 0.1 s: the estimator's first wheel speed is 0 (one encoder sample has no
        // difference), so the very first ticks balance as at a standstill.
        let tau = t.peak(0.1, |s| s.applied.tau_b);
        let travel = t.peak(0.1, |s| s.truth.beta);
        eprintln!(
            "γ = {gamma}: peak tau_b {tau:.3} N·m, balancer travel {:.2}°, peak alpha {:.2}°",
            travel.to_degrees(),
            t.peak(0.0, |s| s.truth.alpha).to_degrees()
        );
        peaks.push((tau, travel));
    }
    assert!(
        peaks[1].0 < peaks[0].0 && peaks[2].0 < peaks[1].0,
        "{peaks:?}"
    );
    assert!(
        peaks[1].1 < peaks[0].1 && peaks[2].1 < peaks[1].1,
        "{peaks:?}"
    );
}

fn check_tracking(name: &str, path: Path, profile: SpeedProfile, v0: f64, seconds: f64) {
    let r = robot();
    let path = Arc::new(path);
    let t = follow(&r, path.clone(), profile, 1.0, v0, 0.0, seconds);
    let (rms, max) = lateral(&t, &path, 5.0);
    let alpha = t.peak(0.0, |s| s.truth.alpha);
    eprintln!(
        "{name}: upright {}, lateral rms {rms:.3} m, max {max:.3} m, peak |alpha| {:.1}°, peak tau_b {:.1} N·m, peak tau_sigma {:.1}",
        t.upright(),
        alpha.to_degrees(),
        t.peak(0.0, |s| s.applied.tau_b),
        t.peak(0.0, |s| s.applied.tau_sigma)
    );
    assert!(t.upright(), "{name} fell at {:?}", t.fell_at_s);
    assert!(rms <= 0.10 && max <= 0.30, "{name}: rms {rms}, max {max}");
    assert!(alpha <= deg(20.0));
}

#[test]
fn track_straight_speed_changes() {
    let profile = SpeedProfile {
        v_start: 1.0,
        v_cruise: 3.0,
        v_end: 1.5,
        accel: 1.0,
        length: 40.0,
    };
    let path = Path::new(&Shape::Straight { length: 40.0 }, Pose::default()).expect("path");
    check_tracking("straight 1 → 3 → 1.5 m/s", path, profile, 1.0, 18.0);
}

#[test]
fn track_sinusoid() {
    let path = Path::new(
        &Shape::Sinusoid {
            amplitude: 1.0,
            wavelength: 20.0,
            length: 60.0,
        },
        Pose::default(),
    )
    .expect("path");
    check_tracking(
        "sinusoid A 1 m, λ 20 m",
        path,
        SpeedProfile::constant(2.0, 60.0),
        2.0,
        28.0,
    );
}

#[test]
fn track_circle() {
    let path = Path::new(
        &Shape::Arc {
            radius: 5.0,
            angle: 4.0 * std::f64::consts::PI,
            turn: Turn::Left,
        },
        Pose::default(),
    )
    .expect("path");
    let len = path.length();
    check_tracking(
        "circle R 5 m",
        path,
        SpeedProfile::constant(2.0, len),
        2.0,
        30.0,
    );
}

#[test]
fn track_figure_eight() {
    let path = figure_eight(6.0, 8.0, 1, Pose::default());
    let len = path.length();
    check_tracking(
        "figure eight 2 × R 6 m, clothoids",
        path,
        SpeedProfile::constant(2.0, len),
        2.0,
        36.0,
    );
}
