//! The runtime's semantics (see `draisine_engine::runtime`), one test per rule, on the toy
//! plant of `common` (whose numbers are chosen for the test; the rule is what is tested).

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};

use common::*;
use draisine_engine::automaton::Outcome;
use draisine_engine::plant::Plant;
use draisine_engine::record::{EventKind, NullRecorder, Recorder, TickRecord};
use draisine_engine::runner::{self, RunConfig, Summary};
use draisine_engine::runtime::{Cause, Event, MAX_TRANSITIONS_PER_TICK, Runtime};

fn run(rt: &mut Runtime, plant: &mut ToyPlant) -> Summary {
    runner::run(
        rt,
        plant,
        &|_| None,
        &mut NullRecorder,
        &RunConfig { max_time_s: 60.0 },
    )
}

fn entered(s: &Summary, mode: &str) -> f64 {
    s.modes
        .iter()
        .find(|m| m.name == mode)
        .unwrap_or_else(|| panic!("{mode} never entered: {}", s.to_text()))
        .enter_s
}

#[test]
fn failsafes_come_before_transitions() {
    // At t > 1 s both the step's transition and the failsafe hold: the failsafe wins.
    let text = mission(
        r#"Balance(name: "a", duration: "10 s", on: [On(when: "time > 1 s", goto: "b")]), Balance(name: "b", duration: "1 s")"#,
        "",
    )
    .replace(r#"failsafes: ["#, r#"failsafes: [Failsafe(name: "late", when: "time > 1 s", then: SafeStop), "#);
    let mut rt = runtime_for(&text, &TestRegistry::default());
    let s = run(&mut rt, &mut ToyPlant::new());
    assert_eq!(s.outcome, Outcome::Failsafe);
    assert!(s.modes.iter().all(|m| m.name != "b"), "{}", s.to_text());
}

#[test]
fn transitions_by_priority_then_written_order() {
    let text = mission(
        r#"Balance(name: "a", duration: "10 s", on: [
            On(when: "time > 1 s", goto: "c", priority: 5),
            On(when: "time > 1 s", goto: "b", priority: 1),
            On(when: "time > 1 s", goto: "d", priority: 1)]),
           Balance(name: "b", duration: "1 s", next: "done"),
           Balance(name: "c", duration: "1 s", next: "done"),
           Balance(name: "d", duration: "1 s", next: "done")"#,
        "",
    );
    let mut rt = runtime_for(&text, &TestRegistry::default());
    let s = run(&mut rt, &mut ToyPlant::new());
    let names: Vec<&str> = s.modes.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["a", "b", "done"]);
}

#[test]
fn a_guard_fires_after_holding_for_its_dwell() {
    // Holds during [1, 1.05) s (50 ms, shorter than the 100 ms dwell), then from 2 s on:
    // fires at 2.1 s (to the tick), never near 1.1 s.
    let text = mission(
        r#"Balance(name: "a", duration: "10 s", on: [On(when: "(time > 1 s and time < 1.05 s) or time > 2 s for 100 ms", goto: "done")])"#,
        "",
    );
    let mut rt = runtime_for(&text, &TestRegistry::default());
    let s = run(&mut rt, &mut ToyPlant::new());
    let t = entered(&s, "done");
    assert!((2.1..=2.102).contains(&t), "{t}");
}

#[test]
fn chattering_is_bounded_and_reported() {
    let text = mission(
        r#"Balance(name: "ping", duration: "10 s", on: [On(when: "true", goto: "pong")]),
           Balance(name: "pong", duration: "10 s", on: [On(when: "true", goto: "ping")])"#,
        "",
    );
    let mut rt = runtime_for(&text, &TestRegistry::default());
    let mut plant = ToyPlant::new();
    let o = plant.observe();
    rt.tick(&o, None, &mut NullRecorder);
    let changes = rt
        .events()
        .iter()
        .filter(|e| matches!(e, Event::ModeChange { .. }))
        .count();
    assert_eq!(changes, MAX_TRANSITIONS_PER_TICK);
    assert!(
        rt.events()
            .iter()
            .any(|e| matches!(e, Event::Chattering { .. }))
    );
}

#[test]
fn a_failed_invariant_is_a_failsafe() {
    let text = mission(
        r#"Balance(name: "a", duration: "5 s", invariant: "time < 1 s")"#,
        "",
    );
    let mut rt = runtime_for(&text, &TestRegistry::default());
    let mut plant = ToyPlant::new();
    let mut cause = None;
    for _ in 0..2000 {
        let o = plant.observe();
        let out = rt.tick(&o, None, &mut NullRecorder);
        for e in rt.events() {
            if let Event::ModeChange { via, to, .. } = e {
                cause = Some((*via, rt.mode_names()[*to as usize].clone(), o.t_s));
            }
        }
        plant.actuate(&out.command);
        plant.advance(1e-3).unwrap();
    }
    let (via, to, t) = cause.expect("left the mode");
    assert_eq!(via, Cause::Invariant);
    assert_eq!(to, "safe_stop");
    assert!((1.0..=1.002).contains(&t), "{t}");
}

#[test]
fn entry_resets_the_behaviour_unless_resumed() {
    // a → b (restart) → a (resume) → done: entries of a (first), b reset; the return to
    // a does not. Three resets in all.
    let counter = Arc::new(AtomicU32::new(0));
    let reg = TestRegistry {
        reset_counter: Some(counter.clone()),
        ..TestRegistry::default()
    };
    let text = mission(
        r#"Balance(name: "a", duration: "3 s", on: [On(when: "time > 1 s and time < 1.5 s", goto: "b")]),"#,
        r#"modes: [Balance(name: "b", duration: "10 s", on: [On(when: "time_in_mode > 0.5 s", goto: "a", reset: Resume)])],"#,
    );
    let mut rt = runtime_for(&text, &reg);
    let s = run(&mut rt, &mut ToyPlant::new());
    let names: Vec<&str> = s.modes.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["a", "b", "a", "done"], "{}", s.to_text());
    // a, b and done are reset on entry; the resumed a is not.
    assert_eq!(counter.load(Ordering::Relaxed), 3);
}

#[test]
fn the_plant_is_told_each_mode_entered() {
    // a → the wheelie's lift and turn → (the `late` failsafe, in the turn) safe stop: the
    // plant hears of each mode at the tick it is entered, the initial one at the first,
    // and needs the wheelie plant exactly in the wheelie's modes.
    let text = mission(
        r#"Balance(name: "a", duration: "1 s", balance: Flywheel),
           WheelieTurn(name: "w", angle: "90 deg", direction: Left, speed: "0.2 m/s")"#,
        "",
    )
    .replace(
        r#"failsafes: ["#,
        r#"failsafes: [Failsafe(name: "late", when: "time > 1.5 s", then: SafeStop), "#,
    );
    let mut rt = runtime_for(&text, &TestRegistry::default());
    let mut plant = ToyPlant::new();
    let s = run(&mut rt, &mut plant);
    assert_eq!(s.outcome, Outcome::Failsafe, "{}", s.to_text());
    let names: Vec<&str> = s.modes.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(
        names,
        ["a", "w.lift", "w.turn", "safe_stop"],
        "{}",
        s.to_text()
    );
    // The summary gives times at the log's resolution (runner::log_time).
    let told: Vec<(f64, bool)> = plant
        .entered
        .iter()
        .map(|(t, c)| (runner::log_time(*t), c.wheelie))
        .collect();
    let modes: Vec<(f64, bool)> = s
        .modes
        .iter()
        .map(|m| (m.enter_s, m.name.starts_with("w.")))
        .collect();
    assert_eq!(told, modes);
    assert_eq!(told[0], (0.0, false));
}

struct MaxTorque {
    requested: f64,
    applied: f64,
    clamped_events: u32,
}

impl Recorder for MaxTorque {
    fn record(&mut self, t: &TickRecord<'_>) {
        self.requested = self.requested.max(t.command_requested.tau_b.abs());
        self.applied = self.applied.max(t.command_applied.tau_b.abs());
        self.clamped_events += t
            .events
            .iter()
            .filter(|e| e.message.contains("clamped"))
            .count() as u32;
    }
}

#[test]
fn commands_are_clamped_to_the_limits() {
    // A behaviour asking for 1000× its torque: the plant only ever sees the limit.
    let reg = TestRegistry {
        gain: Some(1000.0),
        ..TestRegistry::default()
    };
    let text = mission(r#"Balance(name: "a", duration: "1 s")"#, "");
    let mut rt = runtime_for(&text, &reg);
    let limit = rt.limits().max_tau_b_nm;
    let mut plant = ToyPlant::new();
    plant.o.alpha = 0.01;
    let mut rec = MaxTorque {
        requested: 0.0,
        applied: 0.0,
        clamped_events: 0,
    };
    runner::run(
        &mut rt,
        &mut plant,
        &|_| None,
        &mut rec,
        &RunConfig { max_time_s: 5.0 },
    );
    assert!(rec.requested > limit, "{}", rec.requested);
    assert!(rec.applied <= limit, "{}", rec.applied);
    assert!(rec.clamped_events >= 1);
}

#[test]
fn the_ends_of_a_run() {
    // Completed: the sequence ends.
    let text = mission(r#"Balance(duration: "1 s")"#, "");
    let s = run(
        &mut runtime_for(&text, &TestRegistry::default()),
        &mut ToyPlant::new(),
    );
    assert_eq!(s.outcome, Outcome::Completed);
    // Aborted: the operator's abort leads to the safe stop (1 s hold by default).
    let mut rt = runtime_for(
        &mission(r#"Balance(duration: "10 s")"#, ""),
        &TestRegistry::default(),
    );
    rt.request_abort();
    let s = run(&mut rt, &mut ToyPlant::new());
    assert_eq!(s.outcome, Outcome::Aborted);
    assert!(
        s.sim_time_s >= 1.0 && s.sim_time_s < 1.1,
        "{}",
        s.sim_time_s
    );
    // Fell: no balance torque at all (gain 0); the toy falls past 30° of roll even
    // though the tilt failsafe brings it to the safe stop first.
    let reg = TestRegistry {
        gain: Some(0.0),
        ..TestRegistry::default()
    };
    let mut plant = ToyPlant::new();
    plant.o.alpha = 0.01;
    let s = run(
        &mut runtime_for(&mission(r#"Balance(duration: "10 s")"#, ""), &reg),
        &mut plant,
    );
    assert_eq!(s.outcome, Outcome::Fell);
    assert!(s.events.iter().any(|e| e.kind == "failsafe"));
    assert!(s.max_abs_roll_deg > 30.0);
}

#[test]
fn events_reach_the_recorder_with_their_messages() {
    struct Kinds(Vec<(EventKind, String)>);
    impl Recorder for Kinds {
        fn record(&mut self, t: &TickRecord<'_>) {
            self.0
                .extend(t.events.iter().map(|e| (e.kind, e.message.to_string())));
        }
    }
    let text = mission(
        r#"Balance(name: "a", duration: "1 s"), Balance(name: "b", duration: "1 s")"#,
        "",
    );
    let mut rt = runtime_for(&text, &TestRegistry::default());
    let mut k = Kinds(Vec::new());
    runner::run(
        &mut rt,
        &mut ToyPlant::new(),
        &|_| None,
        &mut k,
        &RunConfig::default(),
    );
    assert!(
        k.0.contains(&(
            EventKind::Transition,
            "a -> b: time_in_mode >= 1 s".to_string()
        )),
        "{:?}",
        k.0
    );
    assert!(k.0.contains(&(EventKind::Finished, "completed".to_string())));
}

#[test]
fn same_inputs_give_byte_identical_summaries() {
    let text = std::fs::read_to_string(missions_dir().join("disaster-area.ron")).unwrap();
    let once = || {
        use draisine_engine::mission::{check, parse};
        let loaded = parse::load_str(&missions_dir().join("disaster-area.ron"), &text).unwrap();
        let robot = parse::load_robot(&loaded, None, draisine_engine::robot::load_file).unwrap();
        let checked = check::check(
            &loaded,
            &draisine_engine::limits::Limits::from_section(&robot.limits),
            &TestRegistry::default(),
        )
        .unwrap();
        let mut rt = Runtime::new(
            checked.automaton,
            &TestRegistry::default(),
            toy_limits(),
            1e-3,
        )
        .unwrap();
        let s = run(&mut rt, &mut ToyPlant::new());
        serde_json::to_string(&s).unwrap()
    };
    assert_eq!(once(), once());
}

#[test]
fn the_registry_can_refuse_a_spec() {
    use draisine_engine::mission::{check, parse};
    let text = mission(r#"Straight(length: "2 m", speed: "0.5 m/s")"#, "");
    let loaded = parse::load_str(&missions_dir().join("x.ron"), &text).unwrap();
    let reg = TestRegistry {
        refuse: Some("track"),
        ..TestRegistry::default()
    };
    let checked = check::check(&loaded, &toy_limits(), &reg).unwrap();
    let err = Runtime::new(checked.automaton, &reg, toy_limits(), 1e-3)
        .err()
        .expect("refused");
    assert!(err.to_string().contains("mode `straight-1`"), "{err}");
}

/// The toy plant behind a frozen roll sensor: from `from_s` on, the estimate's roll and
/// roll rate stay at their values then, while the true state moves on.
struct FrozenRoll {
    plant: ToyPlant,
    from_s: f64,
    held: Option<(f64, f64)>,
}

impl Plant for FrozenRoll {
    fn observe(&mut self) -> draisine_engine::plant::Observation {
        let mut o = self.plant.observe();
        if o.t_s >= self.from_s {
            let (a, r) = *self.held.get_or_insert((o.alpha, o.alpha_dot));
            o.alpha = a;
            o.alpha_dot = r;
        }
        o
    }
    fn enter_mode(&mut self, config: &draisine_engine::plant::PlantConfig) {
        self.plant.enter_mode(config);
    }
    fn actuate(&mut self, c: &draisine_engine::plant::Command) {
        self.plant.actuate(c);
    }
    fn advance(&mut self, dt: f64) -> Result<(), draisine_engine::plant::PlantError> {
        self.plant.advance(dt)
    }
}

fn frozen_run(extra_failsafe: bool, with_truth: bool) -> Summary {
    let mut text = mission(
        r#"Balance(name: "stand", duration: "6 s")"#,
        r#"safe_stop: SafeStop(hold: "5 s"),"#,
    );
    if extra_failsafe {
        text = text.replace(
            "failsafes: [",
            r#"failsafes: [Failsafe(name: "sensor_stale", when: "sensor_age > 50 ms", then: SafeStop), "#,
        );
    }
    let mut rt = runtime_for(&text, &TestRegistry::default());
    let mut toy = ToyPlant::new();
    toy.o.alpha = 0.02;
    toy.kicks.push((1.5, 0.3));
    if extra_failsafe {
        toy.stale_from = Some(1.0);
    }
    let mut plant = FrozenRoll {
        plant: toy,
        from_s: 1.0,
        held: None,
    };
    let truth = |p: &FrozenRoll| Some(p.plant.o);
    let none = |_: &FrozenRoll| None;
    let truth: &dyn Fn(&FrozenRoll) -> Option<draisine_engine::plant::Observation> =
        if with_truth { &truth } else { &none };
    runner::run(
        &mut rt,
        &mut plant,
        truth,
        &mut NullRecorder,
        &RunConfig { max_time_s: 60.0 },
    )
}

#[test]
fn the_true_roll_judges_a_fall_where_the_plant_knows_it() {
    // The roll sensor freezes at 1 s; a kick at 1.5 s tips the frame, which the balance
    // law, blind, does not catch.
    let s = frozen_run(false, true);
    assert_eq!(s.outcome, Outcome::Fell, "{}", s.to_text());
    assert!(!s.expected);
    assert!(s.max_abs_roll_deg > 30.0, "{}", s.to_text());
    assert!(s.max_abs_roll_est_deg < 5.0, "{}", s.to_text());
    let end = s.events.last().expect("events");
    assert_eq!(end.kind, EventKind::Finished);
    assert!(
        end.detail.starts_with("fell: the true |roll|"),
        "{}",
        end.detail
    );
    // The robot, which knows only its estimate, cannot tell: the run "completes", and the
    // summary's figures are the estimate's.
    let s = frozen_run(false, false);
    assert_eq!(s.outcome, Outcome::Completed, "{}", s.to_text());
    assert_eq!(s.max_abs_roll_deg, s.max_abs_roll_est_deg);
}

#[test]
fn a_fall_in_the_safe_stop_names_the_failsafe_that_led_there() {
    let s = frozen_run(true, true);
    assert_eq!(s.outcome, Outcome::Fell, "{}", s.to_text());
    assert!(
        s.modes.iter().any(|m| m.name == "safe_stop"),
        "{}",
        s.to_text()
    );
    let end = s.events.last().expect("events");
    assert!(
        end.detail
            .contains("after failsafe sensor_stale: sensor_age > 50 ms"),
        "{}",
        end.detail
    );
}

/// The toy plant whose rear wheel keeps rolling at 1 m/s whatever it is told (a rear
/// drive that runs away): its safe stop never stops.
struct Runaway(ToyPlant);

impl Plant for Runaway {
    fn observe(&mut self) -> draisine_engine::plant::Observation {
        self.0.o.v_r = 1.0;
        self.0.observe()
    }
    fn enter_mode(&mut self, config: &draisine_engine::plant::PlantConfig) {
        self.0.enter_mode(config);
    }
    fn actuate(&mut self, c: &draisine_engine::plant::Command) {
        self.0.actuate(c);
    }
    fn advance(&mut self, dt: f64) -> Result<(), draisine_engine::plant::PlantError> {
        self.0.advance(dt)
    }
}

#[test]
fn a_safe_stop_past_its_timeout_ends_in_a_quick_stop() {
    // The abort at the start takes the robot to the safe stop at once; it never stops, so
    // 3 s later (its timeout) the drives are quick-stopped: no torque, the wheel braked.
    let text = mission(
        r#"Balance(duration: "10 s")"#,
        r#"safe_stop: SafeStop(timeout: "3 s"),"#,
    );
    let mut rt = runtime_for(&text, &TestRegistry::default());
    rt.request_abort();
    let mut plant = Runaway(ToyPlant::new());
    let s = runner::run(
        &mut rt,
        &mut plant,
        &|_| None,
        &mut NullRecorder,
        &RunConfig { max_time_s: 60.0 },
    );
    assert_eq!(s.outcome, Outcome::QuickStop, "{}", s.to_text());
    assert!(!s.expected);
    assert!((3.0..3.01).contains(&s.sim_time_s), "{}", s.sim_time_s);
    let end = s.events.last().expect("events");
    assert_eq!(end.kind, EventKind::Finished);
    assert!(
        end.detail
            .starts_with("quick_stop: safe_stop passed its timeout (3.0 s)"),
        "{}",
        end.detail
    );
    assert_eq!(end.cause.as_deref(), Some("abort"), "{end:?}");
    // The plant's last command: the quick stop's.
    assert_eq!(
        plant.0.cmd,
        draisine_engine::failsafe::Action::quick_stop_command()
    );
}

#[test]
fn the_time_limit_takes_the_robot_to_its_safe_stop() {
    let text = mission(r#"Balance(duration: "100 s")"#, "");
    let mut rt = runtime_for(&text, &TestRegistry::default());
    let s = runner::run(
        &mut rt,
        &mut ToyPlant::new(),
        &|_| None,
        &mut NullRecorder,
        &RunConfig { max_time_s: 2.0 },
    );
    assert_eq!(s.outcome, Outcome::Aborted, "{}", s.to_text());
    let e = s
        .events
        .iter()
        .find(|e| e.kind == EventKind::TimeLimit)
        .expect("a time-limit event");
    assert_eq!(e.cause.as_deref(), Some("time_limit"));
    assert!(e.t_s > 2.0 && e.t_s < 2.002, "{}", e.t_s);
    assert_eq!(entered(&s, "safe_stop"), e.t_s);
}

#[test]
fn a_failsafe_event_names_its_failsafe_and_the_values_that_fired_it() {
    // The toy's IMU goes stale at 1 s: `sensor_age > 50 ms` fires at the first tick past
    // 50 ms of age, with no dwell.
    let text = mission(r#"Balance(name: "stand", duration: "5 s")"#, "").replace(
        "failsafes: [",
        r#"failsafes: [Failsafe(name: "sensor_stale", when: "sensor_age > 50 ms", then: SafeStop), "#,
    );
    let mut rt = runtime_for(&text, &TestRegistry::default());
    let mut plant = ToyPlant::new();
    plant.stale_from = Some(1.0);
    let s = run(&mut rt, &mut plant);
    let e = s
        .events
        .iter()
        .find(|e| e.kind == EventKind::Failsafe)
        .expect("the failsafe fired");
    assert_eq!(e.cause.as_deref(), Some("sensor_stale"), "{e:?}");
    assert!(
        e.detail
            .starts_with("sensor_stale: stand -> safe_stop: sensor_age > 50 ms (sensor_age = 0.05"),
        "{}",
        e.detail
    );
    assert!(e.detail.ends_with("; held 0 ms)"), "{}", e.detail);
}
