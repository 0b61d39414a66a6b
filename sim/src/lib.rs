//! # draisine-sim
//!
//! The built-in simulator of the thesis robot (Keo 2010, chapter 2): parameters, models,
//! integrators, sensors, disturbances and faults. Implements `draisine_engine::Plant`.
//!
//! - [`robot`]: the robot file ([`robot::Robot`]): Table 2.1's parameters, the sensors
//!   and the flywheel hardware, with the engine's `limits` section.
//! - [`params`]: [`ModelParams`], Table 2.1 in SI (from a robot file, or sampled from its
//!   ranges for sweeps).
//! - [`case1`]: the bicycle with only a balancer, (2.30) ([`case1::BalancerOnly`]).
//! - [`full`]: the full model (2.26) with the MODEL-NOTES corrections and joint locks
//!   (2.27)–(2.28) ([`full::FullModel`], [`full::Locks`]).
//! - [`flywheel`]: the flywheel balancer of chapter 5 (linear motor moving the mass).
//! - [`ode`]: RK4 and Dormand–Prince 5(4) with dense output and events, generic over
//!   [`ode::OdeSystem`] (the wheelie model reuses them).
//! - [`linear`]: (2.31), (2.32), (2.34), (2.38), numerical Jacobians, eigenvalues.
//! - [`response`]: zero-input responses (Figs 2.10–2.12), `draisine model response`.
//! - [`plant`]: [`SimPlant`], the `Plant` with actuators, sensors ([`sensors`]) and the
//!   scenario's disturbances and faults ([`disturb`]).
//! - [`trig`]: the fast `sin_cos` of the right-hand sides.

pub mod case1;
pub mod disturb;
pub mod drive;
pub mod flywheel;
pub mod full;
pub mod linear;
pub mod ode;
pub mod params;
pub mod plant;
pub mod response;
pub mod robot;
pub mod sensors;
pub mod trig;
pub mod wheelie;

pub use ode::{Dopri5, Dopri5Options, OdeSystem};
pub use params::ModelParams;
pub use plant::{Configuration, GROUND_CONTACT_RAD, ObservationSource, SimOptions, SimPlant};
