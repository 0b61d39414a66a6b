//! Robot files: the thesis robot loads with Table 2.1's numbers, and malformed files are
//! rejected with the file, line and column of the fault (issue 2: at least 10 cases).

use draisine_sim::ModelParams;
use draisine_sim::robot::{RobotError, load_file, load_str};

const PASSOL: &str = include_str!("../../missions/robots/passol.ron");

#[test]
fn passol_is_table_2_1() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../missions/robots/passol.ron");
    let robot = load_file(&path).expect("passol.ron loads");
    assert_eq!(ModelParams::from_robot(&robot), ModelParams::thesis());
    // Table 2.1: m ±30 %.
    let (lo, hi) = robot.params.m.bounds();
    assert!((lo - 51.2 * 0.7).abs() < 1e-12 && (hi - 51.2 * 1.3).abs() < 1e-12);
    assert_eq!(robot.control_rate_hz, 1000.0);
}

/// Replace the first occurrence of `from` (which must exist) and load; return the error.
fn broken(from: &str, to: &str) -> RobotError {
    assert!(
        PASSOL.contains(from),
        "test text {from:?} not in passol.ron"
    );
    let text = PASSOL.replacen(from, to, 1);
    load_str(&text, "bad.ron").expect_err("must be rejected")
}

/// 1-based line and column of the first occurrence of `needle` in `text`.
fn where_is(text: &str, needle: &str) -> (usize, usize) {
    let at = text.find(needle).expect("needle present");
    let line = text[..at].matches('\n').count() + 1;
    let col = at - text[..at].rfind('\n').map_or(0, |n| n + 1) + 1;
    (line, col)
}

/// Line and column of the first diagnostic.
fn location(err: &RobotError) -> Option<(usize, usize)> {
    err.iter().next()?.line_col()
}

fn assert_at(err: &RobotError, text_after: &str, needle: &str, mentions: &str) {
    let shown = err.to_string();
    let (line, col) = where_is(text_after, needle);
    assert_eq!(location(err), Some((line, col)), "{shown}");
    assert!(
        shown.starts_with(&format!("bad.ron:{line}:{col}: ")),
        "{shown}"
    );
    assert!(
        shown.contains(mentions),
        "{shown} should mention {mentions:?}"
    );
}

fn check(from: &str, to: &str, needle: &str, mentions: &str) {
    let err = broken(from, to);
    let text = PASSOL.replacen(from, to, 1);
    assert_at(&err, &text, needle, mentions);
}

#[test]
fn non_positive_mass() {
    check(
        "m: (value: 51.2,",
        "m: (value: -51.2,",
        "-51.2",
        "mass must be positive",
    );
}

#[test]
fn zero_balancer_mass() {
    check(
        "m_b: (value: 10.39,",
        "m_b: (value: 0.0,",
        "0.0, range: Rel(0.30)),    // kg, balancer",
        "mass must be positive",
    );
}

#[test]
fn head_angle_above_90_degrees() {
    check(
        "eta_deg: (value: 65.0,",
        "eta_deg: (value: 95.0,",
        "95.0",
        "(0°, 90°]",
    );
}

#[test]
fn head_angle_range_leaving_90_degrees() {
    // 80° ± 20 % reaches 96°: the range leaves (0°, 90°].
    check(
        "eta_deg: (value: 65.0,",
        "eta_deg: (value: 80.0,",
        "Rel(0.20)), // degrees",
        "leaves the possible values",
    );
}

#[test]
fn range_excluding_the_nominal() {
    check(
        "h: (value: 0.42, range: Rel(0.30)),",
        "h: (value: 0.42, range: Abs(min: 0.5, max: 0.6)),",
        "Abs(min: 0.5",
        "excludes the nominal",
    );
}

#[test]
fn relative_range_of_100_percent() {
    check(
        "c: (value: 0.35, range: Rel(0.30))",
        "c: (value: 0.35, range: Rel(1.5))",
        "Rel(1.5)",
        "[0, 1)",
    );
}

#[test]
fn negative_torque_limit() {
    check(
        "tau_b_max: 80.0",
        "tau_b_max: -80.0",
        "-80.0",
        "must be positive",
    );
}

#[test]
fn shift_travel_reversed() {
    check(
        "shift_max: 0.26",
        "shift_max: -0.1",
        "-0.1",
        "must be above limits.shift_min",
    );
}

#[test]
fn flywheel_out_position_outside_travel() {
    check(
        "shift_out_m: 0.25",
        "shift_out_m: 0.4",
        "0.4,\n",
        "outside the linear motor's travel",
    );
}

#[test]
fn moving_mass_heavier_than_balancer() {
    check(
        "moving_mass_kg: 9.1432",
        "moving_mass_kg: 12.0",
        "12.0",
        "cannot exceed m_b",
    );
}

#[test]
fn unknown_field() {
    check(
        "    g: 9.81,",
        "    g: 9.81,\n    gravity: 9.8,",
        "gravity",
        "unknown field `gravity`",
    );
}

#[test]
fn syntax_error() {
    check(
        "h_b: (value: 0.22,",
        "h_b: (value: 0.22 0.1,",
        "0.1, range: Rel(0.30)),     // m, joint",
        "expected `,` or `)`",
    );
}

#[test]
fn unknown_range_kind() {
    check(
        "l: (value: 0.68, range: Rel(0.20))",
        "l: (value: 0.68, range: Percent(20))",
        "Percent",
        "Percent",
    );
}

#[test]
fn every_impossible_value_is_reported() {
    // Two faults in one file: both located, in file order.
    let text = PASSOL
        .replacen("m: (value: 51.2,", "m: (value: -51.2,", 1)
        .replacen("v_max: 5.0", "v_max: 0.0", 1);
    let err = load_str(&text, "bad.ron").unwrap_err();
    assert_eq!(err.len(), 2, "{err}");
    let lines: Vec<usize> = err.iter().map(|d| d.line_col().unwrap().0).collect();
    assert_eq!(
        lines,
        vec![where_is(&text, "-51.2").0, where_is(&text, "v_max: 0.0").0]
    );
}

#[test]
fn missing_field() {
    let err = broken("    g: 9.81,\n", "");
    assert!(err.to_string().contains("`g`"), "{err}");
    assert!(location(&err).is_some(), "{err}");
}

#[test]
fn wrong_type() {
    check(
        "control_rate_hz: 1000.0",
        "control_rate_hz: \"fast\"",
        "\"fast\"",
        "",
    );
}

#[test]
fn zero_control_rate() {
    check(
        "control_rate_hz: 1000.0",
        "control_rate_hz: 0.0",
        "0.0,\n    // The `bus` section",
        "control_rate_hz",
    );
}
