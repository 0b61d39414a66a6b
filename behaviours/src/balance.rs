//! Frontal balance with the balancer alone: the output-zeroing controller and the LQR
//! baseline.
//!
//! ## Output zeroing (reconstructed; CONTROL-NOTES "Frontal balance by output zeroing")
//! The thesis' chapter 3 is missing; the abstracts say an output-zeroing controller on the
//! balancer keeps the bicycle up at zero speed. This is the reconstruction in
//! Olfati-Saber's normal form for systems with a kinetic symmetry (TAC 2002):
//! case 1, (2.30), has the momentum `p = M11 alpha_dot + M12 beta_dot` with `p_dot = G(alpha, beta)`
//! and the position `chi = alpha + ∫_0^beta M12/M11` with `chi_dot = p / M11`. With
//! `xi = M11 (chi - chi*)`, the coordinates `(xi, p, p_dot = G, p_ddot = G_dot)` form a chain of
//! integrators (exactly, up to the slow `M11_dot (chi - chi*)` term), and `tau_b` enters
//! its last link: `p_dddot = a(x) + b(beta) tau_b` with
//! `a = G_alpha alpha_ddot0 + G_beta beta_ddot0 - G alpha_dot² - g m_b h_b sin(alpha + beta) (2 alpha_dot beta_dot + beta_dot²)`
//! (`alpha_ddot0`, `beta_ddot0`: accelerations of (2.30) at `tau_b = 0`) and
//! `b = (G_beta M11 - G_alpha M12) / det M`. The law is `tau_b = (v - a) / b` with the linear
//! chain input `v = -k3 p_ddot - k2 p_dot - k1 p - k0 xi`, the poles at
//! `(s + ω)³ (s + r ω)` (`omega`, `chi_pole_ratio` of the gain table). Driving the output
//! `y = p_ddot + c2 p_dot + c1 p + c0 xi` to zero is the same law with one pole chosen by `y`'s
//! own rate; placing all four is the variant used here. `b(beta)` is about −40 (N·m/s³ of
//! `p_dddot` per N·m of `tau_b`) at upright for Table 2.1 and does not cross zero near upright;
//! a guard keeps it at least 1 % of its upright value from zero.
//!
//! On the simulator it settles a little slower than the LQR with half its peak torque, with
//! the reaction swing CONTROL-NOTES expects, and recovers from far larger rolls: the LQR
//! saturates (`behaviours/tests/standstill.rs`; figures in `docs/measurements.md`).
//!
//! **Internal equilibrium angle.** A roll set-point `alpha_ref` (a held lean) is reached at
//! the static equilibrium `G(alpha_ref, beta_ref) = 0`, i.e.
//! `sin(alpha_ref + beta_ref) = -(m h + m_b l) sin(alpha_ref) / (m_b h_b)`; the chain target is
//! `chi* = chi(alpha_ref, beta_ref)`. The set-point is clamped inside the static limit
//! `asin(m_b h_b / (m h + m_b l))` (4.6°) less a margin: no balancer can hold more.
//! `beta_ref` is taken in the whole turn nearest the arm's angle, so an arm that has turned
//! over is not unwound.
//!
//! **Roll-bias observer.** The IMU's roll angle has a bias the estimator cannot see (0.1°
//! in the robot file). The chain law is sensitive to it: `xi` carries the only position
//! information and its gain `k0` is the smallest, so a roll offset `δ` moves the law's
//! equilibrium by about `k2 G_alpha δ / (k0 M11)` along the manifold `G = 0`; on the plant
//! (true state plus 0.1°) the robot settled at 1.2° of roll with the arm at −17°. Physics
//! gives the fix: `p_dot = G` holds exactly, and `p` comes from the rates alone (unbiased once
//! the estimator has removed the gyro bias), so a constant error in the `G` computed from
//! the biased roll is observable. A two-state observer
//! `p_hat_dot = G(alpha - δ_hat, beta) + L1 (p - p_hat)`, `δ_hat_dot = -L2 (p - p_hat)`, with
//! `s² + L1 s + G_alpha L2 = (s + ω_o)²`, estimates `δ`; the law then uses `alpha - δ_hat`.
//!
//! **What was changed from the notes, and why.** The chain target is recomputed every tick
//! from the current `h_b` (the flywheel balancer's linear motor moves it): `chi` depends on
//! `h_b`, so a target kept from another `h_b` would ask for a different equilibrium.
//! There is no integrator in the law, so `reset` has nothing to wind: the torque is a
//! continuous function of the observation and the set-point (bumpless from any state).
//!
//! ## LQR baseline
//! `tau_b = tau_e - K (x - x_e)` with `K` from the Riccati equation of (2.41) with the
//! gain table's weights (solved once at construction), `x = [alpha, beta, alpha_dot, beta_dot]`,
//! `x_e` the same static equilibrium as above and `tau_e = -m_b h_b g sin(alpha_ref + beta_ref)`
//! its holding torque.

use crate::gains::{LqrGains, OutputZeroingGains};
use crate::lqr::{LqrError, lqr};
use crate::model::{BalancerGeometry, Case1, DesignModel, DesignParams};
use draisine_engine::{Behaviour, Channels, Command, Observation, Reference};
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;

/// Coefficients `[k0, k1, k2, k3]` of `(s + ω)³ (s + r ω)`.
pub fn chain_coefficients(omega: f64, ratio: f64) -> [f64; 4] {
    let w = omega;
    let r = ratio;
    [
        r * w.powi(4),
        (1.0 + 3.0 * r) * w.powi(3),
        (3.0 + 3.0 * r) * w * w,
        (3.0 + r) * w,
    ]
}

/// The frontal state the balance laws use: `[alpha, beta, alpha_dot, beta_dot]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrontalState {
    /// Roll, rad.
    pub alpha: f64,
    /// Balancer angle relative to the frame, rad.
    pub beta: f64,
    /// Roll rate, rad/s.
    pub alpha_dot: f64,
    /// Balancer rate, rad/s.
    pub beta_dot: f64,
}

impl FrontalState {
    /// From an observation.
    pub fn of(o: &Observation) -> FrontalState {
        FrontalState {
            alpha: o.alpha,
            beta: o.beta,
            alpha_dot: o.alpha_dot,
            beta_dot: o.beta_dot,
        }
    }
}

/// The balancer angle equivalent to `beta_ref` in the whole turn nearest `beta`.
#[inline]
pub fn nearest_turn(beta_ref: f64, beta: f64) -> f64 {
    beta_ref + 2.0 * PI * ((beta - beta_ref) / (2.0 * PI)).round()
}

/// The static equilibrium `(alpha_ref, beta_ref)` for a requested roll, clamped to what the
/// balancer can hold (`limit` is the static lean limit less the margin).
#[inline]
pub fn static_target(model: &Case1, alpha_ref: f64, limit: f64, beta: f64) -> (f64, f64) {
    let alpha_r = alpha_ref.clamp(-limit, limit);
    let beta_r = model.static_beta(alpha_r).unwrap_or(0.0);
    (alpha_r, nearest_turn(beta_r, beta))
}

/// The chain law: the balancer torque that makes `p_dddot = v(x)`, for the target
/// `chi_star`, with chain coefficients `k = [k0, k1, k2, k3]`.
#[inline]
pub fn chain_torque(model: &Case1, x: &FrontalState, chi_star: f64, k: &[f64; 4]) -> f64 {
    chain_step(model, x, chi_star, k).0
}

/// The chain law with the momentum `p` and gravity term `G` it computed on the way
/// (`(tau_b, p, G)`), each sine and cosine taken once.
#[inline]
pub fn chain_step(model: &Case1, x: &FrontalState, chi_star: f64, k: &[f64; 4]) -> (f64, f64, f64) {
    let FrontalState {
        alpha,
        beta,
        alpha_dot,
        beta_dot,
    } = *x;
    let (sa, ca) = alpha.sin_cos();
    let (sb, cb) = beta.sin_cos();
    let (sab, cab) = (alpha + beta).sin_cos();
    let t = model.terms(sa, ca, sb, cb, sab, cab);
    let det = t.m11 * t.m22 - t.m12 * t.m12;
    let p = t.m11 * alpha_dot + t.m12 * beta_dot;
    let g_dot = t.g_a * alpha_dot + t.g_b * beta_dot;
    let xi = t.m11 * (model.chi_trig(alpha, beta, sb, cb) - chi_star);
    // (2.30) at tau_b = 0.
    let k1 = t.g + t.mbhbl * beta_dot * (2.0 * alpha_dot + beta_dot) * sb;
    let k2 = t.k2_gravity - t.mbhbl * alpha_dot * alpha_dot * sb;
    let add0 = (t.m22 * k1 - t.m12 * k2) / det;
    let bdd0 = (t.m11 * k2 - t.m12 * k1) / det;
    let a = t.g_a * add0 + t.g_b * bdd0 - t.g * alpha_dot * alpha_dot
        + t.g_ab * (2.0 * alpha_dot * beta_dot + beta_dot * beta_dot);
    let b = (t.g_b * t.m11 - t.g_a * t.m12) / det;
    let v = -k[3] * g_dot - k[2] * t.g - k[1] * p - k[0] * xi;
    // b < 0 near upright; keep it at least 1 % of its upright value from zero.
    let b_min = (0.01 * model.upright_b()).abs();
    let b = if b.abs() < b_min { -b_min } else { b };
    ((v - a) / b, p, t.g)
}

/// What the chain law needs that changes only when the balancer mass moves or the roll
/// set-point changes: the case-1 model at the current shift and the chain target. Keeps
/// `update` to one evaluation of the trigonometry per tick.
#[derive(Debug, Clone, Copy)]
pub struct ChainCache {
    shift: f64,
    model: Case1,
    key: (f64, f64),
    alpha_r: f64,
    beta_r: f64,
    chi0: f64,
}

impl ChainCache {
    /// A cache for `params` and `geometry`, filled at `shift`.
    pub fn new(params: &DesignParams, geometry: &BalancerGeometry, shift: f64) -> ChainCache {
        let (h_b, i_b) = geometry.at(shift);
        let model = params.case1_at(h_b, i_b);
        ChainCache {
            shift,
            model,
            key: (f64::NAN, f64::NAN),
            alpha_r: 0.0,
            beta_r: 0.0,
            chi0: 0.0,
        }
    }

    /// The model at `shift` (rebuilt only when the shift changed).
    #[inline]
    pub fn model(
        &mut self,
        params: &DesignParams,
        geometry: &BalancerGeometry,
        shift: f64,
    ) -> Case1 {
        if shift != self.shift {
            let (h_b, i_b) = geometry.at(shift);
            self.model = params.case1_at(h_b, i_b);
            self.shift = shift;
            self.key = (f64::NAN, f64::NAN);
        }
        self.model
    }

    /// `chi*` of the static target of `alpha_ref` (clamped to `limit`) in the arm's
    /// nearest whole turn (as [`static_target`] and [`Case1::chi`]).
    #[inline]
    pub fn chi_star(&mut self, alpha_ref: f64, limit: f64, beta: f64) -> f64 {
        if (alpha_ref, limit) != self.key {
            let (a, b) = static_target(&self.model, alpha_ref, limit, 0.0);
            self.alpha_r = a;
            self.beta_r = b;
            self.chi0 = self.model.chi(a, b);
            self.key = (alpha_ref, limit);
        }
        let turns = ((beta - self.beta_r) / (2.0 * PI)).round();
        self.chi0 + turns * self.model.chi_per_turn()
    }
}

/// The roll-bias observer of the module docs: estimates a constant offset of the
/// observed roll from `p_dot = G`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RollBiasObserver {
    omega: f64,
    limit: f64,
    p_hat: f64,
    bias: f64,
}

impl RollBiasObserver {
    /// An observer with both poles at `-omega` (rad/s), its estimate clamped to `±limit` rad.
    pub fn new(omega: f64, limit: f64) -> RollBiasObserver {
        RollBiasObserver {
            omega,
            limit,
            p_hat: 0.0,
            bias: 0.0,
        }
    }

    /// Restart from the current momentum (the bias estimate is kept: it is the sensor's).
    pub fn reset(&mut self, model: &Case1, x: &FrontalState) {
        self.p_hat = model.momentum(x.beta, x.alpha_dot, x.beta_dot);
    }

    /// The current estimate of the roll offset, rad.
    pub fn bias(&self) -> f64 {
        self.bias
    }

    /// The observed state with the current bias estimate removed from the roll.
    #[inline]
    pub fn corrected(&self, x: &FrontalState) -> FrontalState {
        FrontalState {
            alpha: x.alpha - self.bias,
            ..*x
        }
    }

    /// Fold in the momentum `p` and the gravity term `g` computed at the corrected roll.
    #[inline]
    pub fn fold(&mut self, model: &Case1, p: f64, g: f64, dt: f64) {
        if self.omega <= 0.0 {
            return;
        }
        let e = p - self.p_hat;
        let g_alpha = model.upright_g_alpha().max(1e-9);
        self.p_hat += dt * (g + 2.0 * self.omega * e);
        self.bias =
            (self.bias - dt * self.omega * self.omega / g_alpha * e).clamp(-self.limit, self.limit);
    }

    /// Fold in one observation (`x` as observed), `dt` after the last; returns the state
    /// with the roll corrected.
    #[inline]
    pub fn correct(&mut self, model: &Case1, x: &FrontalState, dt: f64) -> FrontalState {
        if self.omega <= 0.0 {
            return *x;
        }
        let corrected = FrontalState {
            alpha: x.alpha - self.bias,
            ..*x
        };
        let p = model.momentum(x.beta, x.alpha_dot, x.beta_dot);
        let e = p - self.p_hat;
        let g_alpha = model.gravity_gradient(0.0, 0.0).0.max(1e-9);
        self.p_hat += dt * (model.gravity(corrected.alpha, x.beta) + 2.0 * self.omega * e);
        self.bias =
            (self.bias - dt * self.omega * self.omega / g_alpha * e).clamp(-self.limit, self.limit);
        corrected
    }
}

/// Output-zeroing frontal balance with the balancer (module docs). Drives `tau_b` only.
#[derive(Debug, Clone)]
pub struct OutputZeroingBalance {
    params: DesignParams,
    geometry: BalancerGeometry,
    k: [f64; 4],
    lean_limit: f64,
    chi_star: f64,
    observer: RollBiasObserver,
    cache: ChainCache,
}

impl OutputZeroingBalance {
    /// Build from the nominal parameters and the gain table's section, for a balancer
    /// whose mass does not move.
    pub fn new(params: DesignParams, gains: &OutputZeroingGains) -> OutputZeroingBalance {
        OutputZeroingBalance::with_geometry(params, BalancerGeometry::fixed(&params), gains)
    }

    /// Build for a balancer whose `h_b`, `I_b` follow the observed shift (the flywheel
    /// balancer held in balancer mode by another behaviour or the mission).
    pub fn with_geometry(
        params: DesignParams,
        geometry: BalancerGeometry,
        gains: &OutputZeroingGains,
    ) -> OutputZeroingBalance {
        OutputZeroingBalance {
            params,
            geometry,
            k: chain_coefficients(gains.omega, gains.chi_pole_ratio),
            lean_limit: (params.static_lean_limit() - gains.lean_margin).max(0.0),
            chi_star: 0.0,
            observer: RollBiasObserver::new(gains.bias_observer_omega, gains.bias_limit),
            cache: ChainCache::new(&params, &geometry, geometry.shift_out),
        }
    }

    /// The chain target of the last update (`chi*`), rad.
    pub fn chi_star(&self) -> f64 {
        self.chi_star
    }

    /// The roll-bias estimate, rad (module docs).
    pub fn roll_bias(&self) -> f64 {
        self.observer.bias()
    }

    /// The torque law for one observation and roll set-point, `dt` after the last.
    pub fn torque(&mut self, o: &Observation, alpha_ref: f64, dt: f64) -> f64 {
        let model = self.cache.model(&self.params, &self.geometry, o.shift);
        let x = self.observer.corrected(&FrontalState::of(o));
        self.chi_star = self.cache.chi_star(alpha_ref, self.lean_limit, x.beta);
        let (tau, p, g) = chain_step(&model, &x, self.chi_star, &self.k);
        self.observer.fold(&model, p, g, dt);
        tau
    }
}

impl Behaviour for OutputZeroingBalance {
    fn name(&self) -> &str {
        "balance"
    }
    fn drives(&self) -> Channels {
        Channels::TAU_B
    }
    fn reset(&mut self, o: &Observation) {
        // The law is a function of the state: only the observer's momentum restarts.
        let (h_b, i_b) = self.geometry.at(o.shift);
        self.observer
            .reset(&self.params.case1_at(h_b, i_b), &FrontalState::of(o));
    }
    fn update(&mut self, observation: &Observation, reference: &Reference, dt: f64) -> Command {
        Command {
            tau_b: self.torque(observation, reference.alpha_ref, dt),
            ..Command::default()
        }
    }
}

/// LQR frontal balance on (2.41) (module docs). Drives `tau_b` only.
#[derive(Debug, Clone)]
pub struct LqrBalance {
    params: DesignParams,
    model: Case1,
    k: [f64; 4],
    lean_limit: f64,
    observer: RollBiasObserver,
    hold_shift: Option<f64>,
}

impl LqrBalance {
    /// Also drive the linear motor, holding the balancer mass at `shift` (m): the LQR is
    /// designed with the mass out, and the engine's runtime sends 0 (the centre) on a
    /// channel no behaviour drives.
    pub fn holding_shift(mut self, shift: f64) -> LqrBalance {
        self.hold_shift = Some(shift);
        self
    }

    /// Build: solves the Riccati equation of (2.41) with the table's weights. The roll-bias
    /// observer of the output-zeroing section is used too, so the comparison is fair.
    pub fn new(
        params: DesignParams,
        gains: &LqrGains,
        observer: &OutputZeroingGains,
    ) -> Result<LqrBalance, LqrError> {
        let model = params.case1();
        let (a4, b4) = model.linear_upright();
        let a = DMatrix::from_fn(4, 4, |i, j| a4[i][j]);
        let b = DMatrix::from_fn(4, 1, |i, _| b4[i]);
        let q = DMatrix::from_diagonal(&DVector::from_column_slice(&gains.q));
        let r = DMatrix::from_element(1, 1, gains.r);
        let k = lqr(&a, &b, &q, &r)?;
        Ok(LqrBalance {
            params,
            model,
            k: [k[(0, 0)], k[(0, 1)], k[(0, 2)], k[(0, 3)]],
            lean_limit: params.static_lean_limit(),
            observer: RollBiasObserver::new(observer.bias_observer_omega, observer.bias_limit),
            hold_shift: None,
        })
    }

    /// The gain row `K` (`tau_b = -K x`).
    pub fn gain(&self) -> [f64; 4] {
        self.k
    }
}

impl Behaviour for LqrBalance {
    fn name(&self) -> &str {
        "balance_lqr"
    }
    fn drives(&self) -> Channels {
        match self.hold_shift {
            Some(_) => Channels::TAU_B | Channels::SHIFT,
            None => Channels::TAU_B,
        }
    }
    fn reset(&mut self, o: &Observation) {
        self.observer.reset(&self.model, &FrontalState::of(o));
    }
    fn update(&mut self, o: &Observation, reference: &Reference, dt: f64) -> Command {
        let x = self.observer.correct(&self.model, &FrontalState::of(o), dt);
        let (alpha_r, beta_r) =
            static_target(&self.model, reference.alpha_ref, self.lean_limit, x.beta);
        let tau_e = -self.params.m_b * self.params.h_b * self.params.g * (alpha_r + beta_r).sin();
        let e = [x.alpha - alpha_r, x.beta - beta_r, x.alpha_dot, x.beta_dot];
        let tau = tau_e - (0..4).map(|i| self.k[i] * e[i]).sum::<f64>();
        Command {
            tau_b: tau,
            shift_target: self.hold_shift.unwrap_or(0.0),
            ..Command::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gains::GainTable;

    /// RK4 of the controller's own case-1 model, 1 kHz, zero-order-hold torque limited to
    /// `tau_max`; returns (max |alpha| after t_settle, max |tau|, final state, settle time).
    pub(crate) fn run_own_model(
        behaviour: &mut dyn Behaviour,
        alpha0: f64,
        tau_max: f64,
        seconds: f64,
    ) -> (Vec<(f64, FrontalState, f64)>, bool) {
        let p = DesignParams::thesis();
        let model = p.case1();
        let mut x = [alpha0, 0.0, 0.0, 0.0];
        let dt = 1e-3;
        let mut obs = Observation {
            shift: p.h_b,
            ..Observation::default()
        };
        let mut out = Vec::new();
        let f = |x: &[f64; 4], tau: f64| {
            let (a, b) = model.accel(x[0], x[1], x[2], x[3], tau);
            [x[2], x[3], a, b]
        };
        obs.alpha = x[0];
        behaviour.reset(&obs);
        let n = (seconds / dt) as usize;
        for i in 0..n {
            obs.t_s = i as f64 * dt;
            obs.alpha = x[0];
            obs.beta = x[1];
            obs.alpha_dot = x[2];
            obs.beta_dot = x[3];
            let cmd = behaviour.update(&obs, &Reference::default(), dt);
            let tau = cmd.tau_b.clamp(-tau_max, tau_max);
            out.push((obs.t_s, FrontalState::of(&obs), tau));
            let k1 = f(&x, tau);
            let add = |x: &[f64; 4], k: &[f64; 4], h: f64| {
                [
                    x[0] + h * k[0],
                    x[1] + h * k[1],
                    x[2] + h * k[2],
                    x[3] + h * k[3],
                ]
            };
            let k2 = f(&add(&x, &k1, dt / 2.0), tau);
            let k3 = f(&add(&x, &k2, dt / 2.0), tau);
            let k4 = f(&add(&x, &k3, dt), tau);
            for j in 0..4 {
                x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
            }
            if x[0].abs() > 1.2 {
                return (out, false);
            }
        }
        (out, true)
    }

    #[test]
    fn output_zeroing_balances_own_model() {
        let g = GainTable::passol().expect("table");
        let mut c = OutputZeroingBalance::new(DesignParams::thesis(), &g.output_zeroing);
        let (trace, ok) = run_own_model(&mut c, 1f64.to_radians(), 1e9, 6.0);
        assert!(ok);
        let peak_tau = trace.iter().map(|r| r.2.abs()).fold(0.0, f64::max);
        let peak_alpha = trace.iter().map(|r| r.1.alpha.abs()).fold(0.0, f64::max);
        let peak_beta = trace.iter().map(|r| r.1.beta.abs()).fold(0.0, f64::max);
        let settle = trace
            .iter()
            .rev()
            .find(|r| r.1.alpha.abs() > 0.2f64.to_radians())
            .map(|r| r.0)
            .unwrap_or(0.0);
        eprintln!(
            "own model 1°: peak tau {peak_tau:.2} N·m, peak alpha {:.2}°, peak beta {:.2}°, settle {settle:.2} s",
            peak_alpha.to_degrees(),
            peak_beta.to_degrees()
        );
        let last = trace.last().expect("trace").1;
        assert!(
            last.alpha.abs() < 1e-3 && last.beta.abs() < 1e-2,
            "{last:?}"
        );
    }

    #[test]
    fn lqr_balances_own_model() {
        let g = GainTable::passol().expect("table");
        let mut c =
            LqrBalance::new(DesignParams::thesis(), &g.lqr, &g.output_zeroing).expect("lqr");
        eprintln!("K = {:?}", c.gain());
        let (trace, ok) = run_own_model(&mut c, 1f64.to_radians(), 1e9, 6.0);
        assert!(ok);
        let peak_tau = trace.iter().map(|r| r.2.abs()).fold(0.0, f64::max);
        let settle = trace
            .iter()
            .rev()
            .find(|r| r.1.alpha.abs() > 0.2f64.to_radians())
            .map(|r| r.0)
            .unwrap_or(0.0);
        eprintln!("lqr 1°: peak tau {peak_tau:.2}, settle {settle:.2}");
        let last = trace.last().expect("trace").1;
        assert!(last.alpha.abs() < 1e-3, "{last:?}");
    }
}
