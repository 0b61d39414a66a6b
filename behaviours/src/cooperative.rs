//! Cooperative balance with the steering and the balancer, weighted by γ (thesis chapter 4,
//! reconstructed; CONTROL-NOTES "Steering and balancer together").
//!
//! **The law.** A gain-scheduled LQR on the constant-speed linearisation of (2.29)
//! ([`crate::model::linear_at_speed`]), state `[alpha, beta, sigma, alpha_dot, beta_dot, sigma_dot]`,
//! inputs `[tau_b, tau_sigma]`, about the equilibrium of a steady turn of curvature `sigma_ref`:
//! `K1 = 0` and `K3 = 0` of the linear model give the *internal equilibrium angle*
//! `alpha_e = -(c m g Delta sin(eta) + v² MH) sigma_ref / (g MH)` (`MH = m h + m_b (l + h_b)`; the
//! Getz lean `-v² sigma / g` plus the trail's share) and `beta_e = -alpha_e - v² sigma_ref / g`.
//! A steering servo `tau_sigma = M44 (-k_p (sigma - sigma_ref) - k_d sigma_dot) + tau_sigma_e` is always
//! closed (it holds the steering at standstill and at γ = 0, and it is part of the design
//! model); the LQR adds `[tau_b, tau_sigma] = -K (x - x_e)` on top. The weight of the
//! steering's share is `r_sigma / γ²`: γ = 0 leaves the balance to the balancer alone (the
//! steering only follows `sigma_ref`), larger γ makes the steering cheaper so it takes more of
//! the work and the balancer's torque and travel fall. The steering's part is faded out
//! below `v_full` down to `v_handover` (it has no authority at rest): at a standstill the
//! balancer works alone. Gains are computed at construction on a grid of speeds and γ and
//! interpolated bilinearly in `update`.
//!
//! **γ = 0 and the stationary hand-over** use the output-zeroing law of
//! [`crate::balance`] for the balancer (the steering servo only follows `sigma_ref`): the
//! LQR's region of attraction under the 80 N·m limit is small (it asks 78 N·m for 2° at
//! 2 m/s and fell), the chain law's is 8°. Between γ = 0 and the schedule's first γ > 0 the
//! two are blended linearly. The chain knows nothing of the centrifugal term, so a turn at
//! γ = 0 is balanced about the turn's lean `alpha_e` as a roll set-point (clamped to the
//! static limit): balancer-alone tracking of sharp turns at speed is not supported.
//!
//! **Changed from the notes, and why.** CONTROL-NOTES sketches a chain on the momentum
//! with the steering effect `p_s = p + (Σ m_i z_i c_i) v sigma`, with the chain input split by
//! weighted least squares. That split leaves the steering angle as unobserved internal
//! dynamics (two inputs, one chain), so it needs a second output for `sigma` anyway; the LQR
//! on the 6-state model does both at once, with γ entering as the steering's weight
//! exactly as the notes intend, and it is what we could tune and verify in the time we had.

use crate::balance::{OutputZeroingBalance, nearest_turn};
use crate::gains::CooperativeGains;
use crate::lqr::{LqrError, lqr};
use crate::model::{DesignParams, linear_at_speed};
use draisine_engine::{Behaviour, Channels, Command, Observation, Reference};
use nalgebra::{DMatrix, DVector};

/// One gain matrix `K` (2 × 6, rows `tau_b`, `tau_sigma`).
type Gain = [[f64; 6]; 2];

/// The cooperative balance (module docs). Drives `tau_b`, `tau_sigma`, and holds the
/// balancer mass out (`SHIFT`).
#[derive(Debug, Clone)]
pub struct CooperativeBalance {
    params: DesignParams,
    gains: CooperativeGains,
    /// `K` at `speeds[i]`, `gammas[j]`: `table[i * gammas.len() + j]`.
    table: Vec<Gain>,
    m44: f64,
    trail: f64,
    shift_out: f64,
    /// The curvature set-point of the last update, 1/m.
    sigma_ref: f64,
    /// The balancer-alone law (γ = 0 and the stationary hand-over).
    chain: OutputZeroingBalance,
}

/// The equilibrium of a steady turn: `(alpha_e, beta_e)` for curvature `sigma` at speed `v`.
pub fn turn_equilibrium(p: &DesignParams, v: f64, sigma: f64) -> (f64, f64) {
    let mass_height = p.m * p.h + p.m_b * (p.l + p.h_b);
    let trail = p.c * p.m * p.g * p.delta * p.eta.sin();
    let alpha_e = -(trail + v * v * mass_height) * sigma / (p.g * mass_height);
    (alpha_e, -alpha_e - v * v * sigma / p.g)
}

impl CooperativeBalance {
    /// Build: one Riccati solution per grid point of the schedule.
    pub fn new(
        params: DesignParams,
        gains: &CooperativeGains,
        chain: OutputZeroingBalance,
        shift_out: f64,
    ) -> Result<CooperativeBalance, LqrError> {
        let se = params.eta.sin();
        let m44 = params.j_s * params.b * params.b / (se * se);
        let mut table = Vec::with_capacity(gains.speeds.len() * gains.gammas.len());
        for &v in &gains.speeds {
            let (a6, b6) = linear_at_speed(&params, v);
            let mut a = DMatrix::from_fn(6, 6, |i, j| a6[i][j]);
            // The steering servo is part of the design model.
            a[(5, 2)] -= gains.steer_kp;
            a[(5, 5)] -= gains.steer_kd;
            let q = DMatrix::from_diagonal(&DVector::from_column_slice(&gains.q));
            for &gamma in &gains.gammas {
                let mut k: Gain = [[0.0; 6]; 2];
                if gamma <= 0.0 {
                    let b = DMatrix::from_fn(6, 1, |i, _| b6[i][0]);
                    let r = DMatrix::from_element(1, 1, gains.r_b);
                    let kk = lqr(&a, &b, &q, &r)?;
                    for j in 0..6 {
                        k[0][j] = kk[(0, j)];
                    }
                } else {
                    let b = DMatrix::from_fn(6, 2, |i, j| b6[i][j]);
                    let r = DMatrix::from_diagonal(&DVector::from_vec(vec![
                        gains.r_b,
                        gains.r_sigma / (gamma * gamma),
                    ]));
                    let kk = lqr(&a, &b, &q, &r)?;
                    for i in 0..2 {
                        for j in 0..6 {
                            k[i][j] = kk[(i, j)];
                        }
                    }
                }
                table.push(k);
            }
        }
        Ok(CooperativeBalance {
            params,
            gains: gains.clone(),
            table,
            m44,
            trail: params.c * params.m * params.g * params.delta * se,
            shift_out,
            sigma_ref: 0.0,
            chain,
        })
    }

    /// Set the curvature set-point (the tracker's steering command), 1/m.
    pub fn set_sigma_ref(&mut self, sigma_ref: f64) {
        self.sigma_ref = sigma_ref;
    }

    /// The γ actually used at speed `v`: faded to 0 between `v_full` and `v_handover`.
    pub fn effective_gamma(&self, gamma: f64, v: f64) -> f64 {
        let g = &self.gains;
        let w = ((v.abs() - g.v_handover) / (g.v_full - g.v_handover)).clamp(0.0, 1.0);
        gamma.max(0.0) * w
    }

    /// Bilinear interpolation of the gain table at speed `v` and `gamma`.
    fn gain(&self, v: f64, gamma: f64) -> Gain {
        let (i0, i1, wi) = bracket(&self.gains.speeds, v.abs());
        let (j0, j1, wj) = bracket(&self.gains.gammas, gamma);
        let n = self.gains.gammas.len();
        let at = |i: usize, j: usize| &self.table[i * n + j];
        let mut k: Gain = [[0.0; 6]; 2];
        for (r, row) in k.iter_mut().enumerate() {
            for (c, kc) in row.iter_mut().enumerate() {
                let a = at(i0, j0)[r][c] * (1.0 - wj) + at(i0, j1)[r][c] * wj;
                let b = at(i1, j0)[r][c] * (1.0 - wj) + at(i1, j1)[r][c] * wj;
                *kc = a * (1.0 - wi) + b * wi;
            }
        }
        k
    }

    /// The command for this observation, speed and γ (rear wheel not driven here), `dt`
    /// after the last.
    pub fn command(&mut self, o: &Observation, gamma: f64, dt: f64) -> Command {
        let v = o.v_r;
        let gamma_eff = self.effective_gamma(gamma, v);
        // Below the schedule's first γ > 0 the LQR's share fades into the balancer-alone law.
        let gamma_1 = self.gains.gammas.get(1).copied().unwrap_or(1.0);
        let w = (gamma_eff / gamma_1).clamp(0.0, 1.0);
        let k = self.gain(v, gamma_eff.max(gamma_1));
        let sigma_ref = self.sigma_ref;
        let (alpha_e, beta_e) = turn_equilibrium(&self.params, v, sigma_ref);
        let e = [
            o.alpha - alpha_e,
            // The arm's angle from the equilibrium's nearest whole turn: after a flywheel
            // phase the arm may have turned through whole turns.
            o.beta - nearest_turn(beta_e, o.beta),
            o.sigma - sigma_ref,
            o.alpha_dot,
            o.beta_dot,
            o.sigma_dot,
        ];
        let mut u = [0.0; 2];
        for (r, ur) in u.iter_mut().enumerate() {
            *ur = -(0..6).map(|c| k[r][c] * e[c]).sum::<f64>();
        }
        let g = &self.gains;
        let servo = self.m44 * (-g.steer_kp * e[2] - g.steer_kd * e[5]);
        // Holding torque of the steering in the turn: -K4 at the equilibrium lean.
        let hold = -self.trail * alpha_e;
        let tau_chain = if w < 1.0 {
            self.chain.torque(o, alpha_e, dt)
        } else {
            0.0
        };
        Command {
            tau_b: w * u[0] + (1.0 - w) * tau_chain,
            tau_sigma: servo + hold + w * u[1],
            shift_target: self.shift_out,
            ..Command::default()
        }
    }
}

/// Indices and weight of `x` in an increasing grid (clamped at the ends).
fn bracket(grid: &[f64], x: f64) -> (usize, usize, f64) {
    let n = grid.len();
    if n < 2 || x <= grid[0] {
        return (0, 0, 0.0);
    }
    if x >= grid[n - 1] {
        return (n - 1, n - 1, 0.0);
    }
    let i = grid.partition_point(|g| *g <= x).clamp(1, n - 1);
    let (a, b) = (grid[i - 1], grid[i]);
    (i - 1, i, (x - a) / (b - a))
}

impl Behaviour for CooperativeBalance {
    fn name(&self) -> &str {
        "cooperative_balance"
    }
    fn drives(&self) -> Channels {
        Channels::TAU_B | Channels::TAU_SIGMA | Channels::SHIFT
    }
    fn reset(&mut self, o: &Observation) {
        self.sigma_ref = 0.0;
        self.chain.reset(o);
    }
    fn update(&mut self, o: &Observation, r: &Reference, dt: f64) -> Command {
        self.command(o, r.gamma, dt)
    }
}
