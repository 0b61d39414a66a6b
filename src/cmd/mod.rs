//! One module per subcommand: argument types and the wiring of the crates.

pub mod graph;
pub mod model;
pub mod plot;
pub mod progress;
pub mod review;
pub mod run;
pub mod setup;
pub mod sim;
pub mod sweep;
pub mod validate;
