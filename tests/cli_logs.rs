//! `draisine review` through the command line: on a finished log, on a log cut short, with
//! `--json`, `--plots`, `--csv` and `--repair`, and on bad input.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

use draisine_log::synthetic::{info, synthetic_run};
use draisine_log::writer::END_METADATA;
use draisine_log::{LogOptions, LogReader, McapRecorder, RunEnd};

mod common;

use common::{draisine_output as draisine, temp_dir};

/// Write the synthetic run (3 s at 1 kHz; see `draisine_log::synthetic`) to `path`.
fn write_log(path: &Path) {
    let mut recorder =
        McapRecorder::create(path, &info(), LogOptions::default()).expect("creates the log");
    synthetic_run(&mut recorder, 3.0, 1000.0);
    recorder
        .finish(&RunEnd {
            outcome: "failsafe".into(),
            reason: "abs(roll) > 8 deg for 50 ms".into(),
            expected: true,
            wall_time_s: 0.1,
        })
        .expect("finishes");
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn review_prints_the_summary_as_text_and_json() {
    let dir = temp_dir("summary");
    let log = dir.join("run.mcap");
    write_log(&log);
    let out = draisine(&["review", log.to_str().expect("utf-8 path")]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(stdout.contains("mission   circle"), "{stdout}");
    assert!(stdout.contains("outcome   failsafe"), "{stdout}");
    assert!(stdout.contains("abs(roll) > 8 deg for 50 ms"), "{stdout}");

    let out = draisine(&["review", log.to_str().expect("utf-8 path"), "--json"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON summary");
    assert_eq!(json["outcome"], "failsafe");
    assert_eq!(json["seed"], 1234);
    // The synthetic run: balance until 1 s, track until 3 s, then stop (3 s long, so the
    // stop mode is entered on the last tick).
    let modes: Vec<&str> = json["modes"]
        .as_array()
        .expect("modes")
        .iter()
        .map(|m| m["name"].as_str().expect("name"))
        .collect();
    assert_eq!(modes, ["balance", "track"]);
    assert_eq!(json["log"]["complete"], true);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn review_writes_plots_and_csv() {
    let dir = temp_dir("plots");
    let log = dir.join("run.mcap");
    write_log(&log);
    let plots = dir.join("plots");
    let csv = dir.join("csv");
    let out = draisine(&[
        "review",
        log.to_str().expect("utf-8 path"),
        "--plots",
        plots.to_str().expect("utf-8 path"),
        "--csv",
        csv.to_str().expect("utf-8 path"),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    for stem in [
        "roll_balancer",
        "angular_velocities",
        "speed",
        "path",
        "torques_forces",
        "tracking_error",
    ] {
        for ext in ["png", "svg"] {
            let f = plots.join(format!("{stem}.{ext}"));
            assert!(f.exists(), "{} missing", f.display());
        }
    }
    let png = std::fs::read(plots.join("path.png")).expect("png");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let command = std::fs::read_to_string(csv.join("command.csv")).expect("command.csv");
    assert!(command.starts_with("t_s,tau_b,tau_sigma,f_r,"));
    // Header plus 3000 ticks.
    assert_eq!(command.lines().count(), 3001);
    assert!(
        csv.join("mode.csv").exists()
            && csv.join("events.csv").exists()
            && csv.join("tf.csv").exists()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_log_cut_short_is_reviewed_and_repaired() {
    let dir = temp_dir("cut");
    let log = dir.join("run.mcap");
    write_log(&log);
    let bytes = std::fs::read(&log).expect("log");
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write cut");
    let repaired = dir.join("repaired.mcap");
    let out = draisine(&[
        "review",
        cut.to_str().expect("utf-8 path"),
        "--json",
        "--repair",
        repaired.to_str().expect("utf-8 path"),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("truncated"),
        "{}",
        text(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON summary");
    assert_eq!(json["outcome"], "incomplete");
    assert_eq!(json["log"]["complete"], false);
    let r = LogReader::open(&repaired).expect("the repaired copy reads");
    assert!(r.recovery.complete, "{}", r.recovery.describe());
    let original = LogReader::from_bytes(&bytes[..bytes.len() / 2]).expect("cut reads");
    assert_eq!(
        r.signals("/estimate").expect("estimate").len(),
        original.signals("/estimate").expect("estimate").len()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_input_is_a_clear_error() {
    let dir = temp_dir("bad");
    let missing = dir.join("missing.mcap");
    let out = draisine(&["review", missing.to_str().expect("utf-8 path")]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("missing.mcap"),
        "{}",
        text(&out.stderr)
    );
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, "this is not a log").expect("write");
    let out = draisine(&["review", junk.to_str().expect("utf-8 path")]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("not a readable MCAP log"),
        "{}",
        text(&out.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Times in the sim's `--progress-trace` lines (`progress: handed over t = T s`).
fn trace_time(line: &str) -> Option<f64> {
    line.strip_prefix("progress: handed over t = ")?
        .strip_suffix(" s")?
        .parse()
        .ok()
}

/// Run disaster-area with its log, SIGKILL the run's
/// process once it has handed over 20 s of simulated time, and check the log loses at
/// most 0.1 s of what the process had simulated (issue 5). Returns the log's reader, its
/// path, and the last hand-over the process printed before it was frozen.
fn kill_midway(dir: &Path) -> (LogReader, std::path::PathBuf, f64) {
    let log = dir.join("killed.mcap");
    // disaster-area runs 156.8 s of simulated time: long enough to be stopped at 20 s.
    let mission = Path::new(env!("CARGO_MANIFEST_DIR")).join("missions/disaster-area.ron");
    let mut child = Command::new(env!("CARGO_BIN_EXE_draisine"))
        .arg("sim")
        .arg(&mission)
        .arg("--log")
        .arg(&log)
        .args(["--progress-trace", "--quiet"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the sim starts");
    let stderr = child.stderr.take().expect("stderr piped");
    let (tx, rx) = mpsc::channel::<f64>();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(t) = trace_time(&line) {
                let _ = tx.send(t);
            }
        }
    });
    let mut handed_over = 0.0;
    while handed_over < 20.0 {
        handed_over = rx
            .recv_timeout(Duration::from_secs(300))
            .expect("the sim reports its progress");
    }
    // Freeze the process so that what it printed is all it did, then SIGKILL it
    // (Child::kill is SIGKILL on Unix): a crash at an arbitrary instant. Only the run's
    // process: a writer process is not signalled.
    let stopped = Command::new("kill")
        .args(["-STOP", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(stopped.success());
    child.kill().expect("SIGKILL");
    let status = child.wait().expect("the sim ends");
    assert!(!status.success(), "the sim was killed, not finished");
    // Read at once, as an operator's script would: a writer process may still be writing
    // the file, and the reader waits for it (its lock), not the test.
    let cut = LogReader::open(&log).expect("a killed run's log reads");
    reader.join().expect("stderr read to its end");
    // Every line the process printed before it was frozen (the pipe is read to its end).
    handed_over = rx.try_iter().fold(handed_over, f64::max);

    assert_eq!(
        cut.meta(END_METADATA, "outcome"),
        None,
        "the run did not end"
    );
    let recovered = *cut
        .signals("/estimate")
        .expect("estimate")
        .t_s
        .last()
        .expect("ticks recovered");
    // The last hand-over printed was of the batch ending at `handed_over`; the process had
    // not reached the next one, one flush interval later. So it had simulated at most
    // `handed_over + F`, and the log must hold all but 0.1 s of that (issue 5).
    let flush = LogOptions::default().flush_interval_s;
    let reached_at_most = handed_over + flush;
    eprintln!(
        "killed after handing over {handed_over} s; the log holds {recovered} s; \
         lost at most {:.3} s",
        reached_at_most - recovered
    );
    // (The process may have been frozen between a hand-over and its line: then the log
    // holds one batch more than the lines say.)
    assert!(
        recovered <= reached_at_most + 1e-9,
        "recovered {recovered} s, reached at most {reached_at_most} s"
    );
    assert!(
        reached_at_most - recovered <= 0.1 + 1e-9,
        "the process reached up to {reached_at_most} s, the log holds up to {recovered} s"
    );
    // Every numeric channel holds the same ticks.
    let ticks = cut.signals("/estimate").expect("estimate").len();
    for topic in ["/state", "/command", "/tracking", "/health"] {
        assert_eq!(cut.signals(topic).expect(topic).len(), ticks, "{topic}");
    }
    (cut, log, handed_over)
}

#[test]
fn a_sim_killed_midway_leaves_a_whole_log_that_loses_at_most_a_batch() {
    // The default writer, a process of its own, writes everything the run handed over
    // and then the summary section: a whole file, which reads as a run that did not end.
    let dir = temp_dir("kill-process");
    let (cut, log, handed_over) = kill_midway(&dir);
    assert!(cut.recovery.complete, "{}", cut.recovery.describe());
    let recovered = *cut
        .signals("/estimate")
        .expect("estimate")
        .t_s
        .last()
        .expect("ticks");
    assert!(
        recovered >= handed_over - 1e-9,
        "every batch handed over is in the file: {handed_over} s handed over, {recovered} s in it"
    );
    let out = draisine(&["review", log.to_str().expect("utf-8 path")]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("outcome   incomplete"));
    assert!(
        !text(&out.stderr).contains("truncated"),
        "{}",
        text(&out.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The keys of a JSON object, sorted.
fn keys(v: &serde_json::Value) -> Vec<String> {
    let mut k: Vec<String> = v
        .as_object()
        .map(|o| o.keys().cloned().collect())
        .unwrap_or_default();
    k.sort();
    k
}

#[test]
fn review_json_has_every_key_of_the_sim_summary() {
    // sensor-fault: 8 s simulated, a failsafe it declares as expected.
    let dir = temp_dir("keys");
    let log = dir.join("run.mcap");
    let summary = dir.join("summary.json");
    let mission = Path::new(env!("CARGO_MANIFEST_DIR")).join("missions/sensor-fault.ron");
    let out = Command::new(env!("CARGO_BIN_EXE_draisine"))
        .arg("sim")
        .arg(&mission)
        .arg("--log")
        .arg(&log)
        .arg("--summary-json")
        .arg(&summary)
        .output()
        .expect("the sim runs");
    assert!(out.status.success(), "{}", text(&out.stderr));
    let sim: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).expect("summary")).expect("JSON");
    let out = draisine(&["review", log.to_str().expect("utf-8 path"), "--json"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let review: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");

    // Every key of the sim summary is in the review's, and the per-mode and per-event
    // entries have the same keys on both sides.
    let review_keys = keys(&review);
    for k in keys(&sim) {
        assert!(review_keys.contains(&k), "review --json lacks {k}");
    }
    for list in ["modes", "events"] {
        let first = |v: &serde_json::Value| v[list][0].clone();
        assert!(
            !first(&sim).is_null() && !first(&review).is_null(),
            "{list}"
        );
        assert_eq!(keys(&first(&sim)), keys(&first(&review)), "{list}");
    }
    // And they say the same about the run.
    for k in ["mission", "outcome", "expected"] {
        assert_eq!(sim[k], review[k], "{k}");
    }
    assert_eq!(review["expected"], true);
    // The log keeps no wall time (so that it is the same bit for bit): the review says
    // none, rather than a wall time of zero (it printed `wall 0.00 s` before).
    assert!(sim["wall_time_s"].as_f64().is_some_and(|w| w > 0.0));
    assert!(review["wall_time_s"].is_null(), "{}", review["wall_time_s"]);
    let text_out = draisine(&["review", log.to_str().expect("utf-8 path")]);
    assert!(
        !text(&text_out.stdout).contains("wall"),
        "{}",
        text(&text_out.stdout)
    );
    let names = |v: &serde_json::Value| -> Vec<String> {
        v["modes"]
            .as_array()
            .expect("modes")
            .iter()
            .map(|m| m["name"].as_str().unwrap_or("").to_string())
            .collect()
    };
    assert_eq!(names(&sim), names(&review));
    let t = |v: &serde_json::Value| v["sim_time_s"].as_f64().expect("sim_time_s");
    assert!(
        (t(&sim) - t(&review)).abs() < 1e-6,
        "{} {}",
        t(&sim),
        t(&review)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `review --json` and `--summary-json` give the same value for every key they share, from
/// the same source (the true state where the log has it): a run whose safe stop holds, and
/// one that falls in its safe stop while its estimate stays upright (issue 18). Only the
/// wall time differs (the log keeps none).
#[test]
fn review_and_summary_give_the_same_value_for_every_shared_key() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for (mission, outcome) in [
        ("missions/sensor-fault.ron", "failsafe"),
        ("tests/missions/imu-dropout.ron", "fell"),
    ] {
        let dir = temp_dir("same-values");
        let log = dir.join("run.mcap");
        let summary = dir.join("summary.json");
        let out = Command::new(env!("CARGO_BIN_EXE_draisine"))
            .arg("sim")
            .arg(root.join(mission))
            .args(["--seed", "1", "-q", "--log"])
            .arg(&log)
            .arg("--summary-json")
            .arg(&summary)
            .output()
            .expect("the sim runs");
        let mut sim: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&summary).expect("summary"))
                .expect("JSON");
        assert_eq!(sim["outcome"], outcome, "{mission}: {}", text(&out.stdout));
        let out = draisine(&["review", log.to_str().expect("utf-8 path"), "--json"]);
        assert!(out.status.success(), "{}", text(&out.stderr));
        let review: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
        // A fall ends the run as any end does: the last tick recorded, the log closed.
        assert_eq!(
            review["log"]["complete"], true,
            "{mission}: {}",
            review["log"]
        );
        sim["wall_time_s"] = serde_json::Value::Null;
        for k in keys(&sim) {
            assert_eq!(sim[&k], review[&k], "{mission}: {k}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// A log written over an earlier one replaces it whole: it is written beside it and
/// renamed over it (McapRecorder::create, `draisine_log::partial`), nothing of either is
/// left beside the new one once its writer is done (the reader waits for that), and the
/// new log reads back complete.
#[test]
fn a_log_replaces_an_earlier_one_at_its_path() {
    let dir = temp_dir("replace");
    let path = dir.join("run.mcap");
    std::fs::write(&path, vec![0xAB; 1 << 20]).unwrap();
    write_log(&path);
    let log = LogReader::open(&path).expect("reads");
    let entries: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(entries, ["run.mcap"], "nothing left beside the new log");
    assert_eq!(log.recovery.describe(), "complete");
    assert_eq!(log.meta("draisine.end", "outcome"), Some("failsafe"));
}
