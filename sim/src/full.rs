//! The full nonlinear model (2.26) of the bicycle with a balancer, with the corrections of
//! MODEL-NOTES.md, the planar kinematics (2.4), (2.19) with `v_perp = 0` (2.20), and joint
//! locks by Lagrange multipliers (2.27)–(2.28).
//!
//! Generalised velocities `r_dot = [alpha_dot, v_r, beta_dot, sigma_dot]` (2.18), with
//! ```text
//! M q_ddot = K + B u,   u = [F_r, tau_b, tau_sigma]                          (2.26)
//! ```
//! and `M` of the block form
//! ```text
//! [M11 M12 M13  0 ]
//! [M21 M22  0   0 ]
//! [M31  0  M33  0 ]
//! [ 0   0   0  M44]
//! ```
//! Corrections to the printed equations (MODEL-NOTES.md, checked by an independent
//! symbolic derivation, and here by energy conservation):
//! - `K2`: the last term's `sin(alpha + beta)` is `sin(2 alpha + beta)`;
//! - `K4`: `sigma_dot` is squared, not cubed;
//! - `M44 = J_s b² / (sin²(eta) (1 + b² sigma²)²)` (the "(phi_dot sin eta)²" of (2.6) is a typo).
//!
//! Joint locks (2.27)–(2.28): each lock is a holonomic constraint `J q_ddot = 0` whose row of
//! `J` is a unit vector (balancer: `beta_ddot = 0`; steering: `sigma_ddot = 0`; rear speed
//! held: `v_r_dot = 0`), so `J_dot = 0` and the KKT system (2.28) splits: the free
//! accelerations solve the free rows of `M` and each multiplier is its row's residual,
//! `lambda = (K + B u)_locked - (M q_ddot)_locked` (the constraint force is `-lambda`).
//! [`FullModel::accelerations`] does that with the block structure of `M` (no general
//! solve); [`kkt_reference`] solves (2.28) as printed, with a fixed-size LU, for checks.
//!
//! State `[alpha, beta, alpha_dot, beta_dot, sigma, sigma_dot, v_r, theta, x, y]`
//! (see [`ix`]); a roll disturbance torque `tau_alpha` enters the `alpha` row.

use nalgebra::{SMatrix, SVector};

use crate::ode::OdeSystem;
use crate::params::ModelParams;
use crate::trig::sin_cos;

/// Indices of the full model's state.
pub mod ix {
    /// Roll `alpha`, rad.
    pub const ALPHA: usize = 0;
    /// Balancer angle `beta`, rad.
    pub const BETA: usize = 1;
    /// Roll rate, rad/s.
    pub const ALPHA_DOT: usize = 2;
    /// Balancer rate, rad/s.
    pub const BETA_DOT: usize = 3;
    /// Virtual steering `sigma`, 1/m.
    pub const SIGMA: usize = 4;
    /// Its rate, 1/(m·s).
    pub const SIGMA_DOT: usize = 5;
    /// Rear wheel speed `v_r`, m/s.
    pub const V_R: usize = 6;
    /// Yaw `theta`, rad.
    pub const THETA: usize = 7;
    /// Rear contact `x`, m.
    pub const X: usize = 8;
    /// Rear contact `y`, m.
    pub const Y: usize = 9;
}

/// Names of the full state, in order (CSV columns).
pub const STATE_NAMES: [&str; 10] = [
    "alpha",
    "beta",
    "alpha_dot",
    "beta_dot",
    "sigma",
    "sigma_dot",
    "v_r",
    "theta",
    "x",
    "y",
];

/// Which joints are locked by Lagrange multipliers (2.27)–(2.28).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Locks {
    /// Balancer joint locked: `beta_ddot = 0`.
    pub balancer: bool,
    /// Steering locked: `sigma_ddot = 0`.
    pub steering: bool,
    /// Rear wheel speed held: `v_r_dot = 0` (otherwise `F_r` drives it).
    pub rear_speed: bool,
}

/// Inputs of (2.26) and the roll disturbance.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FullInput {
    /// Rear wheel force `F_r`, N.
    pub f_r: f64,
    /// Balancer torque `tau_b`, N·m.
    pub tau_b: f64,
    /// Steering generalised torque `tau_sigma`, N·m².
    pub tau_sigma: f64,
    /// External roll torque about the contact line (disturbance), N·m.
    pub tau_alpha: f64,
}

/// Accelerations of (2.26)/(2.28) and the multipliers of the locked joints.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Accelerations {
    /// `[alpha_ddot, v_r_dot, beta_ddot, sigma_ddot]`.
    pub q_ddot: [f64; 4],
    /// Multipliers `[lambda_v_r, lambda_beta, lambda_sigma]` (0 for free joints).
    pub lambda: [f64; 3],
}

/// The mass matrix and right-hand side of (2.26) at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassAndForces {
    /// `M11, M12, M13, M22, M33, M44`.
    pub m: [f64; 6],
    /// `K + B u` (rows alpha, v_r, beta, sigma).
    pub rhs: [f64; 4],
}

/// The full model with its inputs and locks held.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FullModel {
    /// Parameters.
    pub p: ModelParams,
    /// Inputs.
    pub u: FullInput,
    /// Locked joints.
    pub locks: Locks,
    sin_eta: f64,
}

impl FullModel {
    /// Unforced, all joints free.
    pub fn new(p: ModelParams) -> Self {
        FullModel {
            p,
            u: FullInput::default(),
            locks: Locks::default(),
            sin_eta: p.eta.sin(),
        }
    }

    /// With these locks.
    pub fn with_locks(mut self, locks: Locks) -> Self {
        self.locks = locks;
        self
    }

    /// `M` and `K + B u` of (2.26) at state `x`.
    #[inline(always)]
    pub fn mass_and_forces(&self, x: &[f64; 10]) -> MassAndForces {
        let p = &self.p;
        let se = self.sin_eta;
        let (sa, ca) = sin_cos(x[ix::ALPHA]);
        let (sb, cb) = sin_cos(x[ix::BETA]);
        let sab = sa * cb + ca * sb; // sin(alpha + beta)
        let cab = ca * cb - sa * sb; // cos(alpha + beta)
        let s2ab = sa * cab + ca * sab; // sin(2 alpha + beta)
        let ad = x[ix::ALPHA_DOT];
        let bd = x[ix::BETA_DOT];
        let s = x[ix::SIGMA];
        let sd = x[ix::SIGMA_DOT];
        let v = x[ix::V_R];
        let (m, h, l, c, b, g) = (p.m, p.h, p.l, p.c, p.b, p.g);
        let (mb, hb) = (p.m_b, p.h_b);
        let ll = l * sa + hb * sab; // l sin(alpha) + h_b sin(alpha + beta)
        let one_hs = 1.0 + h * s * sa;
        let one_sl = 1.0 + s * ll;
        let b2s2 = 1.0 + b * b * s * s;

        let m11 = p.i_b + m * h * h + mb * (hb * hb + l * l) + 2.0 * hb * l * mb * cb;
        let m12 = -c * h * m * s * ca;
        let m13 = p.i_b + hb * mb * (hb + l * cb);
        let m22 = m * (c * c * s * s + one_hs * one_hs) + mb * one_sl * one_sl;
        let m33 = p.i_b + hb * hb * mb;
        let m44 = p.j_s * b * b / (se * se * b2s2 * b2s2);

        let k1 = c * m * g * p.delta * s * se * ca
            + h * m * (g * sa + v * (s * v * one_hs + c * sd) * ca)
            + mb * (g * ll
                + s * v
                    * v
                    * (l * (1.0 + l * s * sa) * ca
                        + hb * (1.0 + hb * s * sab) * cab
                        + hb * l * s * s2ab)
                + hb * l * bd * (2.0 * ad + bd) * sb);
        let k2 = -m
            * (h * (c * s * ad * ad + v * sd * one_hs) * sa
                + s * v * (2.0 * h * ad * one_hs * ca + c * c * sd))
            - mb * (2.0 * hb * s * v * ((bd + ad) * (1.0 + hb * s * sab) + l * s * bd * sa) * cab
                + s * v * sd * ll * ll
                + hb * v * sd * sab
                + l * v * sd * sa
                // MODEL-NOTES.md: sin(2 alpha + beta), printed sin(alpha + beta).
                + 2.0 * l * s * v * ad * ((1.0 + l * s * sa) * ca + hb * s * s2ab));
        let k3 = hb * mb * (-l * ad * ad * sb + g * sab + v * v * s * cab * one_sl);
        // MODEL-NOTES.md: sigma_dot squared, printed cubed.
        let k4 = c * p.delta * g * m * se * sa
            + 2.0 * b.powi(4) * p.j_s * s * sd * sd / (se * se * b2s2 * b2s2 * b2s2);

        MassAndForces {
            m: [m11, m12, m13, m22, m33, m44],
            rhs: [
                k1 + self.u.tau_alpha,
                k2 + self.u.f_r,
                k3 + self.u.tau_b,
                k4 + self.u.tau_sigma,
            ],
        }
    }

    /// Accelerations and multipliers at state `x` (block solve of (2.26)/(2.28)).
    #[inline(always)]
    pub fn accelerations(&self, x: &[f64; 10]) -> Accelerations {
        let MassAndForces { m, rhs } = self.mass_and_forces(x);
        self.solve_locked(&m, &rhs)
    }

    /// Solve `M q_ddot = f` under the locks for a generalised force (or, for a velocity
    /// jump, impulse) `f` in the rows `[alpha, v_r, beta, sigma]`.
    pub fn solve_mass(&self, x: &[f64; 10], f: [f64; 4]) -> [f64; 4] {
        let m = self.mass_and_forces(x).m;
        self.solve_locked(&m, &f).q_ddot
    }

    #[inline(always)]
    fn solve_locked(&self, m: &[f64; 6], r: &[f64; 4]) -> Accelerations {
        let [m11, m12, m13, m22, m33, m44] = *m;
        let free_v = !self.locks.rear_speed;
        let free_b = !self.locks.balancer;
        // Schur complement of the arrow-shaped (alpha, v_r, beta) block onto alpha.
        let mut d = m11;
        let mut r1 = r[0];
        if free_v {
            d -= m12 * m12 / m22;
            r1 -= m12 * r[1] / m22;
        }
        if free_b {
            d -= m13 * m13 / m33;
            r1 -= m13 * r[2] / m33;
        }
        let add = r1 / d;
        let (vd, lv) = if free_v {
            ((r[1] - m12 * add) / m22, 0.0)
        } else {
            (0.0, r[1] - m12 * add)
        };
        let (bdd, lb) = if free_b {
            ((r[2] - m13 * add) / m33, 0.0)
        } else {
            (0.0, r[2] - m13 * add)
        };
        let (sdd, ls) = if self.locks.steering {
            (0.0, r[3])
        } else {
            (r[3] / m44, 0.0)
        };
        Accelerations {
            q_ddot: [add, vd, bdd, sdd],
            lambda: [lv, lb, ls],
        }
    }

    /// The constrained energy: kinetic (2.7) + (2.15) with `theta_dot = sigma v_r`,
    /// `v_perp = 0` (the kinetic part of (2.21)), plus the potentials (2.11) + (2.16), J.
    pub fn energy(&self, x: &[f64; 10]) -> f64 {
        let p = &self.p;
        let (a, be) = (x[ix::ALPHA], x[ix::BETA]);
        let (ad, bd) = (x[ix::ALPHA_DOT], x[ix::BETA_DOT]);
        let (s, sd, v) = (x[ix::SIGMA], x[ix::SIGMA_DOT], x[ix::V_R]);
        let (sa, ca) = a.sin_cos();
        let (sab, cab) = (a + be).sin_cos();
        let se = p.eta.sin();
        let b2s2 = 1.0 + p.b * p.b * s * s;
        let m44 = p.j_s * p.b * p.b / (se * se * b2s2 * b2s2);
        let ll = p.l * sa + p.h_b * sab;
        let lc = p.l * ca + p.h_b * cab;
        let k1 = 0.5 * m44 * sd * sd
            + 0.5
                * p.m
                * ((v + p.h * v * s * sa).powi(2)
                    + (-p.h * ad * ca + p.c * v * s).powi(2)
                    + (p.h * ad * sa).powi(2));
        let k2 = 0.5
            * p.m_b
            * ((v + ll * v * s).powi(2)
                + (lc * ad + p.h_b * cab * bd).powi(2)
                + (ll * ad + p.h_b * sab * bd).powi(2))
            + 0.5 * p.i_b * (ad + bd).powi(2);
        let p1 = p.m * p.g * (p.h * ca - p.c * p.delta * s * se * sa);
        let p2 = p.m_b * p.g * (p.l * ca + p.h_b * cab);
        k1 + k2 + p1 + p2
    }
}

impl OdeSystem<10> for FullModel {
    #[inline(always)]
    fn rhs(&self, _t: f64, x: &[f64; 10]) -> [f64; 10] {
        let a = self.accelerations(x).q_ddot;
        let v = x[ix::V_R];
        let (st, ct) = sin_cos(x[ix::THETA]);
        [
            x[ix::ALPHA_DOT],
            x[ix::BETA_DOT],
            a[0],
            a[2],
            x[ix::SIGMA_DOT],
            a[3],
            a[1],
            x[ix::SIGMA] * v, // (2.19)
            v * ct,           // (2.4) with v_perp = 0 (2.20)
            v * st,
        ]
    }
}

/// (2.28) solved as printed: `[M J^T; J 0] [q_ddot; lambda] = [K + B u; -J_dot q_dot]` with
/// one unit row of `J` per lock (`J_dot = 0`), by a fixed-size LU. For checks of
/// [`FullModel::accelerations`]; returns `None` when the system is singular.
pub fn kkt_reference(model: &FullModel, x: &[f64; 10]) -> Option<Accelerations> {
    let MassAndForces { m, rhs } = model.mass_and_forces(x);
    let [m11, m12, m13, m22, m33, m44] = m;
    let mut a = SMatrix::<f64, 7, 7>::zeros();
    let mut y = SVector::<f64, 7>::zeros();
    let mm = [
        [m11, m12, m13, 0.0],
        [m12, m22, 0.0, 0.0],
        [m13, 0.0, m33, 0.0],
        [0.0, 0.0, 0.0, m44],
    ];
    for i in 0..4 {
        for j in 0..4 {
            a[(i, j)] = mm[i][j];
        }
        y[i] = rhs[i];
    }
    // Lock k constrains coordinate (1: v_r, 2: beta, 3: sigma); unused multiplier rows
    // are identity rows (lambda = 0).
    let locked = [
        model.locks.rear_speed,
        model.locks.balancer,
        model.locks.steering,
    ];
    for (k, &on) in locked.iter().enumerate() {
        let row = 4 + k;
        if on {
            a[(row, k + 1)] = 1.0;
            a[(k + 1, row)] = 1.0;
        } else {
            a[(row, row)] = 1.0;
        }
    }
    let sol = a.lu().solve(&y)?;
    Some(Accelerations {
        q_ddot: [sol[0], sol[1], sol[2], sol[3]],
        lambda: [sol[4], sol[5], sol[6]],
    })
}
