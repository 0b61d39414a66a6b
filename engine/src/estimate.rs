//! Raw sensor samples ([`Measurement`]) and the [`Estimator`] trait that turns them into the
//! [`Observation`] the behaviours use.
//!
//! Both plants produce `Measurement`s — the simulator from its sensor models, the robot from
//! its PDOs — and hand them to the same estimator (`draisine-behaviours` provides it), so the
//! code that runs on the robot is the code that was dry-run.

use crate::plant::{Health, Observation};

/// One sample of every sensor, in SI units, as the sensors report it (noisy, biased,
/// quantised, late). Angles follow the thesis' symbols (see [`crate::plant`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Measurement {
    /// Time of the sample set, s.
    pub t_s: f64,
    /// IMU roll angle from its attitude filter, rad.
    pub imu_roll: f64,
    /// IMU roll rate (gyro), rad/s.
    pub imu_roll_rate: f64,
    /// IMU yaw rate (gyro, about the vertical), rad/s.
    pub imu_yaw_rate: f64,
    /// IMU pitch angle, rad.
    pub imu_pitch: f64,
    /// IMU pitch rate, rad/s.
    pub imu_pitch_rate: f64,
    /// Balancer joint angle `beta` (encoder), rad.
    pub beta: f64,
    /// Balancer joint rate (drive's velocity), rad/s.
    pub beta_dot: f64,
    /// Second balancer axis angle (encoder), rad.
    pub beta2: f64,
    /// Second balancer axis rate, rad/s.
    pub beta2_dot: f64,
    /// Front wheel direction `phi` (steering encoder), rad. `sigma = tan(phi) / b`.
    pub phi: f64,
    /// Steering rate `phi_dot`, rad/s.
    pub phi_dot: f64,
    /// Rear wheel speed from its encoder, m/s.
    pub wheel_speed: f64,
    /// Linear motor position (balancer mass from the joint), m.
    pub shift: f64,
    /// Front wheel contact switch or load cell says the wheel is down.
    pub front_contact: bool,
    /// Health as the plant sees it (sample ages, drive states, bus errors).
    pub health: Health,
}

/// Turns measurements into observations. Implementations must not allocate, block or read
/// a clock in `update`.
pub trait Estimator: Send {
    /// Start from this measurement (at the start of a run or after a fault clears).
    fn reset(&mut self, measurement: &Measurement);
    /// Fold in one measurement, `dt` seconds after the previous one, and return the estimate.
    fn update(&mut self, measurement: &Measurement, dt: f64) -> Observation;
}
