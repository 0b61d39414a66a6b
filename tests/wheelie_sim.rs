//! The wheelie in the simulator, end to end (issue 7): a mission with a wheelie step runs
//! through the engine's runtime on `draisine sim`'s plant, which hands the state over to
//! the wheelie plant at the first wheelie mode and back after the landing
//! (sim/src/plant.rs, "The wheelie handover").
//!
//! The mission is `tests/missions/wheelie-straight.ron` (ride, stop, draw the mass in,
//! lift, hold, turn 1°, set down, land, mass out, ride on), checked against the product's
//! limits (`TurnEnvelope::TESTED`: 1° at 1 m/s, exactly what this test validates; the
//! stick–slip ratchet's 180° passes only on the bare wheelie plant, docs/wheelie.md §4).
//!
//! What runs today: the whole mission completes with the true state as the observation
//! and through the robot file's sensors and the state estimator (what `draisine sim`
//! uses), since the energy-shaped lift and the wheel-speed loop (docs/wheelie.md §4).
//! The 1° turn is within the ratchet's 2° heading tolerance, so it is done without
//! tilting the roll axis: the 180° ratchet through the sensors is not (the narrow alley).

mod common;

use std::collections::BTreeMap;

use draisine::dry_run::DryRun;
use draisine::inputs::{Inputs, Overrides, wheelie_section};
use draisine_engine::record::{Recorder, TickRecord};
use draisine_engine::runner::{self, RunConfig, Summary};
use draisine_log::{BicycleGeometry, LogOptions, McapRecorder, RunEnd, RunInfo};
use draisine_sim::wheelie::ContactEvent;
use draisine_sim::{ModelParams, ObservationSource, SimOptions, SimPlant};

const MISSION: &str = "tests/missions/wheelie-straight.ron";
/// The narrow alley: a 180° turn, outside `TurnEnvelope::TESTED` (run with the
/// bare plant's envelope, as `draisine sim --untested-wheelie`).
const NARROW_ALLEY: &str = "missions/narrow-alley.ron";

/// One tick as the tests look at it: time, mode, true pitch, roll, front contact, heading,
/// position and rear wheel speed.
#[derive(Debug, Clone, PartialEq)]
struct Row {
    t_s: f64,
    mode: String,
    pitch: f64,
    alpha: f64,
    front_contact: bool,
    theta: f64,
    x: f64,
    y: f64,
    v_r: f64,
}

/// Keeps a [`Row`] of every tick and passes the tick on.
struct Trace<'a> {
    rows: Vec<Row>,
    inner: &'a mut dyn Recorder,
}

impl Recorder for Trace<'_> {
    fn record(&mut self, t: &TickRecord<'_>) {
        let truth = t.truth.unwrap_or(t.observation);
        self.rows.push(Row {
            t_s: t.t_s,
            mode: t.mode.to_string(),
            pitch: truth.pitch,
            alpha: truth.alpha,
            front_contact: truth.front_contact,
            theta: truth.theta,
            x: truth.x,
            y: truth.y,
            v_r: truth.v_r,
        });
        self.inner.record(t);
    }
}

struct Setup {
    dry: DryRun,
    robot: draisine_sim::robot::Robot,
    scenario: draisine_engine::scenario::Scenario,
}

fn setup() -> Setup {
    setup_of(MISSION, 400.0)
}

/// The dry run of `mission` (relative to the repository) for at most `max_time_s`; a
/// mission with a turn beyond `TurnEnvelope::TESTED` is checked against the bare plant's
/// envelope, as `draisine sim --untested-wheelie` does.
fn setup_of(mission: &str, max_time_s: f64) -> Setup {
    let path = common::root().join(mission);
    let overrides = Overrides {
        untested_wheelie: mission == NARROW_ALLEY,
        ..Overrides::default()
    };
    let inputs = Inputs::load(&path, &overrides).expect("the mission loads and checks");
    assert!(
        inputs.wheelie.is_some(),
        "passol-wheelie.ron lies beside passol.ron"
    );
    let config = RunConfig { max_time_s };
    Setup {
        dry: DryRun::new(&inputs, config),
        robot: inputs.robot,
        scenario: inputs.checked.scenario,
    }
}

/// A run of the mission with `seed`: the product's dry-run plant (sensors, estimator) or,
/// with `perfect`, the same plant observing its true state.
fn run(
    perfect: bool,
    seed: u64,
    recorder: &mut dyn Recorder,
) -> (Summary, Vec<Row>, Vec<ContactEvent>) {
    run_of(MISSION, 400.0, perfect, seed, recorder)
}

/// [`run`] of `mission` for at most `max_time_s`.
fn run_of(
    mission: &str,
    max_time_s: f64,
    perfect: bool,
    seed: u64,
    recorder: &mut dyn Recorder,
) -> (Summary, Vec<Row>, Vec<ContactEvent>) {
    let s = setup_of(mission, max_time_s);
    let mut runtime = s.dry.runtime().expect("the runtime builds");
    let mut plant = if perfect {
        let w = wheelie_section(&common::root().join("missions/robots/passol.ron"), &s.robot)
            .expect("loads")
            .expect("exists");
        SimPlant::with_params(
            &s.robot,
            ModelParams::from_robot(&s.robot),
            &s.scenario,
            SimOptions {
                seed,
                ..SimOptions::default()
            },
            ObservationSource::PerfectState,
        )
        .with_wheelie(&w)
    } else {
        s.dry
            .plant(seed, &BTreeMap::new())
            .expect("the plant builds")
    };
    let truth = |p: &SimPlant| Some(p.truth());
    let mut trace = Trace {
        rows: Vec::new(),
        inner: recorder,
    };
    let summary = runner::run(
        &mut runtime,
        &mut plant,
        &truth,
        &mut trace,
        &RunConfig { max_time_s },
    );
    (summary, trace.rows, plant.wheelie_events().collect())
}

fn event_time(s: &Summary, kind: &str) -> Option<f64> {
    s.events.iter().find(|e| e.kind == kind).map(|e| e.t_s)
}

/// With the true state observed, the mission completes: the three wheelie modes run in
/// order, the engine sees `front_wheel_lifted` and `landed` at the wheelie plant's
/// lift-off and landing (to the tick), the front wheel is up exactly in between and only
/// in the wheelie's modes, the wheelie reaches its pitch (54.3° with the mass at the
/// centre, docs/wheelie.md §1: more than 50° is asked), |roll| stays below 10° (issue 7),
/// and the ride goes on after it.
#[test]
fn with_the_true_state_a_wheelie_on_a_straight_completes() {
    let (s, rows, contact) = run(true, 1, &mut draisine_engine::record::NullRecorder);
    assert!(s.expected, "{:?}: {:?}", s.outcome, s.events);
    let names: Vec<&str> = s.modes.iter().map(|m| m.name.as_str()).collect();
    let at = |n: &str| names.iter().position(|m| *m == n).unwrap_or(usize::MAX);
    assert!(at("draw_in") < at("hop.lift"));
    assert!(at("hop.lift") < at("hop.turn") && at("hop.turn") < at("hop.land"));
    assert!(
        at("hop.land") < at("mass_out") && at("mass_out") < at("done"),
        "{names:?}"
    );
    let [
        ContactEvent::LiftOff { t_s: up },
        ContactEvent::Landing { t_s: down, .. },
    ] = contact[..]
    else {
        panic!("{contact:?}");
    };
    let lifted = event_time(&s, "front_wheel_lifted").expect("front_wheel_lifted");
    let landed = event_time(&s, "landed").expect("landed");
    // The engine sees an edge at the first observation after the event: within a tick.
    assert!(lifted >= up && lifted - up <= 1.001e-3, "{lifted} vs {up}");
    assert!(
        landed >= down && landed - down <= 1.001e-3,
        "{landed} vs {down}"
    );
    let mut max_pitch = 0.0f64;
    for r in &rows {
        let up_now = r.t_s > up && r.t_s <= down + 1e-9;
        assert_eq!(!r.front_contact, up_now, "{r:?}");
        if !r.front_contact {
            assert!(r.mode.starts_with("hop."), "{r:?}");
        } else {
            assert_eq!(r.pitch, 0.0, "{r:?}");
        }
        max_pitch = max_pitch.max(r.pitch);
    }
    assert!(max_pitch > 50f64.to_radians(), "{}", max_pitch.to_degrees());
    assert!(s.max_abs_roll_deg < 10.0, "{}", s.max_abs_roll_deg);
    assert!(rows.iter().any(|r| r.mode == "out"));
}

/// The same seed gives the same run bit for bit through the engine and both handovers.
#[test]
fn the_same_seed_gives_the_same_wheelie_run_bit_for_bit() {
    let (a, ra, ca) = run(true, 4, &mut draisine_engine::record::NullRecorder);
    let (b, rb, cb) = run(true, 4, &mut draisine_engine::record::NullRecorder);
    assert_eq!(ra, rb);
    assert_eq!(ca, cb);
    assert_eq!(a.events.len(), b.events.len());
    for (x, y) in a.events.iter().zip(&b.events) {
        assert_eq!((x.t_s, &x.kind, &x.detail), (y.t_s, &y.kind, &y.detail));
    }
}

/// The run's MCAP log shows the wheelie's modes, and `draisine review` reads it and draws
/// the pitch figure (review/src/figures.rs draws it when the pitch is not all 0).
#[test]
fn the_wheelie_log_shows_its_modes_and_review_plots_the_pitch() {
    let dir = common::temp_dir("wheelie-log");
    let log = dir.join("wheelie.mcap");
    let s = setup();
    let robot_path = common::root().join("missions/robots/passol.ron");
    let info = RunInfo {
        mission_name: "wheelie-straight".into(),
        mission_path: MISSION.into(),
        mission_source: std::fs::read_to_string(common::root().join(MISSION)).expect("reads"),
        robot_name: s.robot.name.clone(),
        robot_path: robot_path.display().to_string(),
        robot_source: std::fs::read_to_string(&robot_path).expect("reads"),
        seed: 1,
        control_rate_hz: s.robot.control_rate_hz,
        plant: "sim".into(),
        command_line: "tests/wheelie_sim.rs".into(),
        planned_path: Vec::new(),
        geometry: BicycleGeometry {
            wheelbase_m: s.robot.params.b.value,
            wheel_radius_m: s.robot.sensors.encoders.wheel_radius_m,
            balancer_joint_height_m: s.robot.params.l.value,
            balancer_arm_m: s.robot.params.h_b.value,
        },
        warnings: Vec::new(),
    };
    let mut mcap = McapRecorder::create(&log, &info, LogOptions::default()).expect("creates");
    let (summary, _, _) = run(true, 1, &mut mcap);
    mcap.finish(&RunEnd {
        outcome: summary.outcome.name().to_string(),
        reason: String::new(),
        expected: summary.expected,
        wall_time_s: 0.0,
    })
    .expect("finishes");
    let plots = dir.join("plots");
    let (code, out, err) = common::draisine(&[
        "review",
        log.to_str().expect("utf-8"),
        "--plots",
        plots.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, 0, "{out}\n{err}");
    for mode in ["hop.lift", "hop.turn", "hop.land"] {
        assert!(out.contains(mode), "review does not list {mode}:\n{out}");
    }
    let figures: Vec<String> = std::fs::read_dir(&plots)
        .expect("plots written")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        figures.iter().any(|f| f.contains("pitch")),
        "no pitch figure in {figures:?}"
    );
}

/// Through the robot file's sensors and the state estimator, the product's `draisine sim`
/// plant, the mission completes on seeds 1, 2 and 3 with the roll below 10° (measured
/// 1.24–1.35° at most, on the ground after the landing). It used to fall about 1.2 s
/// after the lift-off: the lift overshot to 86° at 9.9 m/s and the frontal law (designed
/// at rest) lost the roll; then, once the lift was mended, the IMU's 0.1° roll bias spun
/// the balancer wheel to its no-load speed at rest. Mended by the energy-shaped lift, the
/// speed-scheduled hold and the wheel-speed loop (docs/wheelie.md §4).
#[test]
fn through_the_sensors_and_estimator_a_wheelie_on_a_straight_completes() {
    for seed in 1..=3 {
        let (s, rows, _) = run(false, seed, &mut draisine_engine::record::NullRecorder);
        assert!(s.expected, "seed {seed}: {:?}: {:?}", s.outcome, s.events);
        assert!(event_time(&s, "front_wheel_lifted").is_some());
        assert!(event_time(&s, "landed").is_some());
        let max_roll = rows.iter().map(|r| r.alpha.abs()).fold(0.0, f64::max);
        assert!(max_roll < 10f64.to_radians(), "{}", max_roll.to_degrees());
    }
}

/// The narrow alley's 180° wheelie turn through the sensors and the estimator (issue 7's
/// done-means; docs/wheelie.md §5): on seeds 1, 2, 3 the front wheel lifts and lands,
/// the true heading at the landing is 180° ± 5° (measured 178.7°, 181.1°, 178.4°), |roll|
/// stays below 10° with the front wheel up (0.42–0.44°), the pitch at rest on the rear
/// wheel (the hold and the turn, before the set-down's preparation moves its reference)
/// stays within 3° of the wheelie's 54.3° (0.21°), and the rear contact moves less than
/// the turning circle's 1.86 m less the front wheel's reach (0.83 m) while at rest on
/// the rear wheel (0.27 m). Not asserted: the mission's end. Seed 1 completes; seeds 2
/// and 3 fall in the ride out, the balancer arm left turning at an arbitrary angle by
/// the pulses meeting its end stop as the mass goes out (§5). About 10 minutes of
/// simulated turn per seed: ignored in the dev suite (`cargo test --release --test
/// wheelie_sim -- --ignored`: about 15 s for the three seeds; `draisine sim` of one
/// seed in release: 4 s).
#[test]
#[ignore = "long: 10 minutes of simulated wheelie per seed; run in release"]
fn through_the_sensors_the_narrow_alley_turns_180_degrees_on_the_rear_wheel() {
    /// The wheelie pitch with the mass at the centre (docs/wheelie.md §1).
    const PITCH_REF_DEG: f64 = 54.3;
    /// The front wheel's reach about the rear contact, m (`b cos(psi_e) + r`, §2).
    const REACH_M: f64 = 0.83;
    /// The smallest turning circle at 1 m/s with the 40° steering stop, m (§2).
    const TURNING_CIRCLE_M: f64 = 1.86;
    for seed in 1..=3 {
        let (s, rows, contact) = run_of(
            NARROW_ALLEY,
            3000.0,
            false,
            seed,
            &mut draisine_engine::record::NullRecorder,
        );
        let lifted = event_time(&s, "front_wheel_lifted").expect("front_wheel_lifted");
        let landed = event_time(&s, "landed")
            .unwrap_or_else(|| panic!("seed {seed}: no landing: {:?}", s.events));
        assert!(
            matches!(contact.first(), Some(ContactEvent::LiftOff { .. })),
            "{contact:?}"
        );
        let at_landing = rows
            .iter()
            .find(|r| r.t_s >= landed)
            .expect("rows after the landing");
        let heading = at_landing.theta.to_degrees();
        assert!(
            (heading - 180.0).abs() <= 5.0,
            "seed {seed}: heading at the landing {heading}°"
        );
        let up: Vec<&Row> = rows
            .iter()
            .filter(|r| r.t_s > lifted && r.t_s < landed)
            .collect();
        let max_roll = up.iter().map(|r| r.alpha.abs()).fold(0.0, f64::max);
        assert!(
            max_roll < 10f64.to_radians(),
            "seed {seed}: roll {}",
            max_roll.to_degrees()
        );
        // At rest on the rear wheel: from the first tick slower than 5 cm/s after the
        // lift's roll-out to the set-down's preparation (2 s, then a 0.3 s fall).
        let rest = up
            .iter()
            .position(|r| r.v_r.abs() < 0.05)
            .expect("the wheelie comes to rest");
        let at_rest: Vec<&&Row> = up[rest..].iter().filter(|r| r.t_s < landed - 2.6).collect();
        let worst_pitch = at_rest
            .iter()
            .map(|r| (r.pitch.to_degrees() - PITCH_REF_DEG).abs())
            .fold(0.0, f64::max);
        assert!(worst_pitch < 3.0, "seed {seed}: pitch error {worst_pitch}°");
        let (x0, y0) = (up[rest].x, up[rest].y);
        let travel = at_rest
            .iter()
            .map(|r| (r.x - x0).hypot(r.y - y0))
            .fold(0.0, f64::max);
        assert!(
            REACH_M + travel < TURNING_CIRCLE_M,
            "seed {seed}: the contact moved {travel} m at rest"
        );
    }
}
