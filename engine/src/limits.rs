//! What the robot and its controllers allow: the bounds the checks hold a mission to and
//! the clamps the runtime applies to every command.
//!
//! [`Limits`] is the engine's own view, filled from the robot file's `limits` section
//! ([`crate::robot::LimitsSection`]) and narrowed by the controllers' [`Envelope`] (what the
//! behaviours registry says its controllers handle).

use crate::plant::Command;
use crate::residual::ResidualModel;

/// The robot's and the controllers' limits, SI units.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Limits {
    /// Largest rear wheel speed a segment may ask for, m/s.
    pub max_speed_m_s: f64,
    /// Largest acceleration or deceleration of a speed profile, m/s².
    pub max_accel_m_s2: f64,
    /// Acceleration used when a mission does not give one, m/s².
    pub default_accel_m_s2: f64,
    /// Largest path curvature `|sigma|`, 1/m (from the steering's reach).
    pub max_curvature_per_m: f64,
    /// Largest step of the equilibrium lean `atan(v² Δsigma / g)` at a curvature
    /// discontinuity, rad.
    pub max_lean_step_rad: f64,
    /// Largest forward speed during a wheelie turn, m/s.
    pub max_wheelie_speed_m_s: f64,
    /// Smallest approach speed of a wheelie turn, m/s (the lift-off was tested only from
    /// the wheelie controller's envelope of speeds; 0 when nothing narrows it).
    pub min_wheelie_speed_m_s: f64,
    /// Largest heading change of a wheelie turn, rad (the wheelie controller's tested
    /// envelope; 0 when no wheelie turn has been validated).
    pub max_wheelie_angle_rad: f64,
    /// How far a wheelie turn carries the robot along its heading before it turns (the
    /// lift's roll-out), m: the plan puts the turn there, so the path after it starts
    /// where the robot lands (0 when the controller does not say).
    pub wheelie_run_out_m: f64,
    /// Wheelie-turn angles strictly between these are not inside the tested envelope
    /// (below `max_wheelie_angle_rad` but not validated), rad; `(0, 0)`: no such gap.
    pub wheelie_angle_gap_rad: (f64, f64),
    /// Roll beyond which the robot has fallen (the run ends as `fell`), rad.
    pub fall_roll_rad: f64,
    /// Balancer torque bound `|tau_b|`, N·m.
    pub max_tau_b_nm: f64,
    /// Steering torque bound `|tau_sigma|`.
    pub max_tau_sigma: f64,
    /// Rear wheel force bound `|F_r|`, N.
    pub max_f_r_n: f64,
    /// Second balancer axis torque bound, N·m.
    pub max_tau_b2_nm: f64,
    /// Linear motor range, m from the balancer joint.
    pub shift_range_m: (f64, f64),
    /// The actuator residuals' model and thresholds (the robot file's `monitor` section;
    /// [`ResidualModel::default`], no residuals, when none is given).
    pub residual: ResidualModel,
}

impl Default for Limits {
    /// Conservative limits for Keo-sized robots when no robot file is given: the speeds
    /// of the thesis' experiments (≤ 2 m/s), half a g of braking, the steering's
    /// mechanical reach (about 0.5 1/m), a lean step of half the 4.6° static balancer
    /// limit (CONTROL-NOTES), a fall at 30° of roll.
    fn default() -> Self {
        Limits {
            max_speed_m_s: 2.0,
            max_accel_m_s2: 1.0,
            default_accel_m_s2: 0.5,
            max_curvature_per_m: 0.5,
            max_lean_step_rad: 2.3f64.to_radians(),
            max_wheelie_speed_m_s: 0.5,
            min_wheelie_speed_m_s: 0.0,
            max_wheelie_angle_rad: f64::INFINITY,
            wheelie_run_out_m: 0.0,
            wheelie_angle_gap_rad: (0.0, 0.0),
            fall_roll_rad: 30f64.to_radians(),
            max_tau_b_nm: 40.0,
            max_tau_sigma: 20.0,
            max_f_r_n: 60.0,
            max_tau_b2_nm: 40.0,
            shift_range_m: (0.0, 0.3),
            residual: ResidualModel::default(),
        }
    }
}

/// What the controllers of a behaviours registry can handle (each bound narrows the
/// robot's; `f64::INFINITY` when the controllers add no bound).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope {
    /// Largest speed the tracker is tuned for, m/s.
    pub max_speed_m_s: f64,
    /// Largest curvature the tracker follows, 1/m.
    pub max_curvature_per_m: f64,
    /// Largest wheelie-turn speed, m/s.
    pub max_wheelie_speed_m_s: f64,
    /// Smallest wheelie-turn approach speed, m/s (0: no bound).
    pub min_wheelie_speed_m_s: f64,
    /// Largest wheelie-turn heading change, rad.
    pub max_wheelie_angle_rad: f64,
    /// The wheelie turn's roll-out along the heading before the turn, m (0: none known).
    pub wheelie_run_out_m: f64,
    /// Wheelie-turn angles strictly between these are not tested, rad (`(0, 0)`: none).
    pub wheelie_angle_gap_rad: (f64, f64),
    /// Largest step of equilibrium lean at a join, rad.
    pub max_lean_step_rad: f64,
}

impl Default for Envelope {
    fn default() -> Self {
        Envelope {
            max_speed_m_s: f64::INFINITY,
            max_curvature_per_m: f64::INFINITY,
            max_wheelie_speed_m_s: f64::INFINITY,
            min_wheelie_speed_m_s: 0.0,
            max_wheelie_angle_rad: f64::INFINITY,
            wheelie_run_out_m: 0.0,
            wheelie_angle_gap_rad: (0.0, 0.0),
            max_lean_step_rad: f64::INFINITY,
        }
    }
}

impl Limits {
    /// The limits of a robot file's `limits` section: its actuator bounds, speed, acceleration and path
    /// curvature. The wheelie speed is bounded by the robot's speed `v_max` (the robot file
    /// sets no wheelie speed of its own: the wheelie controller's tested envelope narrows
    /// it, [`Limits::within`]); the second balancer axis by `tau_b_max` (the same
    /// actuator class on both axes, as the wheelie section of the robot file says). The
    /// robot file does not (yet) give a fall angle or a lean step: those keep
    /// [`Limits::default`]'s values.
    pub fn from_section(l: &crate::robot::LimitsSection) -> Limits {
        Limits {
            max_speed_m_s: l.v_max,
            max_wheelie_speed_m_s: l.v_max,
            max_tau_b2_nm: l.tau_b_max,
            max_accel_m_s2: l.a_max,
            default_accel_m_s2: l.a_max / 2.0,
            max_curvature_per_m: l.sigma_max,
            max_tau_b_nm: l.tau_b_max,
            max_tau_sigma: l.tau_sigma_max,
            max_f_r_n: l.f_r_max,
            shift_range_m: (l.shift_min, l.shift_max),
            ..Limits::default()
        }
    }

    /// These limits narrowed by a controller envelope.
    pub fn within(mut self, e: &Envelope) -> Limits {
        self.max_speed_m_s = self.max_speed_m_s.min(e.max_speed_m_s);
        self.max_curvature_per_m = self.max_curvature_per_m.min(e.max_curvature_per_m);
        self.max_wheelie_speed_m_s = self.max_wheelie_speed_m_s.min(e.max_wheelie_speed_m_s);
        self.min_wheelie_speed_m_s = self.min_wheelie_speed_m_s.max(e.min_wheelie_speed_m_s);
        self.max_wheelie_angle_rad = self.max_wheelie_angle_rad.min(e.max_wheelie_angle_rad);
        self.wheelie_run_out_m = self.wheelie_run_out_m.max(e.wheelie_run_out_m);
        if e.wheelie_angle_gap_rad.1 > e.wheelie_angle_gap_rad.0 {
            self.wheelie_angle_gap_rad = e.wheelie_angle_gap_rad;
        }
        self.max_lean_step_rad = self.max_lean_step_rad.min(e.max_lean_step_rad);
        self
    }

    /// The one place commands meet the robot's limits: every field clamped, non-finite
    /// values replaced by zero (and the brake set, so a broken controller stops the robot).
    /// Returns the clamped command and whether anything was changed.
    pub fn clamp(&self, c: &Command) -> (Command, bool) {
        fn bound(v: f64, lim: f64, bad: &mut bool) -> f64 {
            if !v.is_finite() {
                *bad = true;
                return 0.0;
            }
            v.clamp(-lim, lim)
        }
        let mut bad = false;
        let (lo, hi) = self.shift_range_m;
        let mut out = Command {
            tau_b: bound(c.tau_b, self.max_tau_b_nm, &mut bad),
            tau_sigma: bound(c.tau_sigma, self.max_tau_sigma, &mut bad),
            f_r: bound(c.f_r, self.max_f_r_n, &mut bad),
            tau_b2: bound(c.tau_b2, self.max_tau_b2_nm, &mut bad),
            shift_target: if c.shift_target.is_finite() {
                c.shift_target.clamp(lo, hi)
            } else {
                bad = true;
                lo
            },
            brake: c.brake,
        };
        if bad {
            out.brake = true;
        }
        (out, out != *c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamp_bounds_every_field() {
        let l = Limits::default();
        let (c, changed) = l.clamp(&Command {
            tau_b: 1e3,
            tau_sigma: -1e3,
            f_r: f64::NAN,
            tau_b2: 1.0,
            shift_target: 9.0,
            brake: false,
        });
        assert!(changed);
        assert_eq!(c.tau_b, l.max_tau_b_nm);
        assert_eq!(c.tau_sigma, -l.max_tau_sigma);
        assert_eq!(c.f_r, 0.0);
        assert!(c.brake, "a non-finite command brakes");
        assert_eq!(c.tau_b2, 1.0);
        assert_eq!(c.shift_target, l.shift_range_m.1);
        let ok = Command {
            tau_b: 1.0,
            ..Command::default()
        };
        assert_eq!(l.clamp(&ok), (ok, false));
    }
}
