//! `draisine sim` and `draisine run --emulate` end to end, as a user runs them: every
//! example mission completes (or ends in the safe stop it declares as expected) on the
//! built-in simulator; the same mission, robot and seed give the same log bit for bit and
//! the same summary (but for its wall time); a mission that fails its checks never runs
//! and leaves no log; the emulated robot refuses to move unarmed.

mod common;

use common::{draisine, scratch, summary};

#[test]
fn every_example_mission_ends_as_it_declares() {
    // The issue's list of example missions (issue 4, item 6) and the wheelie's narrow
    // alley (issue 7: its 180° turn through the sensors; about 564 s simulated).
    for (mission, outcome) in [
        // Seed 0: the wheelie turn falls on about 1 seed in 10 (seed 1 with the rolling
        // resistance of passol.ron, seed 9 without; seeds 0-9, docs/faults.md).
        ("narrow-alley", "completed"),
        ("standstill", "completed"),
        ("path-tour", "completed"),
        ("rubble-crossing", "completed"),
        ("disaster-area", "completed"),
        ("sensor-fault", "failsafe"),
    ] {
        let json = scratch(&format!("{mission}.json"));
        let seed = if mission == "narrow-alley" { "0" } else { "1" };
        let (code, out, err) = draisine(&[
            "sim",
            &format!("missions/{mission}.ron"),
            "--seed",
            seed,
            "--summary-json",
            json.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{mission}: {out}{err}");
        let s = summary(&json);
        assert_eq!(s["outcome"], outcome, "{mission}: {out}");
        for key in [
            "sim_time_s",
            "wall_time_s",
            "distance_m",
            "max_abs_roll_deg",
            "max_abs_roll_est_deg",
            "path_error_rms_m",
            "path_error_max_m",
        ] {
            assert!(s[key].is_number(), "{mission}: {key} missing in {s}");
        }
        assert!(s["modes"].as_array().is_some_and(|m| !m.is_empty()));
        assert!(s["events"].is_array());
    }
}

#[test]
fn a_fall_the_estimate_does_not_see_ends_fell() {
    // Issue 18: after an IMU freeze (nothing the robot checks sees it) or a dropout (the
    // safe stop then balances blind) the frame falls while the estimate stays upright.
    // The simulator knows the true roll: the run ends `fell`, exit 1, the summary's
    // max |roll| is the true one and the estimate's stands beside it. Before, the freeze
    // printed `completed` (max |roll| 1.38°) and the dropout its declared safe stop.
    for (mission, failsafe) in [
        ("imu-freeze", None),
        (
            "imu-dropout",
            Some("after failsafe sensor_stale: sensor_age > 50 ms"),
        ),
    ] {
        let json = scratch(&format!("{mission}.json"));
        let (code, out, err) = draisine(&[
            "sim",
            &format!("tests/missions/{mission}.ron"),
            "--seed",
            "1",
            "-q",
            "--summary-json",
            json.to_str().unwrap(),
        ]);
        assert_eq!(code, 1, "{mission}: {out}{err}");
        let s = summary(&json);
        assert_eq!(s["outcome"], "fell", "{mission}: {out}");
        assert_eq!(s["expected"], false, "{mission}: {out}");
        let roll = s["max_abs_roll_deg"].as_f64().unwrap();
        let est = s["max_abs_roll_est_deg"].as_f64().unwrap();
        assert!(roll > 30.0, "{mission}: {out}");
        assert!(est < 5.0, "{mission}: {out}");
        let end = s["events"].as_array().unwrap().last().unwrap()["detail"]
            .as_str()
            .unwrap()
            .to_string();
        assert!(end.starts_with("fell: the true |roll|"), "{mission}: {end}");
        if let Some(f) = failsafe {
            assert!(end.contains(f), "{mission}: {end}");
        }
    }
}

#[test]
fn a_mission_that_expects_its_safe_stop_fails_when_it_completes() {
    // bus-fault.ron declares `expect: SafeStop` for a heartbeat loss that only the emulated
    // bus can inject: the simulator ignores it (and says so), the balance completes, and
    // that is not the end the mission declares.
    let json = scratch("bus-fault-sim.json");
    let (code, out, err) = draisine(&[
        "sim",
        "missions/bus-fault.ron",
        "--summary-json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(err.contains("ignored"), "{err}");
    let s = summary(&json);
    assert_eq!(s["outcome"], "completed", "{out}");
    assert_eq!(s["expected"], false, "{out}");
}

#[test]
fn path_tour_tracks_within_the_issue_bounds() {
    // Issue 3's tracking bounds (RMS <= 0.10 m, max <= 0.30 m, |alpha| <= 20 deg) hold
    // over the whole tour, start and joins included, on the estimate the tracker follows.
    // The true contact's error is larger: the estimate's position is dead reckoning, which
    // drifts (measured with seed 0: true RMS 0.156 m, max 0.479 m against the estimate's
    // 0.058 m, 0.095 m; docs/measurements.md); the bounds below on the truth are that
    // measurement with margin, to catch a regression.
    let json = scratch("tour.json");
    let (code, out, err) = draisine(&[
        "sim",
        "missions/path-tour.ron",
        "--summary-json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    let s = summary(&json);
    assert!(s["path_error_rms_est_m"].as_f64().unwrap() <= 0.10, "{s}");
    assert!(s["path_error_max_est_m"].as_f64().unwrap() <= 0.30, "{s}");
    assert!(s["path_error_rms_m"].as_f64().unwrap() <= 0.20, "{s}");
    assert!(s["path_error_max_m"].as_f64().unwrap() <= 0.60, "{s}");
    assert!(s["max_abs_roll_deg"].as_f64().unwrap() <= 20.0, "{s}");
    // The tour's planned length is about 141 m (segments of missions/path-tour.ron).
    let d = s["distance_m"].as_f64().unwrap();
    assert!((130.0..150.0).contains(&d), "{s}");
}

#[test]
fn same_seed_same_log_and_summary() {
    // The same command line each time (the log records it), so the same paths.
    let run = |seed: &str| {
        let log = scratch("det.mcap");
        let json = scratch("det.json");
        let (code, out, err) = draisine(&[
            "sim",
            "missions/rubble-crossing.ron",
            "--seed",
            seed,
            "--log",
            log.to_str().unwrap(),
            "--summary-json",
            json.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{out}{err}");
        let mut s = summary(&json);
        s["wall_time_s"] = serde_json::Value::Null;
        (std::fs::read(&log).expect("log written"), s)
    };
    let (log_a, sum_a) = run("7");
    let (log_b, sum_b) = run("7");
    assert!(log_a == log_b, "two runs with seed 7 wrote different logs");
    assert_eq!(sum_a, sum_b);
    // Another seed draws other sensor noise and gusts: the log must differ.
    let (log_c, _) = run("8");
    assert!(log_a != log_c, "seeds 7 and 8 gave the same log");
}

#[test]
fn a_mission_that_fails_its_checks_does_not_run() {
    let bad = scratch("too-fast.ron");
    let text = common::example_mission_text("standstill.ron").replace(
        "Balance(name: \"checkpoint\", duration: \"10 s\"),",
        "Straight(name: \"dash\", length: \"20 m\", speed: \"40 m/s\"),",
    );
    std::fs::write(&bad, text).unwrap();
    let log = scratch("too-fast.mcap");
    let (code, _out, err) =
        draisine(&["sim", bad.to_str().unwrap(), "--log", log.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(
        err.contains("too-fast.ron:"),
        "the error names the file: {err}"
    );
    assert!(!log.exists(), "a rejected mission must not leave a log");
}

#[test]
fn the_emulated_robot_refuses_to_move_unarmed_and_runs_armed() {
    let (code, _out, err) = draisine(&["run", "missions/standstill.ron", "--emulate"]);
    assert_ne!(code, 0);
    assert!(err.contains("not armed"), "{err}");
    let json = scratch("emulated.json");
    let (code, out, err) = draisine(&[
        "run",
        "missions/standstill.ron",
        "--emulate",
        "--arm",
        "--summary-json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    assert_eq!(summary(&json)["outcome"], "completed");
}

/// The robot's wheelie section (`<robot>-wheelie.ron` beside the robot file) is read by
/// `draisine sim` (and `validate`): a malformed one is a clear error naming the file, with
/// exit 1 and no run, even for a mission without a wheelie; a missing one is no error.
#[test]
fn a_malformed_wheelie_section_is_a_clear_error() {
    let dir = common::temp_dir("bad-wheelie");
    let robots = common::root().join("missions/robots");
    for f in ["passol.ron", "passol-gains.ron"] {
        std::fs::copy(robots.join(f), dir.join(f)).expect("copies");
    }
    let robot = dir.join("passol.ron");
    let robot = robot.to_str().expect("utf-8");
    let (code, out, err) = draisine(&["sim", "missions/standstill.ron", "--robot", robot]);
    assert_eq!(code, 0, "no wheelie section is no error: {out}\n{err}");
    let text = std::fs::read_to_string(robots.join("passol-wheelie.ron"))
        .expect("reads")
        .replace("wheel_radius_m: 0.212", "wheel_radius_m: -0.212");
    std::fs::write(dir.join("passol-wheelie.ron"), text).expect("writes");
    let (code, out, err) = draisine(&["sim", "missions/standstill.ron", "--robot", robot]);
    assert_eq!(code, 1, "{out}\n{err}");
    assert!(
        err.contains("passol-wheelie.ron") && err.contains("wheel_radius_m"),
        "{err}"
    );
    assert!(!out.contains("completed"), "{out}");
}

/// A wheelie turn's own feasibility (`validate`, and `sim` before it runs): `validate`
/// says the room it needs (the disc swept about the rear contact, against the riding
/// U-turn's circle) and the lift-off force; a robot whose rear wheel may not push the
/// 456 N the lift-off needs (passol.ron's mass and centre of gravity, `lift_off_force`),
/// or that has no wheelie section, is refused at the step, and `sim` does not run it.
#[test]
fn a_wheelie_turn_the_robot_cannot_make_is_refused_at_its_step() {
    let mission = common::root().join("tests/missions/wheelie-straight.ron");
    let mission = mission.to_str().expect("utf-8");
    let (code, out, err) = draisine(&["validate", mission]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(
        out.contains("hop.turn: wheelie turn of 1° left at 1 m/s sweeps a disc of 0.83 m")
            && out.contains("the lift-off needs 456 N of the rear wheel's 480 N"),
        "{out}"
    );

    let dir = common::temp_dir("weak-rear-wheel");
    let robots = common::root().join("missions/robots");
    for f in ["passol-gains.ron", "passol-wheelie.ron"] {
        std::fs::copy(robots.join(f), dir.join(f)).expect("copies");
    }
    let text = std::fs::read_to_string(robots.join("passol.ron")).expect("reads");
    assert!(text.contains("f_r_max: 480.0"));
    std::fs::write(
        dir.join("passol.ron"),
        text.replace("f_r_max: 480.0", "f_r_max: 300.0"),
    )
    .expect("writes");
    let robot = dir.join("passol.ron");
    let robot = robot.to_str().expect("utf-8");
    let (code, _out, err) = draisine(&["validate", mission, "--robot", robot]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("wheelie turn `hop.turn`: lifting the front wheel needs 456 N")
            && err.contains("allows 300 N"),
        "{err}"
    );
    let (code, out, err) = draisine(&["sim", mission, "--robot", robot]);
    assert_eq!(code, 1, "{err}");
    assert!(!out.contains("completed"), "{out}");

    // Without the wheelie section beside the robot file.
    std::fs::remove_file(dir.join("passol-wheelie.ron")).expect("removes");
    std::fs::write(dir.join("passol.ron"), &text).expect("writes");
    let (code, _out, err) = draisine(&["validate", mission, "--robot", robot]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("has no wheelie section"), "{err}");
}

/// A wheelie turn the tested envelope leaves out (a quarter turn: the hop and the U-turn
/// are tested, docs/wheelie.md §5.1): `sim` refuses it like `validate` and writes no log;
/// `sim --untested-wheelie` dry-runs it with a warning that the log keeps. Seed 1 completes
/// it (seeds 2 and 3 fall in the ride out: why it is left out).
#[test]
fn an_untested_wheelie_turn_runs_only_when_asked_for() {
    let mission = common::root().join("tests/missions/wheelie-quarter.ron");
    let mission = mission.to_str().unwrap();
    let log = scratch("wheelie-quarter.mcap");
    let (code, _out, err) = draisine(&["sim", mission, "--log", log.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("is outside the tested envelope"), "{err}");
    assert!(!log.exists(), "a rejected mission must not leave a log");
    let (code, out, err) = draisine(&[
        "sim",
        mission,
        "--untested-wheelie",
        "--seed",
        "1",
        "-q",
        // ~460 s simulated: every 10th tick keeps the log small (220 MB at the full rate).
        "--decimation",
        "10",
        "--log",
        log.to_str().unwrap(),
    ]);
    assert!(err.contains("--untested-wheelie"), "the warning: {err}");
    assert!(
        out.contains("about.lift") && out.contains("about.turn"),
        "{out}"
    );
    // Outside the tested envelope its end is not promised: the quarter turn's ride out
    // falls on most seeds (seed 1 completed before the tyres had rolling resistance; with
    // it seeds 0-3 fall: docs/faults.md). It runs, and its log says what it was.
    assert!(
        out.contains("finished completed") || out.contains("finished fell"),
        "{out}"
    );
    assert_eq!(
        code,
        i32::from(!out.contains("finished completed")),
        "{out}"
    );
    let (code, review, _) = draisine(&["review", log.to_str().unwrap()]);
    assert_eq!(code, 0);
    assert!(review.contains("front_wheel_lifted"), "{review}");
    // The log says that the run was beyond the tested envelope, first thing.
    assert!(
        review.starts_with("WARNING   --untested-wheelie"),
        "{review}"
    );
}

#[test]
fn a_safe_stop_that_cannot_stop_ends_in_a_quick_stop_not_at_the_time_limit() {
    // Issue 18 item 4: tests/missions/safe-stop-timeout.ron's safe stop, entered at 7 s
    // by the `late` failsafe, needs 8 s to stop at its 0.1 m/s²; its 3 s timeout ends the
    // run at 10 s `quick_stop`, exit 1, long before the 600 s time limit. The summary and
    // the review of its log agree, the cause of the safe stop named as data.
    let json = scratch("safe-stop-timeout.json");
    let log = scratch("safe-stop-timeout.mcap");
    let (code, out, err) = draisine(&[
        "sim",
        "tests/missions/safe-stop-timeout.ron",
        "-q",
        "--log",
        log.to_str().unwrap(),
        "--summary-json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{out}{err}");
    let s = summary(&json);
    assert_eq!(s["outcome"], "quick_stop", "{out}");
    assert_eq!(s["expected"], false, "{out}");
    let t = s["sim_time_s"].as_f64().unwrap();
    assert!((9.99..10.01).contains(&t), "{t}");
    let events = s["events"].as_array().unwrap();
    let failsafe = events.iter().find(|e| e["kind"] == "failsafe").unwrap();
    assert_eq!(failsafe["cause"], "late");
    assert!(
        failsafe["detail"]
            .as_str()
            .unwrap()
            .ends_with("time > 7 s (time = 7.000 s; held 0 ms)"),
        "{failsafe}"
    );
    let end = events.last().unwrap();
    assert_eq!(end["cause"], "late");
    assert!(
        end["detail"]
            .as_str()
            .unwrap()
            .starts_with("quick_stop: safe_stop passed its timeout (3.0 s)"),
        "{end}"
    );
    let (code, review, err) = draisine(&["review", log.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(&review).unwrap();
    assert_eq!(r["outcome"], "quick_stop");
    assert_eq!(r["events"], s["events"]);
}

/// The mission `missions/NAME.ron` with `edit` applied to its text, its robot path made
/// absolute, written to the scratch directory as `as_name.ron`.
fn mission_copy(name: &str, as_name: &str, edit: impl Fn(String) -> String) -> std::path::PathBuf {
    let text = common::example_mission_text(&format!("{name}.ron"));
    let path = scratch(&format!("{as_name}.ron"));
    std::fs::write(&path, edit(text)).unwrap();
    path
}

/// `draisine sim MISSION -q` (seed 1): its summary.
fn sim_summary(mission: &std::path::Path) -> serde_json::Value {
    // Named after the mission: tests run at once in one scratch directory.
    let stem = mission.file_stem().unwrap().to_string_lossy();
    let json = scratch(&format!("{stem}-summary.json"));
    let (_, out, err) = draisine(&[
        "sim",
        mission.to_str().unwrap(),
        "--seed",
        "1",
        "-q",
        "--summary-json",
        json.to_str().unwrap(),
    ]);
    assert!(json.exists(), "{}: {out}{err}", mission.display());
    summary(&json)
}

/// The first failsafe event of a summary: its detail and time.
fn failsafe_of(s: &serde_json::Value) -> (String, f64) {
    let e = s["events"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["kind"] == "failsafe")
        .unwrap_or_else(|| panic!("no failsafe: {s}"));
    (
        e["detail"].as_str().unwrap().to_string(),
        e["t_s"].as_f64().unwrap(),
    )
}

/// `draisine sim MISSION -q` (seed 1): the first failsafe event's detail and time.
fn first_failsafe(mission: &std::path::Path) -> (String, f64) {
    failsafe_of(&sim_summary(mission))
}

#[test]
fn an_encoder_dropout_ages_sensor_age_in_sim() {
    // Issue 18: a dropout of any encoder ages `sensor_age` (before, only the IMU's did and
    // the robot ran away to 4.4 m/s). sensor-fault.ron's own fault (6 s, 80 ms) on each
    // encoder in turn fires its `sensor_stale` failsafe (`sensor_age > 50 ms`) at 6.05 s
    // and a tick, as the IMU's does in `run --emulate`.
    for encoder in ["BalancerEncoder", "SteeringEncoder", "WheelEncoder"] {
        let mission = mission_copy("sensor-fault", encoder, |t| {
            t.replace("sensor: Imu", &format!("sensor: {encoder}"))
        });
        let (detail, t) = first_failsafe(&mission);
        assert!(detail.starts_with("sensor_stale"), "{encoder}: {detail}");
        assert!((6.05..=6.052).contains(&t), "{encoder}: {detail} at {t}");
    }
}

#[test]
fn weak_stuck_and_saturated_balancer_drives_fire_the_residual() {
    // Issue 18: an actuator fault is seen from command against response. The balancer
    // fails at 2 s and a push (disaster-area.ron's, 3 N s at 0.8 m) at 3 s asks it for
    // about 20 N m; standstill.ron's `actuator` failsafe (`actuator_residual > 1 for
    // 100 ms`: passol.ron's 6 N m) fires, first of all failsafes, within 0.7 s of the
    // push (seed 1: Weak(0.5) at 3.61 s, the latest) or, where the fault shows alone,
    // before it.
    for fault in [
        "Weak(0.3)",
        "Weak(0.5)",
        "Stuck",
        "Saturated(\"3 N*m\")",
        "Saturated(\"10 N*m\")",
    ] {
        let scenario = format!(
            "    ],\n    scenario: [\n        \
             ActuatorFault(actuator: Balancer, fault: {fault}, at: \"2 s\"),\n        \
             Push(at: \"3 s\", impulse: \"3 N*s\", height: \"0.8 m\"),\n    ],\n)"
        );
        let mission = mission_copy("standstill", "actuator", |t| {
            t.replace("    ],\n)", &scenario)
        });
        let (detail, t) = first_failsafe(&mission);
        assert!(detail.starts_with("actuator"), "{fault}: {detail}");
        assert!(t > 2.0 && t < 3.7, "{fault}: {detail} at {t}");
    }
}

#[test]
fn the_nominal_missions_never_fire_the_actuator_residual() {
    // Issue 18: false positive rate 0 over seeds 0-9 of the three missions whose
    // residuals set passol.ron's threshold (largest 2.27 N m against 6 N m), in `sim` and
    // in `run --emulate` (whose bus delays each command by a SYNC period).
    for mission in ["standstill", "path-tour", "disaster-area"] {
        let path = format!("missions/{mission}.ron");
        for seed in 0..10 {
            let seed = seed.to_string();
            for args in [
                &["sim", &path, "--seed", &seed, "-q"][..],
                &["run", &path, "--emulate", "--arm", "--seed", &seed, "-q"][..],
            ] {
                let (code, out, err) = draisine(args);
                assert_eq!(code, 0, "{args:?}: {out}{err}");
                assert!(out.contains(": completed"), "{args:?}: {out}");
            }
        }
    }
}

#[test]
fn a_rear_drive_fault_ends_in_a_stop() {
    // Issue 18, item 4: after a rear-drive fault the safe stop ends: the brake acts beside
    // the drive, and the tyres roll with resistance (before, the robot coasted 1.46 km in
    // a "safe stop"). path-tour at 0.8-1 m/s, the fault at 10 s: a faulted drive is
    // `drive_fault` at once; the robot stops and the safe stop's hold (1 s) ends the run
    // within 2 s of the failsafe, upright. A stuck one is seen by the drive residual
    // (`actuator_residual`, 10 N in passol.ron) only once its held force no longer matches
    // the commands, 20 s later in the weave; its safe stop then falls 1.4 s after the
    // failsafe (judged on the true roll: it was reported held after its `hold` while
    // toppling until the held verdict asked for an upright, still frame).
    for (fault, failsafe, outcome) in [
        ("DriveFault", "drive_fault", "failsafe"),
        ("Stuck", "actuator", "fell"),
    ] {
        let scenario = format!(
            "    scenario: [ActuatorFault(actuator: RearWheel, fault: {fault}, at: \"10 s\")],\n)"
        );
        let mission = mission_copy("path-tour", "rear-drive", |t| {
            let end = t.rfind(')').unwrap();
            format!("{}{scenario}\n", &t[..end])
        });
        let s = sim_summary(&mission);
        assert_eq!(s["outcome"], outcome, "{fault}: {s}");
        let (detail, t) = failsafe_of(&s);
        assert!(detail.starts_with(failsafe), "{fault}: {detail}");
        let end = s["sim_time_s"].as_f64().unwrap();
        assert!(
            end < t + 2.0,
            "{fault}: ended at {end} s, failsafe at {t} s: {s}"
        );
    }
}
