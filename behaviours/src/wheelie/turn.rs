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

/// Settings of the stick–slip ratchet turn ([`StickSlipTurn`], docs/wheelie.md §3.3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RatchetSettings {
    /// Balancer wheel speed of each pulse's fast spin-up, rad/s.
    pub pulse_speed_rad_s: f64,
    /// Wheel torque of the slow spin-down, N·m: its yaw share `tau sin(e)` well below the
    /// tyre's kinetic scrub, so the tyre stays stuck.
    pub slow_torque_nm: f64,
    /// Torque of the fast spin-up, N·m (the drive's envelope limits it further).
    pub swing_torque_nm: f64,
    /// The coast ends when the frame's yaw rate falls below this, rad/s (the tyre has
    /// stuck again).
    pub coast_end_rate_rad_s: f64,
    /// Shortest coast, s.
    pub coast_min_s: f64,
    /// The next pulse starts once the wheel is slower than this, rad/s.
    pub wheel_rest_rad_s: f64,
    /// Time to move the second axis between the hold's and the turn's roll-axis
    /// elevation (the wheel at rest and free, the roll unattended: short), s.
    pub tilt_s: f64,
    /// Share of the kinetic scrub torque the wheel's yaw torque may take while the tyre
    /// is stuck (the roll law's torque is clamped to it).
    pub stuck_torque_share: f64,
    /// Between pulses (and after the tilt in), an observed roll beyond this sends the
    /// sequence back to the hold: the roll axis tilts back to the hold's elevation, where
    /// the hold law has the full drive (region 0.8°, its wheel-speed loop), and the turn
    /// resumes from there, rad. The stuck tyre's share of torque (3.1 N·m) recovers about
    /// a tenth of a degree (docs/wheelie.md §3.4).
    pub retreat_roll_rad: f64,
    /// ... as does the balancer wheel faster than this, rad/s (the stuck law cannot hold
    /// the roll and the wheel runs away towards its no-load speed).
    pub retreat_wheel_rad_s: f64,
}

impl Default for RatchetSettings {
    /// The measured configuration (`behaviours/tests/wheelie_ratchet.rs`): 3 rad/s
    /// pulses, a 2 N·m spin-down (yaw share 1.84 N·m against the 3.2 N·m kinetic scrub),
    /// full swing torque, the coast ending below 0.02 rad/s; faster pulses (3.5 and
    /// 4 rad/s) lose the roll. The retreat: 0.1° of observed roll (about the stuck law's
    /// region) or 12 rad/s of wheel: through the sensors the narrow alley's turn then
    /// completes on seeds 1–3 (docs/wheelie.md §5); on the bare plant, from a perfect
    /// state, the pulses never reach it (roll at most 0.07°, wheel 9.2 rad/s) and the
    /// sequence tests turn exactly as before. 0.06° and 8 rad/s also complete through the
    /// sensors but retreat on the bare plant too.
    fn default() -> Self {
        RatchetSettings {
            pulse_speed_rad_s: 3.0,
            slow_torque_nm: 1.0,
            swing_torque_nm: 80.0,
            coast_end_rate_rad_s: 0.02,
            coast_min_s: 0.05,
            wheel_rest_rad_s: 0.5,
            tilt_s: 0.5,
            stuck_torque_share: 0.9,
            retreat_roll_rad: 0.1f64.to_radians(),
            retreat_wheel_rad_s: 12.0,
        }
    }
}

/// The stage of a stick–slip pulse.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PulseStage {
    /// The wheel spun up fast: the frame's yaw torque breaks the tyre loose.
    Swing,
    /// The wheel free, the frame coasting against the kinetic scrub.
    Coast,
    /// The wheel spun down slowly, the tyre stuck.
    Slow,
}

/// What the ratchet asks of the balancer wheel this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PulseCommand {
    /// Feedforward torque on the roll axis, N·m.
    pub tau_ff: f64,
    /// The wheel's speed reference, rad/s (`None`: no feedback on the wheel's speed).
    pub beta_dot_ref: Option<f64>,
    /// The roll law may act through the wheel (the tyre is stuck), its torque within
    /// `±limit_nm`; `None`: the wheel's torque is the feedforward alone (slipping).
    pub roll_limit_nm: Option<f64>,
}

/// The stick–slip ratchet: pulses of the balancer wheel that turn the robot on its rear
/// tyre, each a fast spin-up (the tyre slips, the frame gains yaw momentum), a coast
/// (the kinetic scrub stops the frame) and a slow spin-down (the tyre sticks and takes
/// the wheel's momentum back), repeated towards the target. Net yaw per pulse, from the
/// momentum balance: `(J omega_p sin e)^2 / (2 I_zz tau_k)` (docs/wheelie.md §3.3).
/// A pure state machine: no allocation, no clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StickSlipTurn {
    settings: RatchetSettings,
    /// The wheel's inertia about its axis with the frame held (`M_beta,beta`), kg m².
    wheel_inertia: f64,
    /// The sign of `beta'` that yaws the frame positive.
    direction: f64,
    /// The yaw share of the wheel's torque, `sin(e)`.
    yaw_share: f64,
    /// The tyre's kinetic scrub torque, N·m.
    scrub_nm: f64,
    stage: PulseStage,
    t_in: f64,
    w_ref: f64,
    goal: f64,
    pulses: usize,
}

impl StickSlipTurn {
    /// A ratchet on `model` at the static wheelie `q0` with the roll axis `elevation` rad
    /// above the horizontal.
    pub fn new(
        model: &WheelieModel,
        q0: &[f64; NQ],
        elevation: f64,
        settings: RatchetSettings,
    ) -> Self {
        let m = model.mass_matrix(q0);
        StickSlipTurn {
            settings,
            wheel_inertia: m[(u::BETA, u::BETA)],
            // With H_z = 0, theta' = -(M_theta,beta / M_theta,theta) beta'.
            direction: -m[(u::THETA, u::BETA)].signum(),
            yaw_share: elevation.sin(),
            scrub_nm: model.scrub_torque_max_nm,
            stage: PulseStage::Swing,
            t_in: 0.0,
            w_ref: 0.0,
            goal: 0.0,
            pulses: 0,
        }
    }

    /// Start the pulses (the wheel at rest).
    pub fn start(&mut self) {
        self.stage = PulseStage::Slow;
        self.t_in = 0.0;
        self.w_ref = 0.0;
        self.pulses = 0;
    }

    /// The largest wheel torque while the tyre is stuck, N·m: the settings' share of the
    /// kinetic scrub over the torque's yaw share `sin(e)`.
    pub fn stuck_limit_nm(&self) -> f64 {
        self.settings.stuck_torque_share * self.scrub_nm / self.yaw_share.abs().max(1e-3)
    }

    /// Pulses begun so far.
    pub fn pulses(&self) -> usize {
        self.pulses
    }

    /// The current stage.
    pub fn stage(&self) -> PulseStage {
        self.stage
    }

    /// One tick: `remaining` the signed heading still to turn (rad), `tolerance` when to
    /// stop (rad), `beta_dot` the wheel's speed and `yaw_rate` the frame's. Returns the
    /// command and whether the turn is done (the heading within tolerance and the wheel
    /// at rest).
    pub fn update(
        &mut self,
        remaining: f64,
        tolerance: f64,
        beta_dot: f64,
        yaw_rate: f64,
        dt: f64,
    ) -> (PulseCommand, bool) {
        let s = &self.settings;
        self.t_in += dt;
        let stuck_limit = self.stuck_limit_nm();
        match self.stage {
            PulseStage::Swing => {
                if (beta_dot - self.goal) * self.goal.signum() >= 0.0 {
                    self.stage = PulseStage::Coast;
                    self.t_in = 0.0;
                    self.w_ref = beta_dot;
                } else {
                    return (
                        PulseCommand {
                            tau_ff: s.swing_torque_nm * self.goal.signum(),
                            beta_dot_ref: None,
                            roll_limit_nm: None,
                        },
                        false,
                    );
                }
            }
            PulseStage::Coast => {
                if self.t_in > s.coast_min_s && yaw_rate.abs() < s.coast_end_rate_rad_s {
                    self.stage = PulseStage::Slow;
                    self.t_in = 0.0;
                }
            }
            PulseStage::Slow => {}
        }
        match self.stage {
            PulseStage::Coast => (
                PulseCommand {
                    tau_ff: 0.0,
                    beta_dot_ref: Some(self.w_ref),
                    roll_limit_nm: None,
                },
                false,
            ),
            _ => {
                let step = s.slow_torque_nm / self.wheel_inertia * dt;
                let mut tau_ff = 0.0;
                if self.w_ref.abs() <= step {
                    self.w_ref = 0.0;
                } else {
                    self.w_ref -= step * self.w_ref.signum();
                    tau_ff = -s.slow_torque_nm * self.w_ref.signum();
                }
                let at_rest = self.w_ref == 0.0 && beta_dot.abs() < s.wheel_rest_rad_s;
                if at_rest && remaining.abs() >= tolerance {
                    // The next pulse, towards the target.
                    self.stage = PulseStage::Swing;
                    self.t_in = 0.0;
                    self.goal = remaining.signum() * self.direction * s.pulse_speed_rad_s;
                    self.pulses += 1;
                }
                (
                    PulseCommand {
                        tau_ff,
                        beta_dot_ref: Some(self.w_ref),
                        roll_limit_nm: Some(stuck_limit),
                    },
                    at_rest && remaining.abs() < tolerance,
                )
            }
        }
    }
}
