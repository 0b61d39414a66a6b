//! The flywheel balancer on the simulator (issue 3): region of attraction at standstill of
//! balancer mode, flywheel mode and the switching law, and the largest lateral push.
//! RK4 at 1 kHz, torque limits, IMU noise and bias through the estimator.

mod common;
use common::*;
use draisine_behaviours::closed_loop::{RunSetup, recovers, region_of_attraction};
use draisine_behaviours::flywheel::{FlywheelBalance, ShiftPolicy};
use draisine_behaviours::model::{BalancerGeometry, DesignParams};
use draisine_engine::Behaviour;
use draisine_engine::scenario::{Scenario, ScenarioItem, Trigger};
use draisine_sim::Configuration;
use draisine_sim::robot::Robot;

fn make(r: &Robot, policy: ShiftPolicy) -> Box<dyn Behaviour> {
    let p = DesignParams::from_robot(r);
    let geo = BalancerGeometry::from_robot(r, &p);
    let g = gains();
    Box::new(FlywheelBalance::new(
        p,
        geo,
        &g.output_zeroing,
        &g.flywheel,
        policy,
    ))
}

/// How long a run has to end upright within 1° of upright, s: the switching law's
/// hand-back puts the mass out at `shift_out_rate_m_s` (0.25 m in 5 s) after the
/// flywheel has calmed, and the roll settles after that (12 s, the window before the
/// ramp, ended in the middle of it).
const WINDOW_S: f64 = 30.0;

/// All three modes run on the flywheel balancer (its arm turns freely, no end stops in
/// any mode). [`plain_robot`] is the plain balancer robot instead: case 1 (2.30) with the
/// arm's 80° end stops (`beta_max_deg` of passol.ron).
fn setup_for(r: &Robot, _policy: ShiftPolicy, alpha0: f64) -> RunSetup {
    let mut s = RunSetup::standstill(r, alpha0, WINDOW_S);
    s.configuration = Configuration::Flywheel;
    s
}

/// The plain balancer robot (end stops at 80°).
fn plain_robot(r: &Robot, alpha0: f64) -> RunSetup {
    let mut s = RunSetup::standstill(r, alpha0, 12.0);
    s.configuration = Configuration::BalancerOnly;
    s
}

fn ok_from(r: &Robot, policy: ShiftPolicy, alpha0_deg: f64) -> bool {
    let mut b = make(r, policy);
    recovers(
        r,
        &gains(),
        &setup_for(r, policy, deg(alpha0_deg)),
        b.as_mut(),
        deg(1.0),
    )
}

/// Quick check of the thesis' claim at chosen angles: all three recover from 2°; from
/// an angle beyond the balancer mode's region (found by the ignored search below) the
/// flywheel and switching modes still recover.
#[test]
fn region_ordering_at_chosen_angles() {
    let r = robot();
    for policy in [
        ShiftPolicy::Balancer,
        ShiftPolicy::Flywheel,
        ShiftPolicy::Switching,
    ] {
        assert!(ok_from(&r, policy, 2.0), "{policy:?} from 2°");
    }
    let beyond = 10.5;
    assert!(
        !ok_from(&r, ShiftPolicy::Balancer, beyond),
        "balancer from {beyond}°"
    );
    assert!(
        ok_from(&r, ShiftPolicy::Flywheel, beyond),
        "flywheel from {beyond}°"
    );
    assert!(
        ok_from(&r, ShiftPolicy::Switching, beyond),
        "switching from {beyond}°"
    );
}

/// The full search in 0.1° steps (issue 3). Run with `--ignored --nocapture`.
#[test]
#[ignore]
fn region_of_attraction_search() {
    let r = robot();
    let g = gains();
    let mut found = Vec::new();
    for policy in [
        ShiftPolicy::Balancer,
        ShiftPolicy::Flywheel,
        ShiftPolicy::Switching,
    ] {
        let roa = region_of_attraction(
            &r,
            &g,
            &setup_for(&r, policy, 0.0),
            &mut || make(&r, policy),
            deg(0.1),
            deg(0.1),
            deg(40.0),
        );
        eprintln!("region of attraction {policy:?}: {:.1}°", roa.to_degrees());
        found.push(roa);
    }
    let plain = region_of_attraction(
        &r,
        &g,
        &plain_robot(&r, 0.0),
        &mut || make(&r, ShiftPolicy::Balancer),
        deg(0.1),
        deg(0.1),
        deg(40.0),
    );
    eprintln!(
        "region of attraction, plain balancer robot (80° arm stops): {:.1}°",
        plain.to_degrees()
    );
    assert!(found[1] > found[0] && found[2] > found[0]);
}

fn survives_push(r: &Robot, policy: ShiftPolicy, impulse: f64) -> bool {
    survives_push_on(r, policy, impulse, setup_for(r, policy, 0.0))
}

fn survives_push_on(r: &Robot, policy: ShiftPolicy, impulse: f64, mut s: RunSetup) -> bool {
    s.seconds = WINDOW_S;
    s.scenario = Scenario {
        items: vec![ScenarioItem::Push {
            at: Trigger::AtTime(4.0),
            impulse_n_s: impulse,
            height_m: 1.0,
        }],
    };
    let mut b = make(r, policy);
    recovers(r, &gains(), &s, b.as_mut(), deg(1.0))
}

/// Largest push (0.5 N·s steps, at 1 m height, 1 s into a standstill) survived.
fn push_limit(r: &Robot, policy: ShiftPolicy) -> f64 {
    let mut last = 0.0;
    let mut j = 0.5;
    while j < 200.0 && survives_push(r, policy, j) {
        last = j;
        j += 0.5;
    }
    last
}

#[test]
#[ignore]
fn push_limit_search() {
    let r = robot();
    let bal = push_limit(&r, ShiftPolicy::Balancer);
    let sw = push_limit(&r, ShiftPolicy::Switching);
    let fw = push_limit(&r, ShiftPolicy::Flywheel);
    let mut plain = 0.0;
    let mut j = 0.5;
    while survives_push_on(&r, ShiftPolicy::Balancer, j, plain_robot(&r, 0.0)) {
        plain = j;
        j += 0.5;
    }
    eprintln!("largest push survived by the plain balancer robot (80° arm stops): {plain} N·s");
    eprintln!(
        "largest push survived (1 m high): balancer {bal} N·s, flywheel {fw} N·s, switching {sw} N·s (switching/balancer {:.2})",
        sw / bal
    );
    assert!(sw >= 1.5 * bal);
}

/// Quick check of the push claim at chosen impulses (1 m high, 4 s into a standstill): the
/// balancer mode survives 8.5 N·s (its limit, found by `push_limit_search`) but not
/// 13 N·s; the switching law survives 13 N·s, more than 1.5 × 8.5 = 12.75 N·s.
#[test]
fn push_ordering_at_chosen_impulses() {
    let r = robot();
    assert!(survives_push(&r, ShiftPolicy::Balancer, 8.5));
    assert!(!survives_push(&r, ShiftPolicy::Balancer, 13.0));
    assert!(survives_push(&r, ShiftPolicy::Switching, 13.0));
}
