//! The mission commands through the CLI: the malformed corpus under `tests/missions/bad/`
//! is rejected by `draisine validate` with the expected message at the expected
//! line:column and a non-zero exit (and never a panic); the example missions validate;
//! `draisine graph` prints the automaton.
//!
//! Each bad mission says on its second line `// expect: LINE:COL: MESSAGE` (or
//! `// expect: FILE:LINE:COL: MESSAGE` when the culprit is in an included file). The
//! position is the culprit's place in the file, marked when the case was written — not
//! copied from the tool's output.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn draisine(dir: &Path, args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_draisine"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run draisine");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn malformed_missions_are_rejected_where_they_are_wrong() {
    let dir = root().join("tests/missions/bad");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .expect("corpus directory")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".ron"))
        .collect();
    files.sort();
    assert!(
        files.len() >= 30,
        "the corpus has {} missions, the issue asks for at least 30",
        files.len()
    );
    let mut failures = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(dir.join(f)).expect("read case");
        let expect = text
            .lines()
            .nth(1)
            .and_then(|l| l.strip_prefix("// expect: "))
            .unwrap_or_else(|| panic!("{f}: second line must be `// expect: LINE:COL: MESSAGE`"));
        let wanted = if expect.contains(".ron:") {
            expect.to_string()
        } else {
            format!("{f}:{expect}")
        };
        // `FILE:LINE:COL: MESSAGE`: the headline must name the place and contain the message.
        let mut parts = wanted.splitn(4, ':');
        let place = format!(
            "{}:{}:{}: ",
            parts.next().unwrap_or(""),
            parts.next().unwrap_or(""),
            parts.next().unwrap_or("")
        );
        let message = parts.next().unwrap_or("").trim();
        let (code, _, stderr) = draisine(&dir, &["validate", f]);
        let found = stderr
            .lines()
            .any(|l| l.contains(&place) && l.contains(message));
        if code == 0 || code == 101 || stderr.contains("panicked") || !found {
            failures.push(format!(
                "{f}: exit {code}, wanted `{wanted}`, got:\n{stderr}"
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn example_missions_validate() {
    let dir = root().join("missions");
    for m in [
        "standstill.ron",
        "path-tour.ron",
        "rubble-crossing.ron",
        "disaster-area.ron",
        "sensor-fault.ron",
    ] {
        let (code, stdout, stderr) = draisine(&dir, &["validate", m]);
        assert_eq!(code, 0, "{m}: {stderr}");
        assert!(stdout.contains("valid"), "{m}: {stdout}");
    }
}

#[test]
fn graph_prints_text_and_dot() {
    let dir = root().join("missions");
    let (code, stdout, stderr) = draisine(&dir, &["graph", "standstill.ron"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("mode checkpoint (initial): stationary"),
        "{stdout}"
    );
    assert!(
        stdout.contains("[100] time_in_mode >= 10 s -> done"),
        "{stdout}"
    );
    let (code, dot, _) = draisine(&dir, &["graph", "standstill.ron", "--dot"]);
    assert_eq!(code, 0);
    assert!(dot.starts_with("digraph \"standstill\" {"), "{dot}");
    assert!(
        dot.contains("any -> n2 [style=dashed"),
        "failsafes go to the safe stop: {dot}"
    );
    // A bad mission: no graph, non-zero exit.
    let bad = root().join("tests/missions/bad");
    let (code, _, stderr) = draisine(&bad, &["graph", "unknown-signal.ron"]);
    assert_ne!(code, 0);
    assert!(stderr.contains("unknown signal `rol`"));
}
