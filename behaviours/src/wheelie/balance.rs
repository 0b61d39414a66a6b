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

/// LQR weights: the inverse squares of the acceptable excursions (Bryson's rule).
///
/// In the wheelie the balancer's mass is at the centre (a reaction wheel about the roll
/// axis, `docs/wheelie.md` §3): its angle `beta` carries no weight (it moves no mass),
/// its rate a loose one (the wheel must spin to balance and to turn), and the heading
/// is a state, so that the turn is a heading reference the same law tracks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BalanceWeights {
    /// Acceptable excursion of each balance state
    /// `(alpha, psi, beta, beta2, theta', alpha', psi', phi', beta', beta2', theta)`
    /// (rad, rad/s); `f64::INFINITY` for no weight.
    pub state: [f64; NZ],
    /// Acceptable effort of `(F_r, tau_b, tau_b2)` (N, N·m, N·m).
    pub input: [f64; NW],
}

impl BalanceWeights {
    /// The wheelie's weights: pitch and roll held to a few degrees, heading to 3°, the
    /// roll axis's torque to a quarter of its 80 N·m, the balancer wheel's rate loosely
    /// (60 rad/s), the rear wheel's speed loosely. Chosen by a weight search on the
    /// wheelie plant (not kept).
    pub const WHEELIE: BalanceWeights = BalanceWeights {
        state: [
            0.1,
            0.1,
            f64::INFINITY,
            1.0,
            0.5,
            1.0,
            1.0,
            4.0,
            60.0,
            6.0,
            0.05,
        ],
        input: [600.0, 20.0, 40.0],
    };
    /// The hold at rest (and up to [`REST_SPEED_M_S`]): as [`BalanceWeights::WHEELIE`]
    /// with the balancer wheel's rate held to 2 rad/s and no heading feedback (at rest
    /// the tyre holds the heading, and the estimate drifts with the yaw gyro's bias: fed
    /// back, the drift would keep the wheel turning).
    /// Rolling, the rear wheel's yaw steers the contact under the centre of mass; at
    /// rest only the balancer wheel holds the roll, and an observed roll bias (the IMU's
    /// 0.1°) would spin it up to its no-load speed, then lose the roll, unless its rate
    /// is fed back: the law then finds the true balance (a lean of the observed roll by
    /// the bias, a steady wheel rate whose torque the tyre holds). Chosen by the example
    /// `wheelie_tables` (`bias-weights`): 0.1°, 0.2°, 0.3° of bias held for 30 s with the
    /// wheel at 8.0, 13.6, 18.5 rad/s at most (4.2, 8.4, 12.5 at the end) by the law
    /// alone; the sequence's wheel-speed loop
    /// ([`super::phases::SequenceSettings::roll_offset_time_s`]) then brings it to rest.
    pub const WHEELIE_REST: BalanceWeights = BalanceWeights {
        state: [
            0.1,
            0.1,
            f64::INFINITY,
            1.0,
            0.5,
            1.0,
            1.0,
            4.0,
            2.0,
            6.0,
            f64::INFINITY,
        ],
        input: [600.0, 20.0, 40.0],
    };
    /// The turn (tyre stuck, roll axis at [`TURN_AXIS_ELEVATION_RAD`]): as
    /// [`BalanceWeights::WHEELIE`] without heading or yaw-rate weight (the tyre holds the
    /// heading between pulses), the wheel's rate to 30 rad/s and `tau_b` to 40 N·m (the
    /// measured configuration of `behaviours/tests/wheelie_ratchet.rs`).
    pub const TURN: BalanceWeights = BalanceWeights {
        state: [
            0.1,
            0.1,
            f64::INFINITY,
            1.0,
            f64::INFINITY,
            1.0,
            1.0,
            4.0,
            30.0,
            6.0,
            f64::INFINITY,
        ],
        input: [600.0, 40.0, 40.0],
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
            f64::INFINITY,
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
    /// Design the law at `(q0, w0)` under `contact`. The tyre's scrub is left out of the
    /// design model (it is a Coulomb torque: linearised at rest it would be a viscous
    /// yaw damper of `(2/3) mu N a / omega_eps` = 64 N·m·s/rad, which the turn must
    /// overcome, not rely on); the plant keeps it and the law rejects it as a
    /// disturbance.
    pub fn design(
        model: &WheelieModel,
        contact: Contact,
        q0: [f64; NQ],
        w0: Inputs,
        weights: &BalanceWeights,
    ) -> Result<Self, DesignError> {
        let (a, b) = lqr::linearise(&model.without_scrub(), contact, &q0, &w0);
        Self::from_linearisation(&a, &b, q0, w0, weights)
    }

    /// The discrete LQR of a continuous linearisation `(A, B)` at the design step.
    fn from_linearisation(
        a: &SMatrix<f64, NZ, NZ>,
        b: &SMatrix<f64, NZ, NW>,
        q0: [f64; NQ],
        w0: Inputs,
        weights: &BalanceWeights,
    ) -> Result<Self, DesignError> {
        let (ad, bd) = lqr::discretise(a, b, DESIGN_STEP_S);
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

    /// Design the law at the steady rolling state `(q0, u0, w0)` ([`lqr::linearise_at`]).
    pub fn design_at(
        model: &WheelieModel,
        contact: Contact,
        q0: [f64; NQ],
        u0: &[f64; NU],
        w0: Inputs,
        weights: &BalanceWeights,
    ) -> Result<Self, DesignError> {
        let (a, b) = lqr::linearise_at(&model.without_scrub(), contact, &q0, u0, &w0);
        let (ad, bd) = lqr::discretise(&a, &b, DESIGN_STEP_S);
        // Discounted (`SCHEDULE_DISCOUNT` a tick): rolling, the yaw momentum's mode is
        // marginal, uncontrollable and weighted (the heading), and the undiscounted
        // Riccati iteration diverges; the discount leaves it alone and barely moves the
        // gains of the unstable modes (time constant 10 s against 0.3 s).
        let g = SCHEDULE_DISCOUNT.sqrt();
        let (qd, rd) = weights.diag();
        let k = lqr::dlqr(&(ad * g), &(bd * g), &qd, &rd)?;
        let spectral_radius = lqr::spectral_radius(&ad, &bd, &k);
        Ok(BalanceLaw {
            k,
            q0,
            w0,
            spectral_radius,
        })
    }

    /// Design a law at `(q0, w0)` for the front wheel up and the rear tyre stuck in yaw
    /// ([`lqr::linearise_yaw_held`]; with no heading weight the heading is not fed back,
    /// the tyre holds it). Used by the stick–slip ratchet measurement
    /// (`behaviours/tests/wheelie_ratchet.rs`, docs/wheelie.md §3.3); not yet by a behaviour.
    pub fn design_yaw_held(
        model: &WheelieModel,
        q0: [f64; NQ],
        w0: Inputs,
        weights: &BalanceWeights,
    ) -> Result<Self, DesignError> {
        let (a, b) = lqr::linearise_yaw_held(&model.without_scrub(), &q0, &w0);
        Self::from_linearisation(&a, &b, q0, w0, weights)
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
    /// The turn's law: at the static wheelie with the roll axis at
    /// [`TURN_AXIS_ELEVATION_RAD`], designed with the rear tyre stuck in yaw and no
    /// heading feedback ([`BalanceLaw::design_yaw_held`], [`BalanceWeights::TURN`]); the
    /// stick–slip ratchet of [`super::turn::StickSlipTurn`] runs on it.
    pub turn: BalanceLaw,
    /// The same design at the hold's wheelie (roll axis at 60°): the turn's tilts and the
    /// set-down's preparation run on it, the tyre stuck, the heading not fed back.
    pub hold_stuck: BalanceLaw,
    /// The hold law's gains designed at the steady rolling wheelie at each of
    /// [`SCHEDULE_SPEEDS_M_S`] (the rear wheel's gyroscopic coupling grows with the speed;
    /// the lift leaves the robot rolling at several m/s), interpolated by
    /// [`WheelieBalance::law_at_speed`].
    pub scheduled: [SMatrix<f64, NW, NZ>; SCHEDULE_LEN],
}

/// The rear wheel speeds at which the hold law is designed, m/s: −2 to 10 m/s every
/// 0.5 m/s (the lift's catch is at 6–8 m/s).
pub const SCHEDULE_SPEEDS_M_S: [f64; SCHEDULE_LEN] = {
    let mut v = [0.0; SCHEDULE_LEN];
    let mut i = 0;
    while i < SCHEDULE_LEN {
        v[i] = -2.0 + 0.5 * i as f64;
        i += 1;
    }
    v
};
/// The hold law is designed with [`BalanceWeights::WHEELIE_REST`] at this rear wheel speed
/// and slower, m/s (between it and the next design speed the gains blend).
pub const REST_SPEED_M_S: f64 = 0.5;

/// The discount a tick of the scheduled designs ([`BalanceLaw::design_at`]).
pub const SCHEDULE_DISCOUNT: f64 = 1.0 - 1e-4;
/// The number of scheduled designs.
pub const SCHEDULE_LEN: usize = 25;

/// Elevation of the balancer's roll axis during the turn, rad: 113°, past the vertical
/// (tilted back). There the wheel's reaction torque gives the frame, yaw free, no roll
/// acceleration (the roll reaction cancels the roll–yaw coupling of the pitched frame,
/// `M_theta,alpha`), so a fast spin-up yaws the frame without disturbing the roll (the
/// scrub's own coupling during the coast leaves 0.05° and 0.5°/s after a 5 rad/s pulse,
/// against 0.13° and 0.77°/s at 60°); with the tyre stuck the wheel keeps 78 % of the 60°
/// axis's roll authority
/// (docs/wheelie.md §3.3, `behaviours/tests/wheelie_ratchet.rs`).
pub const TURN_AXIS_ELEVATION_RAD: f64 = 113.0 * std::f64::consts::PI / 180.0;

/// Elevation of the balancer's roll axis above the horizontal in the wheelie, rad
/// (`psi - beta2`): 60°, so that the balancer wheel's reaction torque has a roll part
/// (`cos 60°` = 0.5 of it) and a yaw part (`sin 60°` = 0.87). From the search in
/// `docs/wheelie.md` §3.3: 40°–60° turn; 60° gave the smallest roll and pitch
/// excursions against the scrub.
pub const ROLL_AXIS_ELEVATION_RAD: f64 = 60.0 * std::f64::consts::PI / 180.0;

impl WheelieBalance {
    /// The second axis's angle that puts the roll axis `elevation` above the horizontal
    /// at the static wheelie (`beta2 = psi_e(beta2) - elevation`, a fixed point found by
    /// iteration; with the mass at the centre `psi_e` does not depend on `beta2`).
    pub fn tilted_beta2(model: &WheelieModel, elevation: f64) -> f64 {
        let mut b2 = model.wheelie_pitch(0.0) - elevation;
        for _ in 0..50 {
            b2 = model.wheelie_pitch(b2) - elevation;
        }
        b2
    }

    /// The second axis's angle that levels the roll axis (`elevation = 0`): its reaction
    /// acts wholly in roll, as on the upright bicycle of chapter 2.
    pub fn levelled_beta2(model: &WheelieModel) -> f64 {
        Self::tilted_beta2(model, 0.0)
    }

    /// The wheelie's design: the roll axis at [`ROLL_AXIS_ELEVATION_RAD`].
    pub fn nominal(model: WheelieModel) -> Result<Self, DesignError> {
        Self::new(model, Self::tilted_beta2(&model, ROLL_AXIS_ELEVATION_RAD))
    }

    /// Design both laws for `model`, with the nominal wheelie at `beta2_0`.
    pub fn new(model: WheelieModel, beta2_0: f64) -> Result<Self, DesignError> {
        Self::with_weights(
            model,
            beta2_0,
            &BalanceWeights::WHEELIE,
            &BalanceWeights::WHEELIE_REST,
        )
    }

    /// The same with the hold law's weights `weights` when rolling and `rest` at
    /// [`REST_SPEED_M_S`] and slower (the other laws keep theirs).
    pub fn with_weights(
        model: WheelieModel,
        beta2_0: f64,
        weights: &BalanceWeights,
        rest: &BalanceWeights,
    ) -> Result<Self, DesignError> {
        let (q0, w0) = model
            .static_wheelie(0.0, beta2_0)
            .ok_or(DesignError::Singular)?;
        let law = BalanceLaw::design_at(&model, Contact::RearOnly, q0, &[0.0; NU], w0, rest)?;
        let mut qg = [0.0; NQ];
        qg[q::BETA2] = 0.0;
        let wg = model.holding_inputs(&qg);
        let ground =
            BalanceLaw::design(&model, Contact::BothWheels, qg, wg, &BalanceWeights::GROUND)?;
        let (qt, wt) = model
            .static_wheelie(0.0, Self::tilted_beta2(&model, TURN_AXIS_ELEVATION_RAD))
            .ok_or(DesignError::Singular)?;
        let turn = BalanceLaw::design_yaw_held(&model, qt, wt, &BalanceWeights::TURN)?;
        let hold_stuck = BalanceLaw::design_yaw_held(&model, q0, w0, &BalanceWeights::TURN)?;
        let mut scheduled = [law.k; SCHEDULE_LEN];
        for (k, v) in scheduled.iter_mut().zip(SCHEDULE_SPEEDS_M_S) {
            let mut u0 = [0.0; NU];
            u0[u::PHI] = v / model.consts.r;
            let w = if v.abs() <= REST_SPEED_M_S {
                rest
            } else {
                weights
            };
            *k = BalanceLaw::design_at(&model, Contact::RearOnly, q0, &u0, w0, w)?.k;
        }
        Ok(WheelieBalance {
            scheduled,
            model,
            law,
            ground,
            beta2_0,
            turn,
            hold_stuck,
        })
    }

    /// The reference for balancer angles `(beta, beta2)` moving at `(beta', beta2')`,
    /// at wheel speed `v` m/s, heading `theta` turning at `theta_dot`. `None` if the
    /// static equilibrium does not exist there.
    #[allow(clippy::too_many_arguments)]
    pub fn reference(
        &self,
        beta: f64,
        beta2: f64,
        beta_dot: f64,
        beta2_dot: f64,
        v: f64,
        theta: f64,
        theta_dot: f64,
    ) -> Option<WheelieReference> {
        let (mut qe, w) = self.model.static_wheelie(beta, beta2)?;
        qe[q::THETA] = theta;
        let mut ue = [0.0; NU];
        ue[u::BETA] = beta_dot;
        ue[u::BETA2] = beta2_dot;
        ue[u::PHI] = v / self.model.consts.r;
        ue[u::THETA] = theta_dot;
        Some(WheelieReference {
            z: lqr::state_of(&qe, &ue),
            w_ff: w,
        })
    }

    /// The hold law with its gains interpolated to the rear wheel speed `v` m/s between
    /// the designs at [`SCHEDULE_SPEEDS_M_S`] (held at the ends).
    pub fn law_at_speed(&self, v: f64) -> BalanceLaw {
        let v0 = SCHEDULE_SPEEDS_M_S[0];
        let step = SCHEDULE_SPEEDS_M_S[1] - v0;
        let s = ((v - v0) / step).clamp(0.0, (SCHEDULE_LEN - 1) as f64);
        let i = (s.floor() as usize).min(SCHEDULE_LEN - 2);
        let f = s - i as f64;
        BalanceLaw {
            k: self.scheduled[i] * (1.0 - f) + self.scheduled[i + 1] * f,
            ..self.law
        }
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
