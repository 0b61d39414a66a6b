//! Zero-input responses (thesis Figs 2.10–2.12): `draisine model response` runs these.

use crate::case1::{self, BalancerOnly};
use crate::full::{self, FullModel, Locks};
use crate::ode::{Dopri5, Dopri5Options, OdeError, OdeSystem, rk4_step};
use crate::params::ModelParams;

/// Which model a response runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ResponseModel {
    /// Case 1, (2.30).
    BalancerOnly,
    /// The full model (2.26) with these locks.
    Full(Locks),
}

impl ResponseModel {
    /// State names (CSV columns after `t`).
    pub fn state_names(self) -> &'static [&'static str] {
        match self {
            ResponseModel::BalancerOnly => &case1::STATE_NAMES,
            ResponseModel::Full(_) => &full::STATE_NAMES,
        }
    }
}

/// The integrator of a response.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Integrator {
    /// Fixed-step RK4 at the output step.
    Rk4,
    /// Dormand–Prince 5(4), [`Dopri5Options::reference`] tolerances, dense output.
    Dopri5,
}

/// A bad `--init` string.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("--init at column {col}: {reason}")]
pub struct InitError {
    /// 1-based column in the string.
    pub col: usize,
    /// What is wrong.
    pub reason: String,
}

/// Parse `"alpha=170deg,beta=-10deg"` into `(state index, SI value)` pairs for a model
/// with these state names. Units: `deg`, `rad`, `deg/s`, `rad/s`, `m`, `m/s`, `1/m`, or
/// none (SI).
pub fn parse_init(text: &str, names: &[&str]) -> Result<Vec<(usize, f64)>, InitError> {
    let mut out = Vec::new();
    let mut col = 1;
    for part in text.split(',') {
        let here = col;
        col += part.chars().count() + 1;
        let trimmed = part.trim();
        if trimmed.is_empty() {
            continue;
        }
        let Some((name, value)) = trimmed.split_once('=') else {
            return Err(InitError {
                col: here,
                reason: format!("expected NAME=VALUE, got {trimmed:?}"),
            });
        };
        let name = name.trim();
        let Some(index) = names.iter().position(|n| *n == name) else {
            return Err(InitError {
                col: here,
                reason: format!(
                    "unknown state {name:?}; the states are {}",
                    names.join(", ")
                ),
            });
        };
        let value = value.trim();
        let split = value
            .find(|c: char| c.is_ascii_alphabetic() || c == '/')
            .unwrap_or(value.len());
        let (num, unit) = value.split_at(split);
        let x: f64 = num.trim().parse().map_err(|_| InitError {
            col: here,
            reason: format!("{name}: {num:?} is not a number"),
        })?;
        let scale = match unit.trim() {
            "" | "rad" | "rad/s" | "m" | "m/s" | "1/m" => 1.0,
            "deg" | "deg/s" => std::f64::consts::PI / 180.0,
            other => {
                return Err(InitError {
                    col: here,
                    reason: format!(
                        "{name}: unknown unit {other:?} (deg, rad, deg/s, rad/s, m, m/s, 1/m)"
                    ),
                });
            }
        };
        if !(x * scale).is_finite() {
            return Err(InitError {
                col: here,
                reason: format!("{name}: not finite"),
            });
        }
        out.push((index, x * scale));
    }
    Ok(out)
}

/// A computed response.
#[derive(Debug, Clone, PartialEq)]
pub struct Response {
    /// Column names: `t` and the states.
    pub columns: Vec<&'static str>,
    /// One row per output time: `t` then the state, SI.
    pub rows: Vec<Vec<f64>>,
    /// Integrator steps taken (RK4 steps, or accepted Dormand–Prince steps).
    pub steps: usize,
    /// Largest relative energy change `|E - E0| / |E0|` over the run.
    pub energy_drift: f64,
}

impl Response {
    /// Write as CSV with a header.
    pub fn write_csv(&self, mut w: impl std::io::Write) -> std::io::Result<()> {
        writeln!(w, "{}", self.columns.join(","))?;
        for row in &self.rows {
            let line: Vec<String> = row.iter().map(|v| format!("{v}")).collect();
            writeln!(w, "{}", line.join(","))?;
        }
        Ok(())
    }

    /// The column `name`.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.columns.iter().position(|c| *c == name)?;
        Some(self.rows.iter().map(|r| r[i]).collect())
    }
}

fn run<S: OdeSystem<N>, const N: usize>(
    sys: &S,
    energy: impl Fn(&[f64; N]) -> f64,
    x0: [f64; N],
    duration: f64,
    dt: f64,
    integrator: Integrator,
    columns: Vec<&'static str>,
) -> Result<Response, OdeError> {
    let n = (duration / dt).round().max(0.0) as usize;
    let e0 = energy(&x0);
    let scale = e0.abs().max(f64::MIN_POSITIVE);
    let mut drift = 0.0f64;
    let mut rows = Vec::with_capacity(n + 1);
    let row = |t: f64, x: &[f64; N]| {
        let mut r = Vec::with_capacity(N + 1);
        r.push(t);
        r.extend_from_slice(x);
        r
    };
    rows.push(row(0.0, &x0));
    let steps;
    match integrator {
        Integrator::Rk4 => {
            let mut x = x0;
            for k in 0..n {
                rk4_step(sys, k as f64 * dt, &mut x, dt);
                if x.iter().any(|v| !v.is_finite()) {
                    return Err(OdeError::NonFinite {
                        t: (k + 1) as f64 * dt,
                    });
                }
                drift = drift.max((energy(&x) - e0).abs() / scale);
                rows.push(row((k + 1) as f64 * dt, &x));
            }
            steps = n;
        }
        Integrator::Dopri5 => {
            let t_end = n as f64 * dt;
            let mut d = Dopri5::new(Dopri5Options::reference(), 0.0, x0);
            let mut next = 1usize;
            while next <= n {
                d.step(sys, t_end)?;
                drift = drift.max((energy(d.x()) - e0).abs() / scale);
                while next <= n && next as f64 * dt <= d.t() + 1e-12 {
                    let t = next as f64 * dt;
                    let x = if next == n { *d.x() } else { d.dense(t) };
                    rows.push(row(t, &x));
                    next += 1;
                }
            }
            steps = d.accepted;
        }
    }
    Ok(Response {
        columns,
        rows,
        steps,
        energy_drift: drift,
    })
}

/// The zero-input response of `model` from `init` (state index, value) pairs (others 0;
/// `v_r` = `speed` for the full model), sampled every `dt` for `duration` seconds.
pub fn zero_input(
    p: &ModelParams,
    model: ResponseModel,
    init: &[(usize, f64)],
    speed: f64,
    duration: f64,
    dt: f64,
    integrator: Integrator,
) -> Result<Response, OdeError> {
    let mut columns = vec!["t"];
    columns.extend_from_slice(model.state_names());
    match model {
        ResponseModel::BalancerOnly => {
            let mut x0 = [0.0; 4];
            for &(i, v) in init {
                x0[i] = v;
            }
            let sys = BalancerOnly::new(*p);
            run(
                &sys,
                |x| sys.energy(x),
                x0,
                duration,
                dt,
                integrator,
                columns,
            )
        }
        ResponseModel::Full(locks) => {
            let mut x0 = [0.0; 10];
            x0[full::ix::V_R] = speed;
            for &(i, v) in init {
                x0[i] = v;
            }
            let sys = FullModel::new(*p).with_locks(locks);
            run(
                &sys,
                |x| sys.energy(x),
                x0,
                duration,
                dt,
                integrator,
                columns,
            )
        }
    }
}
