//! `draisine sweep` and `draisine sweep merge` through the command line: reproducibility
//! (same seed, any number of jobs, shards merged), re-running one run alone with its log,
//! and bad input. The sweeps are of `missions/standstill.ron` (10 s simulated, a few tens
//! of ms per run), a handful of runs each, so the whole file runs in seconds.

use std::path::Path;
use std::process::Output;

mod common;

use common::{draisine_output as draisine, temp_dir};

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn standstill() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("missions/standstill.ron")
        .display()
        .to_string()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Run `draisine sweep` with `args` after the mission; the command must succeed.
fn sweep(args: &[&str]) -> Output {
    let mission = standstill();
    let mut all = vec!["sweep", mission.as_str()];
    all.extend_from_slice(args);
    let out = draisine(&all);
    assert!(
        out.status.success(),
        "draisine {all:?}: {}",
        text(&out.stderr)
    );
    out
}

fn json(b: &[u8]) -> serde_json::Value {
    serde_json::from_slice(b).expect("JSON")
}

#[test]
fn the_same_seed_gives_the_same_table_on_any_number_of_jobs() {
    let a = sweep(&["--runs", "6", "--seed", "11", "--jobs", "1", "--json"]);
    let b = sweep(&["--runs", "6", "--seed", "11", "--jobs", "2", "--json"]);
    assert_eq!(
        text(&a.stdout),
        text(&b.stdout),
        "byte-identical JSON tables"
    );
    let t = json(&a.stdout);
    assert_eq!(t["runs"], 6);
    let successes = t["successes"].as_u64().expect("successes");
    let failures: u64 = t["failure_causes"]
        .as_object()
        .expect("causes")
        .values()
        .map(|v| v.as_u64().expect("count"))
        .sum();
    assert_eq!(successes + failures, 6, "{t}");
    // The standstill has one segment, `checkpoint`, entered by every run.
    assert_eq!(t["segments"][0]["name"], "checkpoint");
    assert_eq!(t["segments"][0]["runs"], 6);
    // Another master seed draws other runs.
    let c = sweep(&["--runs", "6", "--seed", "12", "--json"]);
    assert_ne!(text(&a.stdout), text(&c.stdout));
}

#[test]
fn shards_merged_equal_the_unsharded_sweep() {
    let dir = temp_dir("shards");
    let whole = dir.join("whole.json");
    let table = sweep(&["--runs", "7", "--seed", "5", "--json", "--out", s(&whole)]);
    let mut parts = Vec::new();
    for k in 0..3 {
        let part = dir.join(format!("part-{k}.json"));
        sweep(&[
            "--runs",
            "7",
            "--seed",
            "5",
            "--shard",
            &format!("{k}/3"),
            "--out",
            s(&part),
        ]);
        parts.push(part);
    }
    let merged = dir.join("merged.json");
    let mut args = vec!["sweep", "merge"];
    args.extend(parts.iter().map(|p| s(p)));
    args.extend(["--json", "--out", s(&merged)]);
    let out = draisine(&args);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(text(&out.stdout), text(&table.stdout), "the same table");
    let read = |p: &Path| json(&std::fs::read(p).expect("results"));
    let (w, m) = (read(&whole), read(&merged));
    assert_eq!(w["records"], m["records"], "the same records, bit for bit");
    assert_eq!(m["records"].as_array().map(Vec::len), Some(7));
    // Shard 1/3 holds runs 1 and 4 (index % 3 == 1).
    let p1 = read(&parts[1]);
    let idx: Vec<u64> = p1["records"]
        .as_array()
        .expect("records")
        .iter()
        .map(|r| r["spec"]["index"].as_u64().expect("index"))
        .collect();
    assert_eq!(idx, [1, 4]);
    // Merging a shard twice is refused.
    let out = draisine(&["sweep", "merge", s(&parts[0]), s(&parts[0])]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("appears in two shards"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn one_run_is_re_run_alone_bit_for_bit_with_its_log() {
    let dir = temp_dir("only");
    let whole = dir.join("whole.json");
    let out = sweep(&["--runs", "5", "--seed", "2", "--out", s(&whole)]);
    let stdout = text(&out.stdout);
    assert!(stdout.contains("re-run: draisine sweep"), "{stdout}");
    assert!(stdout.contains("--only"), "{stdout}");
    let one = dir.join("one.json");
    let log = dir.join("run-3.mcap");
    sweep(&[
        "--runs",
        "5",
        "--seed",
        "2",
        "--only",
        "3",
        "--log",
        s(&log),
        "--out",
        s(&one),
    ]);
    let read = |p: &Path| json(&std::fs::read(p).expect("results"));
    assert_eq!(read(&one)["records"][0], read(&whole)["records"][3]);
    // The log is a log of that run: review reads it and names the run's seed.
    let review = draisine(&["review", s(&log), "--json"]);
    assert!(review.status.success(), "{}", text(&review.stderr));
    let summary = json(&review.stdout);
    assert_eq!(summary["seed"], read(&whole)["records"][3]["spec"]["seed"]);
    assert_eq!(
        summary["outcome"],
        read(&whole)["records"][3]["result"]["outcome"]
    );
    // --log-worst re-runs the worst runs into a directory (and checks they reproduce).
    let logs = dir.join("worst");
    sweep(&["--runs", "5", "--seed", "2", "--log-worst", "2", s(&logs)]);
    let written = std::fs::read_dir(&logs).expect("log dir").count();
    assert_eq!(written, 2);
}

#[test]
fn a_variation_file_narrows_the_draw() {
    // Within ±1 % of the nominal mass and balancer mass, the controllers' design point,
    // the standstill balances: the nominal dry run completes (tests/cli_sim.rs).
    let dir = temp_dir("vary");
    let vary = dir.join("near-nominal.ron");
    std::fs::write(
        &vary,
        "[\n  (name: \"m\", min: 50.688, max: 51.712),\n  (name: \"m_b\", min: 10.286, max: 10.494),\n]\n",
    )
    .expect("writes");
    let out = sweep(&[
        "--runs",
        "4",
        "--vary",
        s(&vary),
        "--json",
        "--out",
        s(&dir.join("r.json")),
    ]);
    let t = json(&out.stdout);
    assert_eq!(t["successes"], 4, "{t}");
    let r = json(&std::fs::read(dir.join("r.json")).expect("results"));
    for rec in r["records"].as_array().expect("records") {
        let p = rec["spec"]["parameters"].as_object().expect("parameters");
        assert_eq!(p.len(), 2, "only the listed parameters are drawn");
        let m = p["m"].as_f64().expect("m");
        assert!((50.688..=51.712).contains(&m), "{m}");
    }
}

#[test]
fn bad_variation_files_and_shards_are_located_errors() {
    let dir = temp_dir("bad");
    let vary = dir.join("bad.ron");
    std::fs::write(
        &vary,
        "[\n  (name: \"m\", min: 40.0, max: 60.0),\n  (name: \"mass\", min: 1.0, max: 2.0),\n  (name: \"h\", min: 0.5, max: 0.2),\n]\n",
    )
    .expect("writes");
    let mission = standstill();
    let out = draisine(&["sweep", &mission, "--runs", "2", "--vary", s(&vary)]);
    assert!(!out.status.success());
    let err = text(&out.stderr);
    assert!(
        err.contains("bad.ron:3:"),
        "the unknown name, located: {err}"
    );
    assert!(err.contains("`mass` is not a robot parameter"), "{err}");
    assert!(
        err.contains("bad.ron:4:"),
        "the reversed interval, located: {err}"
    );
    assert!(err.contains("2 problems found"), "{err}");

    std::fs::write(&vary, "[(name: \"m\", min: 40.0, maxx: 60.0)]").expect("writes");
    let out = draisine(&["sweep", &mission, "--runs", "2", "--vary", s(&vary)]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("bad.ron:1:"),
        "{}",
        text(&out.stderr)
    );

    let out = draisine(&[
        "sweep",
        &mission,
        "--runs",
        "2",
        "--vary",
        s(&dir.join("none.ron")),
    ]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("none.ron"),
        "{}",
        text(&out.stderr)
    );

    for bad in ["3/3", "1", "a/2"] {
        let out = draisine(&["sweep", &mission, "--runs", "2", "--shard", bad]);
        assert!(!out.status.success(), "--shard {bad}");
        let err = text(&out.stderr);
        assert!(err.contains("--shard") && err.contains(bad), "{err}");
    }
    let out = draisine(&["sweep", &mission, "--runs", "2", "--only", "2"]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("--only 2"),
        "{}",
        text(&out.stderr)
    );

    let junk = dir.join("junk.json");
    std::fs::write(&junk, "{\"mission\": 3}").expect("writes");
    let out = draisine(&["sweep", "merge", s(&junk)]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("junk.json"),
        "{}",
        text(&out.stderr)
    );
}
