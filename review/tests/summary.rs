//! What a review reads from a log: the summary, mode spans, figures and CSV of the
//! synthetic run (`draisine_log::synthetic`), whose statistics are known in closed form.

use std::io::Cursor;

use draisine_engine::automaton::Outcome;
use draisine_log::reader::{LogReader, repair_bytes};
use draisine_log::synthetic::{finish_to_vec, info, synthetic_run, write_log};
use draisine_log::writer::*;
use draisine_review::figures;
use draisine_review::review;
use draisine_review::review::{Review, mode_spans};

/// A byte in the middle of the first chunk that starts at or after `from`.
fn chunk_middle_after(bytes: &[u8], from: usize) -> usize {
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let op = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().expect("8 bytes")) as usize;
        if op == mcap::records::op::CHUNK && pos >= from {
            return pos + 9 + len / 2;
        }
        pos += 9 + len;
    }
    panic!("no chunk after byte {from}")
}

#[test]
fn summary_of_the_synthetic_run() {
    let (bytes, _, _) = write_log(5.0, LogOptions::default());
    let log = LogReader::from_bytes(&bytes).expect("reads");
    let s = Review::of(&log);
    assert_eq!(s.run.outcome, Outcome::Failsafe);
    assert_eq!(s.seed, Some(1234));
    // Roll 0.1 sin(3t) rad: max |roll| 0.1 rad = 5.7296 deg (from the true state).
    assert!(
        (s.run.max_abs_roll_deg - 0.1f64.to_degrees()).abs() < 1e-3,
        "{}",
        s.run.max_abs_roll_deg
    );
    // Distance 2 m/s for 4.999 s.
    assert!((s.run.distance_m - 9.998).abs() < 1e-9);
    // Lateral error of the estimate 0.05 sin(t), of the true contact 0.04 sin(t), tracked
    // in [1, 3): max at t = π/2, 0.05 m and 0.04 m; the true one is the run's figure.
    assert!((s.run.path_error_max_est_m - 0.05).abs() < 1e-6);
    assert!((s.run.path_error_max_m - 0.04).abs() < 1e-6);
    assert!((s.run.distance_est_m - 9.998).abs() < 1e-9);
    let names: Vec<&str> = s.run.modes.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["balance", "track", "stop"]);
    assert!((s.run.modes[1].duration_s() - 2.0).abs() < 1e-9);
    assert_eq!(s.failsafes.len(), 1);
    // tau_b requested 8 sin(3t), clamped at 5: at the limit on the ticks where
    // |8 sin(3t)| > 5 (about 1 - (2/π) asin(5/8) = 57 % of a whole number of periods),
    // each worth one 1 ms period.
    let expected = (0..5000)
        .filter(|i| (8.0 * (3.0 * *i as f64 / 1000.0).sin()).abs() > 5.0)
        .count() as f64
        * 1e-3;
    let tau_b = &s.actuators[0];
    assert_eq!(tau_b.name, "tau_b");
    assert!(
        (tau_b.time_at_limit_s - expected).abs() < 1e-9,
        "{}",
        tau_b.time_at_limit_s
    );
    assert!((expected / 5.0 - 0.570).abs() < 0.05);
    assert_eq!(tau_b.peak_abs, 5.0);
    assert!((s.sampling.median_dt_s - 1e-3).abs() < 1e-9);
    assert!(s.sampling.gaps.is_empty());
    let json = serde_json::to_value(&s).expect("json");
    for key in [
        "outcome",
        "sim_time_s",
        "wall_time_s",
        "distance_m",
        "max_abs_roll_deg",
        "path_error_rms_m",
        "path_error_max_m",
        "modes",
        "events",
    ] {
        assert!(json.get(key).is_some(), "{key}");
    }
}

#[test]
fn a_truncated_log_says_what_was_lost_and_repairs() {
    let (bytes, _, _) = write_log(3.0, LogOptions::default());
    // Cut inside the chunk that holds the byte two thirds through the file (a cut between
    // chunks, in the message index records that follow each, loses no message).
    let cut = chunk_middle_after(&bytes, bytes.len() * 2 / 3);
    let log = LogReader::from_bytes(&bytes[..cut]).expect("reads");
    assert!(!log.recovery.complete);
    let text = log.recovery.describe();
    assert!(text.starts_with("truncated"), "{text}");
    let lost = log
        .recovery
        .lost_span_s
        .expect("the partial chunk's header is readable");
    // One chunk spans one flush interval.
    assert!(
        lost[1] - lost[0] <= LogOptions::default().flush_interval_s + 1e-9,
        "{lost:?}"
    );
    let s = Review::of(&log);
    assert_eq!(s.run.outcome, Outcome::Incomplete);
    assert!(!s.log.complete);

    let mut out = Cursor::new(Vec::new());
    let (stats, _) = repair_bytes(&bytes[..cut], &mut out).expect("repairs");
    let repaired = LogReader::from_bytes(out.get_ref()).expect("reads the repaired copy");
    assert!(
        repaired.recovery.complete,
        "{}",
        repaired.recovery.describe()
    );
    for (id, c) in &log.channels {
        let r = repaired.channel(&c.topic).expect("channel kept");
        assert_eq!(r.message_count, c.message_count, "{}", c.topic);
        assert_eq!(r.data, c.data, "channel {id} {}", c.topic);
    }
    assert_eq!(stats.attachments, 2);
    assert_eq!(repaired.meta(RUN_METADATA, "seed"), Some("1234"));
    // The repaired copy has a summary section that mcap's own indexed reader accepts.
    let summary = mcap::Summary::read(out.get_ref())
        .expect("summary")
        .expect("present");
    assert!(!summary.chunk_indexes.is_empty());
}

#[test]
fn mode_spans_close_at_the_next_change() {
    let modes = vec![
        (0.0, "a".to_string()),
        (1.5, "b".to_string()),
        (2.0, "b".to_string()),
        (4.0, "a".to_string()),
    ];
    let spans = mode_spans(&modes, 5.0);
    let got: Vec<(&str, f64, f64)> = spans
        .iter()
        .map(|s| (s.name.as_str(), s.enter_s, s.exit_s))
        .collect();
    assert_eq!(got, [("a", 0.0, 1.5), ("b", 1.5, 4.0), ("a", 4.0, 5.0)]);
}

#[test]
fn figures_and_csv_are_written() {
    let (bytes, _, ticks) = write_log(5.0, LogOptions::default());
    let log = LogReader::from_bytes(&bytes).expect("reads");
    let dir = std::env::temp_dir().join(format!("draisine-log-test-{}", std::process::id()));
    let files = figures::write_figures(&log, &dir.join("plots")).expect("plots");
    // roll_balancer, angular_velocities, speed, path, torques_forces, tracking_error (no
    // pitch: the synthetic run never lifts the front wheel), each PNG and SVG.
    assert_eq!(files.len(), 12, "{files:?}");
    for f in &files {
        let len = std::fs::metadata(f).expect("written").len();
        assert!(len > 1000, "{} is {len} bytes", f.display());
    }
    let csv = review::write_csv(&log, &dir.join("csv")).expect("csv");
    let estimate = std::fs::read_to_string(dir.join("csv/estimate.csv")).expect("estimate.csv");
    // A header and one line per tick.
    assert_eq!(estimate.lines().count() as u64, ticks + 1);
    assert!(estimate.starts_with("t_s,alpha,alpha_dot,"));
    let events = std::fs::read_to_string(dir.join("csv/events.csv")).expect("events.csv");
    assert!(events.contains("failsafe,abs(roll) > 8 deg for 50 ms"));
    assert!(csv.len() >= 10);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn warnings_of_the_run_are_kept_and_shown_first() {
    let warned = RunInfo {
        warnings: vec!["--untested-wheelie: turns up to 180° accepted".into()],
        ..info()
    };
    let mut recorder =
        McapRecorder::new(Cursor::new(Vec::new()), &warned, LogOptions::default()).expect("starts");
    synthetic_run(&mut recorder, 0.2, 1000.0);
    let log = LogReader::from_bytes(&finish_to_vec(recorder)).expect("reads");
    let s = Review::of(&log);
    assert_eq!(s.warnings, warned.warnings);
    assert!(
        s.to_text()
            .starts_with("WARNING   --untested-wheelie: turns up to 180° accepted\n"),
        "{}",
        s.to_text()
    );
    // A run without warnings shows none (and its JSON has an empty list).
    let (bytes, _, _) = write_log(0.2, LogOptions::default());
    let s = Review::of(&LogReader::from_bytes(&bytes).expect("reads"));
    assert!(s.warnings.is_empty());
    assert!(!s.to_text().contains("WARNING"));
    let json = serde_json::to_value(&s).expect("JSON");
    assert_eq!(json["warnings"], serde_json::json!([]));
}
