//! Sensor models: the IMU (rate, latency, white noise, constant bias, gyro saturation) and
//! the encoders (rate, quantisation; rates from differences of quantised positions, as a
//! drive's velocity estimate does), with the scenario's sensor faults. Seeded (ChaCha
//! stream 1 of the run's seed); allocation-free after construction.
//!
//! The IMU measures roll, roll rate, yaw rate, pitch and pitch rate (the bus frames'
//! `ImuRoll`, `ImuRollRate`, `ImuYawRate`, `ImuPitch`, `ImuPitchRate`), pitch with the
//! angle's noise and bias, pitch rate with the gyro's; both wheels down the true pitch is 0.
//! The second balancer axis `beta2` has an encoder like the first (the balancer's counts
//! and faults, the fault's bias but no extra noise draw, so the random streams of runs
//! without a wheelie are what they were). The front wheel's contact switch reports the
//! truth. The wheel encoder gives the rear contact's rolled distance in the wheelie too
//! (`r phi`); a real one turns with the frame and would read `r (phi + psi)` while the
//! pitch moves (the estimator would subtract `r psi'`): not modelled.

use crate::robot::Sensors;
use draisine_engine::Measurement;
use draisine_engine::plant::Health;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::disturb::SensorFaults;

/// The true quantities the sensors see at one instant (SI).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Truth {
    /// Time, s.
    pub t_s: f64,
    /// Roll, rad.
    pub alpha: f64,
    /// Roll rate, rad/s.
    pub alpha_dot: f64,
    /// Yaw rate `sigma v_r`, rad/s.
    pub yaw_rate: f64,
    /// Balancer angle, rad.
    pub beta: f64,
    /// Front wheel direction `phi = atan(b sigma)`, rad.
    pub phi: f64,
    /// Rear wheel rolled distance (signed), m.
    pub wheel_distance: f64,
    /// Linear motor position, m.
    pub shift: f64,
    /// Pitch of the frame (wheelie), rad; 0 with both wheels down.
    pub pitch: f64,
    /// Pitch rate, rad/s.
    pub pitch_rate: f64,
    /// Second (sagittal) balancer axis, rad; 0 outside the wheelie.
    pub beta2: f64,
    /// The front wheel touches the ground (its contact switch).
    pub front_contact: bool,
}

const HISTORY: usize = 256;

/// The sensors of one robot.
#[derive(Debug, Clone)]
pub struct SensorModel {
    spec: Sensors,
    rng: ChaCha8Rng,
    history: Box<[Truth; HISTORY]>,
    head: usize,
    len: usize,
    next_imu_s: f64,
    next_enc_s: f64,
    imu_stamp_s: f64,
    /// Newest sample of each encoder stream: balancer, steering, wheel.
    enc_stamp_s: [f64; 3],
    last_due_s: f64,
    last: Measurement,
    prev_q: [f64; 4],
}

fn quantise(x: f64, step: f64) -> f64 {
    (x / step).round() * step
}

impl SensorModel {
    /// Sensors of this specification, seeded.
    pub fn new(spec: Sensors, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(1);
        SensorModel {
            spec,
            rng,
            history: Box::new([Truth::default(); HISTORY]),
            head: 0,
            len: 0,
            next_imu_s: f64::NEG_INFINITY,
            next_enc_s: f64::NEG_INFINITY,
            imu_stamp_s: f64::NEG_INFINITY,
            enc_stamp_s: [f64::NEG_INFINITY; 3],
            last_due_s: f64::NEG_INFINITY,
            last: Measurement::default(),
            prev_q: [f64::NAN; 4],
        }
    }

    fn push(&mut self, truth: Truth) {
        self.head = (self.head + 1) % HISTORY;
        self.history[self.head] = truth;
        self.len = (self.len + 1).min(HISTORY);
    }

    /// The newest recorded truth at or before `t` (the oldest one when none is).
    fn at(&self, t: f64) -> Truth {
        let mut i = self.head;
        for _ in 0..self.len {
            let tr = self.history[i];
            if tr.t_s <= t + 1e-12 {
                return tr;
            }
            i = (i + HISTORY - 1) % HISTORY;
        }
        self.history[(self.head + HISTORY + 1 - self.len) % HISTORY]
    }

    fn gauss(&mut self) -> f64 {
        self.rng.sample(StandardNormal)
    }

    /// Record the truth at `truth.t_s` and produce the measurement the sensors give then.
    /// `faults` are the scenario's sensor faults (IMU, balancer, steering, wheel);
    /// `health` carries the drive states. Sensors that are due produce a new sample
    /// (a dropped-out or frozen one does not: its age grows); the others repeat their last
    /// one. The encoder age is the oldest encoder stream's.
    pub fn sample(
        &mut self,
        truth: Truth,
        faults: &[SensorFaults; 4],
        health: Health,
    ) -> Measurement {
        self.push(truth);
        let t = truth.t_s;
        let imu = self.spec.imu;
        if t + 1e-12 >= self.next_imu_s {
            self.next_imu_s = next_due(self.next_imu_s, t, imu.rate_hz);
            let f = faults[0];
            // A frozen stream repeats its last frame, sample counter included: the
            // computer sees no new sample, as in a dropout (the values are held either way).
            if !f.dropout && !f.freeze {
                self.imu_stamp_s = t;
                let late = self.at(t - imu.latency_s);
                let range = imu.gyro_range_deg_s.to_radians();
                let angle_sd = imu.angle_noise_deg.to_radians().hypot(f.noise);
                let gyro_sd = imu.gyro_noise_deg_s.to_radians().hypot(f.noise);
                let angle_bias = imu.angle_bias_deg.to_radians() + f.bias;
                let gyro_bias = imu.gyro_bias_deg_s.to_radians() + f.bias;
                let n = [
                    self.gauss(),
                    self.gauss(),
                    self.gauss(),
                    self.gauss(),
                    self.gauss(),
                ];
                let m = &mut self.last;
                m.imu_roll = late.alpha + angle_bias + angle_sd * n[0];
                m.imu_roll_rate =
                    (late.alpha_dot + gyro_bias + gyro_sd * n[1]).clamp(-range, range);
                m.imu_yaw_rate = (late.yaw_rate + gyro_bias + gyro_sd * n[2]).clamp(-range, range);
                m.imu_pitch = late.pitch + angle_bias + angle_sd * n[3];
                m.imu_pitch_rate =
                    (late.pitch_rate + gyro_bias + gyro_sd * n[4]).clamp(-range, range);
            }
        }
        let enc = self.spec.encoders;
        if t + 1e-12 >= self.next_enc_s {
            self.next_enc_s = next_due(self.next_enc_s, t, enc.rate_hz);
            let tau = std::f64::consts::TAU;
            let steps = [
                tau / enc.balancer_counts_per_rev,
                tau / enc.steering_counts_per_rev,
                tau * enc.wheel_radius_m / enc.wheel_counts_per_rev,
            ];
            let raw = [truth.beta, truth.phi, truth.wheel_distance];
            for k in 0..3 {
                let f = faults[k + 1];
                let pos = quantise(raw[k], steps[k]);
                let dt = t - self.last_due_s;
                let rate = if self.prev_q[k].is_finite() && dt > 0.0 {
                    (pos - self.prev_q[k]) / dt
                } else {
                    0.0
                };
                self.prev_q[k] = pos;
                // Dropped or frozen (its counter repeats): no new sample, the stream ages.
                if f.dropout || f.freeze {
                    continue;
                }
                self.enc_stamp_s[k] = t;
                let noise = if f.noise > 0.0 {
                    f.noise * self.gauss()
                } else {
                    0.0
                };
                let m = &mut self.last;
                match k {
                    0 => (m.beta, m.beta_dot) = (pos + f.bias + noise, rate),
                    1 => (m.phi, m.phi_dot) = (pos + f.bias + noise, rate),
                    _ => m.wheel_speed = rate + f.bias + noise,
                }
            }
            // The second balancer axis: the balancer's encoder and its faults.
            let step2 = tau / enc.balancer_counts_per_rev;
            let pos2 = quantise(truth.beta2, step2);
            let dt2 = t - self.last_due_s;
            let rate2 = if self.prev_q[3].is_finite() && dt2 > 0.0 {
                (pos2 - self.prev_q[3]) / dt2
            } else {
                0.0
            };
            self.prev_q[3] = pos2;
            let f2 = faults[1];
            if !f2.dropout && !f2.freeze {
                (self.last.beta2, self.last.beta2_dot) = (pos2 + f2.bias, rate2);
            }
            self.last.shift = quantise(truth.shift, enc.shift_resolution_m);
            self.last_due_s = t;
        }
        let mut m = self.last;
        m.t_s = t;
        m.health = health;
        m.health.imu_age_s = t - self.imu_stamp_s + imu.latency_s;
        // The oldest encoder stream: one encoder gone is a stale encoder.
        let oldest = self
            .enc_stamp_s
            .iter()
            .fold(f64::INFINITY, |a, &b| a.min(b));
        m.health.encoder_age_s = t - oldest;
        m.health.balancer_encoder_age_s = t - self.enc_stamp_s[0];
        m.health.steering_encoder_age_s = t - self.enc_stamp_s[1];
        m.health.wheel_encoder_age_s = t - self.enc_stamp_s[2];
        m.front_contact = truth.front_contact;
        m
    }

    /// Forget all history (a new run).
    pub fn reset(&mut self) {
        self.len = 0;
        self.next_imu_s = f64::NEG_INFINITY;
        self.next_enc_s = f64::NEG_INFINITY;
        self.imu_stamp_s = f64::NEG_INFINITY;
        self.enc_stamp_s = [f64::NEG_INFINITY; 3];
        self.last_due_s = f64::NEG_INFINITY;
        self.last = Measurement::default();
        self.prev_q = [f64::NAN; 4];
    }
}

/// The next due time of a periodic sensor: one period after the last due time (no drift),
/// or after `t` at the first sample or after a gap of more than a period.
fn next_due(due: f64, t: f64, rate_hz: f64) -> f64 {
    let period = 1.0 / rate_hz;
    if due.is_finite() && t - due < period {
        due + period
    } else {
        t + period
    }
}
