//! `draisine run --emulate` end to end, as a dry-run operator uses it: the mission's own
//! bus and node faults (its `scenario`) are applied by the emulated robot and end in the
//! failsafe the mission declares, with the drivers' cause in the summary and in the MCAP
//! log; `sim`, which has no bus, ignores them and says so; and the emulated runs of the
//! standstill and path-tour missions end like the direct simulation (issue 6: same
//! outcome, path error within 10%).

use draisine_log::LogReader;

mod common;

use common::{draisine, scratch, summary};

/// The events of a summary of `kind`, as `(t_s, detail)`.
fn events(s: &serde_json::Value, kind: &str) -> Vec<(f64, String)> {
    s["events"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter(|e| e["kind"] == kind)
                .map(|e| {
                    (
                        e["t_s"].as_f64().unwrap_or(f64::NAN),
                        e["detail"].as_str().unwrap_or("").to_string(),
                    )
                })
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn a_heartbeat_loss_from_the_mission_ends_in_its_declared_safe_stop() {
    let json = scratch("bus-fault.json");
    let log = scratch("bus-fault.mcap");
    let (code, out, err) = draisine(&[
        "run",
        "missions/bus-fault.ron",
        "--emulate",
        "--arm",
        "--seed",
        "3",
        "--summary-json",
        json.to_str().unwrap(),
        "--log",
        log.to_str().unwrap(),
    ]);
    // bus-fault.ron expects its safe stop: reaching it is success.
    assert_eq!(code, 0, "{out}{err}");
    assert!(err.contains("1 bus/node fault(s)"), "{err}");
    let s = summary(&json);
    assert_eq!(s["outcome"], "failsafe", "{out}");
    assert_eq!(s["expected"], true, "{out}");
    let failsafes = events(&s, "failsafe");
    assert_eq!(failsafes.len(), 1, "{out}");
    let (t, detail) = &failsafes[0];
    assert!(detail.starts_with("node_lost:"), "{out}");
    // NoHeartbeat(node: 3) from 2 s; heartbeats every 50 ms, consumer time 150 ms
    // (robots/passol.ron's bus section): flagged 100..150 ms after the fault began,
    // within one 2 ms cycle.
    assert!(*t > 2.100 && *t <= 2.152, "{out}");
    let drivers = events(&s, "drivers");
    assert!(
        drivers
            .iter()
            .any(|(td, d)| (td - t).abs() < 1e-9 && d == "heartbeat lost (node 3)"),
        "{out}"
    );
    let (_, cause) = drivers.last().expect("a cause");
    assert!(
        cause.starts_with("cause of failsafe node_lost at ")
            && cause.contains("heartbeat lost (node 3)"),
        "{out}"
    );

    // The MCAP log: the end record names the cause, and the health channel shows the
    // flag from the failsafe's time on.
    let reader = LogReader::open(&log).expect("the log reads back");
    assert_eq!(reader.meta("draisine.end", "outcome"), Some("failsafe"));
    let reason = reader.meta("draisine.end", "reason").unwrap_or("");
    assert!(reason.contains("heartbeat lost (node 3)"), "{reason}");
    let health = reader.signals("/health").expect("a health channel");
    let lost = health.column("heartbeat_lost").expect("heartbeat_lost");
    let first = health
        .t_s
        .iter()
        .zip(lost)
        .find(|(_, v)| **v != 0.0)
        .map(|(t, _)| *t);
    assert!(
        first.is_some_and(|f| (f - t).abs() < 0.0011),
        "first heartbeat_lost at {first:?}, failsafe at {t}"
    );
    // The events channel: the drivers' cause, then the failsafe, at the same tick.
    let lines = draisine_review::review::events(&reader);
    let cause_at = lines
        .iter()
        .position(|e| e.detail == "heartbeat lost (node 3)");
    let failsafe_at = lines.iter().position(|e| e.kind == "failsafe");
    match (cause_at, failsafe_at) {
        (Some(c), Some(f)) => {
            assert!(c < f, "{lines:?}");
            assert!((lines[c].t_s - lines[f].t_s).abs() < 1e-6, "{lines:?}");
            assert_eq!(lines[c].kind, "drivers");
        }
        _ => panic!("no drivers cause or no failsafe in the log's events: {lines:?}"),
    }
    // The raw bus beside it, in candump -L format.
    let candump = std::fs::read_to_string(log.with_extension("candump")).expect("bus log");
    assert!(candump.lines().count() > 1000);
}

#[test]
fn sim_has_no_bus_and_says_it_ignores_the_bus_faults() {
    let json = scratch("bus-fault-sim.json");
    let (_code, out, err) = draisine(&[
        "sim",
        "missions/bus-fault.ron",
        "--summary-json",
        json.to_str().unwrap(),
    ]);
    assert!(
        err.contains("1 bus/node fault(s) are ignored") && err.contains("--emulate"),
        "{err}"
    );
    // Without the bus nothing goes wrong: the balance completes.
    assert_eq!(summary(&json)["outcome"], "completed", "{out}");
}

#[test]
fn a_node_fault_on_a_node_the_robot_has_not_is_an_error() {
    let mission = scratch("node-42.ron");
    let text = common::example_mission_text("bus-fault.ron")
        .replace("NoHeartbeat(node: 3)", "NoHeartbeat(node: 42)");
    std::fs::write(&mission, text).unwrap();
    let (code, out, err) = draisine(&["run", mission.to_str().unwrap(), "--emulate", "--arm"]);
    assert_ne!(code, 0, "{out}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        err.contains("node 42 is not on the robot's bus") && err.contains("10, 11"),
        "{err}"
    );
}

#[test]
fn emulated_runs_end_like_the_direct_simulation() {
    // Issue 6, "done means": same outcome, path error within 10%.
    for mission in ["standstill", "path-tour"] {
        let sim_json = scratch(&format!("{mission}-sim.json"));
        let emu_json = scratch(&format!("{mission}-emu.json"));
        let path = format!("missions/{mission}.ron");
        let (code, out, err) = draisine(&[
            "sim",
            &path,
            "--seed",
            "1",
            "--summary-json",
            sim_json.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{mission} sim: {out}{err}");
        let (code, out, err) = draisine(&[
            "run",
            &path,
            "--emulate",
            "--arm",
            "--seed",
            "1",
            "--summary-json",
            emu_json.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{mission} run --emulate: {out}{err}");
        let (s, e) = (summary(&sim_json), summary(&emu_json));
        assert_eq!(s["outcome"], e["outcome"], "{mission}: {s}\n{e}");
        for key in ["path_error_rms_m", "path_error_max_m"] {
            let (a, b) = (s[key].as_f64().unwrap(), e[key].as_f64().unwrap());
            assert!(
                (b - a).abs() <= 0.10 * a,
                "{mission} {key}: sim {a}, emulated {b}"
            );
        }
        // The standstill has no path (its errors are 0 both ways): compare the roll it
        // held instead, with the same 10%.
        let (a, b) = (
            s["max_abs_roll_deg"].as_f64().unwrap(),
            e["max_abs_roll_deg"].as_f64().unwrap(),
        );
        assert!(
            (b - a).abs() <= 0.10 * a,
            "{mission} max |roll|: sim {a}, emulated {b}"
        );
    }
}

#[test]
fn the_emulated_robot_is_judged_by_its_true_state() {
    // Issue 18: the emulator's physics knows the true state; after an IMU freeze the
    // frame falls while the estimate stays upright. Before, `run --emulate` judged by the
    // estimate and printed `completed`.
    let json = scratch("emulated-freeze.json");
    let (code, out, err) = draisine(&[
        "run",
        "tests/missions/imu-freeze.ron",
        "--emulate",
        "--arm",
        "--seed",
        "1",
        "-q",
        "--summary-json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{out}{err}");
    let s = summary(&json);
    assert_eq!(s["outcome"], "fell", "{out}");
    assert!(s["max_abs_roll_deg"].as_f64().unwrap() > 30.0, "{out}");
    assert!(s["max_abs_roll_est_deg"].as_f64().unwrap() < 5.0, "{out}");
}
