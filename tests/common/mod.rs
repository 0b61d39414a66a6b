//! What the CLI tests share: run the `draisine` binary from the repository root, a scratch
//! directory per test binary, and reading a `--summary-json` file.
#![allow(dead_code)] // each test binary uses a part of it

use std::path::{Path, PathBuf};
use std::process::Command;

/// The repository root (the examples' paths are relative to it).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Run `draisine ARGS` from the repository root: exit code, stdout, stderr.
pub fn draisine(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_draisine"))
        .current_dir(root())
        .args(args)
        .output()
        .expect("run draisine");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A path `name` in this test binary's scratch directory (created).
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "draisine-{}-{}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir.join(name)
}

/// A `--summary-json` file, parsed.
pub fn summary(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).expect("summary written");
    serde_json::from_str(&text).expect("summary is JSON")
}

/// Run `draisine ARGS` from the repository root, its whole output.
pub fn draisine_output(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_draisine"))
        .current_dir(root())
        .args(args)
        .output()
        .expect("the draisine binary runs")
}

/// A fresh, empty directory `name` in this test binary's temporary space.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "draisine-{}-{}-{name}",
        env!("CARGO_CRATE_NAME"),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// The text of the example mission `missions/NAME` (`standstill.ron`,
/// `faults/riding.ron`) with its `robot` path made absolute, so a variant of it can be
/// written anywhere.
pub fn example_mission_text(name: &str) -> String {
    let path = root().join("missions").join(name);
    let text = std::fs::read_to_string(&path).expect("the example mission reads");
    let field = "robot: \"";
    let start = text.find(field).expect("the mission names its robot") + field.len();
    let end = start + text[start..].find('"').expect("the robot path ends");
    let robot = path.parent().expect("a directory").join(&text[start..end]);
    let robot = std::fs::canonicalize(&robot).expect("the robot file exists");
    format!("{}{}{}", &text[..start], robot.display(), &text[end..])
}
