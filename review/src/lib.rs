//! # draisine-review
//!
//! What a Draisine log says, for a person: the run's [`Review`] (outcome, modes,
//! failsafes, actuators at their limits), its events and CSV tables ([`review`]), the
//! thesis-style figures of a run and the planned path of a mission before any run
//! ([`figures`]). It reads logs through `draisine-log`.

pub mod figures;
pub mod review;

pub use review::Review;
