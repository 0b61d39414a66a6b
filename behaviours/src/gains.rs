//! Gain tables: what the thesis' Tables 3.1, 3.2, 4.1 and 5.1 held, for our reconstructed
//! controllers, read from RON (`missions/robots/passol-gains.ron`).
//!
//! Every field is documented with its meaning and unit; the file's comments say how each
//! value was chosen. Unknown fields and impossible values are rejected with the file, line
//! and column (or the field) and the reason.

use serde::{Deserialize, Serialize};
use std::path::Path;

/// Output-zeroing frontal balance (balancer only), the thesis' Table 3.1 analogue.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputZeroingGains {
    /// Closed-loop pole of the normal-form chain, rad/s: all four poles at `-omega`
    /// (`(s + omega)⁴`), so `k3 = 4ω, k2 = 6ω², k1 = 4ω³, k0 = ω⁴`.
    pub omega: f64,
    /// Pole of the chain's position (`chi`) coordinate as a fraction of `omega` (1 places
    /// all four poles together; smaller keeps the balancer's slow return gentler).
    pub chi_pole_ratio: f64,
    /// Margin kept inside the static lean limit when a lean `alpha_ref` is asked for, rad.
    pub lean_margin: f64,
    /// Poles of the roll-bias observer, rad/s (0 turns it off): estimates the IMU's roll
    /// bias from `p_dot = G`.
    pub bias_observer_omega: f64,
    /// Largest roll bias the observer may estimate, rad.
    pub bias_limit: f64,
}

/// LQR on the linear model (2.41), the thesis' baseline (Table 3.2 analogue).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LqrGains {
    /// State weights on `[alpha, beta, alpha_dot, beta_dot]`, in SI (1/rad², s²/rad²).
    pub q: Vec<f64>,
    /// Input weight on `tau_b`, 1/(N·m)².
    pub r: f64,
}

/// Flywheel balancer: flywheel mode and the switching law (Table 5.1 analogue).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlywheelGains {
    /// Chain pole in flywheel mode (mass at the centre), rad/s.
    pub omega: f64,
    /// Position (`chi`) pole as a fraction of `omega` in flywheel mode.
    pub chi_pole_ratio: f64,
    /// Linear motor target in flywheel mode: the mass's distance from the joint, m.
    pub shift_flywheel_m: f64,
    /// Switch to flywheel when `|s| = |alpha + alpha_dot / omega0|` exceeds this, rad
    /// (below the static limit, so the balancer never meets a roll it cannot hold).
    pub s_to_flywheel: f64,
    /// Switch back to balancer only when `|s|` is below this, rad (hysteresis).
    pub s_to_balancer: f64,
    /// ... and the arm is within this of upright (modulo whole turns), rad ...
    pub arm_to_balancer: f64,
    /// ... and turning slower than this, rad/s ...
    pub arm_rate_to_balancer: f64,
    /// ... for at least this long, s.
    pub dwell_s: f64,
    /// While the mass moves, the chain gains are `k_fly + λ^e (k_bal - k_fly)` with `λ` the
    /// fraction of the way out; this is `e` (> 0; small keeps the balancer's gains longer).
    pub gain_blend_exponent: f64,
    /// The mass goes out (to balancer mode) no faster than this, m/s; it comes in as fast
    /// as the linear motor can (a push asks for the flywheel at once). See the
    /// `flywheel` module: stepped out, the hand-back chattered.
    pub shift_out_rate_m_s: f64,
}

/// Cooperative balance by steering and balancer at speed (gain-scheduled LQR on the
/// constant-speed linearisation of (2.29); Table 4.1 analogue).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CooperativeGains {
    /// State weights on `[alpha, beta, sigma, alpha_dot, beta_dot, sigma_dot]`, SI.
    pub q: Vec<f64>,
    /// Input weight on `tau_b`, 1/(N·m)².
    pub r_b: f64,
    /// Input weight on the steering's balancing torque at `gamma = 1`; the weight used is
    /// `r_sigma / gamma²`, so a larger γ lets the steering take more of the work.
    pub r_sigma: f64,
    /// Steering servo to the curvature set-point: stiffness, 1/s² (`sigma_ddot` per unit
    /// `sigma` error), always active.
    pub steer_kp: f64,
    /// Steering servo damping, 1/s.
    pub steer_kd: f64,
    /// Below this speed the steering takes no part in balance (the balancer works
    /// alone), m/s.
    pub v_handover: f64,
    /// From this speed on the steering takes its full γ share, m/s.
    pub v_full: f64,
    /// Speeds of the gain schedule, m/s, increasing.
    pub speeds: Vec<f64>,
    /// γ values of the gain schedule, increasing, the first 0.
    pub gammas: Vec<f64>,
}

/// Trajectory tracker: input-output linearisation of a point ahead of the rear contact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerGains {
    /// Distance `L` of the tracked point ahead of the rear contact, m.
    pub look_ahead_m: f64,
    /// Lateral error gain of the tracked point, 1/s.
    pub k_lateral: f64,
    /// Rear wheel speed loop: proportional gain, 1/s (`F_r = M v_dot_ref + M k (v_ref - v_r)`).
    pub k_speed: f64,
    /// Largest curvature the tracker asks of the steering, 1/m.
    pub sigma_max: f64,
    /// Time constant of the filter on the curvature handed to the balance, s.
    pub sigma_filter_s: f64,
    /// Below this speed the tracker hands over to stationary balance, m/s.
    pub v_stationary: f64,
    /// Curvature preview, s: the path's curvature this far ahead (at the current speed)
    /// replaces the curvature at the projection in the feed-forward, to make up for the
    /// lag of leaning into a turn (the non-minimum-phase roll response).
    pub preview_s: f64,
}

/// State estimator: complementary filters and dead reckoning.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorGains {
    /// Crossover time constant of the roll complementary filter, s: the IMU's roll angle
    /// is trusted below `1 / (2π tc)`, the integrated gyro above.
    pub roll_tc_s: f64,
    /// Time constant of the low-pass on rates (gyro, drive velocities), s (0: none).
    pub rate_filter_s: f64,
    /// Time constant of the low-pass on the rear wheel speed, s.
    pub speed_filter_s: f64,
    /// Weight of the gyro's yaw rate against the kinematic `v_r sigma` in dead reckoning, 0..1.
    pub yaw_gyro_weight: f64,
    /// A sample older than this is not folded in (the estimate coasts), s.
    pub stale_after_s: f64,
}

/// All gain tables of one robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainTable {
    /// Output-zeroing balance.
    pub output_zeroing: OutputZeroingGains,
    /// LQR baseline.
    pub lqr: LqrGains,
    /// Flywheel mode and switching.
    pub flywheel: FlywheelGains,
    /// Cooperative balance.
    pub cooperative: CooperativeGains,
    /// Trajectory tracker.
    pub tracker: TrackerGains,
    /// State estimator.
    pub estimator: EstimatorGains,
}

/// A gain file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum GainError {
    /// The file could not be read.
    #[error("{path}: cannot read the gain table: {source}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// RON syntax or shape error, with its position.
    #[error("{path}:{line}:{col}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        col: usize,
        /// What was wrong.
        message: String,
    },
    /// A value outside what the controllers can use.
    #[error("{path}: {field} = {value}: {reason}")]
    Invalid {
        /// The file.
        path: String,
        /// The field, as `section.name`.
        field: String,
        /// The value found.
        value: String,
        /// Why it is rejected.
        reason: &'static str,
    },
}

impl GainTable {
    /// Parse a gain table from RON text; `origin` names it in errors.
    pub fn from_ron_str(text: &str, origin: &str) -> Result<GainTable, GainError> {
        let table: GainTable = ron::from_str(text).map_err(|e| GainError::Parse {
            path: origin.to_string(),
            line: e.position.line,
            col: e.position.col,
            message: e.code.to_string(),
        })?;
        table.validate(origin)?;
        Ok(table)
    }

    /// Read and check a gain file.
    pub fn load(path: &Path) -> Result<GainTable, GainError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| GainError::Io {
            path: origin.clone(),
            source,
        })?;
        GainTable::from_ron_str(&text, &origin)
    }

    /// The thesis robot's table, `missions/robots/passol-gains.ron`, compiled in.
    pub fn passol() -> Result<GainTable, GainError> {
        GainTable::from_ron_str(PASSOL_GAINS, "missions/robots/passol-gains.ron")
    }

    fn validate(&self, origin: &str) -> Result<(), GainError> {
        let bad = |field: &str, value: f64, reason: &'static str| GainError::Invalid {
            path: origin.to_string(),
            field: field.to_string(),
            value: format!("{value}"),
            reason,
        };
        let positive = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(field, v, "must be a positive finite number"))
            }
        };
        let non_negative = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(bad(field, v, "must be a non-negative finite number"))
            }
        };
        let oz = &self.output_zeroing;
        positive("output_zeroing.omega", oz.omega)?;
        positive("output_zeroing.chi_pole_ratio", oz.chi_pole_ratio)?;
        non_negative("output_zeroing.lean_margin", oz.lean_margin)?;
        non_negative("output_zeroing.bias_observer_omega", oz.bias_observer_omega)?;
        non_negative("output_zeroing.bias_limit", oz.bias_limit)?;
        check_len(origin, "lqr.q", &self.lqr.q, 4)?;
        for (i, q) in self.lqr.q.iter().enumerate() {
            non_negative(&format!("lqr.q[{i}]"), *q)?;
        }
        positive("lqr.r", self.lqr.r)?;
        let fw = &self.flywheel;
        positive("flywheel.omega", fw.omega)?;
        positive("flywheel.chi_pole_ratio", fw.chi_pole_ratio)?;
        non_negative("flywheel.shift_flywheel_m", fw.shift_flywheel_m)?;
        positive("flywheel.s_to_flywheel", fw.s_to_flywheel)?;
        positive("flywheel.s_to_balancer", fw.s_to_balancer)?;
        if fw.s_to_balancer >= fw.s_to_flywheel {
            return Err(bad(
                "flywheel.s_to_balancer",
                fw.s_to_balancer,
                "must be below s_to_flywheel (hysteresis)",
            ));
        }
        positive("flywheel.arm_to_balancer", fw.arm_to_balancer)?;
        positive("flywheel.arm_rate_to_balancer", fw.arm_rate_to_balancer)?;
        non_negative("flywheel.dwell_s", fw.dwell_s)?;
        positive("flywheel.gain_blend_exponent", fw.gain_blend_exponent)?;
        positive("flywheel.shift_out_rate_m_s", fw.shift_out_rate_m_s)?;
        let co = &self.cooperative;
        check_len(origin, "cooperative.q", &co.q, 6)?;
        for (i, q) in co.q.iter().enumerate() {
            non_negative(&format!("cooperative.q[{i}]"), *q)?;
        }
        positive("cooperative.r_b", co.r_b)?;
        positive("cooperative.r_sigma", co.r_sigma)?;
        positive("cooperative.steer_kp", co.steer_kp)?;
        positive("cooperative.steer_kd", co.steer_kd)?;
        non_negative("cooperative.v_handover", co.v_handover)?;
        if co.v_full <= co.v_handover {
            return Err(bad(
                "cooperative.v_full",
                co.v_full,
                "must exceed v_handover",
            ));
        }
        check_grid(origin, "cooperative.speeds", &co.speeds)?;
        check_grid(origin, "cooperative.gammas", &co.gammas)?;
        if co.gammas.first() != Some(&0.0) {
            return Err(bad(
                "cooperative.gammas[0]",
                co.gammas.first().copied().unwrap_or(f64::NAN),
                "the γ schedule must start at 0 (balancer alone)",
            ));
        }
        let tr = &self.tracker;
        positive("tracker.look_ahead_m", tr.look_ahead_m)?;
        positive("tracker.k_lateral", tr.k_lateral)?;
        positive("tracker.k_speed", tr.k_speed)?;
        positive("tracker.sigma_max", tr.sigma_max)?;
        non_negative("tracker.sigma_filter_s", tr.sigma_filter_s)?;
        positive("tracker.v_stationary", tr.v_stationary)?;
        non_negative("tracker.preview_s", tr.preview_s)?;
        let es = &self.estimator;
        positive("estimator.roll_tc_s", es.roll_tc_s)?;
        non_negative("estimator.rate_filter_s", es.rate_filter_s)?;
        non_negative("estimator.speed_filter_s", es.speed_filter_s)?;
        if !(0.0..=1.0).contains(&es.yaw_gyro_weight) {
            return Err(bad(
                "estimator.yaw_gyro_weight",
                es.yaw_gyro_weight,
                "must be in [0, 1]",
            ));
        }
        positive("estimator.stale_after_s", es.stale_after_s)?;
        Ok(())
    }
}

fn check_len(origin: &str, field: &str, v: &[f64], n: usize) -> Result<(), GainError> {
    if v.len() == n {
        return Ok(());
    }
    Err(GainError::Invalid {
        path: origin.to_string(),
        field: field.to_string(),
        value: format!("{v:?}"),
        reason: if n == 4 {
            "needs 4 weights: [alpha, beta, alpha_dot, beta_dot]"
        } else {
            "needs 6 weights: [alpha, beta, sigma, alpha_dot, beta_dot, sigma_dot]"
        },
    })
}

fn check_grid(origin: &str, field: &str, grid: &[f64]) -> Result<(), GainError> {
    let bad = |value: String, reason| GainError::Invalid {
        path: origin.to_string(),
        field: field.to_string(),
        value,
        reason,
    };
    if grid.len() < 2 {
        return Err(bad(format!("{grid:?}"), "needs at least two points"));
    }
    if grid.iter().any(|v| !v.is_finite() || *v < 0.0) {
        return Err(bad(
            format!("{grid:?}"),
            "points must be finite and non-negative",
        ));
    }
    if grid.windows(2).any(|w| w[1] <= w[0]) {
        return Err(bad(format!("{grid:?}"), "points must increase"));
    }
    Ok(())
}

/// The checked-in gain table of the thesis robot.
pub const PASSOL_GAINS: &str = include_str!("../../missions/robots/passol-gains.ron");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checked_in_table_loads() {
        let t = GainTable::from_ron_str(PASSOL_GAINS, "passol-gains.ron").expect("valid");
        assert!(t.output_zeroing.omega > 0.0);
    }

    #[test]
    fn unknown_field_is_located() {
        let text = PASSOL_GAINS.replacen("omega:", "omegaa:", 1);
        let err = GainTable::from_ron_str(&text, "g.ron").expect_err("must fail");
        let msg = err.to_string();
        assert!(msg.starts_with("g.ron:") && msg.contains("omegaa"), "{msg}");
    }

    #[test]
    fn bad_value_is_named() {
        let text = PASSOL_GAINS.replacen("        r: 0.1,", "        r: -0.1,", 1);
        let err = GainTable::from_ron_str(&text, "g.ron").expect_err("must fail");
        assert!(err.to_string().contains("lqr.r"), "{err}");
        // The mass's ramp out: zero would never hand back.
        let text = PASSOL_GAINS.replacen("shift_out_rate_m_s: 0.04", "shift_out_rate_m_s: 0.0", 1);
        assert_ne!(text, PASSOL_GAINS);
        let err = GainTable::from_ron_str(&text, "g.ron").expect_err("must fail");
        assert!(
            err.to_string().contains("flywheel.shift_out_rate_m_s"),
            "{err}"
        );
    }
}
