//! Case 1 of the thesis: the bicycle with only a balancer, (2.30) (steering locked at
//! `sigma = 0`, standing still, `v_r = 0`). Exactly right as printed (MODEL-NOTES.md).
//!
//! State `[alpha, beta, alpha_dot, beta_dot]` (the order of (2.31)'s `X`), input `tau_b`
//! in the `beta` row. A roll disturbance torque `tau_alpha` (wind, pushes) enters the
//! `alpha` row as a generalised force.

use crate::ode::OdeSystem;
use crate::params::ModelParams;
use crate::trig::sin_cos_n;

/// Indices of the case-1 state.
pub mod ix {
    /// Roll `alpha`, rad.
    pub const ALPHA: usize = 0;
    /// Balancer angle `beta`, rad.
    pub const BETA: usize = 1;
    /// Roll rate, rad/s.
    pub const ALPHA_DOT: usize = 2;
    /// Balancer rate, rad/s.
    pub const BETA_DOT: usize = 3;
}

/// Names of the case-1 state, in order (CSV columns).
pub const STATE_NAMES: [&str; 4] = ["alpha", "beta", "alpha_dot", "beta_dot"];

/// The balancer-only model (2.30) with its inputs held.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BalancerOnly {
    /// Parameters.
    pub p: ModelParams,
    /// Balancer torque `tau_b`, N·m.
    pub tau_b: f64,
    /// External roll torque about the contact line (disturbance), N·m.
    pub tau_alpha: f64,
    /// Lock the balancer joint (2.27)–(2.28): `beta_ddot = 0`, the multiplier takes `tau_b`.
    pub balancer_locked: bool,
}

impl BalancerOnly {
    /// Unforced, unlocked.
    pub fn new(p: ModelParams) -> Self {
        BalancerOnly {
            p,
            tau_b: 0.0,
            tau_alpha: 0.0,
            balancer_locked: false,
        }
    }

    /// The accelerations `(alpha_ddot, beta_ddot)` of (2.30), and the joint's Lagrange
    /// multiplier (0 when unlocked; the constraint torque is `-lambda`).
    #[inline(always)]
    pub fn accelerations(&self, x: &[f64; 4]) -> (f64, f64, f64) {
        let (ta, tb) = angles(x);
        self.accelerations_with(x, ta, tb)
    }

    /// [`BalancerOnly::accelerations`] given `(sin, cos)` of `alpha` and of `beta` (shared
    /// with [`BalancerOnly::energy_with`] where both are evaluated at one state).
    #[inline(always)]
    pub(crate) fn accelerations_with(
        &self,
        x: &[f64; 4],
        (sa, ca): (f64, f64),
        (sb, cb): (f64, f64),
    ) -> (f64, f64, f64) {
        let p = &self.p;
        let sab = sa * cb + ca * sb;
        let (ad, bd) = (x[2], x[3]);
        let mbhb = p.m_b * p.h_b;
        let m22 = p.i_b + mbhb * p.h_b;
        let m12 = m22 + mbhb * p.l * cb;
        let m11 = p.m * p.h * p.h + p.m_b * p.l * p.l + m22 + 2.0 * mbhb * p.l * cb;
        let k1 = p.g * ((p.m * p.h + p.m_b * p.l) * sa + mbhb * sab)
            + mbhb * p.l * bd * (2.0 * ad + bd) * sb
            + self.tau_alpha;
        let k2 = mbhb * (p.g * sab - p.l * ad * ad * sb) + self.tau_b;
        if self.balancer_locked {
            let a = k1 / m11;
            (a, 0.0, k2 - m12 * a)
        } else {
            let inv_det = 1.0 / (m11 * m22 - m12 * m12);
            (
                (m22 * k1 - m12 * k2) * inv_det,
                (m11 * k2 - m12 * k1) * inv_det,
                0.0,
            )
        }
    }

    /// Solve (2.30)'s mass matrix for a generalised force (or impulse) `(f_alpha, f_beta)`:
    /// the accelerations (or velocity jumps), with the lock respected.
    pub fn solve_mass(&self, x: &[f64; 4], f_alpha: f64, f_beta: f64) -> (f64, f64) {
        let p = &self.p;
        let cb = x[1].cos();
        let mbhb = p.m_b * p.h_b;
        let m22 = p.i_b + mbhb * p.h_b;
        let m12 = m22 + mbhb * p.l * cb;
        let m11 = p.m * p.h * p.h + p.m_b * p.l * p.l + m22 + 2.0 * mbhb * p.l * cb;
        if self.balancer_locked {
            (f_alpha / m11, 0.0)
        } else {
            let det = m11 * m22 - m12 * m12;
            (
                (m22 * f_alpha - m12 * f_beta) / det,
                (m11 * f_beta - m12 * f_alpha) / det,
            )
        }
    }

    /// Total energy `T + V` (MODEL-NOTES.md, case 1), J. With the right-hand side's
    /// `sin_cos` pair, as `draisine model response` evaluates it at every output sample.
    #[inline]
    pub fn energy(&self, x: &[f64; 4]) -> f64 {
        let (ta, tb) = angles(x);
        self.energy_with(x, ta, tb)
    }

    /// [`BalancerOnly::energy`] given `(sin, cos)` of `alpha` and of `beta`.
    #[inline(always)]
    pub(crate) fn energy_with(
        &self,
        x: &[f64; 4],
        (sa, ca): (f64, f64),
        (sb, cb): (f64, f64),
    ) -> f64 {
        let p = &self.p;
        let (ad, bd) = (x[2], x[3]);
        let cab = ca * cb - sa * sb;
        let w = ad + bd;
        let t = 0.5 * p.m * (p.h * ad).powi(2)
            + 0.5
                * p.m_b
                * (p.l * p.l * ad * ad + p.h_b * p.h_b * w * w + 2.0 * p.l * p.h_b * ad * w * cb)
            + 0.5 * p.i_b * w * w;
        let v = p.m * p.g * p.h * ca + p.m_b * p.g * (p.l * ca + p.h_b * cab);
        t + v
    }
}

/// `((sin, cos) of alpha, (sin, cos) of beta)`, the pair evaluated at once.
#[inline(always)]
pub(crate) fn angles(x: &[f64; 4]) -> ((f64, f64), (f64, f64)) {
    let ([sa, sb], [ca, cb]) = sin_cos_n([x[0], x[1]]);
    ((sa, ca), (sb, cb))
}

impl OdeSystem<4> for BalancerOnly {
    #[inline(always)]
    fn rhs(&self, _t: f64, x: &[f64; 4]) -> [f64; 4] {
        let (add, bdd, _) = self.accelerations(x);
        [x[2], x[3], add, bdd]
    }
}
