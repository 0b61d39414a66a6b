//! Everything a run needs, loaded once: the mission file and its includes, the robot file,
//! the gain table and the robot's wheelie section, put through the check stages with
//! the registry of `draisine-behaviours` ([`Inputs::load`]). Every command, bench and test
//! that loads a mission goes through it, so the load-and-check sequence exists once; see
//! `docs/pipeline.md` for the path a mission takes from here to the first tick.

use std::path::{Path, PathBuf};

use draisine_behaviours::gains::GainTable;
use draisine_behaviours::registry::Registry;
use draisine_behaviours::wheelie::check::TurnEnvelope;
use draisine_engine::limits::Limits;
use draisine_engine::mission::check::Checked;
use draisine_engine::mission::parse::{self, Loaded};
use draisine_engine::registry::BehaviourRegistry;
use draisine_engine::runtime::{BuildError, Runtime};
use draisine_engine::source::Diagnostics;
use draisine_sim::robot::Robot;
use draisine_sim::wheelie::WheelieParams;

/// What the operator chose instead of what the mission names.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// This robot file instead of the one the mission names.
    pub robot: Option<PathBuf>,
    /// This gain table instead of `<robot name>-gains.ron` beside the robot file.
    pub gains: Option<PathBuf>,
    /// Wheelie turns are held to what passes on the bare wheelie plant
    /// ([`TurnEnvelope::ON_THE_WHEELIE_PLANT`]) instead of the tested envelope
    /// (`draisine sim --untested-wheelie` only: a dry run to work on the turn, never a
    /// mission for the robot).
    pub untested_wheelie: bool,
}

impl Overrides {
    /// What these overrides let through that the checks would not (printed before the
    /// run, recorded in its log).
    pub fn warnings(&self) -> Vec<String> {
        if !self.untested_wheelie {
            return Vec::new();
        }
        let wide = TurnEnvelope::ON_THE_WHEELIE_PLANT.angle_max_rad;
        let (lo, hi) = TurnEnvelope::TESTED.angle_gap_rad;
        vec![format!(
            "--untested-wheelie: wheelie turns of any angle up to {:.0}° are accepted, also \
             those the tested envelope leaves out ({:.0}° to {:.0}°, and beyond {:.0}°; \
             docs/wheelie.md §5.1): a dry run only",
            wide.to_degrees(),
            lo.to_degrees(),
            hi.to_degrees(),
            TurnEnvelope::TESTED.angle_max_rad.to_degrees()
        )]
    }
}

/// Why the inputs could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The mission or its robot file could not be read (located diagnostics).
    #[error("{0}")]
    Files(Diagnostics),
    /// A file beside the robot file could not be read: the gain table or the wheelie
    /// section.
    #[error("{0}")]
    Beside(String),
    /// The mission failed its checks (located diagnostics).
    #[error("{0}")]
    Check(Diagnostics),
}

/// A mission that passed its checks, with what it was checked against and what a run of
/// it needs.
pub struct Inputs {
    /// The files as loaded.
    pub loaded: Loaded,
    /// The robot file (the simulator's, the behaviours' and the engine's part).
    pub robot: Robot,
    /// Its `bus` section, if it has one (the drivers').
    pub bus: Option<draisine_drivers::bus::BusSection>,
    /// Where the robot file was read from.
    pub robot_path: PathBuf,
    /// The gain table of the behaviours.
    pub gains: GainTable,
    /// The robot's wheelie section (`<robot name>-wheelie.ron` beside the robot file),
    /// when there is one: the simulator's wheelie plant is built from it.
    pub wheelie: Option<WheelieParams>,
    /// The behaviours, which checked the mission and build its runtime.
    pub registry: Registry,
    /// The limits the mission was checked against (and commands are clamped to): the
    /// robot's, narrowed by the registry's envelope.
    pub limits: Limits,
    /// The checked mission: its automaton, scenario and the registry's notes.
    pub checked: Checked,
    /// What the checks let through only because the operator asked for it.
    pub warnings: Vec<String>,
}

impl Inputs {
    /// Load `mission` and what it names (or `overrides` says), and check it.
    pub fn load(mission: &Path, overrides: &Overrides) -> Result<Inputs, LoadError> {
        let loaded = parse::load_file(mission).map_err(LoadError::Files)?;
        let robot_override = overrides.robot.as_deref();
        let file = crate::robot::load_for(&loaded, robot_override).map_err(LoadError::Files)?;
        let robot = file.robot.clone();
        let robot_path =
            robot_override.map_or_else(|| parse::robot_path(&loaded), Path::to_path_buf);
        let gains_path = overrides
            .gains
            .clone()
            .unwrap_or_else(|| beside(&robot_path, &format!("{}-gains.ron", robot.name)));
        let gains = GainTable::load(&gains_path).map_err(|e| {
            LoadError::Beside(format!(
                "loading the gain table {}: {e}",
                gains_path.display()
            ))
        })?;
        let wheelie = wheelie_section(&robot_path, &robot).map_err(LoadError::Beside)?;
        let turns = if overrides.untested_wheelie {
            TurnEnvelope::ON_THE_WHEELIE_PLANT
        } else {
            TurnEnvelope::TESTED
        };
        let registry = Registry::new(&robot, gains.clone()).checking_wheelies(wheelie, turns);
        let mut limits = Limits::from_section(&robot.limits).within(&registry.envelope());
        limits.residual = robot.residual_model();
        let checked = file
            .check(&loaded, &limits, &registry)
            .map_err(LoadError::Check)?;
        Ok(Inputs {
            loaded,
            robot,
            bus: file.bus,
            robot_path,
            gains,
            wheelie,
            registry,
            limits,
            checked,
            warnings: overrides.warnings(),
        })
    }

    /// Tick period of the robot's control rate, s.
    pub fn dt(&self) -> f64 {
        1.0 / self.robot.control_rate_hz
    }

    /// A runtime of the mission at its initial mode, its behaviours built by the registry.
    pub fn runtime(&self) -> Result<Runtime, BuildError> {
        Runtime::new(
            self.checked.automaton.clone(),
            &self.registry,
            self.limits,
            self.dt(),
        )
    }
}

/// `name` in the robot file's directory.
fn beside(robot_path: &Path, name: &str) -> PathBuf {
    robot_path.parent().unwrap_or(Path::new(".")).join(name)
}

/// The robot's wheelie section: `<robot name>-wheelie.ron` beside the robot file at
/// `robot_path`, parsed and range-checked; `None` when there is no such file (the robot
/// cannot run a wheelie in the simulator, and the check refuses a wheelie turn).
pub fn wheelie_section(robot_path: &Path, robot: &Robot) -> Result<Option<WheelieParams>, String> {
    let path = beside(robot_path, &format!("{}-wheelie.ron", robot.name));
    if !path.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("reading the wheelie section {}: {e}", path.display()))?;
    WheelieParams::from_ron_str(&text)
        .map(Some)
        .map_err(|e| format!("{}: {e}", path.display()))
}
