//! The turning strategy: a closed swing of the two balancer axes that leaves a net yaw.
//!
//! With the robot on its rear wheel and at rest, the angular momentum about the vertical
//! through the contact, `H_z = (M u)_theta`, is changed only by the tyre's scrub torque.
//! Without scrub, `H_z = 0` gives the yaw rate as a linear function of the shape rates,
//! `theta' = -(M_theta,s / M_theta,theta) s'` (a mechanical connection), so a closed loop in
//! the balancer's angles leaves the net yaw `Delta theta = -∮ (M_theta,s / M_theta,theta) ds`
//! (a geometric phase, the falling cat's trick). It is not zero because the coupling of
//! the roll axis to yaw depends on the second axis: the roll axis lies along the gimbal
//! ring, pitched up by `psi - beta2` from the horizontal, so swinging the arm about it
//! turns the body the other way with a lever that grows with `sin(psi - beta2)` (none
//! when the axis is level) and with the arm's inertia about that axis. Swinging out with
//! the axis tilted and back with it level ratchets the yaw.
//!
//! The loop used is `beta = s A e(t) sin(w t)`, `beta2 = beta2_0 + B e(t) (1 - cos(w t))`,
//! with the envelope `e` rising over the first cycle and the sign `s` choosing the
//! direction; the balance controller follows it along the static-equilibrium manifold
//! (the frame counter-rolls and re-pitches as the balancer moves).
//! [`yaw_per_cycle`] evaluates the geometric phase of one cycle on that manifold.

use draisine_sim::wheelie::WheelieModel;
use draisine_sim::wheelie::model::{NQ, NU, u};
use nalgebra::Vector6;

/// The swing loop of the balancer's two axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingLoop {
    /// Roll axis amplitude `A`, rad.
    pub beta_amp: f64,
    /// Second axis excursion `B` (the loop spans `beta2_0 .. beta2_0 + 2 B`), rad.
    pub beta2_amp: f64,
    /// Period, s.
    pub period_s: f64,
    /// The second axis's angle at the loop's start, rad.
    pub beta2_0: f64,
    /// `+1` or `-1`: the loop's orientation, hence the direction of the turn.
    pub sign: f64,
}

/// Reference angles and rates of the balancer at one instant of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SwingPoint {
    /// `beta`, rad.
    pub beta: f64,
    /// `beta2`, rad.
    pub beta2: f64,
    /// `beta'`, rad/s.
    pub beta_dot: f64,
    /// `beta2'`, rad/s.
    pub beta2_dot: f64,
}

impl SwingLoop {
    /// Angular frequency, rad/s.
    pub fn omega(&self) -> f64 {
        std::f64::consts::TAU / self.period_s
    }

    /// The loop at time `t` since its start with a given envelope `e` and its rate.
    pub fn at(&self, t: f64, e: f64, e_dot: f64) -> SwingPoint {
        let w = self.omega();
        let (s, c) = (w * t).sin_cos();
        SwingPoint {
            beta: self.sign * self.beta_amp * e * s,
            beta2: self.beta2_0 + self.beta2_amp * e * (1.0 - c),
            beta_dot: self.sign * self.beta_amp * (e * w * c + e_dot * s),
            beta2_dot: self.beta2_amp * (e * w * s + e_dot * (1.0 - c)),
        }
    }
}

/// The connection's yaw rate for shape rates `s'`: `theta' = -(M_theta,: u_s) / M_theta,theta`
/// with the wheel held (`phi' = 0`).
pub fn connection_yaw_rate(model: &WheelieModel, qv: &[f64; NQ], u_shape: &[f64; NU]) -> f64 {
    let m = model.mass_matrix(qv);
    let mut us = Vector6::from_row_slice(u_shape);
    us[u::THETA] = 0.0;
    us[u::PHI] = 0.0;
    let row = m.row(u::THETA);
    -(row * us)[0] / m[(u::THETA, u::THETA)]
}

/// Net yaw of one full cycle of `swing` at full amplitude, rad, with the robot at rest
/// on the static-equilibrium manifold and no scrub (the geometric phase). `None` if the
/// loop leaves the manifold (no static wheelie for some balancer angles).
pub fn yaw_per_cycle(model: &WheelieModel, swing: &SwingLoop, steps: usize) -> Option<f64> {
    let dt = swing.period_s / steps as f64;
    let shape = |t: f64| -> Option<[f64; NQ]> {
        let p = swing.at(t, 1.0, 0.0);
        Some(model.static_wheelie(p.beta, p.beta2)?.0)
    };
    let mut total = 0.0;
    for i in 0..steps {
        // Midpoint rule on the connection along the loop.
        let t = (i as f64 + 0.5) * dt;
        let qa = shape(t - 0.5 * dt)?;
        let qb = shape(t + 0.5 * dt)?;
        let qm = shape(t)?;
        let mut us = [0.0; NU];
        for (k, uk) in [
            (draisine_sim::wheelie::model::q::ALPHA, u::ALPHA),
            (draisine_sim::wheelie::model::q::PSI, u::PSI),
            (draisine_sim::wheelie::model::q::BETA, u::BETA),
            (draisine_sim::wheelie::model::q::BETA2, u::BETA2),
        ] {
            us[uk] = (qb[k] - qa[k]) / dt;
        }
        total += connection_yaw_rate(model, &qm, &us) * dt;
    }
    Some(total)
}
