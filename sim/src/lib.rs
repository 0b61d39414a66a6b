//! # draisine-sim
//!
//! The built-in simulator of the thesis robot (Keo 2010, chapter 2): parameters, models,
//! integrators, sensors, disturbances and faults. Implements `draisine_engine::Plant`.

pub mod wheelie;
