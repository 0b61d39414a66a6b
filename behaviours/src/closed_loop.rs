//! Closed-loop runs of a behaviour on the simulator: the harness of the behaviours' tests,
//! searches and benches (region of attraction, push limits, tracking errors).
//!
//! A run ticks like the engine's runtime at the robot's control rate: observe (through the
//! estimator, or the true state), update the behaviour, clamp to the robot's limits,
//! actuate, advance. It records the *true* state and the applied command of every tick.

use crate::estimator::StateEstimator;
use crate::gains::GainTable;
use draisine_engine::behaviour::merge_channels;
use draisine_engine::scenario::Scenario;
use draisine_engine::{Behaviour, Command, Observation, Plant, PlantError, Reference};
use draisine_sim::full::ix;
use draisine_sim::robot::Robot;
use draisine_sim::{Configuration, ObservationSource, SimOptions, SimPlant};

/// One recorded tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// The true state after the tick's command was chosen (the plant's truth).
    pub truth: Observation,
    /// What the behaviour observed.
    pub observed: Observation,
    /// The command the actuators delivered (after limits).
    pub applied: Command,
}

/// The record of a run.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Every tick.
    pub samples: Vec<Sample>,
    /// The plant diverged (or the roll passed the fall limit) at this time, s.
    pub fell_at_s: Option<f64>,
}

/// How a run starts and what it sees.
#[derive(Debug, Clone)]
pub struct RunSetup {
    /// The model to integrate.
    pub configuration: Configuration,
    /// Initial state (full-model layout, `draisine_sim::full::ix`).
    pub x0: [f64; 10],
    /// Initial linear motor position, m (the robot's "out" position for balancer mode).
    pub shift0: f64,
    /// Observe through the estimator (IMU noise, bias, quantisation) or the true state.
    pub use_estimator: bool,
    /// Seed of the sensors and disturbances.
    pub seed: u64,
    /// Disturbances and faults.
    pub scenario: Scenario,
    /// Duration, s.
    pub seconds: f64,
    /// A roll beyond this counts as a fall and ends the run, rad.
    pub fall_alpha: f64,
}

impl RunSetup {
    /// Standing still, balancer mode, estimator on, from roll `alpha0`.
    pub fn standstill(robot: &Robot, alpha0: f64, seconds: f64) -> RunSetup {
        let mut x0 = [0.0; 10];
        x0[ix::ALPHA] = alpha0;
        RunSetup {
            configuration: Configuration::BalancerOnly,
            x0,
            shift0: robot.flywheel.shift_out_m,
            use_estimator: true,
            seed: 1,
            scenario: Scenario::default(),
            seconds,
            fall_alpha: 60f64.to_radians(),
        }
    }
}

/// Clamp a command to the robot's limits (what the engine's runtime does in one place).
pub fn clamp_to_limits(robot: &Robot, c: &Command) -> Command {
    let l = &robot.limits;
    Command {
        tau_b: c.tau_b.clamp(-l.tau_b_max, l.tau_b_max),
        tau_sigma: c.tau_sigma.clamp(-l.tau_sigma_max, l.tau_sigma_max),
        f_r: c.f_r.clamp(-l.f_r_max, l.f_r_max),
        tau_b2: c.tau_b2,
        shift_target: c.shift_target.clamp(l.shift_min, l.shift_max),
        brake: c.brake,
    }
}

/// Run `behaviour` on a simulator of `robot` (the plant may have other parameters than
/// the controller: pass the plant's robot here). `reference` gives the set-points per tick.
pub fn run(
    plant_robot: &Robot,
    gains: &GainTable,
    setup: &RunSetup,
    behaviour: &mut dyn Behaviour,
    reference: &mut dyn FnMut(f64, &Observation) -> Reference,
) -> Result<Trace, PlantError> {
    let source = if setup.use_estimator {
        ObservationSource::Estimator(Box::new(StateEstimator::new(
            plant_robot.params.b.value,
            &gains.estimator,
        )))
    } else {
        ObservationSource::PerfectState
    };
    let options = SimOptions {
        seed: setup.seed,
        max_substep_s: 1e-3,
        configuration: setup.configuration,
        ..SimOptions::default()
    };
    let mut plant = SimPlant::new(plant_robot, &setup.scenario, options, source);
    plant.set_state(setup.x0, setup.shift0);
    let dt = 1.0 / plant_robot.control_rate_hz;
    let n = (setup.seconds / dt).round() as usize;
    let mut trace = Trace {
        samples: Vec::with_capacity(n),
        fell_at_s: None,
    };
    let first = plant.observe();
    behaviour.reset(&first);
    for _ in 0..n {
        let o = plant.observe();
        let r = reference(o.t_s, &o);
        // Channels the behaviour does not drive keep their idle value; the linear motor's
        // idle position is "out" (balancer mode), not the zero of Command::default().
        let mut c = Command {
            shift_target: plant_robot.flywheel.shift_out_m,
            ..Command::default()
        };
        merge_channels(&mut c, &behaviour.update(&o, &r, dt), behaviour.drives());
        let c = clamp_to_limits(plant_robot, &c);
        plant.actuate(&c);
        let truth_before = plant.truth();
        if let Err(e) = plant.advance(dt) {
            trace.fell_at_s = Some(truth_before.t_s);
            let _ = e;
            break;
        }
        trace.samples.push(Sample {
            truth: truth_before,
            observed: o,
            applied: *plant.applied(),
        });
        if truth_before.alpha.abs() > setup.fall_alpha {
            trace.fell_at_s = Some(truth_before.t_s);
            break;
        }
    }
    Ok(trace)
}

impl Trace {
    /// The run ended upright (no fall).
    pub fn upright(&self) -> bool {
        self.fell_at_s.is_none()
    }

    /// Largest |f(sample)| over samples with `t >= from_s`.
    pub fn peak(&self, from_s: f64, f: impl Fn(&Sample) -> f64) -> f64 {
        self.samples
            .iter()
            .filter(|s| s.truth.t_s >= from_s)
            .map(|s| f(s).abs())
            .fold(0.0, f64::max)
    }

    /// The last time |f| exceeded `band` (0 if never): the settling time into the band.
    pub fn settle_time(&self, band: f64, f: impl Fn(&Sample) -> f64) -> f64 {
        self.samples
            .iter()
            .rev()
            .find(|s| f(s).abs() > band)
            .map_or(0.0, |s| s.truth.t_s)
    }

    /// Root mean square of f over samples with `t >= from_s`.
    pub fn rms(&self, from_s: f64, f: impl Fn(&Sample) -> f64) -> f64 {
        let (sum, n) = self
            .samples
            .iter()
            .filter(|s| s.truth.t_s >= from_s)
            .fold((0.0, 0usize), |(a, n), s| (a + f(s).powi(2), n + 1));
        if n == 0 { 0.0 } else { (sum / n as f64).sqrt() }
    }

    /// The final true state.
    pub fn last(&self) -> Option<&Observation> {
        self.samples.last().map(|s| &s.truth)
    }
}

/// Whether `behaviour` recovers from roll `alpha0` at rest: upright after `seconds` with
/// |alpha| below `band` at the end.
pub fn recovers(
    plant_robot: &Robot,
    gains: &GainTable,
    setup: &RunSetup,
    behaviour: &mut dyn Behaviour,
    band: f64,
) -> bool {
    match run(plant_robot, gains, setup, behaviour, &mut |_, _| {
        Reference::default()
    }) {
        Ok(trace) => trace.upright() && trace.last().is_some_and(|o| o.alpha.abs() < band),
        Err(_) => false,
    }
}

/// Largest initial roll (searched upward in steps of `step` rad from `start`) from which
/// `make()` recovers; returns the last angle that recovered.
pub fn region_of_attraction(
    plant_robot: &Robot,
    gains: &GainTable,
    base: &RunSetup,
    make: &mut dyn FnMut() -> Box<dyn Behaviour>,
    start: f64,
    step: f64,
    max: f64,
) -> f64 {
    let mut last_ok = 0.0;
    let mut a = start;
    while a <= max + 1e-12 {
        let mut setup = base.clone();
        setup.x0[ix::ALPHA] = a;
        let mut b = make();
        if !recovers(plant_robot, gains, &setup, b.as_mut(), 1f64.to_radians()) {
            break;
        }
        last_ok = a;
        a += step;
    }
    last_ok
}
