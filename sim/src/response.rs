//! Zero-input responses (thesis Figs 2.10–2.12): `draisine model response` runs these.
//! The energy and the extrema are gathered at the output samples as they come ([`Setup::run`]),
//! so a long run is summarised without being kept.

use crate::case1::{self, BalancerOnly};
use crate::full::{self, FullModel, Locks};
use crate::ode::{Dopri5, Dopri5Options, OdeError, OdeSystem, rk4_step_from};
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

/// A model whose response reports its energy.
trait Conservative<const N: usize>: OdeSystem<N> {
    /// Total energy at `x`, J.
    fn energy_at(&self, x: &[f64; N]) -> f64;

    /// The right-hand side and the energy at `(t, x)`: RK4 evaluates the right-hand side at
    /// every output sample anyway (its first stage), so a model may share the work.
    #[inline(always)]
    fn rhs_and_energy(&self, t: f64, x: &[f64; N]) -> ([f64; N], f64) {
        (self.rhs(t, x), self.energy_at(x))
    }
}

impl Conservative<4> for BalancerOnly {
    fn energy_at(&self, x: &[f64; 4]) -> f64 {
        self.energy(x)
    }

    #[inline(always)]
    fn rhs_and_energy(&self, _t: f64, x: &[f64; 4]) -> ([f64; 4], f64) {
        let (ta, tb) = case1::angles(x);
        let (add, bdd, _) = self.accelerations_with(x, ta, tb);
        ([x[2], x[3], add, bdd], self.energy_with(x, ta, tb))
    }
}

impl Conservative<10> for FullModel {
    fn energy_at(&self, x: &[f64; 10]) -> f64 {
        self.energy(x)
    }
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

/// How a response is run: the model, its start and its sampling.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setup<'a> {
    /// Which model.
    pub model: ResponseModel,
    /// `(state index, value)` pairs of the start (others 0).
    pub init: &'a [(usize, f64)],
    /// `v_r` at the start (full model), m/s.
    pub speed: f64,
    /// Duration, s (rounded to a whole number of samples).
    pub duration: f64,
    /// Output interval (and RK4 step), s.
    pub dt: f64,
    /// Integrator.
    pub integrator: Integrator,
}

/// What a run reports besides its samples.
#[derive(Debug, Clone, PartialEq)]
pub struct RunStats {
    /// Output samples delivered, `t = 0` included.
    pub samples: usize,
    /// Integrator steps taken (RK4 steps, or accepted Dormand–Prince steps).
    pub steps: usize,
    /// Largest relative energy change `|E - E0| / |E0|` over the output samples.
    pub energy_drift: f64,
    /// Smallest value of each state over the output samples.
    pub min: Vec<f64>,
    /// Largest value of each state over the output samples.
    pub max: Vec<f64>,
    /// The last output sample.
    pub last: Vec<f64>,
}

impl Setup<'_> {
    /// The number of output samples, `t = 0` included: `duration / dt` rounded, plus one.
    pub fn samples(&self) -> usize {
        ((self.duration / self.dt).round().max(0.0) as usize).saturating_add(1)
    }

    /// Run the response, handing each output sample `(t, state)` to `each` in time order
    /// (from `t = 0`, every `dt`); the energy is evaluated at those samples too.
    pub fn run(
        &self,
        p: &ModelParams,
        each: impl FnMut(f64, &[f64]),
    ) -> Result<RunStats, OdeError> {
        match self.model {
            ResponseModel::BalancerOnly => {
                let mut x0 = [0.0; 4];
                for &(i, v) in self.init {
                    x0[i] = v;
                }
                let sys = BalancerOnly::new(*p);
                run(&sys, x0, self, each)
            }
            ResponseModel::Full(locks) => {
                let mut x0 = [0.0; 10];
                x0[full::ix::V_R] = self.speed;
                for &(i, v) in self.init {
                    x0[i] = v;
                }
                let sys = FullModel::new(*p).with_locks(locks);
                run(&sys, x0, self, each)
            }
        }
    }
}

/// A computed response, every sample kept.
#[derive(Debug, Clone, PartialEq)]
pub struct Response {
    /// Column names: `t` and the states.
    pub columns: Vec<&'static str>,
    /// One row per output time: `t` then the state, SI.
    pub rows: Vec<Vec<f64>>,
    /// Integrator steps taken (RK4 steps, or accepted Dormand–Prince steps).
    pub steps: usize,
    /// Largest relative energy change `|E - E0| / |E0|` over the output samples.
    pub energy_drift: f64,
}

impl Response {
    /// Write as CSV with a header.
    pub fn write_csv(&self, w: impl std::io::Write) -> std::io::Result<()> {
        write_csv(w, &self.columns, self.rows.iter().map(Vec::as_slice))
    }

    /// The column `name`.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.columns.iter().position(|c| *c == name)?;
        Some(self.rows.iter().map(|r| r[i]).collect())
    }
}

/// Write rows (`t` then the state) as CSV under a header of `columns`; each value is
/// printed as `{}` prints an `f64` (the shortest text that reads back to the same value).
pub fn write_csv<'r>(
    mut w: impl std::io::Write,
    columns: &[&str],
    rows: impl IntoIterator<Item = &'r [f64]>,
) -> std::io::Result<()> {
    writeln!(w, "{}", columns.join(","))?;
    for row in rows {
        for (i, v) in row.iter().enumerate() {
            if i > 0 {
                w.write_all(b",")?;
            }
            write!(w, "{v}")?;
        }
        w.write_all(b"\n")?;
    }
    w.flush()
}

fn run<S: Conservative<N>, const N: usize>(
    sys: &S,
    x0: [f64; N],
    setup: &Setup,
    mut each: impl FnMut(f64, &[f64]),
) -> Result<RunStats, OdeError> {
    let dt = setup.dt;
    let n = setup.samples() - 1;
    let (mut k1, e0) = sys.rhs_and_energy(0.0, &x0);
    // The largest |E - E0|, divided once at the end: dividing by a positive constant keeps
    // the order, so this is the largest relative change exactly.
    let mut worst = 0.0f64;
    let (mut lo, mut hi, mut last) = ([f64::MAX; N], [f64::MIN; N], x0);
    // Plain comparisons (`minsd`, `maxsd`): the states are finite, so `f64::min`'s NaN
    // handling would only cost time.
    let mut sample = |t: f64, x: &[f64; N], e: f64| {
        let d = (e - e0).abs();
        worst = if d > worst { d } else { worst };
        for i in 0..N {
            lo[i] = if x[i] < lo[i] { x[i] } else { lo[i] };
            hi[i] = if x[i] > hi[i] { x[i] } else { hi[i] };
        }
        last = *x;
        each(t, x);
    };
    sample(0.0, &x0, e0);
    let steps = match setup.integrator {
        Integrator::Rk4 => {
            let mut x = x0;
            for k in 0..n {
                rk4_step_from(sys, k as f64 * dt, &mut x, dt, k1);
                let t = (k + 1) as f64 * dt;
                if x.iter().any(|v| !v.is_finite()) {
                    return Err(OdeError::NonFinite { t });
                }
                // The next step's first stage, and the energy, at this sample.
                let e;
                (k1, e) = sys.rhs_and_energy(t, &x);
                sample(t, &x, e);
            }
            n
        }
        Integrator::Dopri5 => {
            let t_end = n as f64 * dt;
            let mut d = Dopri5::new(Dopri5Options::reference(), 0.0, x0);
            let mut next = 1usize;
            while next <= n {
                d.step(sys, t_end)?;
                while next <= n && next as f64 * dt <= d.t() + 1e-12 {
                    let t = next as f64 * dt;
                    let x = if next == n { *d.x() } else { d.dense(t) };
                    sample(t, &x, sys.energy_at(&x));
                    next += 1;
                }
            }
            d.accepted
        }
    };
    Ok(RunStats {
        samples: n + 1,
        steps,
        energy_drift: worst / e0.abs().max(f64::MIN_POSITIVE),
        min: lo.to_vec(),
        max: hi.to_vec(),
        last: last.to_vec(),
    })
}

/// The zero-input response of `model` from `init` (state index, value) pairs (others 0;
/// `v_r` = `speed` for the full model), sampled every `dt` for `duration` seconds, every
/// sample kept ([`Setup::run`] hands them over one at a time instead).
pub fn zero_input(
    p: &ModelParams,
    model: ResponseModel,
    init: &[(usize, f64)],
    speed: f64,
    duration: f64,
    dt: f64,
    integrator: Integrator,
) -> Result<Response, OdeError> {
    let setup = Setup {
        model,
        init,
        speed,
        duration,
        dt,
        integrator,
    };
    let mut rows = Vec::with_capacity(setup.samples());
    let stats = setup.run(p, |t, x| {
        let mut row = Vec::with_capacity(x.len() + 1);
        row.push(t);
        row.extend_from_slice(x);
        rows.push(row);
    })?;
    let mut columns = vec!["t"];
    columns.extend_from_slice(model.state_names());
    Ok(Response {
        columns,
        rows,
        steps: stats.steps,
        energy_drift: stats.energy_drift,
    })
}
