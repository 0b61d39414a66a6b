//! The state estimator: raw sensor samples ([`Measurement`]) to the [`Observation`] the
//! controllers use. The same code runs on the simulator and on the robot.
//!
//! - **Roll and roll rate**: a complementary filter with gyro-bias estimation (the
//!   steady-state form of a two-state Kalman filter on `[alpha, gyro bias]` with the IMU's
//!   roll angle as measurement; Mahony's PI filter in one axis):
//!   `alpha_hat_dot = (omega_m - b_hat) + k_p (alpha_imu - alpha_hat)`, `b_hat_dot = -k_i (alpha_imu - alpha_hat)`,
//!   `k_p = 2 ω_c`, `k_i = ω_c²`, `ω_c = 1 / roll_tc_s` (critically damped error dynamics).
//!   The roll rate handed on is `omega_m - b_hat`. Why the bias matters: a gyro bias of 0.2°/s
//!   (the robot file's IMU) seen as a roll rate makes the output-zeroing law settle about 1°
//!   off upright (the `p` term of its chain); with the bias removed it settles at the IMU
//!   angle's own bias.
//! - **Balancer, steering**: encoders as measured; their rates (the encoder's own
//!   differences) low-passed with `rate_filter_s`. `sigma = tan(phi) / b` and
//!   `sigma_dot = phi_dot (1 + tan²(phi)) / b`.
//! - **Rear speed**: the wheel encoder's speed low-passed with `speed_filter_s` (a 1 kHz
//!   difference of a 2000-count encoder is quantised to about 1 m/s: it needs averaging);
//!   after a reset the filter is the running mean until one time constant has passed.
//! - **Dead reckoning** of `theta, x, y`: `theta_dot = w omega_yaw + (1 - w) v_r sigma` (gyro weight
//!   `w`; the yaw gyro's bias is learned while standing still on both wheels), then the rear contact moves
//!   by `v_r (cos theta, sin theta)` (2.4), (2.19); midpoint rule.
//!   With the front wheel off the ground (a wheelie) the steering's kinematics do not
//!   hold: the yaw rate is the gyro's alone.
//! - **Wheelie quantities**: pitch and pitch rate from the IMU as measured (the gyro's
//!   bias left in: 0.2°/s against the wheelie's 3° pitch tolerance), the second balancer
//!   axis from its encoder with its rate low-passed as the first's (`rate_filter_s`), the
//!   front contact from its switch.
//! - A sample older than `stale_after_s` (health; each encoder stream by its own age) is not
//!   folded in: the estimate coasts on that stream's last rates.

use crate::gains::EstimatorGains;
use draisine_engine::{Estimator, Measurement, Observation};

/// The estimator of the robot's state (module docs).
#[derive(Debug, Clone)]
pub struct StateEstimator {
    wheelbase: f64,
    gains: EstimatorGains,
    alpha: f64,
    gyro_bias: f64,
    alpha_dot: f64,
    beta_dot: f64,
    beta2_dot: f64,
    sigma_dot: f64,
    v_r: f64,
    yaw_bias: f64,
    theta: f64,
    x: f64,
    y: f64,
    since_reset_s: f64,
}

/// One step of a first-order low-pass with time constant `tc` (none when `tc` is 0).
#[inline]
fn low_pass(state: f64, input: f64, tc: f64, dt: f64) -> f64 {
    if tc <= 0.0 {
        input
    } else {
        state + (input - state) * (dt / (tc + dt))
    }
}

impl StateEstimator {
    /// An estimator for a robot with wheelbase `wheelbase` (m, for `sigma = tan(phi)/b`).
    pub fn new(wheelbase: f64, gains: &EstimatorGains) -> StateEstimator {
        StateEstimator {
            wheelbase,
            gains: *gains,
            alpha: 0.0,
            gyro_bias: 0.0,
            alpha_dot: 0.0,
            beta_dot: 0.0,
            beta2_dot: 0.0,
            sigma_dot: 0.0,
            v_r: 0.0,
            yaw_bias: 0.0,
            theta: 0.0,
            x: 0.0,
            y: 0.0,
            since_reset_s: 0.0,
        }
    }

    /// The current estimate of the roll-gyro bias, rad/s.
    pub fn gyro_bias(&self) -> f64 {
        self.gyro_bias
    }

    /// Start dead reckoning from this pose (the mission's start).
    pub fn set_pose(&mut self, x: f64, y: f64, theta: f64) {
        self.x = x;
        self.y = y;
        self.theta = theta;
    }

    fn sigma_of(&self, phi: f64) -> (f64, f64) {
        let t = phi.tan();
        (t / self.wheelbase, (1.0 + t * t) / self.wheelbase)
    }

    fn observation(&self, m: &Measurement) -> Observation {
        let (sigma, _) = self.sigma_of(m.phi);
        Observation {
            t_s: m.t_s,
            alpha: self.alpha,
            alpha_dot: self.alpha_dot,
            beta: m.beta,
            beta_dot: self.beta_dot,
            sigma,
            sigma_dot: self.sigma_dot,
            v_r: self.v_r,
            theta: self.theta,
            x: self.x,
            y: self.y,
            pitch: m.imu_pitch,
            pitch_dot: m.imu_pitch_rate,
            beta2: m.beta2,
            beta2_dot: self.beta2_dot,
            shift: m.shift,
            front_contact: m.front_contact,
            health: draisine_engine::plant::Health {
                imu_gyro_bias_rad_s: self.gyro_bias,
                ..m.health
            },
        }
    }
}

impl Estimator for StateEstimator {
    fn reset(&mut self, m: &Measurement) {
        self.alpha = m.imu_roll;
        self.gyro_bias = 0.0;
        self.alpha_dot = m.imu_roll_rate;
        self.beta_dot = m.beta_dot;
        self.beta2_dot = m.beta2_dot;
        let (_, ds) = self.sigma_of(m.phi);
        self.sigma_dot = m.phi_dot * ds;
        self.v_r = m.wheel_speed;
        self.yaw_bias = 0.0;
        self.since_reset_s = 0.0;
    }

    fn update(&mut self, m: &Measurement, dt: f64) -> Observation {
        let g = self.gains;
        self.since_reset_s += dt;
        let imu_fresh = m.health.imu_age_s <= g.stale_after_s;
        // Each encoder stream on its own: a lost steering or wheel encoder must not freeze
        // the balancer's rate (the balance would run on a stale beta_dot and fall).
        let h = &m.health;
        let balancer_fresh = h.balancer_encoder_age_s <= g.stale_after_s;
        let steering_fresh = h.steering_encoder_age_s <= g.stale_after_s;
        let wheel_fresh = h.wheel_encoder_age_s <= g.stale_after_s;
        if imu_fresh {
            let wc = 1.0 / g.roll_tc_s;
            let err = m.imu_roll - self.alpha;
            let rate = m.imu_roll_rate - self.gyro_bias;
            self.alpha += dt * (rate + 2.0 * wc * err);
            self.gyro_bias -= dt * wc * wc * err;
            self.alpha_dot = low_pass(self.alpha_dot, rate, g.rate_filter_s, dt);
        } else {
            self.alpha += dt * self.alpha_dot;
        }
        if balancer_fresh {
            self.beta_dot = low_pass(self.beta_dot, m.beta_dot, g.rate_filter_s, dt);
            self.beta2_dot = low_pass(self.beta2_dot, m.beta2_dot, g.rate_filter_s, dt);
        }
        if steering_fresh {
            let (_, ds) = self.sigma_of(m.phi);
            self.sigma_dot = low_pass(self.sigma_dot, m.phi_dot * ds, g.rate_filter_s, dt);
        }
        if wheel_fresh {
            // Until one time constant has passed, the filter is the running mean of the
            // samples since the reset (it does not start from a stale zero).
            let tc = g.speed_filter_s.min(self.since_reset_s);
            self.v_r = low_pass(self.v_r, m.wheel_speed, tc, dt);
        }
        let (sigma, _) = self.sigma_of(m.phi);
        let kinematic = self.v_r * sigma;
        let standing = self.v_r.abs() < 0.02 && wheel_fresh && m.front_contact;
        if standing && imu_fresh {
            // Standing still on both wheels the true yaw rate is zero: what the gyro reads
            // is its bias (not on the rear wheel alone: a wheelie turns on the spot).
            self.yaw_bias = low_pass(self.yaw_bias, m.imu_yaw_rate, 2.0, dt);
        }
        let yaw_rate = if imu_fresh && !m.front_contact {
            m.imu_yaw_rate - self.yaw_bias
        } else if imu_fresh {
            g.yaw_gyro_weight * (m.imu_yaw_rate - self.yaw_bias)
                + (1.0 - g.yaw_gyro_weight) * kinematic
        } else {
            kinematic
        };
        let theta_mid = self.theta + 0.5 * dt * yaw_rate;
        self.theta += dt * yaw_rate;
        self.x += dt * self.v_r * theta_mid.cos();
        self.y += dt * self.v_r * theta_mid.sin();
        self.observation(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gains::GainTable;

    fn gains() -> EstimatorGains {
        match GainTable::passol() {
            Ok(g) => g.estimator,
            Err(e) => panic!("{e}"),
        }
    }

    /// A constant gyro bias is learned: at rest with a 0.2°/s bias (the robot file's IMU)
    /// the roll rate handed on goes to 0 and the roll to the IMU's angle.
    #[test]
    fn learns_gyro_bias() {
        let mut e = StateEstimator::new(1.06, &gains());
        let bias = 0.2f64.to_radians();
        let m = Measurement {
            imu_roll: 0.01,
            imu_roll_rate: bias,
            ..Measurement::default()
        };
        e.reset(&m);
        let mut o = Observation::default();
        for k in 0..10_000 {
            o = e.update(
                &Measurement {
                    t_s: k as f64 * 1e-3,
                    ..m
                },
                1e-3,
            );
        }
        assert!((e.gyro_bias() - bias).abs() < 1e-6, "{}", e.gyro_bias());
        assert!(o.alpha_dot.abs() < 1e-6 && (o.alpha - 0.01).abs() < 1e-6);
    }

    /// In a wheelie (front wheel up) the heading follows the yaw gyro alone, whatever the
    /// gyro weight: turning at 0.5 rad/s (the wheelie turn's heading rate,
    /// `SequenceSettings::turn_rate_rad_s`) for 2 s gives 1 rad; pitch and the second axis
    /// pass through from the IMU and its encoder.
    #[test]
    fn in_a_wheelie_the_heading_is_the_gyros() {
        let mut g = gains();
        g.yaw_gyro_weight = 0.0;
        let mut e = StateEstimator::new(1.06, &g);
        let m = Measurement {
            imu_yaw_rate: 0.5,
            imu_pitch: 0.9,
            imu_pitch_rate: -0.1,
            beta2: 0.2,
            front_contact: false,
            ..Measurement::default()
        };
        e.reset(&m);
        let mut o = Observation::default();
        for k in 0..2000 {
            o = e.update(
                &Measurement {
                    t_s: k as f64 * 1e-3,
                    ..m
                },
                1e-3,
            );
        }
        assert!((o.theta - 1.0).abs() < 1e-9, "{}", o.theta);
        assert_eq!((o.pitch, o.pitch_dot, o.beta2), (0.9, -0.1, 0.2));
        assert!(!o.front_contact);
    }

    /// Dead reckoning on a circle: `sigma = tan(phi)/b = 0.2 1/m` at 2 m/s comes back to the
    /// start after one turn, 2π / (v sigma) s (2.19).
    #[test]
    fn dead_reckoning_closes_a_circle() {
        let mut g = gains();
        g.yaw_gyro_weight = 0.0;
        let b = 1.06;
        let mut e = StateEstimator::new(b, &g);
        let m = Measurement {
            phi: (0.2 * b).atan(),
            wheel_speed: 2.0,
            front_contact: true,
            ..Measurement::default()
        };
        e.reset(&m);
        let dt = 1e-3;
        let n = (2.0 * std::f64::consts::PI / (2.0 * 0.2) / dt).round() as usize;
        let mut o = Observation::default();
        for k in 0..n {
            o = e.update(
                &Measurement {
                    t_s: k as f64 * dt,
                    ..m
                },
                dt,
            );
        }
        assert!((o.sigma - 0.2).abs() < 1e-12);
        assert!(o.x.abs() < 0.01 && o.y.abs() < 0.01, "{} {}", o.x, o.y);
    }
}
