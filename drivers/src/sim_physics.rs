//! The simulator behind the robot emulator (feature `emulator-sim`): [`SimPhysics`]
//! implements [`EmulatedPhysics`] with `draisine-sim`'s [`SimPlant`], so
//! `draisine run --emulate` drives the same model `draisine sim` does, through the whole
//! driver stack. This is the only place the drivers name the simulator.

use draisine_engine::scenario::Scenario;
use draisine_engine::{Command, Measurement, Plant, PlantError};
use draisine_sim::plant::{ObservationSource, SimOptions, SimPlant};
use draisine_sim::robot::Robot;

use crate::emulator::EmulatedPhysics;

/// The simulator as the emulated robot's physics: the actuation the emulated drives
/// produce goes in as the plant's command; the simulator's sensor models (noise, bias,
/// quantisation, rates) give the values the emulated IMU, encoders and drives report.
#[derive(Debug)]
pub struct SimPhysics {
    plant: SimPlant,
}

impl SimPhysics {
    /// The simulator for `robot` with the mission's `scenario` (disturbances and
    /// sensor/actuator faults), seeded with `seed`.
    pub fn new(robot: &Robot, scenario: &Scenario, seed: u64) -> SimPhysics {
        let options = SimOptions {
            seed,
            ..SimOptions::default()
        };
        SimPhysics {
            plant: SimPlant::new(robot, scenario, options, ObservationSource::PerfectState),
        }
    }

    /// The simulator (its true state, for summaries and comparisons).
    pub fn plant(&self) -> &SimPlant {
        &self.plant
    }
}

impl EmulatedPhysics for SimPhysics {
    fn step(&mut self, actuation: &Command, dt: f64) -> Result<Measurement, PlantError> {
        self.plant.actuate(actuation);
        self.plant.advance(dt)?;
        Ok(*self.plant.measurement())
    }

    fn measure(&self) -> Measurement {
        *self.plant.measurement()
    }

    fn truth(&self) -> Option<draisine_engine::Observation> {
        Some(self.plant.truth())
    }
}
