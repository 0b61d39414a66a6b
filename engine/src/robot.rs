//! What the engine reads of a robot file: its `limits` section ([`LimitsSection`]) and the
//! control rate; the checks and the one command clamp ([`crate::limits::Limits`]) need no
//! more.
//!
//! The rest of the file belongs to the crates that use it: Table 2.1's parameters, the
//! sensors and the flywheel hardware to `draisine-sim` (`draisine_sim::robot`, which also
//! holds the whole file, `Robot`), the `bus` section to `draisine-drivers`. This module
//! gives them the shared pieces of a located check: [`Problem`], [`Check`] and [`locate`].
//!
//! Units: SI, except angles, which a person writes: every angle field says its unit in
//! its name (`phi_max_deg`).

use serde::{Deserialize, Serialize};

use crate::source::{self, Diagnostic, Diagnostics, Document, SourceFile};

/// The engine's part of a robot file (the other sections are read and skipped, so any
/// robot file loads; `draisine_sim::robot` checks them).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename = "Robot")]
pub struct EngineView {
    /// Actuator limits: the engine clamps every command to these.
    pub limits: LimitsSection,
    /// Rate of the control loop (the runtime's tick), Hz.
    pub control_rate_hz: f64,
}

/// The `limits` section of a robot file. Chapters 1–2 of the thesis give none of them:
/// each value says how it was chosen. [`crate::limits::Limits`] is the engine's view.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsSection {
    /// Peak balancer torque `|tau_b|`, N·m (the drive's static limit: the amplifier's
    /// current limit through the gear).
    pub tau_b_max: f64,
    /// The balancer drive's power limit `|tau_b beta'| <= P`, W (the amplifier's output, in
    /// both quadrants). `sim::drive` applies it with `tau_b_max` and
    /// [`LimitsSection::beta_dot_no_load_rad_s`]; the wheelie's two balancer axes use the
    /// same actuator.
    pub tau_b_power_max_w: f64,
    /// The balancer drive's no-load speed at the joint, rad/s (the motor's no-load speed
    /// over the gear ratio): the motoring torque falls linearly from `tau_b_max` at rest
    /// to zero there (the DC motor's voltage line, `sim::drive`).
    pub beta_dot_no_load_rad_s: f64,
    /// Peak steering generalised torque `|tau_sigma|` (the input of the `sigma` row of
    /// (2.26), N·m²; a shaft torque `T` gives about `T b / sin(eta)`).
    pub tau_sigma_max: f64,
    /// Peak front-wheel steering rate `|phi_dot|`, degrees/s.
    pub phi_dot_max_deg_s: f64,
    /// Largest front-wheel direction `|phi|`, degrees (mechanical stop).
    pub phi_max_deg: f64,
    /// Largest path curvature the engine accepts in a mission (`1 / R_min`), 1/m.
    pub sigma_max: f64,
    /// Peak rear wheel force `|F_r|`, N.
    pub f_r_max: f64,
    /// Largest rear wheel speed `|v_r|`, m/s.
    pub v_max: f64,
    /// Largest rear wheel acceleration `|v_r_dot|` a mission may ask for, m/s².
    pub a_max: f64,
    /// Balancer travel `|beta|` in balancer mode, degrees (the flywheel mode has none).
    pub beta_max_deg: f64,
    /// Linear motor travel: the balancer mass's smallest distance from the joint, m.
    pub shift_min: f64,
    /// Linear motor travel: the largest distance, m.
    pub shift_max: f64,
    /// Linear motor peak speed, m/s.
    pub shift_rate_max: f64,
}

/// One impossible value of a robot file.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Dotted path of the field, e.g. `params.m.value`.
    pub path: String,
    /// What is wrong with it.
    pub reason: String,
}

/// A robot file could not be loaded: every problem found, each located at its file, line
/// and column (`Display` prints one `path:line:col: message` line per problem).
pub type RobotError = Diagnostics;

/// Collects the [`Problem`]s of a robot file's values.
#[derive(Debug)]
pub struct Check<'a> {
    /// Where the problems go.
    pub problems: &'a mut Vec<Problem>,
}

impl Check<'_> {
    /// Record a problem at `path`.
    pub fn fail(&mut self, path: &str, reason: String) {
        self.problems.push(Problem {
            path: path.to_string(),
            reason,
        });
    }
    /// Whether `v` is finite (a problem at `path` if not).
    pub fn finite(&mut self, path: &str, v: f64) -> bool {
        if v.is_finite() {
            true
        } else {
            self.fail(path, format!("must be a finite number, got {v}"));
            false
        }
    }
    /// A problem unless `v` is positive.
    pub fn positive(&mut self, path: &str, v: f64) {
        if self.finite(path, v) && v <= 0.0 {
            self.fail(path, format!("must be positive, got {v}"));
        }
    }
    /// A problem if `v` is negative.
    pub fn non_negative(&mut self, path: &str, v: f64) {
        if self.finite(path, v) && v < 0.0 {
            self.fail(path, format!("must not be negative, got {v}"));
        }
    }

    /// The impossible values of a `limits` section.
    pub fn limits(&mut self, l: &LimitsSection) {
        let c = self;
        c.positive("limits.tau_b_max", l.tau_b_max);
        c.positive("limits.tau_b_power_max_w", l.tau_b_power_max_w);
        c.positive("limits.beta_dot_no_load_rad_s", l.beta_dot_no_load_rad_s);
        c.positive("limits.tau_sigma_max", l.tau_sigma_max);
        c.positive("limits.phi_dot_max_deg_s", l.phi_dot_max_deg_s);
        if c.finite("limits.phi_max_deg", l.phi_max_deg)
            && !(l.phi_max_deg > 0.0 && l.phi_max_deg < 90.0)
        {
            c.fail(
                "limits.phi_max_deg",
                format!("must lie in (0°, 90°), got {}", l.phi_max_deg),
            );
        }
        c.positive("limits.sigma_max", l.sigma_max);
        c.positive("limits.f_r_max", l.f_r_max);
        c.positive("limits.v_max", l.v_max);
        c.positive("limits.a_max", l.a_max);
        if c.finite("limits.beta_max_deg", l.beta_max_deg)
            && !(l.beta_max_deg > 0.0 && l.beta_max_deg <= 180.0)
        {
            c.fail(
                "limits.beta_max_deg",
                format!("must lie in (0°, 180°], got {}", l.beta_max_deg),
            );
        }
        c.non_negative("limits.shift_min", l.shift_min);
        if c.finite("limits.shift_max", l.shift_max) && l.shift_max <= l.shift_min {
            c.fail(
                "limits.shift_max",
                format!(
                    "must be above limits.shift_min ({}), got {}",
                    l.shift_min, l.shift_max
                ),
            );
        }
        c.positive("limits.shift_rate_max", l.shift_rate_max);
    }

    /// A problem unless the control rate lies in (0, 100 kHz].
    pub fn control_rate(&mut self, control_rate_hz: f64) {
        if self.finite("control_rate_hz", control_rate_hz)
            && !(control_rate_hz > 0.0 && control_rate_hz <= 100_000.0)
        {
            self.fail(
                "control_rate_hz",
                format!("must be in (0, 100000] Hz, got {control_rate_hz}"),
            );
        }
    }
}

impl EngineView {
    /// Every impossible value of the engine's part, in the file's order.
    pub fn validate(&self) -> Vec<Problem> {
        let mut problems = Vec::new();
        let mut c = Check {
            problems: &mut problems,
        };
        c.limits(&self.limits);
        c.control_rate(self.control_rate_hz);
        problems
    }
}

/// Each problem of `problems` located at its value in `document` (or at its field's name,
/// or the file's head when the path names nothing there).
pub fn locate(problems: Vec<Problem>, document: &Document, file: &SourceFile) -> Diagnostics {
    let root = &document.root;
    problems
        .into_iter()
        .map(|p| {
            let span = root
                .find(&p.path)
                .or_else(|| root.find_field_name(&p.path))
                .unwrap_or_else(|| root.head_span());
            Diagnostic::at(file, span, format!("{}: {}", p.path, p.reason))
        })
        .collect()
}

/// Parse a robot file, read a `T` from it and validate it with `validate`: syntax, type,
/// unknown and missing fields stop at the first error; impossible values are all
/// reported, each at its value. The loader of every section (sim's, the drivers').
pub fn load_with<T: serde::de::DeserializeOwned>(
    file: &SourceFile,
    validate: impl FnOnce(&T) -> Vec<Problem>,
) -> Result<T, RobotError> {
    let document = source::parse_document(file)?;
    let value: T = source::from_document(&document, file)?;
    let problems = validate(&value);
    if problems.is_empty() {
        Ok(value)
    } else {
        Err(locate(problems, &document, file))
    }
}

/// Parse and validate the engine's part of a robot file.
pub fn load_source(file: &SourceFile) -> Result<EngineView, RobotError> {
    load_with(file, EngineView::validate)
}

/// Read, parse and validate the engine's part of a robot file.
pub fn load_file(path: &std::path::Path) -> Result<EngineView, RobotError> {
    load_source(&SourceFile::read(path)?)
}
