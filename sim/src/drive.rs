//! The balancer drive's torque–speed envelope: what a DC motor behind a gear can give.
//!
//! A brushed DC motor on a current-limited amplifier, seen at the joint through its gear,
//! obeys three bounds at once (`omega` the joint speed, `tau` the joint torque):
//!
//! 1. **Static limit** `|tau| <= tau_max`: the amplifier's current limit (times the
//!    torque constant and the gear ratio), or the gear's rated peak torque.
//! 2. **Power limit** `|tau * omega| <= P`: the amplifier's (and battery's) output power,
//!    in both quadrants (motoring and braking: a braking motor's power also flows through
//!    the amplifier, into the bus or a braking resistor).
//! 3. **The voltage line** while motoring (`tau * omega > 0`): the back-EMF grows with the
//!    speed, so the torque the supply can drive falls linearly to zero at the no-load
//!    speed `omega_0`: `|tau| <= tau_max (1 - |omega| / omega_0)`. The real line starts
//!    at the stall torque (above `tau_max` for a current-limited drive) and meets the
//!    static limit at a corner speed; starting it at `tau_max` is the simplest honest
//!    version and errs on the weak side (it under-states the torque between 0 and the
//!    corner). Beyond `omega_0` the drive cannot push further; it can still brake.
//!
//! Braking (`tau * omega < 0`) is bounded by the static and power limits only.
//!
//! These are pure functions, used by the wheelie plant for both balancer axes and meant
//! for the full model's balancer (`beta`) too.

use serde::{Deserialize, Serialize};

/// A drive's torque–speed envelope at its joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveLimits {
    /// Static torque limit `tau_max`, N·m.
    pub torque_max_nm: f64,
    /// Power limit `P`, W.
    pub power_max_w: f64,
    /// No-load speed `omega_0`, rad/s: the motor's no-load speed over the gear ratio.
    pub no_load_speed_rad_s: f64,
}

impl DriveLimits {
    /// The balancer drive of a robot file's `limits`: `tau_b_max`, `tau_b_power_max_w`,
    /// `beta_dot_no_load_rad_s`.
    pub fn balancer(limits: &crate::robot::LimitsSection) -> Self {
        DriveLimits {
            torque_max_nm: limits.tau_b_max,
            power_max_w: limits.tau_b_power_max_w,
            no_load_speed_rad_s: limits.beta_dot_no_load_rad_s,
        }
    }

    /// The torque interval `[lo, hi]` the drive can give at joint speed `omega`, N·m
    /// (always contains 0).
    pub fn available(&self, omega: f64) -> (f64, f64) {
        let w = omega.abs();
        let by_power = if w > 0.0 {
            self.power_max_w / w
        } else {
            f64::INFINITY
        };
        // Braking side: static and power limits.
        let braking = self.torque_max_nm.min(by_power);
        // Motoring side: also the voltage line.
        let line = (self.torque_max_nm * (1.0 - w / self.no_load_speed_rad_s)).max(0.0);
        let motoring = braking.min(line);
        if omega > 0.0 {
            (-braking, motoring)
        } else if omega < 0.0 {
            (-motoring, braking)
        } else {
            (-motoring, motoring)
        }
    }

    /// The torque the drive gives when `tau` is asked for at joint speed `omega`, N·m:
    /// `tau` clamped to [`DriveLimits::available`]. A NaN request gives 0.
    pub fn limit(&self, tau: f64, omega: f64) -> f64 {
        if tau.is_nan() {
            return 0.0;
        }
        let (lo, hi) = self.available(omega);
        tau.clamp(lo, hi)
    }

    /// Check the values: each finite and positive. `Err` names the first bad field.
    pub fn validate(&self) -> Result<(), (&'static str, f64)> {
        for (name, v) in [
            ("torque_max_nm", self.torque_max_nm),
            ("power_max_w", self.power_max_w),
            ("no_load_speed_rad_s", self.no_load_speed_rad_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((name, v));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The robot file's balancer drive (passol.ron `limits`): 80 N·m, 400 W, 25 rad/s.
    const D: DriveLimits = DriveLimits {
        torque_max_nm: 80.0,
        power_max_w: 400.0,
        no_load_speed_rad_s: 25.0,
    };

    #[test]
    fn at_rest_the_static_limit_holds_both_ways() {
        assert_eq!(D.available(0.0), (-80.0, 80.0));
        assert_eq!(D.limit(120.0, 0.0), 80.0);
        assert_eq!(D.limit(-120.0, 0.0), -80.0);
        assert_eq!(D.limit(12.5, 0.0), 12.5);
    }

    #[test]
    fn motoring_follows_the_static_and_power_limits_then_the_voltage_line() {
        // At 4 rad/s: line 80 (1 - 4/25) = 67.2 N·m, power 400 / 4 = 100: the line.
        let (_, hi) = D.available(4.0);
        assert!((hi - 80.0 * (1.0 - 4.0 / 25.0)).abs() < 1e-12, "{hi}");
        // At 10 rad/s: line 48 N·m, power 40 N·m: the power limit.
        assert!((D.available(10.0).1 - 40.0).abs() < 1e-12);
        assert!((D.available(-10.0).0 + 40.0).abs() < 1e-12);
        // At 20 rad/s: line 16 N·m, power 20 N·m: the line again.
        assert!((D.available(20.0).1 - 16.0).abs() < 1e-12);
        // At and beyond the no-load speed it cannot push further.
        assert_eq!(D.available(25.0).1, 0.0);
        assert_eq!(D.available(30.0).1, 0.0);
        assert_eq!(D.available(-30.0).0, 0.0);
    }

    #[test]
    fn braking_is_bounded_by_the_static_and_power_limits_only() {
        // At 4 rad/s braking: min(80, 400 / 4 = 100) = 80 N·m.
        assert_eq!(D.available(4.0).0, -80.0);
        // At 30 rad/s (above the no-load speed): 400 / 30 = 13.3 N·m, still available.
        assert!((D.available(30.0).0 + 400.0 / 30.0).abs() < 1e-12);
        assert!((D.available(-30.0).1 - 400.0 / 30.0).abs() < 1e-12);
    }

    #[test]
    fn the_power_never_exceeds_the_limit() {
        for i in -700..=700 {
            let w = f64::from(i) * 0.05;
            let (lo, hi) = D.available(w);
            assert!(lo <= 0.0 && hi >= 0.0);
            assert!((lo * w).abs() <= D.power_max_w + 1e-9, "{w}");
            assert!((hi * w).abs() <= D.power_max_w + 1e-9, "{w}");
        }
    }

    #[test]
    fn bad_values_are_named() {
        let bad = DriveLimits {
            power_max_w: f64::NAN,
            ..D
        };
        assert_eq!(bad.validate().map_err(|e| e.0), Err("power_max_w"));
        assert!(D.validate().is_ok());
        assert_eq!(D.limit(f64::NAN, 1.0), 0.0);
    }
}
