//! A toy plant and a test registry for the engine's own tests.
//!
//! These exist to test the *engine's semantics* (guards, transitions, dwell, failsafes,
//! bumpless entry, clamping, determinism), not control: the plant is a point-mass
//! inverted pendulum on a kinematic unicycle, the behaviours simple PD laws on it. The
//! real plant is `draisine-sim`, the real behaviours `draisine-behaviours`.

#![allow(dead_code)]

use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};

use draisine_engine::behaviour::{Behaviour, BehaviourStatus, Channels, Reference};
use draisine_engine::limits::Limits;
use draisine_engine::mission::path::Path;
use draisine_engine::mission::spec::{BehaviourSpec, WheeliePhase};
use draisine_engine::plant::{Command, Observation, Plant, PlantConfig, PlantError};
use draisine_engine::registry::{BehaviourRegistry, BuildContext};

/// Pendulum height, m, and mass, kg (Keo-sized: m h ≈ 51.2 kg × 0.42 m of Table 2.1).
pub const H: f64 = 0.42;
/// Mass, kg.
pub const M: f64 = 51.2;
/// Roll inertia about the contact line, kg·m² (point mass: m h²).
pub const I: f64 = M * H * H;
/// Gravity, m/s².
pub const G: f64 = 9.81;

/// The toy plant: roll `I α̈ = m g h sin α + m v² σ h cos α − τ_b + push`, balancer
/// `β̈ = τ_b / 0.5`, speed `m v̇ = F_r` (the brake stops it at 3 m/s²), steering rate
/// `σ̇ = τ_σ`, unicycle kinematics, pitch rate `= τ_b2` (front wheel up when pitch > 0.02
/// rad), yaw rate `= τ_σ` while the front wheel is up. Explicit Euler at the tick.
#[derive(Debug, Clone, Default)]
pub struct ToyPlant {
    pub o: Observation,
    pub cmd: Command,
    /// Roll impulses to apply: (time, angular velocity change in rad/s).
    pub kicks: Vec<(f64, f64)>,
    /// Sensor age to report from this time on.
    pub stale_from: Option<f64>,
    /// The plant configurations the plant was told ([`Plant::enter_mode`]), with the time.
    pub entered: Vec<(f64, PlantConfig)>,
}

impl ToyPlant {
    pub fn new() -> Self {
        let mut p = ToyPlant::default();
        p.o.front_contact = true;
        p.o.shift = 0.22;
        p
    }
}

impl Plant for ToyPlant {
    fn observe(&mut self) -> Observation {
        let mut o = self.o;
        if let Some(t0) = self.stale_from
            && o.t_s >= t0
        {
            o.health.imu_age_s = o.t_s - t0;
        }
        o
    }
    fn enter_mode(&mut self, config: &PlantConfig) {
        self.entered.push((self.o.t_s, *config));
    }
    fn actuate(&mut self, c: &Command) {
        self.cmd = *c;
    }
    fn advance(&mut self, dt: f64) -> Result<(), PlantError> {
        let (o, c) = (&mut self.o, self.cmd);
        let acc = (M * G * H * o.alpha.sin() + M * o.v_r * o.v_r * o.sigma * H * o.alpha.cos()
            - c.tau_b)
            / I;
        o.alpha_dot += acc * dt;
        for (t, dw) in &self.kicks {
            if (o.t_s - t).abs() < dt / 2.0 {
                o.alpha_dot += dw;
            }
        }
        o.alpha += o.alpha_dot * dt;
        o.beta_dot += c.tau_b / 0.5 * dt;
        o.beta += o.beta_dot * dt;
        let mut dv = c.f_r / M * dt;
        if c.brake {
            dv = -o.v_r.signum() * (3.0 * dt).min(o.v_r.abs());
        }
        o.v_r += dv;
        if o.front_contact {
            o.sigma_dot = c.tau_sigma;
            o.sigma += o.sigma_dot * dt;
            o.theta += o.v_r * o.sigma * dt;
        } else {
            o.theta += c.tau_sigma * dt;
        }
        o.x += o.v_r * o.theta.cos() * dt;
        o.y += o.v_r * o.theta.sin() * dt;
        o.pitch_dot = c.tau_b2;
        o.pitch = (o.pitch + o.pitch_dot * dt).max(0.0);
        o.front_contact = o.pitch < 0.02;
        o.t_s += dt;
        if !o.alpha.is_finite() {
            return Err(PlantError::Diverged {
                t_s: o.t_s,
                reason: "roll is not finite".into(),
            });
        }
        Ok(())
    }
}

/// Balance torque for the toy plant: cancels gravity and the turn's centrifugal term and
/// places both roll poles at -4 rad/s.
fn balance(o: &Observation) -> f64 {
    let w = 4.0;
    M * G * H * o.alpha.sin()
        + M * o.v_r * o.v_r * o.sigma * H
        + I * (w * w * o.alpha + 2.0 * w * o.alpha_dot)
}

/// What one test behaviour does.
#[derive(Debug, Clone)]
pub enum Job {
    Stationary,
    Track {
        path: Arc<Path>,
        s: f64,
    },
    Stop,
    Wheelie {
        phase: WheeliePhase,
        angle: f64,
        sign: f64,
        turned: f64,
        speed: f64,
    },
}

/// One composite behaviour driving every channel.
#[derive(Debug, Clone)]
pub struct TestBehaviour {
    pub job: Job,
    pub status: BehaviourStatus,
    pub resets: u32,
    /// Raw commands are scaled by this (to provoke clamping in tests).
    pub gain: f64,
    /// Counts resets, shared with the test.
    pub reset_counter: Option<Arc<AtomicU32>>,
}

impl Behaviour for TestBehaviour {
    fn name(&self) -> &str {
        "test"
    }
    fn drives(&self) -> Channels {
        Channels::ALL
    }
    fn reset(&mut self, o: &Observation) {
        self.resets += 1;
        if let Some(c) = &self.reset_counter {
            c.fetch_add(1, Ordering::Relaxed);
        }
        self.status = BehaviourStatus::default();
        match &mut self.job {
            Job::Track { path, s } => {
                *s = path.project(o.x, o.y, 0.0, 1.0).0;
            }
            Job::Wheelie { turned, .. } => *turned = 0.0,
            _ => {}
        }
    }
    fn update(&mut self, o: &Observation, r: &Reference, dt: f64) -> Command {
        let mut c = Command {
            tau_b: balance(o),
            shift_target: 0.22,
            ..Command::default()
        };
        match &mut self.job {
            Job::Stationary => {
                c.f_r = -M * 2.0 * o.v_r;
            }
            Job::Stop => {
                c.f_r = -M * 2.0 * o.v_r;
                c.brake = o.v_r.abs() < 0.05;
                self.status.segment_done = o.v_r.abs() < 0.01;
            }
            Job::Track { path, s } => {
                let (sp, lat) = path.project(o.x, o.y, *s, 1.0);
                *s = sp;
                let p = path.at(sp);
                let len = path.length();
                let v_ref = if sp < len - 0.02 {
                    r.speed.max(0.05)
                } else {
                    0.0
                };
                c.f_r = M * 2.0 * (v_ref - o.v_r);
                let sigma_cmd = p.sigma - 0.5 * lat - 1.0 * (o.theta - p.theta);
                c.tau_sigma = 10.0 * (sigma_cmd - o.sigma);
                self.status = BehaviourStatus {
                    segment_done: sp >= len - 0.02,
                    progress_m: sp,
                    lateral_error_m: lat,
                    tracks_path: true,
                };
            }
            Job::Wheelie {
                phase,
                angle,
                sign,
                turned,
                speed,
            } => {
                c.f_r = M * 2.0 * (*speed - o.v_r);
                match phase {
                    WheeliePhase::Lift => c.tau_b2 = 0.5,
                    WheeliePhase::Turn => {
                        c.tau_sigma = *sign * 0.5;
                        *turned += 0.5 * dt;
                        self.status.segment_done = *turned >= *angle;
                    }
                    WheeliePhase::Land => c.tau_b2 = -0.5,
                }
            }
        }
        c.tau_b *= self.gain;
        c
    }
    fn status(&self) -> BehaviourStatus {
        self.status
    }
}

/// The test registry.
#[derive(Debug, Clone, Default)]
pub struct TestRegistry {
    /// Refuse specs of this kind (to test registry errors).
    pub refuse: Option<&'static str>,
    /// Scale of the balance torque (1 normally).
    pub gain: Option<f64>,
    /// Count the resets of every behaviour built.
    pub reset_counter: Option<Arc<AtomicU32>>,
}

impl BehaviourRegistry for TestRegistry {
    fn build(
        &self,
        spec: &BehaviourSpec,
        _ctx: &BuildContext<'_>,
    ) -> Result<Box<dyn Behaviour>, String> {
        if self.refuse == Some(spec.kind_name()) {
            return Err(format!("no {} behaviour here", spec.kind_name()));
        }
        let job = match spec {
            BehaviourSpec::Stationary { .. } => Job::Stationary,
            BehaviourSpec::Stop { .. } => Job::Stop,
            BehaviourSpec::Track { path, .. } => Job::Track {
                path: path.clone(),
                s: 0.0,
            },
            BehaviourSpec::Wheelie {
                phase,
                angle_rad,
                turn,
                speed_m_s,
                ..
            } => Job::Wheelie {
                phase: *phase,
                angle: *angle_rad,
                sign: turn.sign(),
                turned: 0.0,
                speed: *speed_m_s,
            },
        };
        Ok(Box::new(TestBehaviour {
            job,
            status: BehaviourStatus::default(),
            resets: 0,
            gain: self.gain.unwrap_or(1.0),
            reset_counter: self.reset_counter.clone(),
        }))
    }
}

/// Limits for the toy: generous torques so the PD laws are not clamped in normal runs.
pub fn toy_limits() -> Limits {
    Limits {
        max_tau_b_nm: 2000.0,
        max_tau_sigma: 50.0,
        max_f_r_n: 500.0,
        ..Limits::default()
    }
}

/// The path of the repository's `missions/` directory.
pub fn missions_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../missions")
}

/// Load, check and compile a mission given as text (robot file: passol), and build its
/// runtime with `registry` at 1 kHz.
pub fn runtime_for(text: &str, registry: &TestRegistry) -> draisine_engine::runtime::Runtime {
    use draisine_engine::mission::{check, parse};
    let path = missions_dir().join("inline-test.ron");
    let loaded = parse::load_str(&path, text).unwrap_or_else(|e| panic!("{e}"));
    let robot = parse::load_robot(&loaded, None, draisine_engine::robot::load_file)
        .unwrap_or_else(|e| panic!("{e}"));
    let limits = Limits::from_section(&robot.limits);
    let checked = check::check(&loaded, &limits, registry).unwrap_or_else(|e| panic!("{e}"));
    draisine_engine::runtime::Runtime::new(checked.automaton, registry, toy_limits(), 1e-3)
        .unwrap_or_else(|e| panic!("{e}"))
}

/// A mission around some steps, with the tilt failsafe.
pub fn mission(steps: &str, extra: &str) -> String {
    format!(
        r#"Mission(name: "t", robot: "robots/passol.ron",
    failsafes: [Failsafe(name: "tilt", when: "abs(roll) > 15 deg for 50 ms", then: SafeStop)],
    {extra}
    steps: [{steps}])"#
    )
}
