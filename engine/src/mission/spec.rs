//! What a mode asks of its behaviour ([`BehaviourSpec`]): written by the mission, resolved
//! by the check stage, read by the registry that builds the behaviour. Specs say what a
//! mode must do, never how a controller does it.

use std::sync::Arc;

use crate::mission::path::{Path, SpeedProfile, Turn};

/// Which balancing device configuration a mode uses (the flywheel balancer of Keo et al.).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum BalanceKind {
    /// Mass out on the arm: the balancer shifts the centre of gravity (holds a lean,
    /// clears obstacles).
    #[default]
    Balancer,
    /// Mass at the centre: a reaction wheel (large disturbances, turns freely).
    Flywheel,
    /// The switching law picks balancer or flywheel from the state (with hysteresis).
    Switching,
}

/// Which balance control law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Controller {
    /// Output zeroing on the momentum chain (CONTROL-NOTES).
    #[default]
    OutputZeroing,
    /// LQR on the linearised model (2.41): the baseline.
    Lqr,
}

/// How a mode balances.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BalanceSpec {
    /// Balancer, flywheel or switching.
    pub kind: BalanceKind,
    /// The control law.
    pub controller: Controller,
    /// Weighting gain γ between steering and balancer: 0 = balancer only; > 0 =
    /// cooperative (steering and balancer), the thesis' experiments used 1 and 2.
    pub gamma: f64,
}

impl Default for BalanceSpec {
    fn default() -> Self {
        BalanceSpec {
            kind: BalanceKind::Balancer,
            controller: Controller::OutputZeroing,
            gamma: 0.0,
        }
    }
}

/// The phases of a wheelie turn, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum WheeliePhase {
    /// Lift the front wheel (ends on `front_wheel_lifted`).
    Lift,
    /// Turn on the rear wheel (ends on `segment_done` when the angle is reached).
    Turn,
    /// Put the front wheel down (ends on `landed`).
    Land,
}

/// What a mode asks of its behaviour.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub enum BehaviourSpec {
    /// Balance at a standstill (zero speed set-point).
    Stationary {
        /// How to balance.
        balance: BalanceSpec,
    },
    /// Track a path segment with a speed profile while balancing. `segment_done` when
    /// the end of the path is reached.
    Track {
        /// How to balance.
        balance: BalanceSpec,
        /// The segment, sampled in world coordinates.
        #[serde(skip)]
        path: Arc<Path>,
        /// The speed set-point along it.
        profile: SpeedProfile,
    },
    /// Come to a stop at `decel` and hold, braked, while balancing. `segment_done` once
    /// stopped.
    Stop {
        /// How to balance.
        balance: BalanceSpec,
        /// Deceleration, m/s².
        decel_m_s2: f64,
    },
    /// One phase of a wheelie turn.
    Wheelie {
        /// How to balance in the frontal plane.
        balance: BalanceSpec,
        /// Which phase.
        phase: WheeliePhase,
        /// Heading change of the whole turn, rad (> 0).
        angle_rad: f64,
        /// Direction of the turn.
        turn: Turn,
        /// Forward speed during the turn, m/s.
        speed_m_s: f64,
    },
}

impl BehaviourSpec {
    /// How the mode balances.
    pub fn balance(&self) -> &BalanceSpec {
        match self {
            BehaviourSpec::Stationary { balance }
            | BehaviourSpec::Track { balance, .. }
            | BehaviourSpec::Stop { balance, .. }
            | BehaviourSpec::Wheelie { balance, .. } => balance,
        }
    }

    /// A short name of the kind of behaviour, for logs and graphs.
    pub fn kind_name(&self) -> &'static str {
        match self {
            BehaviourSpec::Stationary { .. } => "stationary",
            BehaviourSpec::Track { .. } => "track",
            BehaviourSpec::Stop { .. } => "stop",
            BehaviourSpec::Wheelie {
                phase: WheeliePhase::Lift,
                ..
            } => "wheelie-lift",
            BehaviourSpec::Wheelie {
                phase: WheeliePhase::Turn,
                ..
            } => "wheelie-turn",
            BehaviourSpec::Wheelie {
                phase: WheeliePhase::Land,
                ..
            } => "wheelie-land",
        }
    }
}
