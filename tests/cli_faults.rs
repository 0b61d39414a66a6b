//! Fault campaigns through the command line (`draisine sweep MISSION --faults FILE`): each
//! case of the campaign file runs `--runs N` times, the table says per case what happened
//! and whether a rule broke (exit 2), shards merge to the unsharded table, bus faults need
//! the emulated robot, and a bad campaign file is a located error. Small campaigns on
//! `missions/faults/standstill.ron` (12 s simulated), so the file runs in seconds.

use std::path::{Path, PathBuf};

mod common;

use common::{draisine, scratch};

fn mission(name: &str) -> String {
    format!("missions/faults/{name}.ron")
}

/// A campaign file with these `Fault(...)` cases, in the scratch directory.
fn campaign(name: &str, cases: &[&str]) -> PathBuf {
    let path = scratch(name);
    let body: Vec<String> = cases.iter().map(|c| format!("        {c},")).collect();
    std::fs::write(
        &path,
        format!(
            "FaultCampaign(\n    faults: [\n{}\n    ],\n)\n",
            body.join("\n")
        ),
    )
    .expect("writes the campaign");
    path
}

/// `draisine sweep missions/faults/standstill.ron --faults FILE ARGS`.
fn standstill_campaign(file: &Path, args: &[&str]) -> (i32, String, String) {
    let m = mission("standstill");
    let mut all = vec!["sweep", m.as_str(), "--faults", s(file)];
    all.extend_from_slice(args);
    draisine(&all)
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).expect("JSON")
}

const DROPOUT_80MS: &str = r#"Fault(name: "imu-gap", scenario: [SensorFault(sensor: Imu, fault: Dropout, at: "4 s", duration: "80 ms")])"#;
const DROPOUT: &str =
    r#"Fault(name: "imu-lost", scenario: [SensorFault(sensor: Imu, fault: Dropout, at: "4 s")])"#;
const ROUGH: &str = r#"Fault(name: "rough", scenario: [RoughGround(amplitude: "1 cm", wavelength: "0.5 m", from: "1 m", until: "100 m")])"#;

#[test]
fn a_campaign_runs_each_case_and_names_what_fired() {
    let file = campaign("three.ron", &[DROPOUT_80MS, DROPOUT, ROUGH]);
    let (code, out, err) = standstill_campaign(&file, &["--runs", "2", "--json"]);
    assert_eq!(code, 0, "{err}{out}");
    let t = json(&out);
    let rows = t["rows"].as_array().expect("rows");
    let names: Vec<&str> = rows.iter().map(|r| r["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["imu-gap", "imu-lost", "rough"]);
    let outcomes = |i: usize| -> Vec<&str> {
        rows[i]["outcomes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|o| o.as_str().unwrap())
            .collect()
    };
    // An 80 ms gap is caught by `sensor_stale` and the safe stop holds (the bundled
    // missions/sensor-fault.ron's case); a lost IMU is caught too, but the safe stop
    // cannot balance blind: it falls, judged on the true roll while the estimate stays
    // upright; rough ground at a standstill is never reached (it starts at 1 m).
    assert_eq!(outcomes(0), ["S", "S"], "{out}");
    assert_eq!(outcomes(1), ["F", "F"], "{out}");
    assert_eq!(outcomes(2), ["C", "C"], "{out}");
    for row in &rows[..2] {
        assert_eq!(row["first_failsafes"][0], "sensor_stale", "{out}");
        assert!(
            row["cause"].as_str().unwrap().starts_with("sensor_stale"),
            "{out}"
        );
    }
    let fall = 30.0;
    assert!(
        rows[1]["max_abs_roll_deg"].as_f64().unwrap() > fall,
        "{out}"
    );
    assert!(
        rows[1]["max_abs_roll_est_deg"].as_f64().unwrap() < 5.0,
        "{out}"
    );
    assert_eq!(rows[1]["fell_after_failsafe"], 2, "{out}");
    assert_eq!(rows[2]["failsafes_fired"], 0, "{out}");
    let checks = &t["checks"];
    for k in [
        "fell_reported_upright",
        "fell_without_failsafe",
        "time_limit",
    ] {
        assert_eq!(checks[k].as_array().map(Vec::len), Some(0), "{k}: {out}");
    }
    // The text and Markdown tables say the same.
    let (code, md, _) = standstill_campaign(&file, &["--runs", "2", "--markdown"]);
    assert_eq!(code, 0);
    assert!(md.contains("| imu-lost | F F | sensor_stale |"), "{md}");
    assert!(
        md.contains("falls with no failsafe fired before: 0"),
        "{md}"
    );
}

#[test]
fn a_fall_with_no_failsafe_breaks_the_campaign() {
    // The standstill without its failsafes (one that cannot fire, so the safe stop stays
    // reachable): a hard push fells it and nothing fired.
    let text = common::example_mission_text("faults/standstill.ron");
    let start = text.find("    failsafes: [").expect("failsafes");
    let end = start + text[start..].find("    ],\n").expect("end") + "    ],\n".len();
    let bare = format!(
        "{}    failsafes: [Failsafe(name: \"late\", when: \"time > 1000 s\", then: SafeStop)],\n{}",
        &text[..start],
        &text[end..]
    );
    let path = scratch("no-failsafes.ron");
    std::fs::write(&path, bare).expect("writes");
    let file = campaign(
        "push.ron",
        &[
            r#"Fault(name: "push-hard", scenario: [Push(at: "4 s", impulse: "10 N*s", height: "1 m")])"#,
        ],
    );
    let (code, out, err) = draisine(&["sweep", s(&path), "--faults", s(&file), "--runs", "1"]);
    assert_eq!(code, 2, "{err}{out}");
    assert!(
        out.contains("falls with no failsafe fired before: 1 (runs 0)"),
        "{out}"
    );
    assert!(err.contains("broke a rule"), "{err}");
}

#[test]
fn campaign_shards_merge_to_the_unsharded_table() {
    let file = campaign("shards.ron", &[DROPOUT_80MS, ROUGH]);
    let f = s(&file);
    let m = mission("standstill");
    let (code, whole, err) = draisine(&["sweep", &m, "--faults", f, "--runs", "2", "--json"]);
    assert_eq!(code, 0, "{err}");
    let mut parts = Vec::new();
    for k in 0..3 {
        let out = scratch(&format!("shard-{k}.json"));
        let shard = format!("{k}/3");
        let (code, _, err) = draisine(&[
            "sweep",
            &m,
            "--faults",
            f,
            "--runs",
            "2",
            "--shard",
            &shard,
            "--out",
            s(&out),
        ]);
        assert_eq!(code, 0, "{err}");
        parts.push(out);
    }
    let mut args = vec!["sweep", "merge", "--json"];
    args.extend(parts.iter().map(|p| s(p)));
    let (code, merged, err) = draisine(&args);
    assert_eq!(code, 0, "{err}");
    assert_eq!(json(&merged), json(&whole));
    // A shard of another campaign is refused.
    let other = campaign("other.ron", &[DROPOUT, ROUGH]);
    let foreign = scratch("foreign.json");
    let (code, _, err) = draisine(&[
        "sweep",
        &m,
        "--faults",
        s(&other),
        "--runs",
        "2",
        "--shard",
        "1/3",
        "--out",
        s(&foreign),
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = draisine(&["sweep", "merge", s(&parts[0]), s(&foreign)]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("another sweep"), "{err}");
}

#[test]
fn bus_faults_run_on_the_emulated_robot_only() {
    let file = campaign(
        "bus.ron",
        &[
            r#"Fault(name: "no-heartbeat", scenario: [NodeFault(kind: NoHeartbeat(node: 1), from: "4 s")])"#,
        ],
    );
    let m = mission("standstill");
    let (code, _, err) = draisine(&["sweep", &m, "--faults", s(&file), "--runs", "1"]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("fault `no-heartbeat` injects a bus or node fault")
            && err.contains("--emulate"),
        "{err}"
    );
    let (code, out, err) = draisine(&[
        "sweep",
        &m,
        "--faults",
        s(&file),
        "--runs",
        "2",
        "--emulate",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}{out}");
    let t = json(&out);
    assert_eq!(t["plant"], "emulated robot");
    assert_eq!(
        t["rows"][0]["outcomes"],
        serde_json::json!(["S", "S"]),
        "{out}"
    );
    assert_eq!(t["rows"][0]["first_failsafes"][0], "node_lost", "{out}");
}

#[test]
fn bad_campaign_files_are_located_errors() {
    let m = mission("standstill");
    let cases: [(&str, &[&str], &str); 4] = [
        (
            "twice.ron",
            &[DROPOUT, DROPOUT],
            "fault `imu-lost` is named twice",
        ),
        (
            "unit.ron",
            &[
                r#"Fault(name: "late", scenario: [SensorFault(sensor: Imu, fault: Dropout, at: "4 kg")])"#,
            ],
            "neither a time nor a distance",
        ),
        (
            "empty-case.ron",
            &[r#"Fault(name: "none", scenario: [])"#],
            "has no scenario item",
        ),
        ("empty.ron", &[], "lists no fault"),
    ];
    for (name, faults, message) in cases {
        let file = campaign(name, faults);
        let (code, out, err) = draisine(&["sweep", &m, "--faults", s(&file), "--runs", "1"]);
        assert_eq!(code, 1, "{name}: {err}{out}");
        assert!(err.contains(message), "{name}: {err}");
        assert!(
            err.contains(name),
            "{name}: the error names the file: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn a_lost_encoder_while_riding_ends_in_a_held_safe_stop() {
    // Issue 18: the estimator froze every encoder rate when any encoder stream was stale
    // (a lost steering encoder left the balancer on a frozen beta_dot: the safe stop fell),
    // and a stop with a lost wheel encoder waited for a speed that never changed (it ended
    // only at its timeout, `quick_stop`). Both now hold, judged on the simulator's truth.
    let file = campaign(
        "riding-encoders.ron",
        &[
            r#"Fault(name: "steering", scenario: [SensorFault(sensor: SteeringEncoder, fault: Dropout, at: "4 s")])"#,
            r#"Fault(name: "wheel", scenario: [SensorFault(sensor: WheelEncoder, fault: Dropout, at: "4 s")])"#,
        ],
    );
    let (code, out, err) = draisine(&[
        "sweep",
        &mission("riding"),
        "--faults",
        s(&file),
        "--runs",
        "2",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}{out}");
    let t = json(&out);
    for row in t["rows"].as_array().expect("rows") {
        assert_eq!(row["outcomes"], serde_json::json!(["S", "S"]), "{out}");
        assert_eq!(row["first_failsafes"][0], "sensor_stale", "{out}");
        assert!(row["max_abs_roll_deg"].as_f64().unwrap() < 5.0, "{out}");
    }
}

#[test]
fn an_imu_bias_is_seen_by_the_gyro_against_angle_check() {
    // Issue 18 item 3: the estimator learns the roll gyro's bias against the IMU's angle;
    // `gyro_bias` reads it (the campaign missions' `imu_bias` failsafe at 0.5 deg/s, 2.5
    // times the robot file's IMU bias of 0.2 deg/s; no nominal run passes 0.3 deg/s). A 2
    // deg IMU bias (2 deg/s on the gyro) fires it before the tilt failsafe.
    let file = campaign(
        "imu-bias.ron",
        &[
            r#"Fault(name: "bias", scenario: [SensorFault(sensor: Imu, fault: Bias("2 deg"), at: "4 s")])"#,
        ],
    );
    let (code, out, err) = standstill_campaign(&file, &["--runs", "2", "--json"]);
    assert_eq!(code, 0, "{err}{out}");
    let t = json(&out);
    let row = &t["rows"][0];
    assert_eq!(
        row["first_failsafes"],
        serde_json::json!(["imu_bias"]),
        "{out}"
    );
    assert!(
        row["cause"].as_str().unwrap().contains("gyro_bias = "),
        "{out}"
    );
}
