//! # draisine-sim
//!
//! The built-in simulator of the thesis robot (Keo 2010, chapter 2): parameters, models,
//! integrators, sensors, disturbances and faults. Implements `draisine_engine::Plant`.
//!
//! - [`case1`]: the bicycle with only a balancer, (2.30).
//! - [`full`]: the full model (2.26) with joint locks (2.27)–(2.28).
//! - [`flywheel`]: the flywheel balancer of chapter 5 (linear motor moving the mass).
//! - [`plant`]: [`SimPlant`], the `Plant` with actuators, sensors, disturbances, faults.
//! - [`ode`]: RK4 and Dormand–Prince 5(4) with events, generic over [`ode::OdeSystem`].

pub mod case1;
pub mod disturb;
pub mod flywheel;
pub mod full;
pub mod linear;
pub mod ode;
pub mod params;
pub mod plant;
pub mod response;
pub mod sensors;
pub mod trig;

pub use ode::{Dopri5, Dopri5Options, OdeSystem};
pub use params::ModelParams;
pub use plant::{Configuration, ObservationSource, SimOptions, SimPlant};
