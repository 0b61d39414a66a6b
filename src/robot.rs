//! The whole robot file: the simulator's part ([`Robot`]: Table 2.1's parameters, the
//! sensors, the flywheel and the engine's `limits`) and the drivers' `bus` section, read
//! from one file. It lives in the root crate, the one crate that reaches both, so that
//! neither the simulator nor the engine names the bus.

use std::path::Path;

use draisine_drivers::bus::{self, BusNodes, BusSection};
use draisine_engine::limits::Limits;
use draisine_engine::mission::check::{self, Checked};
use draisine_engine::mission::parse::{self, Loaded};
use draisine_engine::registry::BehaviourRegistry;
use draisine_engine::source::Diagnostics;
use draisine_sim::robot::Robot;

/// A robot file, every section read.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotFile {
    /// The robot as the simulator, the behaviours and the engine read it.
    pub robot: Robot,
    /// How its drives and sensors sit on the CAN bus (`None`: the file has no `bus`).
    pub bus: Option<BusSection>,
}

/// Read, parse and validate the robot file at `path`, every section.
pub fn load_file(path: &Path) -> Result<RobotFile, Diagnostics> {
    let robot = draisine_sim::robot::load_file(path)?;
    let bus = bus::load_file(path)?;
    Ok(RobotFile { robot, bus })
}

/// The robot file the mission names (or `override_path`), a failure reported at the
/// mission's `robot` field.
pub fn load_for(loaded: &Loaded, override_path: Option<&Path>) -> Result<RobotFile, Diagnostics> {
    parse::load_robot(loaded, override_path, load_file)
}

impl RobotFile {
    /// Check `loaded` against `limits` and `registry`'s behaviours, its bus and node
    /// faults against this robot's bus
    /// (every CANopen node and drive when the file has no `bus` section).
    pub fn check(
        &self,
        loaded: &Loaded,
        limits: &Limits,
        registry: &dyn BehaviourRegistry,
    ) -> Result<Checked, Diagnostics> {
        let nodes = self.bus.as_ref().map_or(BusNodes::every(), BusNodes::of);
        check::check_with(loaded, limits, registry, &nodes)
    }
}
