//! Bad input and lost data (issue 18, item 6) through the command line: each bad option
//! or file is a clear error naming it, with a non-zero exit, before anything is created,
//! truncated or replaced; a log is written whole or not at all at its name.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

mod common;

use common::{root, temp_dir};

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn standstill() -> PathBuf {
    root().join("missions/standstill.ron")
}

/// Run `draisine ARGS` from the repository root; a run still going after `limit` is
/// killed and fails the test (a bad option must not run forever).
fn draisine_within(args: &[&str], limit: Duration) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_draisine"))
        .current_dir(root())
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the draisine binary runs");
    let start = Instant::now();
    loop {
        if child.try_wait().expect("wait").is_some() {
            return child.wait_with_output().expect("output");
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("draisine {args:?} still ran after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// `out` failed, and its stderr names `what`.
fn refused(out: &Output, what: &str) {
    let err = text(&out.stderr);
    assert!(!out.status.success(), "exit 0; stderr: {err}");
    assert!(err.contains(what), "stderr does not name {what}: {err}");
}

#[test]
fn max_time_must_be_finite_and_positive() {
    let mission = standstill();
    for bad in ["nan", "NaN", "inf", "-inf", "0", "-1", "ten"] {
        // `--max-time=-1`: a value that starts with `-` is taken as an option otherwise.
        let arg = format!("--max-time={bad}");
        for cmd in [
            vec!["sim", s(&mission), &arg],
            vec!["sweep", s(&mission), "--runs", "1", &arg],
        ] {
            let out = draisine_within(&cmd, Duration::from_secs(20));
            refused(&out, "--max-time");
        }
    }
}

#[test]
fn jobs_are_bounded_by_the_machine() {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mission = standstill();
    let too_many = (cores * 4 + 1).to_string();
    for bad in ["100000", too_many.as_str()] {
        let out = draisine_within(
            &["sweep", s(&mission), "--runs", "1", "--jobs", bad],
            Duration::from_secs(20),
        );
        refused(&out, "--jobs");
    }
    let dir = temp_dir("jobs");
    let ok = (cores * 4).to_string();
    let out = draisine_within(
        &[
            "sweep",
            s(&mission),
            "--runs",
            "1",
            "--jobs",
            &ok,
            "--out",
            s(&dir.join("r.json")),
        ],
        Duration::from_secs(120),
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

/// An earlier log and bus log at `dir/run.mcap`, `dir/run.candump`.
fn earlier_logs(dir: &Path) -> (PathBuf, PathBuf) {
    let log = dir.join("run.mcap");
    let candump = dir.join("run.candump");
    std::fs::write(&log, b"an earlier log").expect("write");
    std::fs::write(&candump, b"an earlier bus log").expect("write");
    (log, candump)
}

/// The files of `dir`, sorted.
fn files(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// `dir` holds only the earlier logs, unchanged.
fn left_as_they_were(dir: &Path, log: &Path, candump: &Path) {
    assert_eq!(files(dir), ["run.candump", "run.mcap"]);
    assert_eq!(std::fs::read(log).expect("log"), b"an earlier log");
    assert_eq!(
        std::fs::read(candump).expect("candump"),
        b"an earlier bus log"
    );
}

#[test]
fn bad_log_options_are_refused_before_a_file_is_opened() {
    let dir = temp_dir("log-options");
    let (log, candump) = earlier_logs(&dir);
    let mission = standstill();
    for (option, value) in [
        ("--decimation", "0"),
        ("--scene-rate", "0"),
        ("--scene-rate", "nan"),
        ("--log-compression", "gzip"),
    ] {
        let arg = format!("{option}={value}");
        for cmd in [
            vec!["sim", s(&mission), "--log", s(&log), &arg],
            vec![
                "run",
                s(&mission),
                "--emulate",
                "--arm",
                "--log",
                s(&log),
                &arg,
            ],
        ] {
            let out = draisine_within(&cmd, Duration::from_secs(60));
            refused(&out, option);
            left_as_they_were(&dir, &log, &candump);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// While a run writes its log, an earlier log stays whole at the name; four runs at once
/// on one path leave one whole log there and nothing beside it.
#[test]
fn a_log_takes_its_name_only_when_whole() {
    use std::io::{BufRead, BufReader};
    let dir = temp_dir("whole");
    let (log, _) = earlier_logs(&dir);
    std::fs::remove_file(dir.join("run.candump")).expect("rm");
    let mission = root().join("missions/disaster-area.ron");
    let mut child = Command::new(env!("CARGO_BIN_EXE_draisine"))
        .current_dir(root())
        .args([
            "sim",
            s(&mission),
            "--log",
            s(&log),
            "--progress-trace",
            "-q",
        ])
        .args(["--max-time", "20"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the sim starts");
    let mut lines = BufReader::new(child.stderr.take().expect("stderr")).lines();
    let first = lines.next().expect("a progress line").expect("text");
    assert!(first.starts_with("progress:"), "{first}");
    assert_eq!(
        std::fs::read(&log).expect("the earlier log"),
        b"an earlier log",
        "the earlier log is left whole while the run writes its own"
    );
    for _ in lines.by_ref() {}
    child.wait().expect("the sim ends");
    let read = draisine_log::LogReader::open(&log).expect("the new log reads");
    assert!(read.recovery.complete, "{}", read.recovery.describe());
    assert_eq!(files(&dir), ["run.mcap"]);

    let runs: Vec<_> = (0..4)
        .map(|seed| {
            Command::new(env!("CARGO_BIN_EXE_draisine"))
                .current_dir(root())
                .args(["sim", s(&standstill()), "--log", s(&log), "-q"])
                .args(["--seed", &seed.to_string()])
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .expect("the sim starts")
        })
        .collect();
    for run in runs {
        let out = run.wait_with_output().expect("ends");
        assert!(out.status.success(), "{}", text(&out.stderr));
    }
    let read = draisine_log::LogReader::open(&log).expect("the log reads");
    assert!(read.recovery.complete, "{}", read.recovery.describe());
    assert_eq!(
        read.meta(draisine_log::writer::END_METADATA, "outcome"),
        Some("completed")
    );
    assert_eq!(files(&dir), ["run.mcap"], "nothing left beside the log");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_unarmed_run_leaves_an_earlier_bus_log() {
    let dir = temp_dir("unarmed");
    let (log, candump) = earlier_logs(&dir);
    let out = draisine_within(
        &["run", s(&standstill()), "--emulate", "--log", s(&log)],
        Duration::from_secs(60),
    );
    refused(&out, "not armed");
    left_as_they_were(&dir, &log, &candump);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A guard nested 5,000 deep crashed `validate` with a stack overflow: it is now an error
/// at the file, line and column of the `(` that goes too deep.
#[test]
fn a_deeply_nested_guard_is_a_located_error() {
    let dir = temp_dir("deep-guard");
    let mission = dir.join("deep.ron");
    let deep = format!("{}roll > 12 deg{}", "(".repeat(5000), ")".repeat(5000));
    let text = common::example_mission_text("standstill.ron")
        .replace("abs(roll) > 12 deg for 50 ms", &deep);
    assert!(text.contains(&deep));
    std::fs::write(&mission, text).expect("write");
    let shallow = "(".repeat(100) + "roll > 12 deg" + &")".repeat(100);
    let shallow_mission = dir.join("shallow.ron");
    let text = common::example_mission_text("standstill.ron")
        .replace("abs(roll) > 12 deg for 50 ms", &shallow);
    std::fs::write(&shallow_mission, text).expect("write");
    for (path, what) in [
        (&mission, "longer than"),
        (&shallow_mission, "nests deeper"),
    ] {
        for cmd in ["validate", "sim"] {
            let out = draisine_within(&[cmd, s(path)], Duration::from_secs(60));
            assert!(out.status.code().is_some(), "killed by a signal: {out:?}");
            refused(&out, what);
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            // The column of the `(` that goes one level too deep: line 7 of the example.
            refused(&out, &format!("{name}:7:"));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The example robot files copied into `dir`: the robot file's path there and its text.
fn robot_copy(dir: &Path) -> (PathBuf, String) {
    let robots = root().join("missions/robots");
    for e in std::fs::read_dir(&robots).expect("robots") {
        let e = e.expect("entry");
        std::fs::copy(e.path(), dir.join(e.file_name())).expect("copy");
    }
    let original = std::fs::read_to_string(robots.join("passol.ron")).expect("robot");
    (dir.join("passol.ron"), original)
}

/// A 1e308 kg robot validated: the robot file's values are bounded to what a robot of
/// this class can be, where the robot file is loaded (validate, sim, sweep, run).
#[test]
fn a_robot_file_out_of_physical_ranges_is_refused() {
    let dir = temp_dir("insane-robot");
    let (robot, original) = robot_copy(&dir);
    for (from, to, field) in [
        ("m: (value: 51.2,", "m: (value: 1e308,", "params.m.value"),
        ("m: (value: 51.2,", "m: (value: 0.01,", "params.m.value"),
        ("b: (value: 1.06,", "b: (value: 1000.0,", "params.b.value"),
        (
            "i_b: (value: 0.18,",
            "i_b: (value: 1e9,",
            "params.i_b.value",
        ),
        (
            "m: (value: 51.2, range: Rel(0.30))",
            "m: (value: 51.2, range: Abs(min: 40.0, max: 5000.0))",
            "params.m.range",
        ),
    ] {
        assert!(original.contains(from), "{from}");
        std::fs::write(&robot, original.replacen(from, to, 1)).expect("write");
        for cmd in [
            vec!["validate", s(&standstill()), "--robot", s(&robot)],
            vec!["sim", s(&standstill()), "--robot", s(&robot)],
            vec![
                "sweep",
                s(&standstill()),
                "--runs",
                "1",
                "--robot",
                s(&robot),
            ],
        ] {
            let out = draisine_within(&cmd, Duration::from_secs(60));
            refused(&out, field);
            refused(&out, "passol.ron:");
        }
    }
    // The robot file as shipped is inside every bound.
    std::fs::write(&robot, &original).expect("write");
    let out = draisine_within(
        &["validate", s(&standstill()), "--robot", s(&robot)],
        Duration::from_secs(60),
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A log that cannot be started (`/dev/full` fails every write) stops `sim` before its
/// first tick: an error naming the log, a non-zero exit, no summary of a run that did
/// not happen.
#[test]
fn a_log_that_cannot_be_started_stops_the_run() {
    let out = draisine_within(
        &["sim", s(&standstill()), "--log", "/dev/full", "-q"],
        Duration::from_secs(60),
    );
    refused(&out, "/dev/full");
    refused(&out, "did not start");
    assert!(
        !text(&out.stdout).contains("mission standstill"),
        "{}",
        text(&out.stdout)
    );
}

/// Run `draisine ARGS` with files limited to `bytes` (RLIMIT_FSIZE, SIGXFSZ ignored: a
/// write past it fails with EFBIG, as on a full disk), from the repository root.
fn draisine_on_a_small_disk(args: &[&str], bytes: u64) -> Output {
    use std::os::unix::process::CommandExt;
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_draisine"));
    cmd.current_dir(root()).args(args);
    // SAFETY: only async-signal-safe calls between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            let lim = libc::rlimit {
                rlim_cur: bytes as libc::rlim_t,
                rlim_max: bytes as libc::rlim_t,
            };
            if libc::setrlimit(libc::RLIMIT_FSIZE, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            Ok(())
        });
    }
    cmd.output().expect("the draisine binary runs")
}

/// On a full disk (writes fail part-way through the run) the summary still reaches
/// stdout, the exit is non-zero, the error names the log and where what was written is
/// kept, and the earlier log at the name is left as it was.
#[test]
fn on_a_full_disk_the_summary_is_printed_and_the_exit_is_non_zero() {
    let dir = temp_dir("full-disk");
    let (log, candump) = earlier_logs(&dir);
    for cmd in [
        vec!["sim", s(&standstill()), "--log", s(&log), "-q"],
        vec![
            "run",
            s(&standstill()),
            "--emulate",
            "--arm",
            "--log",
            s(&log),
            "-q",
        ],
    ] {
        let out = draisine_on_a_small_disk(&cmd, 256 * 1024);
        refused(&out, "run.mcap");
        assert!(
            text(&out.stdout).contains("mission standstill"),
            "{cmd:?}: no summary on stdout: {}",
            text(&out.stderr)
        );
        assert_eq!(std::fs::read(&log).expect("log"), b"an earlier log");
        assert_eq!(
            std::fs::read(&candump).expect("candump"),
            b"an earlier bus log"
        );
        for f in files(&dir) {
            if f.starts_with("run.mcap.partial-") {
                std::fs::remove_file(dir.join(f)).expect("rm");
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `validate` checks the robot file's bus section as `run` does: a bit rate no CAN bus
/// has passed `validate` and failed `run`.
#[test]
fn validate_checks_the_bus_section_as_run_does() {
    let dir = temp_dir("bad-bus");
    let (robot, original) = robot_copy(&dir);
    let from = "bitrate_bps: 1000000,";
    assert!(original.contains(from));
    std::fs::write(&robot, original.replacen(from, "bitrate_bps: 5,", 1)).expect("write");
    for cmd in [
        vec!["validate", s(&standstill()), "--robot", s(&robot)],
        vec!["run", s(&standstill()), "--emulate", "--robot", s(&robot)],
    ] {
        let out = draisine_within(&cmd, Duration::from_secs(60));
        refused(&out, "bitrate_bps");
        refused(&out, "passol.ron");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
