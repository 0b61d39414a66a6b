//! Actuator residuals: command against response, so that a weak, stuck or saturated drive
//! is seen by the robot's own checks (issue 18, item 3).
//!
//! The balancer's row of (2.26) is `m13 alpha'' + m33 beta'' = K3 + tau_b`, with
//! `m13 = J + S l cos(beta)`, `m33 = J`, `K3 = S (-l alpha'^2 sin(beta) + g sin(alpha + beta)
//! + v_r^2 sigma cos(alpha + beta) (1 + sigma (l sin(alpha) + h_b sin(alpha + beta))))`, where
//! `S = m_b h_b` and `J = I_b + m_b h_b^2` are the balancer's first moment and inertia about
//! its joint (`sim/src/full.rs`; with a linear motor, `S = S0 + m_s r`, `J = J0 + m_s r^2`
//! at the shift `r`, as `sim/src/flywheel.rs`). The residual is a generalised-momentum
//! observer of that row (De Luca and Mattone, ICRA 2003): with the row's momentum
//! `p = m13 alpha' + m33 beta'`,
//! ```text
//! r(t) = K (p(t) - p(t0) - integral of (tau_b,cmd + K3 + m13' alpha' + m33' beta' + r) dt)
//! ```
//! follows `K / (s + K)` of the torque the joint got beyond the one commanded: zero while
//! the drive does what it is told, `-(1 - k) tau_b` for a `Weak(k)` drive, the held torque
//! less the commanded one for a stuck drive, the excess over the cap for a saturated one.
//! It needs no acceleration: only the estimated rates and angles and the commands, which the
//! robot has as the simulator does, so it runs in the runtime for both (`m13'`, `m33'` are
//! the tick's differences: the shift's `S` and `J` move with the linear motor, as in the
//! simulator's quasi-static model).
//!
//! Not observed: a wheelie (its plant has another balancer row and a second axis), and the
//! balancer at its end stop (within [`STOP_MARGIN_RAD`] of it, with the stops engaged):
//! the stop's torque is nobody's command. The observer restarts (from zero) once the
//! balancer is off the stop, both wheels are down and no wheelie mode is active.

use crate::plant::{Command, Observation};

/// How near its end stop the balancer counts as on it, rad: 1°, ten times the 0.1° a
/// stop lets the arm pass (`sim/src/plant.rs`'s `STOP_OMEGA` stops a joint within a few
/// tenths of a degree at the speeds the balance laws reach).
pub const STOP_MARGIN_RAD: f64 = 1.0 * std::f64::consts::PI / 180.0;

/// The balancer's row of (2.26), from the robot file.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BalancerRow {
    /// First moment about the joint of the part the linear motor does not move, `S0`, kg·m
    /// (all of `m_b h_b` without a linear motor).
    pub s0_kg_m: f64,
    /// Inertia about the joint of that part, `J0`, kg·m² (all of `I_b + m_b h_b^2`
    /// without a linear motor).
    pub j0_kg_m2: f64,
    /// The linear motor's moving mass `m_s`, kg (0 without one).
    pub moving_mass_kg: f64,
    /// The balancer's mass `m_b`, kg.
    pub m_b_kg: f64,
    /// Ground to balancer joint `l`, m.
    pub l_m: f64,
    /// Gravity, m/s².
    pub g_m_s2: f64,
    /// The end stops' angle `beta_max`, rad: at a stop the joint gets the stop's torque,
    /// which no drive commanded.
    pub stop_rad: f64,
    /// The shift beyond which the stops catch the arm, m (the linear motor draws the
    /// carriage under them below it).
    pub stops_from_shift_m: f64,
}

/// The rear wheel's row of (2.26) on a straight (`m22 v_r' = F_r` less the rolling
/// resistance; the row's products of `sigma`, `alpha'` and `sigma'` are left out: under
/// 1 % of `m22` at the missions' curvatures), from the robot file.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DriveRow {
    /// The robot's mass `m + m_b`, kg.
    pub mass_kg: f64,
    /// The rolling resistance `c_rr (m + m_b) g`, N.
    pub rolling_n: f64,
    /// The speed below which the rolling resistance falls linearly to zero, m/s.
    pub rolling_speed_m_s: f64,
}

/// What the residuals need: the model rows and the robot file's thresholds.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ResidualModel {
    /// The balancer's row; `None`: no balancer residual (it reads 0).
    pub balancer: Option<BalancerRow>,
    /// Observer time constant `1 / K`, s.
    pub time_constant_s: f64,
    /// The balancer residual at which `actuator_residual` reaches 1, N·m.
    pub balancer_max_nm: f64,
    /// The rear wheel's row; `None`: no drive residual.
    pub drive: Option<DriveRow>,
    /// The drive observer's time constant, s.
    pub drive_time_constant_s: f64,
    /// The drive residual at which `actuator_residual` reaches 1, N.
    pub drive_max_n: f64,
}

impl Default for ResidualModel {
    /// No model: every residual reads 0.
    fn default() -> Self {
        ResidualModel {
            balancer: None,
            time_constant_s: 0.05,
            balancer_max_nm: f64::INFINITY,
            drive: None,
            drive_time_constant_s: 0.5,
            drive_max_n: f64::INFINITY,
        }
    }
}

impl BalancerRow {
    /// `(m13, m33, K3)` of the row at observation `o`.
    fn row(&self, o: &Observation) -> (f64, f64, f64) {
        let s = self.s0_kg_m + self.moving_mass_kg * o.shift;
        let j = self.j0_kg_m2 + self.moving_mass_kg * o.shift * o.shift;
        let (sa, ca) = o.alpha.sin_cos();
        let (sb, cb) = o.beta.sin_cos();
        let sab = sa * cb + ca * sb;
        let cab = ca * cb - sa * sb;
        let h_b = s / self.m_b_kg;
        let ll = self.l_m * sa + h_b * sab;
        let k3 = s
            * (-self.l_m * o.alpha_dot * o.alpha_dot * sb
                + self.g_m_s2 * sab
                + o.v_r * o.v_r * o.sigma * cab * (1.0 + o.sigma * ll));
        (j + s * self.l_m * cb, j, k3)
    }
}

/// The residual observers' state: allocation-free, one update per tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Residuals {
    model: ResidualModel,
    started: bool,
    prev: Observation,
    /// `(m13, m33, K3)` at `prev`.
    prev_row: (f64, f64, f64),
    p0: f64,
    integral: f64,
    /// The observer's output `r`, N·m.
    observer_nm: f64,
    /// `r` through one more `K / (s + K)`, N·m: what the signal reads.
    balancer_filtered_nm: f64,
    tau_b_cmd: f64,
    drive: Momentum,
    f_r_cmd: f64,
    brake: bool,
}

/// A one-row momentum observer and its output filter.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Momentum {
    started: bool,
    p0: f64,
    integral: f64,
    r: f64,
    filtered: f64,
}

impl Momentum {
    fn stop(&mut self) {
        *self = Momentum::default();
    }
    /// One tick: momentum `p` now, `force` (commanded plus modelled) over the tick.
    fn step(&mut self, p: f64, force: f64, dt: f64, tc: f64) {
        if !self.started {
            *self = Momentum {
                started: true,
                p0: p,
                ..Momentum::default()
            };
            return;
        }
        let k = 1.0 / tc;
        self.integral += (force + self.r) * dt;
        self.r = k * (p - self.p0 - self.integral);
        self.filtered += (self.r - self.filtered) * (k * dt).min(1.0);
    }
}

impl Residuals {
    /// Observers for `model`, not started.
    pub fn new(model: ResidualModel) -> Residuals {
        Residuals {
            model,
            started: false,
            prev: Observation::default(),
            prev_row: (0.0, 0.0, 0.0),
            p0: 0.0,
            integral: 0.0,
            observer_nm: 0.0,
            balancer_filtered_nm: 0.0,
            tau_b_cmd: 0.0,
            drive: Momentum::default(),
            f_r_cmd: 0.0,
            brake: false,
        }
    }

    /// The command sent this tick (after the limits): it acts until the next observation.
    pub fn commanded(&mut self, c: &Command) {
        self.tau_b_cmd = c.tau_b;
        self.f_r_cmd = c.f_r;
        self.brake = c.brake;
    }

    /// Update at observation `o`, `dt` after the last one; `observable` false (a wheelie)
    /// stops the observers and zeroes them, and they restart from the next observable one.
    pub fn update(&mut self, o: &Observation, dt: f64, observable: bool) {
        self.update_drive(o, dt, observable);
        let Some(b) = self.model.balancer else {
            return;
        };
        let wrapped = o.beta - std::f64::consts::TAU * (o.beta / std::f64::consts::TAU).round();
        let on_stop =
            o.shift > b.stops_from_shift_m && wrapped.abs() > b.stop_rad - STOP_MARGIN_RAD;
        if !observable || on_stop || !(o.alpha_dot.is_finite() && o.beta_dot.is_finite()) {
            self.started = false;
            self.observer_nm = 0.0;
            self.balancer_filtered_nm = 0.0;
            return;
        }
        let row = b.row(o);
        let p = row.0 * o.alpha_dot + row.1 * o.beta_dot;
        if !self.started {
            self.started = true;
            self.p0 = p;
            self.integral = 0.0;
            self.observer_nm = 0.0;
            self.balancer_filtered_nm = 0.0;
        } else {
            let q = &self.prev;
            // The rows' change over the tick (the balancer angle and the shift moved).
            let dm = (row.0 - self.prev_row.0) * 0.5 * (o.alpha_dot + q.alpha_dot)
                + (row.1 - self.prev_row.1) * 0.5 * (o.beta_dot + q.beta_dot);
            self.integral += (self.tau_b_cmd + self.prev_row.2 + self.observer_nm) * dt + dm;
            let k = 1.0 / self.model.time_constant_s;
            self.observer_nm = k * (p - self.p0 - self.integral);
            // The momentum goes through `r` at gain K: the encoder's quantised rate and the
            // IMU's latency against the encoder (a push moves beta' 2 ms before the gyro
            // sees alpha') would pass at K times their size. One more first-order filter
            // makes `r` follow the torque error as (K / (s + K))^2.
            self.balancer_filtered_nm +=
                (self.observer_nm - self.balancer_filtered_nm) * (k * dt).min(1.0);
        }
        self.prev = *o;
        self.prev_row = row;
    }

    /// The drive's observer: not while braking (the brake's force is no drive command;
    /// on the robot it is the rear drive's quick stop, with its own law).
    fn update_drive(&mut self, o: &Observation, dt: f64, observable: bool) {
        let Some(d) = self.model.drive else {
            return;
        };
        if !observable || self.brake || !o.v_r.is_finite() {
            self.drive.stop();
            return;
        }
        let rolling = -d.rolling_n * (o.v_r / d.rolling_speed_m_s).clamp(-1.0, 1.0);
        self.drive.step(
            d.mass_kg * o.v_r,
            self.f_r_cmd + rolling,
            dt,
            self.model.drive_time_constant_s,
        );
    }

    /// The drive residual: force at the rear contact beyond the commanded one, N.
    pub fn drive_n(&self) -> f64 {
        self.drive.filtered
    }

    /// The balancer residual: torque at the joint beyond the commanded one, N·m.
    pub fn balancer_nm(&self) -> f64 {
        self.balancer_filtered_nm
    }

    /// The largest residual as a fraction of its robot-file threshold (1 at the threshold).
    pub fn normalized(&self) -> f64 {
        (self.balancer_filtered_nm.abs() / self.model.balancer_max_nm)
            .max(self.drive.filtered.abs() / self.model.drive_max_n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The balancer of Table 2.1 without a linear motor, the frame held upright:
    /// `J beta'' = S g sin(beta) + tau` (the row of the module docs at `alpha = 0`,
    /// `alpha' = 0`, `v_r = 0`), integrated with the tick of 1 ms.
    fn run(actual: impl Fn(f64) -> f64, tau_cmd: f64, seconds: f64) -> Residuals {
        let (m_b, h_b, i_b) = (10.39, 0.22, 0.18);
        let row = BalancerRow {
            s0_kg_m: m_b * h_b,
            j0_kg_m2: i_b + m_b * h_b * h_b,
            moving_mass_kg: 0.0,
            m_b_kg: m_b,
            l_m: 0.68,
            g_m_s2: 9.81,
            stop_rad: 90f64.to_radians(),
            stops_from_shift_m: 0.0,
        };
        let mut r = Residuals::new(ResidualModel {
            balancer: Some(row),
            time_constant_s: 0.05,
            balancer_max_nm: 6.0,
            ..ResidualModel::default()
        });
        let dt = 1e-3;
        let mut o = Observation {
            beta: 0.1,
            front_contact: true,
            ..Observation::default()
        };
        for _ in 0..(seconds / dt) as usize {
            r.update(&o, dt, true);
            r.commanded(&Command {
                tau_b: tau_cmd,
                ..Command::default()
            });
            let acc = (row.s0_kg_m * row.g_m_s2 * o.beta.sin() + actual(tau_cmd)) / row.j0_kg_m2;
            o.beta_dot += acc * dt;
            o.beta += o.beta_dot * dt;
            o.t_s += dt;
        }
        r
    }

    /// A drive that does what it is told leaves the residual at the integration's error;
    /// a `Weak(0.5)` one shows half the command missing, a torque capped at 2 N·m the
    /// excess. Ten time constants of the two filters: within 1 % (e^-10 of the step, and
    /// the explicit Euler step's error).
    #[test]
    fn the_residual_is_the_torque_the_drive_did_not_give() {
        let tau = 4.0;
        let ok = run(|t| t, tau, 0.5);
        assert!(ok.balancer_nm().abs() < 0.02 * tau, "{}", ok.balancer_nm());
        let weak = run(|t| 0.5 * t, tau, 0.5);
        assert!(
            (weak.balancer_nm() + 0.5 * tau).abs() < 0.02 * tau,
            "{}",
            weak.balancer_nm()
        );
        let capped = run(|t: f64| t.clamp(-2.0, 2.0), tau, 0.5);
        assert!(
            (capped.balancer_nm() + 2.0).abs() < 0.02 * tau,
            "{}",
            capped.balancer_nm()
        );
        assert!((capped.normalized() - 2.0 / 6.0).abs() < 0.02);
    }

    /// The drive's row: `M v_r' = F_r - c_rr W`; a drive stuck at 20 N while the command
    /// is 50 N shows 30 N missing after ten time constants (e^-10 of the step); braking,
    /// it is not observed.
    #[test]
    fn the_drive_residual_is_the_force_the_drive_did_not_give() {
        let row = DriveRow {
            mass_kg: 61.59,
            rolling_n: 6.04,
            rolling_speed_m_s: 0.05,
        };
        let mut r = Residuals::new(ResidualModel {
            drive: Some(row),
            drive_time_constant_s: 0.5,
            drive_max_n: 10.0,
            ..ResidualModel::default()
        });
        let dt = 1e-3;
        let mut o = Observation {
            v_r: 1.0,
            front_contact: true,
            ..Observation::default()
        };
        let cmd = Command {
            f_r: 50.0,
            ..Command::default()
        };
        for _ in 0..5000 {
            r.update(&o, dt, true);
            r.commanded(&cmd);
            o.v_r += (20.0 - row.rolling_n) / row.mass_kg * dt;
        }
        assert!((r.drive_n() + 30.0).abs() < 0.3, "{}", r.drive_n());
        assert!((r.normalized() - 3.0).abs() < 0.03);
        r.commanded(&Command { brake: true, ..cmd });
        r.update(&o, dt, true);
        assert_eq!(r.drive_n(), 0.0);
    }

    /// At the end stop, or in a wheelie, the observer reads zero and starts afresh.
    #[test]
    fn no_residual_where_it_is_not_observed() {
        let mut r = run(|t| 0.5 * t, 4.0, 0.5);
        let o = Observation {
            beta: 89.5f64.to_radians(),
            shift: 0.25,
            front_contact: true,
            ..Observation::default()
        };
        r.update(&o, 1e-3, true);
        assert_eq!(r.balancer_nm(), 0.0);
        let mut r = run(|t| 0.5 * t, 4.0, 0.5);
        r.update(&Observation::default(), 1e-3, false);
        assert_eq!(r.balancer_nm(), 0.0);
    }
}
