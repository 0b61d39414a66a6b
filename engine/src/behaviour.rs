//! The [`Behaviour`] trait: a controller the engine runs in a mode.
//!
//! A mode names its behaviours; each drives a set of actuator [`Channels`]. The compiler
//! rejects a mode in which two behaviours drive the same channel, so the runtime can take
//! every channel of the [`Command`] from its one owner. Controllers that must share an
//! actuator (balance and tracking both steer, weighted by γ) are one composite behaviour.

use crate::plant::{Actuator, Command, Observation};

/// Actuator channels of a [`Command`], as a bit set: bit [`Actuator::index`] for each
/// actuator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct Channels(pub u8);

impl Channels {
    /// No channel.
    pub const NONE: Channels = Channels(0);
    /// Balancer torque `tau_b`.
    pub const TAU_B: Channels = Channels::of(Actuator::Balancer);
    /// Steering torque `tau_sigma`.
    pub const TAU_SIGMA: Channels = Channels::of(Actuator::Steering);
    /// Rear wheel force `F_r` (and the brake).
    pub const F_R: Channels = Channels::of(Actuator::RearWheel);
    /// Linear motor target.
    pub const SHIFT: Channels = Channels::of(Actuator::Shift);
    /// Second balancer axis torque.
    pub const TAU_B2: Channels = Channels::of(Actuator::BalancerPitch);
    /// Every channel.
    pub const ALL: Channels = Channels((1 << Actuator::COUNT) - 1);

    /// The channel of one actuator.
    pub const fn of(actuator: Actuator) -> Channels {
        Channels(1 << actuator.index())
    }
    /// The actuators in the set, in index order.
    pub fn actuators(self) -> impl Iterator<Item = Actuator> {
        Actuator::ALL
            .into_iter()
            .filter(move |&a| self.contains(Channels::of(a)))
    }
    /// Union of two sets.
    pub const fn union(self, other: Channels) -> Channels {
        Channels(self.0 | other.0)
    }
    /// True when the two sets share a channel.
    pub const fn intersects(self, other: Channels) -> bool {
        self.0 & other.0 != 0
    }
    /// True when every channel of `other` is in `self`.
    pub const fn contains(self, other: Channels) -> bool {
        self.0 & other.0 == other.0
    }
}

impl std::ops::BitOr for Channels {
    type Output = Channels;
    fn bitor(self, rhs: Channels) -> Channels {
        self.union(rhs)
    }
}

/// The mode's set-points for this tick, handed to every active behaviour.
///
/// The geometry of a path segment is given to a tracking behaviour when it is built (by
/// the registry, at compile time), so nothing is allocated per tick; the reference carries
/// only what changes from tick to tick or is chosen by the mission.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reference {
    /// Time since the mode was entered, s.
    pub time_in_mode_s: f64,
    /// Speed set-point of the rear wheel, m/s (after the mission's speed profile).
    pub speed: f64,
    /// The speed set-point is ramping back to the profile at its acceleration (a path
    /// segment resumed with `reset: Resume`): a tracker follows `speed`, not its profile,
    /// until this clears.
    pub ramping: bool,
    /// Roll set-point, rad (0 for upright; a lean held by the balancer).
    pub alpha_ref: f64,
    /// Weighting gain γ between steering and balancer (CONTROL-NOTES: 0, 1, 2).
    pub gamma: f64,
}

/// What a behaviour reports back to the engine after an update: the signals guards and
/// summaries read (`segment_done`, `distance`, path error).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BehaviourStatus {
    /// The behaviour's segment is finished (end of path reached, turn completed).
    pub segment_done: bool,
    /// Progress along the behaviour's path, m (0 for behaviours without a path).
    pub progress_m: f64,
    /// Signed lateral error of the rear contact from the path, m (0 without a path).
    pub lateral_error_m: f64,
    /// True when this behaviour tracks a path (so `lateral_error_m` is meaningful).
    pub tracks_path: bool,
}

/// A controller run by the engine in a mode.
///
/// `update` is called once per tick and must not allocate, block or read a clock.
pub trait Behaviour: Send {
    /// A short name for logs (`"balance"`, `"track"`, ...).
    fn name(&self) -> &str;
    /// The actuator channels this behaviour drives.
    fn drives(&self) -> Channels;
    /// Re-initialise from the current observation so the command does not jump on entry
    /// to a mode (bumpless transfer).
    fn reset(&mut self, observation: &Observation);
    /// One control step: the command for the channels this behaviour drives (other fields
    /// are ignored by the runtime).
    fn update(&mut self, observation: &Observation, reference: &Reference, dt: f64) -> Command;
    /// Signals for guards and summaries, as of the last `update`.
    fn status(&self) -> BehaviourStatus {
        BehaviourStatus::default()
    }
}

/// Take each channel of `from` that `channels` names into `into`.
pub fn merge_channels(into: &mut Command, from: &Command, channels: Channels) {
    if channels.contains(Channels::TAU_B) {
        into.tau_b = from.tau_b;
    }
    if channels.contains(Channels::TAU_SIGMA) {
        into.tau_sigma = from.tau_sigma;
    }
    if channels.contains(Channels::F_R) {
        into.f_r = from.f_r;
        into.brake = from.brake;
    }
    if channels.contains(Channels::TAU_B2) {
        into.tau_b2 = from.tau_b2;
    }
    if channels.contains(Channels::SHIFT) {
        into.shift_target = from.shift_target;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merge_takes_only_owned_channels() {
        let mut into = Command::default();
        let from = Command {
            tau_b: 1.0,
            tau_sigma: 2.0,
            f_r: 3.0,
            tau_b2: 4.0,
            shift_target: 5.0,
            brake: true,
        };
        merge_channels(&mut into, &from, Channels::TAU_B | Channels::F_R);
        assert_eq!(into.tau_b, 1.0);
        assert_eq!(into.tau_sigma, 0.0);
        assert_eq!(into.f_r, 3.0);
        assert!(into.brake);
        assert_eq!(into.tau_b2, 0.0);
        assert_eq!(into.shift_target, 0.0);
    }

    #[test]
    fn channel_sets() {
        let a = Channels::TAU_B | Channels::SHIFT;
        assert!(a.intersects(Channels::SHIFT));
        assert!(!a.intersects(Channels::F_R));
        assert!(Channels::ALL.contains(a));
    }
}
