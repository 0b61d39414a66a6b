//! Shared test support: the robot file's bus section fixture, a linear physics model
//! from the thesis, a pass-through estimator, and a pole-placement controller.
#![allow(dead_code)]

use draisine_drivers::bus::BusSection;
use draisine_drivers::config::BusConfig;
use draisine_drivers::emulator::{EmulatedPhysics, RobotEmulator};
use draisine_drivers::transport::emulated::EmulatedBus;
use draisine_drivers::{RobotPlant, SteeringGeometry};
use draisine_engine::{Command, Estimator, Measurement, Observation, PlantError};

/// The fixture: the bus section proposed for missions/robots/passol.ron.
pub fn bus_section() -> BusSection {
    let text = include_str!("../fixtures/passol-bus.ron");
    ron::from_str(text).expect("the fixture parses")
}

/// The compiled fixture.
pub fn bus_config() -> BusConfig {
    BusConfig::compile(&bus_section()).expect("the fixture is a valid bus section")
}

/// Table 2.1: b = 1.06 m, eta = 65°, h_b = 0.22 m.
pub fn geometry() -> SteeringGeometry {
    SteeringGeometry {
        wheelbase_m: 1.06,
        head_angle_rad: 65f64.to_radians(),
        nominal_shift_m: 0.22,
    }
}

/// The printed linearisation (2.41) of Case 1 (steering locked, v_r = 0), with Table
/// 2.1 and g = 9.81 (MODEL-NOTES.md: reproduced to all digits):
/// `[alpha_dd, beta_dd] = A21 [alpha, beta] + B tau_b`.
pub const A21: [[f64; 2]; 2] = [[22.2589, -4.9563], [-40.0869, 49.0748]];
/// Input column of (2.41) for `tau_b`.
pub const B: [f64; 2] = [-0.3181, 2.5067];

/// Linear physics: (2.41) for roll and balancer; the steering row at sigma = 0,
/// `M44 sigma_dd = tau_sigma` with `M44 = J_s b² / sin²(eta)` (MODEL-NOTES, J_s = 0.32);
/// the rear wheel `(m + m_b) v_dot = F_r` (Table 2.1: 51.2 + 10.39 kg); yaw
/// `theta_dot = sigma v_r` (2.19). Integrated by RK4 in steps of at most 0.5 ms.
#[derive(Debug, Clone, Copy, Default)]
pub struct LinearPhysics {
    /// [alpha, beta, alpha_dot, beta_dot].
    pub x: [f64; 4],
    /// Virtual steering and its rate.
    pub sigma: f64,
    /// Rate of sigma.
    pub sigma_dot: f64,
    /// Rear speed.
    pub v_r: f64,
    /// Yaw.
    pub theta: f64,
    /// Time, s.
    pub t_s: f64,
    /// Shift (follows the target at once).
    pub shift: f64,
    /// Last actuation applied.
    pub last: Command,
}

pub const M44: f64 = 0.32 * 1.06 * 1.06 / (0.906_307_787_036_649_9 * 0.906_307_787_036_649_9);
pub const MASS: f64 = 51.2 + 10.39;

fn deriv(x: &[f64; 4], tau_b: f64) -> [f64; 4] {
    [
        x[2],
        x[3],
        A21[0][0] * x[0] + A21[0][1] * x[1] + B[0] * tau_b,
        A21[1][0] * x[0] + A21[1][1] * x[1] + B[1] * tau_b,
    ]
}

impl LinearPhysics {
    /// Start at roll `alpha` (rad), everything else at rest.
    pub fn at_roll(alpha: f64) -> LinearPhysics {
        LinearPhysics {
            x: [alpha, 0.0, 0.0, 0.0],
            shift: 0.22,
            ..LinearPhysics::default()
        }
    }

    fn rk4(&mut self, tau_b: f64, h: f64) {
        let x = self.x;
        let add = |a: &[f64; 4], k: &[f64; 4], s: f64| {
            [
                a[0] + s * k[0],
                a[1] + s * k[1],
                a[2] + s * k[2],
                a[3] + s * k[3],
            ]
        };
        let k1 = deriv(&x, tau_b);
        let k2 = deriv(&add(&x, &k1, h / 2.0), tau_b);
        let k3 = deriv(&add(&x, &k2, h / 2.0), tau_b);
        let k4 = deriv(&add(&x, &k3, h), tau_b);
        for i in 0..4 {
            self.x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }

    /// Advance without the bus (the direct simulation the bus run is compared with).
    pub fn advance(&mut self, a: &Command, dt: f64) {
        let n = (dt / 0.0005).ceil().max(1.0) as usize;
        let h = dt / n as f64;
        for _ in 0..n {
            self.rk4(a.tau_b, h);
            self.sigma_dot += a.tau_sigma / M44 * h;
            self.sigma += self.sigma_dot * h;
            self.v_r += a.f_r / MASS * h;
            self.theta += self.sigma * self.v_r * h;
        }
        self.shift = a.shift_target;
        self.t_s += dt;
        self.last = *a;
    }

    /// Ideal sensors.
    pub fn sensors(&self) -> Measurement {
        let b = 1.06;
        let phi = (self.sigma * b).atan();
        Measurement {
            t_s: self.t_s,
            imu_roll: self.x[0],
            imu_roll_rate: self.x[2],
            imu_yaw_rate: self.sigma * self.v_r,
            beta: self.x[1],
            beta_dot: self.x[3],
            phi,
            phi_dot: b * self.sigma_dot / (1.0 + (b * self.sigma).powi(2)),
            wheel_speed: self.v_r,
            shift: self.shift,
            front_contact: true,
            ..Measurement::default()
        }
    }
}

impl EmulatedPhysics for LinearPhysics {
    fn step(&mut self, actuation: &Command, dt: f64) -> Result<Measurement, PlantError> {
        self.advance(actuation, dt);
        if self.x.iter().any(|v| !v.is_finite()) {
            return Err(PlantError::Diverged {
                t_s: self.t_s,
                reason: "non-finite state".into(),
            });
        }
        Ok(self.sensors())
    }
    fn measure(&self) -> Measurement {
        self.sensors()
    }
}

/// Pass-through estimator: the measurement as the state (sigma from phi by
/// `sigma = tan(phi)/b`, its rate by differentiating), yaw integrated from the gyro.
#[derive(Debug, Clone, Copy, Default)]
pub struct PassThrough {
    theta: f64,
}

impl Estimator for PassThrough {
    fn reset(&mut self, _m: &Measurement) {
        self.theta = 0.0;
    }
    fn update(&mut self, m: &Measurement, dt: f64) -> Observation {
        let b = 1.06;
        self.theta += m.imu_yaw_rate * dt;
        Observation {
            t_s: m.t_s,
            alpha: m.imu_roll,
            alpha_dot: m.imu_roll_rate,
            beta: m.beta,
            beta_dot: m.beta_dot,
            sigma: m.phi.tan() / b,
            sigma_dot: m.phi_dot / (b * m.phi.cos().powi(2)),
            v_r: m.wheel_speed,
            theta: self.theta,
            pitch: m.imu_pitch,
            pitch_dot: m.imu_pitch_rate,
            beta2: m.beta2,
            beta2_dot: m.beta2_dot,
            shift: m.shift,
            front_contact: m.front_contact,
            health: m.health,
            ..Observation::default()
        }
    }
}

/// State feedback `tau_b = -K [alpha, beta, alpha_dot, beta_dot]` placing the poles of
/// (2.41) at -4, -5, -6, -7 rad/s, by Ackermann's formula (computed, not copied).
pub fn balance_gain() -> [f64; 4] {
    use nalgebra::{Matrix4, RowVector4, Vector4};
    let a = Matrix4::new(
        0.0, 0.0, 1.0, 0.0, //
        0.0, 0.0, 0.0, 1.0, //
        A21[0][0], A21[0][1], 0.0, 0.0, //
        A21[1][0], A21[1][1], 0.0, 0.0,
    );
    let b = Vector4::new(0.0, 0.0, B[0], B[1]);
    let c = nalgebra::Matrix4::from_columns(&[b, a * b, a * a * b, a * a * a * b]);
    let poles = [-4.0, -5.0, -6.0, -7.0];
    let i = Matrix4::<f64>::identity();
    let mut phi = i;
    for p in poles {
        phi *= a - i * p;
    }
    let inv = c.try_inverse().expect("(2.41) is controllable from tau_b");
    let k: RowVector4<f64> = RowVector4::new(0.0, 0.0, 0.0, 1.0) * inv * phi;
    [k[0], k[1], k[2], k[3]]
}

/// The balance command from an observation.
pub fn balance(k: &[f64; 4], o: &Observation) -> Command {
    Command {
        tau_b: -(k[0] * o.alpha + k[1] * o.beta + k[2] * o.alpha_dot + k[3] * o.beta_dot),
        shift_target: 0.22,
        ..Command::default()
    }
}

/// The emulated robot on its bus, physics `p`, seed 7.
pub type EmuBus = EmulatedBus<RobotEmulator<LinearPhysics>>;

/// A started (not armed) robot plant on the emulated robot.
pub fn emulated_plant(p: LinearPhysics, seed: u64) -> RobotPlant<EmuBus> {
    let config = bus_config();
    let emulator = RobotEmulator::new(&config, geometry(), p);
    let bus = EmulatedBus::new(emulator, config.bitrate_bps, seed);
    let mut plant = RobotPlant::new(bus, config, geometry(), Box::new(PassThrough::default()));
    plant.start().expect("the emulated robot starts");
    plant
}
