//! The failsafe policy as a table: inputs (time, health, signals, the runtime's state) →
//! action and cause (`draisine_engine::failsafe`, whose module docs give the table this
//! tests). The thresholds are the mission's below; the fall angle is the toy's 30°.

mod common;

use common::*;
use draisine_engine::automaton::{Automaton, Terminal};
use draisine_engine::failsafe::{Action, Cause, Clear, Decision, Policy, State};
use draisine_engine::mission::signals::{Signal, SignalValues};
use draisine_engine::plant::{DriveState, Health};

/// Failsafes in this order: `wobble` (to a recovery mode), `tilt` (50 ms dwell),
/// `stale`, then the built-in `abort`; mode `ride` has an invariant.
fn automaton() -> Automaton {
    let text = r#"Mission(name: "t", robot: "robots/passol.ron",
    failsafes: [
        Failsafe(name: "wobble", when: "abs(roll) > 8 deg", then: Goto("steady")),
        Failsafe(name: "tilt", when: "abs(roll) > 15 deg for 50 ms", then: SafeStop),
        Failsafe(name: "stale", when: "sensor_age > 50 ms", then: SafeStop),
    ],
    safe_stop: SafeStop(hold: "2 s", timeout: "20 s"),
    steps: [
        Balance(name: "ride", duration: "10 s", invariant: "abs(steering) < 0.4 1/m"),
    ],
    modes: [Balance(name: "steady", duration: "1 s", next: "safe_stop")])"#;
    runtime_for(text, &TestRegistry::default())
        .automaton()
        .clone()
}

/// One row: what the policy sees, and what it must decide.
struct Row {
    what: &'static str,
    mode: &'static str,
    time_in_mode_s: f64,
    roll_deg: f64,
    sensor_age_s: f64,
    steering: f64,
    drive_fault: bool,
    /// The same inputs were seen since this time (for dwells); `None`: only now.
    since_s: Option<f64>,
    t_s: f64,
    time_limit_s: f64,
    /// The decision: action, cause, the target mode's name.
    expect: (Action, Option<Cause>, Option<&'static str>),
}

const OK: Row = Row {
    what: "",
    mode: "ride",
    time_in_mode_s: 1.0,
    roll_deg: 0.0,
    sensor_age_s: 0.001,
    steering: 0.0,
    drive_fault: false,
    since_s: None,
    t_s: 5.0,
    time_limit_s: f64::INFINITY,
    expect: (Action::Continue, None, None),
};

/// The decision to stop for `cause`.
const fn stop(cause: Cause) -> (Action, Option<Cause>, Option<&'static str>) {
    (Action::SafeStop, Some(cause), Some("safe_stop"))
}

fn decide(a: &Automaton, r: &Row) -> Decision {
    let mut p = Policy::new(a, 30f64.to_radians());
    p.set_time_limit(r.time_limit_s);
    let node = a.mode(r.mode).expect("mode");
    let mut v = SignalValues::default();
    v.set(Signal::Roll, r.roll_deg.to_radians());
    v.set(Signal::SensorAge, r.sensor_age_s);
    v.set(Signal::Steering, r.steering);
    v.set_bool(Signal::DriveFault, r.drive_fault);
    let mut health = Health::default();
    if r.drive_fault {
        health.drives[0] = DriveState::Fault;
    }
    let state = State {
        mode: node.index() as u16,
        terminal: a.graph[node].terminal,
        time_in_mode_s: r.time_in_mode_s,
        roll_rad: r.roll_deg.to_radians(),
    };
    if let Some(t0) = r.since_s {
        p.update(t0, &health, &v, &state);
    }
    p.update(r.t_s, &health, &v, &state)
}

#[test]
fn the_policy_as_a_table() {
    let a = automaton();
    let rows = [
        Row {
            what: "all well",
            ..OK
        },
        Row {
            what: "a drive in fault, no failsafe on it: warn",
            drive_fault: true,
            expect: (Action::Warn, Some(Cause::Watchdog), None),
            ..OK
        },
        Row {
            what: "wobble: to its recovery mode",
            roll_deg: 9.0,
            expect: (Action::Hold, Some(Cause::Failsafe(0)), Some("steady")),
            ..OK
        },
        Row {
            what: "wobble never fires in its own target",
            mode: "steady",
            roll_deg: 9.0,
            ..OK
        },
        Row {
            what: "tilt before its dwell: only the wobble",
            roll_deg: 16.0,
            since_s: Some(4.97),
            expect: (Action::Hold, Some(Cause::Failsafe(0)), Some("steady")),
            ..OK
        },
        Row {
            what: "tilt after its 50 ms dwell outranks the wobble (safe stop > hold)",
            roll_deg: 16.0,
            since_s: Some(4.95),
            expect: stop(Cause::Failsafe(1)),
            ..OK
        },
        Row {
            what: "stale sensor",
            sensor_age_s: 0.06,
            expect: stop(Cause::Failsafe(2)),
            ..OK
        },
        Row {
            what: "two safe stops: the one written first",
            roll_deg: 16.0,
            since_s: Some(4.9),
            sensor_age_s: 0.06,
            expect: stop(Cause::Failsafe(1)),
            ..OK
        },
        Row {
            what: "the invariant of ride fails",
            steering: 0.5,
            expect: stop(Cause::Invariant),
            ..OK
        },
        Row {
            what: "a failsafe before the invariant",
            steering: 0.5,
            sensor_age_s: 0.06,
            expect: stop(Cause::Failsafe(2)),
            ..OK
        },
        Row {
            what: "steady has no invariant",
            mode: "steady",
            steering: 0.5,
            ..OK
        },
        Row {
            what: "the time limit",
            time_limit_s: 4.0,
            expect: stop(Cause::TimeLimit),
            ..OK
        },
        Row {
            what: "no failsafe, invariant or time limit in the safe stop",
            mode: "safe_stop",
            sensor_age_s: 0.06,
            steering: 0.5,
            time_limit_s: 4.0,
            ..OK
        },
        Row {
            what: "the safe stop within its 20 s",
            mode: "safe_stop",
            time_in_mode_s: 19.9,
            ..OK
        },
        Row {
            what: "the safe stop past its 20 s: quick stop",
            mode: "safe_stop",
            time_in_mode_s: 20.1,
            expect: (Action::QuickStop, Some(Cause::SafeStopTimeout), None),
            ..OK
        },
        Row {
            what: "a fall outranks everything",
            roll_deg: 31.0,
            since_s: Some(4.0),
            sensor_age_s: 0.06,
            expect: (Action::Disarm, Some(Cause::Fall), None),
            ..OK
        },
        Row {
            what: "a fall in the safe stop, past its timeout too",
            mode: "safe_stop",
            time_in_mode_s: 25.0,
            roll_deg: -31.0,
            expect: (Action::Disarm, Some(Cause::Fall), None),
            ..OK
        },
        Row {
            what: "a fall in done",
            mode: "done",
            roll_deg: f64::NAN,
            expect: (Action::Disarm, Some(Cause::Fall), None),
            ..OK
        },
    ];
    for r in &rows {
        let d = decide(&a, r);
        let (action, cause, target) = r.expect;
        let target = target.map(|n| a.mode(n).expect("target").index() as u16);
        assert_eq!(
            (d.action, d.cause, d.target),
            (action, cause, target),
            "{}",
            r.what
        );
    }
}

#[test]
fn actions_are_ordered_by_precedence_and_say_how_they_clear() {
    let order = [
        Action::Continue,
        Action::Warn,
        Action::Hold,
        Action::SafeStop,
        Action::QuickStop,
        Action::Disarm,
    ];
    assert!(order.windows(2).all(|w| w[0] < w[1]));
    assert_eq!(Action::Hold.clears(), Clear::ModeLeft);
    assert_eq!(Action::Warn.clears(), Clear::ConditionGone);
    assert_eq!(Action::QuickStop.clears(), Clear::RunEnds);
    let q = Action::quick_stop_command();
    assert!(q.brake && q.tau_b == 0.0 && q.tau_sigma == 0.0 && q.f_r == 0.0);
}

#[test]
fn the_safe_stop_timeout_is_the_missions_or_a_bound_from_speed_and_hold() {
    let a = automaton();
    assert_eq!(a.graph[a.safe_stop].terminal, Terminal::SafeStop);
    assert_eq!(a.graph[a.safe_stop].timeout_s, 20.0);
    // Unset: 2 v_max / a_max + hold + 5 s, passol.ron's 5 m/s and 1.5 m/s², 1 s hold.
    let rt = runtime_for(
        &mission(r#"Balance(duration: "1 s")"#, ""),
        &TestRegistry::default(),
    );
    let t = rt.policy().safe_stop_timeout_s();
    assert!((t - (2.0 * 5.0 / 1.5 + 1.0 + 5.0)).abs() < 1e-9, "{t}");
}
