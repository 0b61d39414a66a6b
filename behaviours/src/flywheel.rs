//! The flywheel balancer (thesis chapter 5, reconstructed; CONTROL-NOTES "Flywheel mode and
//! the switching law"): balancer mode, flywheel mode, and the switching law between them
//! through the linear motor.
//!
//! **Both modes use the same chain law** ([`crate::balance::chain_torque`]) on the case-1
//! model at the *measured* mass position: `h_b` and `I_b` follow the observation's `shift`
//! through [`BalancerGeometry`]. With the mass at the centre gravity no longer depends on
//! `beta` and the system is the reaction-wheel pendulum; `M11 alpha + M12 beta` (our `xi`) is then
//! a flat output of relative degree four and the chain law linearises it exactly.
//! - Balancer mode: the mass out, the chain target the static equilibrium of the roll
//!   set-point (as [`crate::balance::OutputZeroingBalance`]).
//! - Flywheel mode: the mass at the centre, roll target 0, the arm's target the nearest
//!   whole turn (so the arm is upright when the mass goes out again); the chain gains of the
//!   `flywheel` section, the position pole slow (the arm's final angle matters little).
//!   While the mass moves, the chain gains are blended by `λ^e`, `λ` the fraction of the
//!   way out and `e = gain_blend_exponent`. A linear blend (`e = 1`) let the switching law
//!   survive pushes only 1.47× the balancer mode's; keeping the balancer's gains for most
//!   of the travel (`e = 0.25`) gave 1.59× (13.5 against 8.5 N·s; `push_limit_search`).
//! - The switching law: the indicator `s = (chi - chi*) + p / (M11 omega0)`, `omega0 = sqrt(G_alpha / M11)`
//!   (about 4.1 rad/s, the falling pendulum's rate; CONTROL-NOTES suggested `alpha + alpha_dot / omega0`,
//!   which the balancer's own reaction swing trips: see [`FlywheelBalance::indicator`]),
//!   with hysteresis: to flywheel when `|s| > s_to_flywheel`, back to balancer once
//!   `|s| < s_to_balancer`, the arm within `arm_to_balancer` of a whole turn and slower
//!   than `arm_rate_to_balancer`, all for `dwell_s`.
//! - **The mass goes out slowly, in fast** ([`FlywheelGains::shift_out_rate_m_s`], 0.04 m/s:
//!   0.25 m in 6.25 s): the linear motor's target steps inwards at once (a push asks for the
//!   flywheel now) but ramps outwards. Stepped out, the mass reached a quarter of its travel
//!   in about 0.25 s, the roll it stirred tripped the indicator, and the hand-back chattered
//!   for minutes after 6 N·s pushes (`missions/rubble-crossing.ron` with 6 N·s, seeds 0–3,
//!   7, 42: braces of 88 s to over 270 s); ramped, every seed hands back within 20 s of
//!   the first push, and the region and push limits are unchanged (searches in
//!   `behaviours/tests/flywheel.rs`).
//!
//! **Bumpless hand-over.** The chain target `chi*` is recomputed every tick with the current
//! `h_b` (the integral `∫ M12/M11` depends on it), so neither a switch nor the mass's motion
//! makes the target jump; there is no integrator to re-initialise, and `reset` picks the
//! mode from the observation (the shift's position) so entering the behaviour mid-flight
//! does not move the mass needlessly.
//!
//! **Changed from the notes:** the smooth (logistic) law of the notes with the thesis'
//! gains `a1`, `a` is not used: its meaning is unconfirmed, and the hysteresis law with a
//! dwell is simpler to reason about and to test.

use crate::balance::{
    ChainCache, FrontalState, RollBiasObserver, chain_coefficients, chain_step, nearest_turn,
};
use crate::gains::{FlywheelGains, OutputZeroingGains};
use crate::model::{BalancerGeometry, DesignModel, DesignParams};
use draisine_engine::{Behaviour, Channels, Command, Observation, Reference};

/// Which mass position the behaviour asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShiftPolicy {
    /// Always balancer mode (mass out).
    Balancer,
    /// Always flywheel mode (mass at the centre).
    Flywheel,
    /// The switching law.
    Switching,
}

/// The current mode of the flywheel balancer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShiftMode {
    /// Mass out: the balancer shifts the centre of gravity.
    Balancer,
    /// Mass at the centre: a reaction wheel.
    Flywheel,
}

/// Frontal balance with the flywheel balancer (module docs). Drives `tau_b` and the
/// linear motor (`SHIFT`).
#[derive(Debug, Clone)]
pub struct FlywheelBalance {
    params: DesignParams,
    geometry: BalancerGeometry,
    k_balancer: [f64; 4],
    k_flywheel: [f64; 4],
    gains: FlywheelGains,
    lean_limit: f64,
    policy: ShiftPolicy,
    mode: ShiftMode,
    calm_s: f64,
    switches: u32,
    /// The linear motor's target as sent: towards the mode's at most
    /// `shift_out_rate_m_s` outwards, at once inwards, m.
    shift_cmd: f64,
    observer: RollBiasObserver,
    cache: ChainCache,
}

impl FlywheelBalance {
    /// Build from the nominal parameters, the balancer geometry and the two gain sections.
    pub fn new(
        params: DesignParams,
        geometry: BalancerGeometry,
        balancer: &OutputZeroingGains,
        flywheel: &FlywheelGains,
        policy: ShiftPolicy,
    ) -> FlywheelBalance {
        FlywheelBalance {
            params,
            geometry,
            k_balancer: chain_coefficients(balancer.omega, balancer.chi_pole_ratio),
            k_flywheel: chain_coefficients(flywheel.omega, flywheel.chi_pole_ratio),
            gains: *flywheel,
            lean_limit: (params.static_lean_limit() - balancer.lean_margin).max(0.0),
            policy,
            mode: match policy {
                ShiftPolicy::Flywheel => ShiftMode::Flywheel,
                _ => ShiftMode::Balancer,
            },
            calm_s: 0.0,
            switches: 0,
            shift_cmd: geometry.shift_out,
            observer: RollBiasObserver::new(balancer.bias_observer_omega, balancer.bias_limit),
            cache: ChainCache::new(&params, &geometry, geometry.shift_out),
        }
    }

    /// The current mode.
    pub fn mode(&self) -> ShiftMode {
        self.mode
    }

    /// Mode switches since the last reset.
    pub fn switches(&self) -> u32 {
        self.switches
    }

    /// The switching indicator `s = (chi - chi*) + p / (M11 omega0)`, rad: where the frame's
    /// unstable mode is heading. `chi_dot = p / M11` and `p_dot = G` do not see `tau_b`, so the
    /// balancer's own reaction swing does not trip the switch (an indicator on `alpha` did:
    /// the output-zeroing law swings the roll 3× the initial roll on purpose).
    pub fn indicator(&mut self, o: &Observation) -> f64 {
        let model = self.cache.model(&self.params, &self.geometry, o.shift);
        let omega0 = (model.gravity_gradient(0.0, 0.0).0 / model.m11(0.0)).sqrt();
        let alpha = o.alpha - self.observer.bias();
        let beta_up = nearest_turn(0.0, o.beta);
        let chi = model.chi(alpha, o.beta) - model.chi(0.0, beta_up);
        chi + model.momentum(o.beta, o.alpha_dot, o.beta_dot) / (model.m11(o.beta) * omega0)
    }

    fn switching_law(&mut self, o: &Observation, dt: f64) {
        let s = self.indicator(o).abs();
        match self.mode {
            ShiftMode::Balancer => {
                if s > self.gains.s_to_flywheel {
                    self.mode = ShiftMode::Flywheel;
                    self.calm_s = 0.0;
                    self.switches += 1;
                }
            }
            ShiftMode::Flywheel => {
                let arm = (o.beta - nearest_turn(0.0, o.beta)).abs();
                let calm = s < self.gains.s_to_balancer
                    && arm < self.gains.arm_to_balancer
                    && o.beta_dot.abs() < self.gains.arm_rate_to_balancer;
                self.calm_s = if calm { self.calm_s + dt } else { 0.0 };
                if self.calm_s >= self.gains.dwell_s {
                    self.mode = ShiftMode::Balancer;
                    self.switches += 1;
                }
            }
        }
    }
}

impl FlywheelBalance {
    /// The linear motor's target this tick: `target` at once when it is further in than
    /// the last one sent, else no more than `shift_out_rate_m_s * dt` further out.
    fn ramp_shift(&mut self, target: f64, dt: f64) -> f64 {
        let step = self.gains.shift_out_rate_m_s * dt;
        self.shift_cmd = if target <= self.shift_cmd {
            target
        } else {
            target.min(self.shift_cmd + step)
        };
        self.shift_cmd
    }
}

impl Behaviour for FlywheelBalance {
    fn name(&self) -> &str {
        match self.policy {
            ShiftPolicy::Balancer => "balancer_mode",
            ShiftPolicy::Flywheel => "flywheel_mode",
            ShiftPolicy::Switching => "flywheel_switching",
        }
    }
    fn drives(&self) -> Channels {
        Channels::TAU_B | Channels::SHIFT
    }
    fn reset(&mut self, o: &Observation) {
        let (h_b, i_b) = self.geometry.at(o.shift);
        self.observer
            .reset(&self.params.case1_at(h_b, i_b), &FrontalState::of(o));
        self.calm_s = 0.0;
        self.switches = 0;
        self.shift_cmd = o.shift;
        self.mode = match self.policy {
            ShiftPolicy::Balancer => ShiftMode::Balancer,
            ShiftPolicy::Flywheel => ShiftMode::Flywheel,
            // Keep the mass where it is: out (more than half way) means balancer mode.
            ShiftPolicy::Switching => {
                if self.geometry.fraction_out(o.shift) >= 0.5 {
                    ShiftMode::Balancer
                } else {
                    ShiftMode::Flywheel
                }
            }
        };
    }
    fn update(&mut self, o: &Observation, reference: &Reference, dt: f64) -> Command {
        if self.policy == ShiftPolicy::Switching {
            self.switching_law(o, dt);
        }
        let model = self.cache.model(&self.params, &self.geometry, o.shift);
        let x = self.observer.corrected(&FrontalState::of(o));
        let lambda = self.geometry.fraction_out(o.shift);
        let lambda_k = lambda.powf(self.gains.gain_blend_exponent);
        let mut k = [0.0; 4];
        for (i, ki) in k.iter_mut().enumerate() {
            *ki = self.k_flywheel[i] + lambda_k * (self.k_balancer[i] - self.k_flywheel[i]);
        }
        let (target_alpha, shift_target) = match self.mode {
            ShiftMode::Balancer => (reference.alpha_ref, self.geometry.shift_out),
            ShiftMode::Flywheel => (0.0, self.gains.shift_flywheel_m),
        };
        // While the mass is still (partly) out the static target holds; at the centre the
        // static limit is zero and the target is upright with the arm at a whole turn.
        let limit = self.lean_limit * lambda;
        let chi_star = self.cache.chi_star(target_alpha, limit, x.beta);
        let (tau_b, p, g) = chain_step(&model, &x, chi_star, &k);
        self.observer.fold(&model, p, g, dt);
        Command {
            tau_b,
            shift_target: self.ramp_shift(shift_target, dt),
            ..Command::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gains::GainTable;

    fn balance() -> FlywheelBalance {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../missions/robots/passol.ron");
        let robot = draisine_sim::robot::load_file(std::path::Path::new(path)).expect("robot");
        let g = GainTable::passol().expect("gains");
        let p = DesignParams::from_robot(&robot);
        let geo = BalancerGeometry::from_robot(&robot, &p);
        FlywheelBalance::new(
            p,
            geo,
            &g.output_zeroing,
            &g.flywheel,
            ShiftPolicy::Switching,
        )
    }

    #[test]
    fn the_mass_ramps_out_and_steps_in() {
        let mut b = balance();
        let rate = b.gains.shift_out_rate_m_s;
        assert!(rate > 0.0);
        let dt = 0.001;
        b.shift_cmd = 0.0;
        // Outwards: `rate * dt` a tick (0.04 m/s: 4e-5 m a tick) until the target.
        let first = b.ramp_shift(0.25, dt);
        assert!((first - rate * dt).abs() < 1e-15, "{first}");
        let mut last = first;
        let mut ticks: usize = 1;
        while last < 0.25 {
            last = b.ramp_shift(0.25, dt);
            ticks += 1;
            assert!(ticks < 1_000_000);
        }
        assert_eq!(last, 0.25);
        let expect = (0.25 / (rate * dt)).ceil() as usize;
        assert!(
            ticks.abs_diff(expect) <= 1,
            "{ticks} ticks, {expect} expected"
        );
        // Inwards: at once, from anywhere on the way out.
        b.shift_cmd = 0.1;
        assert_eq!(b.ramp_shift(0.0, dt), 0.0);
        // And the ramp restarts from there.
        assert!((b.ramp_shift(0.25, dt) - rate * dt).abs() < 1e-15);
    }
}
