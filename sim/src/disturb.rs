//! The scenario of a dry run at run time: disturbances (pushes, wind, rough ground) and
//! faults (sensor dropout, freeze, bias, noise; actuator stuck, weak, saturated, drive
//! fault), as declared by `draisine_engine::scenario`. Everything random is drawn from
//! ChaCha streams of the run's seed, so a run is reproducible bit for bit.
//!
//! # Disturbance models
//! - **Push** (`impulse` N·s at `height` m): a lateral impulse on the frame. The point's
//!   lateral position is `height · sin(alpha)`, so the generalised impulse on `alpha` is
//!   `impulse · height · cos(alpha)`; the plant turns it into a velocity jump
//!   `Δq_dot = M⁻¹ (impulse · height · cos(alpha), 0, 0, 0)` with the model's own mass
//!   matrix (locks respected).
//! - **Wind**: a roll torque `mean + gust`, the gust an Ornstein–Uhlenbeck process of the
//!   given standard deviation and a correlation time of [`WIND_CORRELATION_S`] (gusts of
//!   about a second), advanced once per tick, from `from_s` to `until_s`.
//! - **Rough ground**: the tyres ride over bumps that push the contact line sideways by
//!   `y_g(s)`, a seeded smooth random profile of the distance `s` (a sum of
//!   [`GROUND_MODES`] sinusoids with wavelengths spread over 0.5–2 × `wavelength_m` and
//!   random phases, scaled to an RMS of `amplitude_m`). A moving base accelerates the
//!   frame like a pendulum on a cart: `y_g_ddot = v_r² y_g''(s)` gives the roll torque
//!   `-(m h + m_b l) y_g_ddot cos(alpha) - m_b h_b y_g_ddot cos(alpha + beta)`. At
//!   standstill rough ground does nothing.

use draisine_engine::scenario::{
    Actuator, ActuatorFault, Scenario, ScenarioItem, Sensor, SensorFault, Trigger,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Correlation time of wind gusts, s (a reasoned choice: gusts of about a second).
pub const WIND_CORRELATION_S: f64 = 1.0;
/// Number of sinusoids in a rough-ground profile.
pub const GROUND_MODES: usize = 8;

/// Active sensor faults of one sensor.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorFaults {
    /// No new samples.
    pub dropout: bool,
    /// Samples repeat the value held when the freeze began.
    pub freeze: bool,
    /// Added offset (SI unit of the sensor).
    pub bias: f64,
    /// Extra white-noise standard deviation.
    pub noise: f64,
}

/// Active actuator faults of one actuator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorFaults {
    /// Hold the output of the fault's start.
    pub stuck: bool,
    /// Output scale (1 when healthy).
    pub scale: f64,
    /// Output magnitude cap (infinite when healthy).
    pub cap: f64,
    /// Zero output, drive reports a fault.
    pub drive_fault: bool,
}

impl Default for ActuatorFaults {
    fn default() -> Self {
        ActuatorFaults {
            stuck: false,
            scale: 1.0,
            cap: f64::INFINITY,
            drive_fault: false,
        }
    }
}

/// What the scenario does during one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Effects {
    /// Lateral impulses fired this tick: `Σ impulse · height`, N·m·s (multiply by
    /// `cos(alpha)` for the generalised impulse on `alpha`).
    pub push_moment_n_m_s: f64,
    /// Roll torque of the wind, N·m.
    pub wind_nm: f64,
    /// Lateral base acceleration from rough ground, m/s² (per unit `v_r²`: multiply by
    /// `v_r²`), i.e. `y_g''(s)`, 1/m.
    pub ground_curvature: f64,
    /// Faults of IMU, balancer encoder, steering encoder, wheel encoder (the order of
    /// [`sensor_index`]).
    pub sensors: [SensorFaults; 4],
    /// Faults of each actuator, indexed by [`Actuator::index`].
    pub actuators: [ActuatorFaults; Actuator::COUNT],
}

/// Index of a sensor in [`Effects::sensors`].
pub fn sensor_index(s: Sensor) -> usize {
    match s {
        Sensor::Imu => 0,
        Sensor::BalancerEncoder => 1,
        Sensor::SteeringEncoder => 2,
        Sensor::WheelEncoder => 3,
    }
}

#[derive(Debug, Clone, Copy)]
struct ItemState {
    /// Time the item began (triggers fire once), s.
    started_s: Option<f64>,
    /// Wind gust (OU) state, N·m.
    gust: f64,
    /// Rough ground modes: (wavenumber 1/m, phase rad, amplitude m).
    modes: [(f64, f64, f64); GROUND_MODES],
}

impl ItemState {
    /// Start the item when its trigger fires (once); true while it lasts.
    fn active(&mut self, at: &Trigger, t: f64, s: f64, duration_s: f64) -> bool {
        if self.started_s.is_none() && triggered(at, t, s) {
            self.started_s = Some(t);
        }
        self.started_s.is_some_and(|t0| t < t0 + duration_s)
    }
}

/// A scenario being applied.
#[derive(Debug, Clone)]
pub struct ScenarioRun {
    items: Vec<ScenarioItem>,
    state: Vec<ItemState>,
    rng: ChaCha8Rng,
}

fn triggered(at: &Trigger, t: f64, s: f64) -> bool {
    match *at {
        Trigger::AtTime(t0) => t >= t0,
        Trigger::AtDistance(s0) => s >= s0,
    }
}

impl ScenarioRun {
    /// Prepare a scenario with the run's seed (rough ground profiles are drawn here).
    pub fn new(scenario: &Scenario, seed: u64) -> Self {
        let mut ground = ChaCha8Rng::seed_from_u64(seed);
        ground.set_stream(3);
        let state = scenario
            .items
            .iter()
            .map(|item| {
                let mut modes = [(0.0, 0.0, 0.0); GROUND_MODES];
                if let ScenarioItem::RoughGround {
                    amplitude_m,
                    wavelength_m,
                    ..
                } = item
                {
                    // Equal-energy modes: the RMS of a sum of N sinusoids of amplitude a is
                    // a sqrt(N / 2), so a = amplitude sqrt(2 / N).
                    let a = amplitude_m * (2.0 / GROUND_MODES as f64).sqrt();
                    for m in modes.iter_mut() {
                        let lambda = wavelength_m * (0.5 + 1.5 * ground.random::<f64>());
                        let phase = std::f64::consts::TAU * ground.random::<f64>();
                        *m = (std::f64::consts::TAU / lambda, phase, a);
                    }
                }
                ItemState {
                    started_s: None,
                    gust: 0.0,
                    modes,
                }
            })
            .collect();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(2);
        ScenarioRun {
            items: scenario.items.clone(),
            state,
            rng,
        }
    }

    /// The effects during the tick that starts at `t` (s) with the rear contact at
    /// distance `s` (m, travelled), lasting `dt`. Allocation-free.
    pub fn update(&mut self, t: f64, s: f64, dt: f64) -> Effects {
        let mut fx = Effects::default();
        let decay = (-dt / WIND_CORRELATION_S).exp();
        let kick = (1.0 - decay * decay).sqrt();
        for (item, st) in self.items.iter().zip(self.state.iter_mut()) {
            match item {
                ScenarioItem::Push {
                    at,
                    impulse_n_s,
                    height_m,
                } => {
                    if st.started_s.is_none() && triggered(at, t, s) {
                        st.started_s = Some(t);
                        fx.push_moment_n_m_s += impulse_n_s * height_m;
                    }
                }
                ScenarioItem::Wind {
                    mean_nm,
                    gust_std_nm,
                    from_s,
                    until_s,
                } => {
                    if t >= *from_s && t < *until_s {
                        let n: f64 = self.rng.sample(StandardNormal);
                        st.gust = st.gust * decay + gust_std_nm * kick * n;
                        fx.wind_nm += mean_nm + st.gust;
                    }
                }
                ScenarioItem::RoughGround {
                    from_m, until_m, ..
                } => {
                    if s >= *from_m && s < *until_m {
                        // y_g'' = -Σ a k² sin(k s + phase)
                        let mut c = 0.0;
                        for &(k, ph, a) in &st.modes {
                            c -= a * k * k * (k * s + ph).sin();
                        }
                        fx.ground_curvature += c;
                    }
                }
                ScenarioItem::Sensor {
                    sensor,
                    fault,
                    at,
                    duration_s,
                } => {
                    if st.active(at, t, s, *duration_s) {
                        let f = &mut fx.sensors[sensor_index(*sensor)];
                        match *fault {
                            SensorFault::Dropout => f.dropout = true,
                            SensorFault::Freeze => f.freeze = true,
                            SensorFault::Bias(b) => f.bias += b,
                            SensorFault::Noise(sd) => f.noise = f.noise.hypot(sd),
                        }
                    }
                }
                ScenarioItem::Actuator {
                    actuator,
                    fault,
                    at,
                    duration_s,
                } => {
                    if st.active(at, t, s, *duration_s) {
                        let f = &mut fx.actuators[actuator.index()];
                        match *fault {
                            ActuatorFault::Stuck => f.stuck = true,
                            ActuatorFault::Weak(k) => f.scale *= k,
                            ActuatorFault::Saturated(c) => f.cap = f.cap.min(c.abs()),
                            ActuatorFault::DriveFault => f.drive_fault = true,
                        }
                    }
                }
                // Bus and node faults act on the CAN bus, which the simulator has not:
                // the robot emulator applies them.
                ScenarioItem::BusFault { .. } | ScenarioItem::NodeFault { .. } => {}
            }
        }
        fx
    }
}
