//! The wheelie's balance: the sagittal and frontal controllers around the static wheelie,
//! and the frontal balance on both wheels for the approach and the ride on.
//!
//! ## Structure
//! At the static wheelie the linearised plant splits exactly into a sagittal block
//! `(psi, beta2, psi', phi', beta2')` driven by `F_r` and `tau_b2`, and a frontal block
//! `(alpha, beta, theta', alpha', beta')` driven by `tau_b` (the robot is symmetric about
//! its wheel plane there, so the blocks do not couple to first order).
//!
//! The sagittal block is the chain of the generalised momentum about the rear contact,
//! `p_c` ([`draisine_sim::wheelie::WheelieModel::contact_momentum`]): no input enters
//! `p_c'`, which is gravity's moment `-M g d` (`d` the centre of mass's distance ahead of
//! the contact); `d` moves with the actuated coordinates (the wheel rolls the contact under
//! the centre of mass, the second axis moves the balancer's mass), so `p_c -> d -> d'` is
//! a chain of relative degree three into `(F_r, tau_b2)`, the same structure as the
//! frontal chain of CONTROL-NOTES. The frontal block is the roll chain on `tau_b`.
//!
//! ## Gains
//! Both blocks are stabilised by one discrete LQR on the full linearisation (designed at
//! the runtime's 1 ms tick), not by the nonlinear output-zeroing law: the law
//! `u = w_ff(ref) - K (z - z_ref)` with `w_ff` and `z_ref` from the exact static
//! equilibrium of the reference balancer angles ([`WheelieModel::static_wheelie`]), so
//! moving the balancer along the equilibrium manifold (the turning swing) is feedforward
//! and the feedback only corrects. The weights are in [`BalanceWeights`].

use draisine_engine::{Channels, Command};
use draisine_sim::wheelie::model::{NQ, NU, q, u};
use draisine_sim::wheelie::{Contact, Inputs, WheelieModel};
use nalgebra::{SMatrix, SVector};

use super::lqr::{self, DesignError, NW, NZ};

/// LQR weights: the inverse squares of the acceptable excursions (Bryson's rule). The
/// roll axis's torque is weighted heavily (4 N·m): the frontal block of the wheelie is
/// weakly controllable (its transmission zeros, where the reaction torque and the shift
/// of the balancer's weight cancel, lie among its unstable poles), and the
/// minimum-energy gain on roll is already about 4,000 N·m/rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BalanceWeights {
    /// Acceptable excursion of each balance state
    /// `(alpha, psi, beta, beta2, theta', alpha', psi', phi', beta', beta2')`
    /// (rad, rad/s); `f64::INFINITY` for no weight.
    pub state: [f64; NZ],
    /// Acceptable effort of `(F_r, tau_b, tau_b2)` (N, N·m, N·m).
    pub input: [f64; NW],
}

impl BalanceWeights {
    /// The wheelie's weights: pitch and roll held to a few degrees, the balancer free to
    /// swing, the wheel speed loosely held.
    pub const WHEELIE: BalanceWeights = BalanceWeights {
        state: [0.1, 0.1, 1.0, 1.0, f64::INFINITY, 1.0, 1.0, 4.0, 6.0, 6.0],
        input: [600.0, 4.0, 40.0],
    };
    /// Both wheels down: roll and the balancer; pitch and yaw are held by the ground.
    pub const GROUND: BalanceWeights = BalanceWeights {
        state: [
            0.03,
            f64::INFINITY,
            0.6,
            0.3,
            f64::INFINITY,
            0.5,
            f64::INFINITY,
            1.0,
            3.0,
            3.0,
        ],
        input: [200.0, 15.0, 15.0],
    };

    fn diag(&self) -> ([f64; NZ], [f64; NW]) {
        let mut qd = [0.0; NZ];
        for (o, s) in qd.iter_mut().zip(self.state) {
            *o = if s.is_finite() { 1.0 / (s * s) } else { 0.0 };
        }
        let mut rd = [0.0; NW];
        for (o, s) in rd.iter_mut().zip(self.input) {
            *o = 1.0 / (s * s);
        }
        (qd, rd)
    }
}

/// The LQR design step, s.
pub const DESIGN_STEP_S: f64 = 0.001;

/// One linear balance law around an operating point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BalanceLaw {
    /// Gain `K` (`w = w_ff - K (z - z_ref)`).
    pub k: SMatrix<f64, NW, NZ>,
    /// The operating point's configuration.
    pub q0: [f64; NQ],
    /// The operating point's inputs.
    pub w0: Inputs,
    /// Largest closed-loop discrete eigenvalue modulus of the design (< 1: stable).
    pub spectral_radius: f64,
}

impl BalanceLaw {
    /// Design the law at `(q0, w0)` under `contact`.
    pub fn design(
        model: &WheelieModel,
        contact: Contact,
        q0: [f64; NQ],
        w0: Inputs,
        weights: &BalanceWeights,
    ) -> Result<Self, DesignError> {
        let (a, b) = lqr::linearise(model, contact, &q0, &w0);
        let (ad, bd) = lqr::discretise(&a, &b, DESIGN_STEP_S);
        let (qd, rd) = weights.diag();
        let k = lqr::dlqr(&ad, &bd, &qd, &rd)?;
        let spectral_radius = lqr::spectral_radius(&ad, &bd, &k);
        Ok(BalanceLaw {
            k,
            q0,
            w0,
            spectral_radius,
        })
    }

    /// `w = w_ff - K (z - z_ref)`.
    pub fn command(&self, z: &SVector<f64, NZ>, z_ref: &SVector<f64, NZ>, w_ff: &Inputs) -> Inputs {
        let dw = self.k * (z - z_ref);
        Inputs {
            f_r: w_ff.f_r - dw[0],
            tau_b: w_ff.tau_b - dw[1],
            tau_b2: w_ff.tau_b2 - dw[2],
        }
    }
}

/// The reference of the wheelie balance for given balancer angles and rates: the static
/// equilibrium's configuration and holding inputs, the reference rates, and the speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelieReference {
    /// Reference balance state.
    pub z: SVector<f64, NZ>,
    /// Feedforward inputs (the static holding inputs).
    pub w_ff: Inputs,
}

/// The wheelie balance: the law at the nominal wheelie and the reference generator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelieBalance {
    /// The plant model the law was designed on.
    pub model: WheelieModel,
    /// The law at the static wheelie `(beta, beta2) = (0, beta2_0)`.
    pub law: BalanceLaw,
    /// The law with both wheels down, upright.
    pub ground: BalanceLaw,
    /// The second axis's angle at the nominal wheelie, rad.
    pub beta2_0: f64,
}

impl WheelieBalance {
    /// The second axis's angle that makes the balancer arm vertical and the roll axis
    /// level at the static wheelie (`beta2 = psi_e(beta2)`, a fixed point found by
    /// iteration; about 59° for the nominal robot). There the roll axis's reaction
    /// torque acts wholly in roll, as on the upright bicycle of chapter 2.
    pub fn levelled_beta2(model: &WheelieModel) -> f64 {
        let mut b2 = model.wheelie_pitch(0.0);
        for _ in 0..50 {
            b2 = model.wheelie_pitch(b2);
        }
        b2
    }

    /// Design both laws for `model`, with the nominal wheelie at `beta2_0`.
    pub fn new(model: WheelieModel, beta2_0: f64) -> Result<Self, DesignError> {
        let (q0, w0) = model
            .static_wheelie(0.0, beta2_0)
            .ok_or(DesignError::Singular)?;
        let law = BalanceLaw::design(&model, Contact::RearOnly, q0, w0, &BalanceWeights::WHEELIE)?;
        let mut qg = [0.0; NQ];
        qg[q::BETA2] = 0.0;
        let wg = model.holding_inputs(&qg);
        let ground =
            BalanceLaw::design(&model, Contact::BothWheels, qg, wg, &BalanceWeights::GROUND)?;
        Ok(WheelieBalance {
            model,
            law,
            ground,
            beta2_0,
        })
    }

    /// The reference for balancer angles `(beta, beta2)` moving at `(beta', beta2')`,
    /// at wheel speed `v` m/s. `None` if the static equilibrium does not exist there.
    pub fn reference(
        &self,
        beta: f64,
        beta2: f64,
        beta_dot: f64,
        beta2_dot: f64,
        v: f64,
    ) -> Option<WheelieReference> {
        let (qe, w) = self.model.static_wheelie(beta, beta2)?;
        let mut ue = [0.0; NU];
        ue[u::BETA] = beta_dot;
        ue[u::BETA2] = beta2_dot;
        ue[u::PHI] = v / self.model.consts.r;
        Some(WheelieReference {
            z: lqr::state_of(&qe, &ue),
            w_ff: w,
        })
    }

    /// Clamp inputs to the wheelie section's limits.
    pub fn clamp(&self, w: Inputs) -> Inputs {
        let p = &self.model.params;
        Inputs {
            f_r: w.f_r.clamp(-p.rear_force_max_n, p.rear_force_max_n),
            tau_b: w.tau_b.clamp(-p.tau_b_max_nm, p.tau_b_max_nm),
            tau_b2: w.tau_b2.clamp(-p.tau_b2_max_nm, p.tau_b2_max_nm),
        }
    }
}

/// The actuator channels of the wheelie's behaviours: both balancer axes and the rear
/// wheel.
pub const WHEELIE_CHANNELS: Channels =
    Channels(Channels::TAU_B.0 | Channels::F_R.0 | Channels::TAU_B2.0);

/// The engine command carrying the wheelie's inputs (other channels zero).
pub fn command_of(w: Inputs) -> Command {
    Command {
        tau_b: w.tau_b,
        f_r: w.f_r,
        tau_b2: w.tau_b2,
        ..Command::default()
    }
}
