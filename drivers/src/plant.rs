//! The robot as a [`Plant`]: one SYNC-driven bus cycle per control period.
//!
//! One cycle ([`RobotPlant::advance`]):
//! 1. receive until the cycle's SYNC is due (heartbeats, EMCYs, late frames);
//! 2. send the drives' receive PDOs (controlword and target from the last [`Command`],
//!    limited again here, whatever the engine clamped), then the SYNC; synchronous
//!    RPDOs take effect on that SYNC (CiA 301 §7.2.2.2);
//! 3. receive the transmit PDOs and sensor frames the SYNC triggers, until all have come
//!    or the synchronous window ends;
//! 4. decode them into a [`Measurement`], hand it to the [`Estimator`], and attach the
//!    watchdog's [`Health`] to the [`Observation`] the next `observe` returns.
//!
//! Nothing in a cycle allocates; time comes from the bus ([`CanBus::now_s`]).
//! Unarmed, the drives are never enabled and no receive PDO is sent at all.

use crate::bus::{DriveMode, SensorSignal};
use draisine_engine::scenario::{Actuator, Scenario, ScenarioItem};
use draisine_engine::{
    Command, DriveState, Estimator, Health, Measurement, Observation, Plant, PlantError,
};

use crate::canopen::emcy::{self, Emergency};
use crate::canopen::heartbeat::{self, HeartbeatConsumer};
use crate::canopen::nmt::{NmtCommand, NmtState};
use crate::canopen::pdo::{DriveValues, PdoLayout};
use crate::canopen::sdo::{self, SdoError};
use crate::canopen::sync::SyncProducer;
use crate::canopen::{COB_EMCY, COB_HEARTBEAT};
use crate::cia402::{self, Goal, State402, cw, mode_value};
use crate::config::{BusConfig, DriveConfig, FrameConfig, read_field};
use crate::frame::{BusErrorKind, BusEvent, Frame, Received};
use crate::geometry::SteeringGeometry;
use crate::transport::{BusError, CanBus};

/// Number of drive slots, one per [`Actuator`] (slot [`Actuator::index`]).
pub const DRIVE_SLOTS: usize = Actuator::COUNT;

/// Whether the drives may move.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arming {
    /// Drives are never enabled; no receive PDO is sent.
    Disarmed,
    /// Drives are enabled and follow the commands.
    Armed,
}

/// Why the robot could not be brought up or run.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    /// The bus failed.
    #[error("CAN bus: {0}")]
    Bus(#[from] BusError),
    /// An SDO transfer failed.
    #[error(transparent)]
    Sdo(#[from] SdoError),
    /// A node did not boot or send what it must.
    #[error("{0}")]
    Startup(String),
}

/// Why a mission's bus and node faults could not be applied.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FaultError {
    /// The bus is not the emulated one.
    #[error("this bus takes no injected faults (only the emulated robot, `--emulate`, does)")]
    NotEmulated,
    /// A fault names a node or a drive the robot file does not have.
    #[error("scenario item {item}: {reason}")]
    Refused {
        /// Position of the item in the scenario, from 1.
        item: usize,
        /// What the bus lacks.
        reason: String,
    },
    /// More faults than the emulator holds.
    #[error("scenario item {item}: too many bus or node faults (the emulator holds 32 of each)")]
    TooMany {
        /// Position of the item in the scenario, from 1.
        item: usize,
    },
}

/// Counters and last events, for the log and the run summary: the causes behind the
/// health flags.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Diagnostics {
    /// Cycles run.
    pub cycles: u64,
    /// Cycles whose SYNC was sent later than a full period after it was due.
    pub overruns: u64,
    /// Transmit PDOs or sensor frames that came after their cycle's window.
    pub late_frames: u64,
    /// Cycles whose window ended before every transmit PDO and sensor frame had come
    /// (frames lost, delayed or corrupted).
    pub incomplete_cycles: u64,
    /// Frames with a known COB-ID but a wrong length or an undefined statusword.
    pub malformed_frames: u32,
    /// Frames nobody on this robot sends (other ids, extended or remote frames).
    pub unknown_frames: u64,
    /// Error frames and controller errors.
    pub bus_errors: u32,
    /// The controller is bus-off now.
    pub bus_off: bool,
    /// Sends that failed.
    pub tx_errors: u64,
    /// Commands clamped by the drivers' own limits.
    pub clamped_commands: u64,
    /// Commands with a non-finite field (sent as zero torque).
    pub non_finite_commands: u64,
    /// Heartbeat losses (all nodes).
    pub heartbeat_losses: u32,
    /// Node whose heartbeat was lost most recently.
    pub heartbeat_lost_node: Option<u8>,
    /// A node sent a boot-up message during the run (it restarted).
    pub unexpected_boot_ups: u32,
    /// Last emergency message received.
    pub last_emergency: Option<Emergency>,
    /// Drive (slot) that went to fault most recently.
    pub faulted_drive: Option<usize>,
}

/// Cycles without a sample after which the trouble log calls a sensor stream stale: more
/// than one or two lost frames explain. (The mission's own bound, `sensor_age > 50 ms`,
/// decides the failsafe; this one only says what the log reports.)
pub const STALE_AFTER_CYCLES: f64 = 5.0;

/// Changes the trouble log keeps (later ones are counted, not kept).
pub const TROUBLE_LOG_CAPACITY: usize = 64;

/// What the watchdog sees wrong at one cycle, in a form compared cycle to cycle: a change
/// is a line of the log ([`TroubleChange`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Trouble {
    /// Nodes whose heartbeat is lost (bit `n` for node `n`).
    pub heartbeat_lost: u128,
    /// Drive slots in fault (bit [`Actuator::index`]).
    pub drive_faults: u8,
    /// The controller is bus-off.
    pub bus_off: bool,
    /// The IMU's newest sample is older than [`STALE_AFTER_CYCLES`] cycles.
    pub imu_stale: bool,
    /// The encoders' newest sample is older than [`STALE_AFTER_CYCLES`] cycles.
    pub encoders_stale: bool,
    /// Malformed frames were seen (and ignored) since the start.
    pub malformed: bool,
    /// Error frames or controller errors were seen since the start.
    pub bus_errors: bool,
}

impl Trouble {
    /// True when nothing is wrong.
    pub fn is_clear(&self) -> bool {
        *self == Trouble::default()
    }

    /// What is wrong, one clause per item ("heartbeat lost (node 3)"), with the counters
    /// and last events of `diag` and the sample ages of `health`; `"all clear"` when
    /// nothing is.
    pub fn describe(&self, health: &Health, diag: &Diagnostics) -> String {
        let mut parts = Vec::new();
        self.clauses(health, diag, &mut parts);
        if parts.is_empty() {
            "all clear".to_string()
        } else {
            parts.join("; ")
        }
    }

    fn clauses(&self, health: &Health, diag: &Diagnostics, parts: &mut Vec<String>) {
        let stale = |what: &str, age: f64| {
            let age = if age.is_finite() {
                format!("{:.0} ms", age * 1e3)
            } else {
                "ever".to_string()
            };
            format!(
                "{what} stale (no sample for {age}; {} incomplete cycles, {} late frames so far)",
                diag.incomplete_cycles, diag.late_frames
            )
        };
        if self.imu_stale {
            parts.push(stale("IMU", health.imu_age_s));
        }
        if self.encoders_stale {
            parts.push(stale("encoders", health.encoder_age_s));
        }
        if self.bus_off {
            parts.push("CAN controller bus-off".to_string());
        }
        for node in 0..128u8 {
            if self.heartbeat_lost & (1u128 << node) != 0 {
                parts.push(format!("heartbeat lost (node {node})"));
            }
        }
        for a in Actuator::ALL {
            let name = a.name();
            if self.drive_faults & (1 << a.index()) != 0 {
                let emcy = diag
                    .last_emergency
                    .map(|e| format!(", last EMCY {:#06X} {}", e.code, e.class()))
                    .unwrap_or_default();
                parts.push(format!("{name} drive in fault{emcy}"));
            }
        }
        if self.malformed {
            parts.push(format!(
                "{} malformed frames ignored so far",
                health.malformed_frames
            ));
        }
        if self.bus_errors {
            parts.push(format!("{} bus errors so far", health.bus_errors));
        }
    }
}

/// One change of the watchdog's [`Trouble`], at a cycle (mission time).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TroubleChange {
    /// Time of the cycle, s since the nodes were started (the observation's time).
    pub t_s: f64,
    /// The trouble before this cycle.
    pub before: Trouble,
    /// The trouble from this cycle on.
    pub after: Trouble,
    /// Health at this cycle.
    pub health: Health,
    /// Counters at this cycle.
    pub diagnostics: Diagnostics,
}

impl TroubleChange {
    /// What changed, for the log: new items as [`Trouble::describe`] says them, items
    /// gone as "... cleared".
    pub fn describe(&self) -> String {
        let new = Trouble {
            heartbeat_lost: self.after.heartbeat_lost & !self.before.heartbeat_lost,
            drive_faults: self.after.drive_faults & !self.before.drive_faults,
            bus_off: self.after.bus_off && !self.before.bus_off,
            imu_stale: self.after.imu_stale && !self.before.imu_stale,
            encoders_stale: self.after.encoders_stale && !self.before.encoders_stale,
            malformed: self.after.malformed && !self.before.malformed,
            bus_errors: self.after.bus_errors && !self.before.bus_errors,
        };
        let gone = Trouble {
            heartbeat_lost: self.before.heartbeat_lost & !self.after.heartbeat_lost,
            drive_faults: self.before.drive_faults & !self.after.drive_faults,
            bus_off: self.before.bus_off && !self.after.bus_off,
            imu_stale: self.before.imu_stale && !self.after.imu_stale,
            encoders_stale: self.before.encoders_stale && !self.after.encoders_stale,
            malformed: false,
            bus_errors: false,
        };
        let mut parts = Vec::new();
        new.clauses(&self.health, &self.diagnostics, &mut parts);
        if gone.imu_stale {
            parts.push("IMU samples back".into());
        }
        if gone.encoders_stale {
            parts.push("encoder samples back".into());
        }
        if gone.bus_off {
            parts.push("bus-off ended".into());
        }
        for node in 0..128u8 {
            if gone.heartbeat_lost & (1u128 << node) != 0 {
                parts.push(format!("heartbeat of node {node} back"));
            }
        }
        for a in Actuator::ALL {
            let name = a.name();
            if gone.drive_faults & (1 << a.index()) != 0 {
                parts.push(format!("{name} drive out of fault"));
            }
        }
        parts.join("; ")
    }
}

#[derive(Debug, Clone, Copy)]
struct DriveRuntime {
    present: bool,
    node: u8,
    mode: DriveMode,
    feedback: DriveValues,
    targets: DriveValues,
    state: Option<State402>,
    feedback_t: Option<f64>,
    tpdo_seen: u8,
    tpdo_count: u8,
    goal: Goal,
    fault_reset: Option<u32>,
    new_set_point: bool,
}

impl Default for DriveRuntime {
    fn default() -> Self {
        DriveRuntime {
            present: false,
            node: 0,
            mode: DriveMode::CyclicSynchronousTorque,
            feedback: DriveValues::default(),
            targets: DriveValues::default(),
            state: None,
            feedback_t: None,
            tpdo_seen: 0,
            tpdo_count: 0,
            goal: Goal::Off,
            fault_reset: None,
            new_set_point: false,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Route {
    Tpdo { slot: usize, pdo: usize },
    Imu { frame: usize },
    Encoder { frame: usize },
}

/// Sensor signals, latest values (SI).
#[derive(Debug, Clone, Copy, Default)]
struct SensorValues {
    roll: f64,
    roll_rate: f64,
    yaw_rate: f64,
    pitch: f64,
    pitch_rate: f64,
    wheel_speed: f64,
    front_contact: Option<bool>,
}

/// Frames of one sensor seen: time of the last one of each, and bits of the current cycle.
#[derive(Debug, Clone, Copy, Default)]
struct SensorTimes {
    last_t: [Option<f64>; 8],
    n: usize,
    seen: u8,
}

impl SensorTimes {
    fn oldest(&self) -> Option<f64> {
        let mut oldest = f64::INFINITY;
        for t in &self.last_t[..self.n] {
            oldest = oldest.min((*t)?);
        }
        Some(oldest)
    }
    fn complete(&self) -> bool {
        self.n == 0 || self.seen.count_ones() as usize == self.n
    }
}

/// Time allowed for each SDO answer during start-up, s.
pub const SDO_TIMEOUT_S: f64 = 0.1;
/// Time allowed for the nodes to boot after a reset, s.
pub const BOOT_TIMEOUT_S: f64 = 2.0;

/// The robot over its CAN bus.
pub struct RobotPlant<B: CanBus> {
    bus: B,
    config: BusConfig,
    geometry: SteeringGeometry,
    estimator: Box<dyn Estimator>,
    arming: Arming,
    sync: SyncProducer,
    heartbeats: HeartbeatConsumer,
    drives: [DriveRuntime; DRIVE_SLOTS],
    routes: Vec<(u16, Route)>,
    imu_times: SensorTimes,
    encoder_times: SensorTimes,
    sensors: SensorValues,
    command: Command,
    measurement: Measurement,
    observation: Observation,
    t0_s: f64,
    next_sync_s: f64,
    cycle_sync_s: f64,
    last_estimate_t: Option<f64>,
    diag: Diagnostics,
    frames: u64,
    pending_s: f64,
    trouble: Trouble,
    trouble_log: Vec<TroubleChange>,
    trouble_dropped: u32,
}

impl<B: CanBus> std::fmt::Debug for RobotPlant<B> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotPlant")
            .field("arming", &self.arming)
            .field("diagnostics", &self.diag)
            .finish_non_exhaustive()
    }
}

impl<B: CanBus> RobotPlant<B> {
    /// A plant on `bus` for the compiled `config`. Nothing is sent until
    /// [`RobotPlant::start`].
    pub fn new(
        bus: B,
        config: BusConfig,
        geometry: SteeringGeometry,
        estimator: Box<dyn Estimator>,
    ) -> RobotPlant<B> {
        let mut drives = [DriveRuntime::default(); DRIVE_SLOTS];
        let mut routes = Vec::new();
        for d in &config.drives {
            let rt = &mut drives[d.slot];
            rt.present = true;
            rt.node = d.node_id;
            rt.mode = d.mode;
            rt.tpdo_count = d.tpdo.len() as u8;
            rt.targets.mode = mode_value(d.mode);
            for (i, p) in d.tpdo.iter().enumerate() {
                routes.push((
                    p.cob_id,
                    Route::Tpdo {
                        slot: d.slot,
                        pdo: i,
                    },
                ));
            }
        }
        for (i, f) in config.imu.frames.iter().enumerate() {
            routes.push((f.cob_id, Route::Imu { frame: i }));
        }
        for (i, f) in config.wheel_encoder.frames.iter().enumerate() {
            routes.push((f.cob_id, Route::Encoder { frame: i }));
        }
        routes.sort_by_key(|r| r.0);
        let imu_times = SensorTimes {
            n: config.imu.frames.len().min(8),
            ..SensorTimes::default()
        };
        let encoder_times = SensorTimes {
            n: config.wheel_encoder.frames.len().min(8),
            ..SensorTimes::default()
        };
        let now = bus.now_s();
        let mut heartbeats = HeartbeatConsumer::new(now, BOOT_TIMEOUT_S);
        for d in &config.drives {
            heartbeats.add(d.node_id, d.heartbeat_timeout_s);
        }
        heartbeats.add(config.imu.node_id, config.imu.heartbeat_timeout_s);
        heartbeats.add(
            config.wheel_encoder.node_id,
            config.wheel_encoder.heartbeat_timeout_s,
        );
        RobotPlant {
            bus,
            config,
            geometry,
            estimator,
            arming: Arming::Disarmed,
            sync: SyncProducer::without_counter(),
            heartbeats,
            drives,
            routes,
            imu_times,
            encoder_times,
            sensors: SensorValues::default(),
            command: Command::default(),
            measurement: Measurement::default(),
            observation: Observation::default(),
            t0_s: now,
            next_sync_s: now,
            cycle_sync_s: now,
            last_estimate_t: None,
            diag: Diagnostics::default(),
            frames: 0,
            pending_s: 0.0,
            trouble: Trouble::default(),
            trouble_log: Vec::with_capacity(TROUBLE_LOG_CAPACITY),
            trouble_dropped: 0,
        }
    }

    /// Bring the bus up: reset the nodes, wait for their boot-up, check each drive is a
    /// CiA 402 device, write heartbeat periods, modes, torque limits, interpolation
    /// period and PDO mappings by SDO, start the nodes, and run cycles until every PDO
    /// and sensor frame has been seen; then the estimator starts from that measurement.
    /// The drives stay disabled.
    pub fn start(&mut self) -> Result<(), DriverError> {
        self.bus.send(&NmtCommand::ResetCommunication.frame(0))?;
        let start = self.bus.now_s();
        self.heartbeats.restart(start);
        let deadline = start + BOOT_TIMEOUT_S;
        let mut booted = [false; 128];
        let wanted: Vec<(u8, String)> = self
            .config
            .drives
            .iter()
            .map(|d| (d.node_id, format!("{:?} drive", d.actuator)))
            .chain([
                (self.config.imu.node_id, "IMU".to_string()),
                (
                    self.config.wheel_encoder.node_id,
                    "wheel encoder".to_string(),
                ),
            ])
            .collect();
        while !wanted.iter().all(|(n, _)| booted[usize::from(*n)]) {
            let Some(rx) = self.bus.recv_until(deadline)? else {
                let missing: Vec<String> = wanted
                    .iter()
                    .filter(|(n, _)| !booted[usize::from(*n)])
                    .map(|(n, w)| format!("{w} (node {n})"))
                    .collect();
                return Err(DriverError::Startup(format!(
                    "no boot-up message within {BOOT_TIMEOUT_S} s from {}: check power, wiring, \
                     bit rate and node ids",
                    missing.join(", ")
                )));
            };
            if let BusEvent::Frame(f) = rx.event
                && let Some((node, state)) = heartbeat::decode(&f)
            {
                if state == NmtState::BootUp {
                    booted[usize::from(node)] = true;
                }
                self.heartbeats.on_heartbeat(rx.t_s, node, state);
            }
        }
        let drives = self.config.drives.clone();
        for d in &drives {
            self.configure_drive(d)?;
        }
        for (node, period) in [
            (self.config.imu.node_id, self.config.imu.heartbeat_period_ms),
            (
                self.config.wheel_encoder.node_id,
                self.config.wheel_encoder.heartbeat_period_ms,
            ),
        ] {
            self.sdo_write(node, 0x1017, 0, &period.to_le_bytes())?;
        }
        self.bus.send(&NmtCommand::Start.frame(0))?;
        let now = self.bus.now_s();
        self.t0_s = now;
        self.next_sync_s = now;
        self.heartbeats.restart(now);
        // Run cycles until every frame and heartbeat has been seen once (at most 1 s);
        // heartbeat monitoring starts with a node's first heartbeat (CiA 301 §7.2.8.3.2.2).
        let cycles = (1.0 / self.config.sync_period_s).ceil() as u32;
        for _ in 0..cycles {
            self.cycle();
            if self.all_seen() {
                self.estimator.reset(&self.measurement);
                self.last_estimate_t = Some(self.measurement.t_s);
                self.observation = self.estimate(0.0);
                return Ok(());
            }
        }
        Err(DriverError::Startup(format!(
            "the nodes were started but not every PDO and sensor frame arrived within 1 s \
             (missing: {})",
            self.missing_frames()
        )))
    }

    fn sdo_write(&mut self, node: u8, index: u16, sub: u8, data: &[u8]) -> Result<(), SdoError> {
        let hb = &mut self.heartbeats;
        sdo::download(
            &mut self.bus,
            node,
            index,
            sub,
            data,
            SDO_TIMEOUT_S,
            &mut |rx: &Received| {
                if let BusEvent::Frame(f) = rx.event
                    && let Some((n, s)) = heartbeat::decode(&f)
                {
                    hb.on_heartbeat(rx.t_s, n, s);
                }
            },
        )
    }

    fn configure_drive(&mut self, d: &DriveConfig) -> Result<(), DriverError> {
        let node = d.node_id;
        let hb = &mut self.heartbeats;
        let device_type = sdo::upload(
            &mut self.bus,
            node,
            0x1000,
            0,
            SDO_TIMEOUT_S,
            &mut |rx: &Received| {
                if let BusEvent::Frame(f) = rx.event
                    && let Some((n, s)) = heartbeat::decode(&f)
                {
                    hb.on_heartbeat(rx.t_s, n, s);
                }
            },
        )?;
        let profile = match device_type.as_slice() {
            [a, b, ..] => u16::from_le_bytes([*a, *b]),
            _ => 0,
        };
        if profile != 402 {
            return Err(DriverError::Startup(format!(
                "node {node} ({:?} drive) reports device profile {profile} in object 0x1000, \
                 not 402: it is not a CiA 402 drive",
                d.actuator
            )));
        }
        self.sdo_write(node, 0x1017, 0, &d.heartbeat_period_ms.to_le_bytes())?;
        self.sdo_write(node, 0x6060, 0, &[mode_value(d.mode) as u8])?;
        if let crate::config::Scale::Rotary {
            nm_per_permille,
            max_joint_torque_nm,
            ..
        } = d.scale
        {
            // 0x6072 max torque, ‰ of rated: the drive's own limit, the same as ours.
            let permille = (max_joint_torque_nm / nm_per_permille.abs())
                .floor()
                .clamp(1.0, f64::from(u16::MAX));
            self.sdo_write(node, 0x6072, 0, &(permille as u16).to_le_bytes())?;
        }
        // 0x60C2 interpolation time period: value × 10^index s (CiA 402-2).
        let (value, exp) = interpolation_period(self.config.sync_period_s);
        self.sdo_write(node, 0x60C2, 1, &[value])?;
        self.sdo_write(node, 0x60C2, 2, &[exp as u8])?;
        for p in d.rpdo.iter().chain(&d.tpdo) {
            for w in p.configuration() {
                self.sdo_write(node, w.index, w.sub, w.data())?;
            }
        }
        Ok(())
    }

    fn all_seen(&self) -> bool {
        self.drives
            .iter()
            .filter(|d| d.present)
            .all(|d| d.feedback_t.is_some() && d.state.is_some())
            && self.imu_times.oldest().is_some()
            && self.encoder_times.oldest().is_some()
            && self.heartbeats.nodes().iter().all(|m| m.last_s.is_some())
    }

    fn missing_frames(&self) -> String {
        let mut m = Vec::new();
        for (i, d) in self.drives.iter().enumerate() {
            if d.present && d.feedback_t.is_none() {
                m.push(format!(
                    "{} drive TPDOs (node {})",
                    Actuator::ALL[i].name(),
                    d.node
                ));
            }
        }
        if self.imu_times.oldest().is_none() {
            m.push("IMU frames".into());
        }
        if self.encoder_times.oldest().is_none() {
            m.push("wheel encoder frames".into());
        }
        for n in self
            .heartbeats
            .nodes()
            .iter()
            .filter(|m| m.last_s.is_none())
        {
            m.push(format!("heartbeat of node {}", n.node));
        }
        m.join(", ")
    }

    /// Enable the drives: from now on each cycle moves them towards "operation enabled"
    /// (one state-machine transition per cycle) and, once enabled, sends the commanded
    /// torques. Drives in fault are reset once.
    pub fn arm(&mut self) {
        self.arming = Arming::Armed;
        for d in self.drives.iter_mut().filter(|d| d.present) {
            d.goal = Goal::Enabled;
            if matches!(d.state, Some(State402::Fault)) {
                d.fault_reset = Some(0);
            }
        }
    }

    /// Disable the drives: zero targets and "shutdown" until they report "ready to switch
    /// on" (no torque). The receive PDOs keep going so the drives see the command.
    pub fn disarm(&mut self) {
        self.arming = Arming::Disarmed;
        for d in self.drives.iter_mut().filter(|d| d.present) {
            d.goal = Goal::Ready;
        }
    }

    /// Armed or not.
    pub fn arming(&self) -> Arming {
        self.arming
    }

    /// True once every drive reports "operation enabled".
    pub fn all_enabled(&self) -> bool {
        self.drives
            .iter()
            .filter(|d| d.present)
            .all(|d| d.state == Some(State402::OperationEnabled))
    }

    /// Apply a mission scenario's bus and node faults ([`ScenarioItem::BusFault`],
    /// [`ScenarioItem::NodeFault`]; other items are the simulator's and are skipped).
    /// Their times are mission times (the observation's `t_s`, from the start of the
    /// nodes). Every item is checked against the robot file before any is applied: a
    /// node fault must name a node of the bus, a drive fault an actuator with a drive.
    /// Returns how many faults were scheduled. Call after [`RobotPlant::start`].
    pub fn inject_scenario(&mut self, scenario: &Scenario) -> Result<usize, FaultError> {
        use crate::bus::BusNodes;
        use crate::fault::{BusFault, BusFaultKind, NodeFault};
        use draisine_engine::scenario::{self as sc, FaultTarget};
        enum Planned {
            Bus(BusFault),
            Node(NodeFault),
        }
        let epoch = self.t0_s;
        let c = &self.config;
        let bus = BusNodes::new(
            c.drives
                .iter()
                .map(|d| d.node_id)
                .chain([c.imu.node_id, c.wheel_encoder.node_id]),
            c.drives.iter().map(|d| d.actuator),
        );
        let check_node = |item: usize, node: u8| {
            bus.node(i64::from(node)).map_err(|r| FaultError::Refused {
                item,
                reason: r.reason,
            })
        };
        let mut plan = Vec::new();
        for (i, it) in scenario.items.iter().enumerate() {
            let item = i + 1;
            match *it {
                ScenarioItem::BusFault {
                    kind,
                    from_s,
                    until_s,
                } => {
                    let kind = match kind {
                        sc::BusFaultKind::Loss {
                            probability,
                            node: None,
                        } => BusFaultKind::Loss {
                            probability,
                            cob_ids: (0, 0x7FF),
                        },
                        sc::BusFaultKind::Loss {
                            probability,
                            node: Some(node),
                        } => BusFaultKind::LossFrom {
                            probability,
                            node: check_node(item, node)?,
                        },
                        sc::BusFaultKind::Delay { delay_s } => BusFaultKind::Delay { delay_s },
                        sc::BusFaultKind::Malformed { probability } => {
                            BusFaultKind::Malformed { probability }
                        }
                        sc::BusFaultKind::BusOff => BusFaultKind::BusOff,
                    };
                    plan.push((
                        item,
                        Planned::Bus(BusFault {
                            from_s: epoch + from_s,
                            until_s: epoch + until_s,
                            kind,
                        }),
                    ));
                }
                ScenarioItem::NodeFault {
                    kind,
                    from_s,
                    until_s,
                } => {
                    match kind {
                        sc::NodeFaultKind::NoHeartbeat { node }
                        | sc::NodeFaultKind::Silent { node } => {
                            check_node(item, node)?;
                        }
                        sc::NodeFaultKind::DriveFault { actuator, .. } => {
                            bus.drive(actuator).map_err(|r| FaultError::Refused {
                                item,
                                reason: r.reason,
                            })?;
                        }
                    }
                    plan.push((
                        item,
                        Planned::Node(NodeFault {
                            from_s: epoch + from_s,
                            until_s: epoch + until_s,
                            kind,
                        }),
                    ));
                }
                _ => {}
            }
        }
        if plan.is_empty() {
            return Ok(0);
        }
        let target = self.bus.fault_injection().ok_or(FaultError::NotEmulated)?;
        for (item, p) in &plan {
            let ok = match p {
                Planned::Bus(f) => target.inject_bus_fault(*f),
                Planned::Node(f) => target.inject_node_fault(*f),
            };
            if !ok {
                return Err(FaultError::TooMany { item: *item });
            }
        }
        Ok(plan.len())
    }

    /// Counters and last events behind the health flags.
    pub fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }

    /// What the watchdog sees wrong at the last cycle.
    pub fn trouble(&self) -> Trouble {
        self.trouble
    }

    /// What is wrong now, in words ([`Trouble::describe`]); `None` when all is well.
    pub fn cause(&self) -> Option<String> {
        (!self.trouble.is_clear())
            .then(|| self.trouble.describe(&self.measurement.health, &self.diag))
    }

    /// Every change of the watchdog's [`Trouble`] since the start, in order (the first
    /// [`TROUBLE_LOG_CAPACITY`]; [`RobotPlant::trouble_dropped`] counts the rest).
    pub fn trouble_log(&self) -> &[TroubleChange] {
        &self.trouble_log
    }

    /// Changes that came after the trouble log was full.
    pub fn trouble_dropped(&self) -> u32 {
        self.trouble_dropped
    }

    /// What was wrong at time `t_s` (s, the observation's time) in words, with the time
    /// it began: the cause behind a failsafe that fired then. `None` when all was well.
    pub fn cause_at(&self, t_s: f64) -> Option<String> {
        let log = &self.trouble_log;
        let i = log.iter().rposition(|c| c.t_s <= t_s + 1e-9)?;
        let c = &log[i];
        if c.after.is_clear() {
            return None;
        }
        // The episode began at the last change before it that started from all clear.
        let since = log[..=i]
            .iter()
            .rev()
            .find(|x| x.before.is_clear())
            .map_or(c.t_s, |x| x.t_s);
        Some(format!(
            "{} (since {since:.3} s)",
            c.after.describe(&c.health, &c.diagnostics)
        ))
    }

    /// The heartbeat consumer (per-node last heartbeat, state, losses).
    pub fn heartbeats(&self) -> &HeartbeatConsumer {
        &self.heartbeats
    }

    /// The compiled configuration.
    pub fn config(&self) -> &BusConfig {
        &self.config
    }

    /// The last measurement handed to the estimator.
    pub fn measurement(&self) -> &Measurement {
        &self.measurement
    }

    /// The bus (the emulator, to inject faults; a recording, to finish it).
    pub fn bus(&self) -> &B {
        &self.bus
    }

    /// The bus, mutably.
    pub fn bus_mut(&mut self) -> &mut B {
        &mut self.bus
    }

    /// The CiA 402 state each drive slot last reported.
    pub fn drive_state(&self, slot: usize) -> Option<State402> {
        self.drives.get(slot).and_then(|d| d.state)
    }

    /// Take the bus back (after a run, to flush a recording).
    pub fn into_bus(self) -> B {
        self.bus
    }

    /// Frames received so far.
    pub fn frames_received(&self) -> u64 {
        self.frames
    }

    fn send(&mut self, frame: &Frame) {
        if self.bus.send(frame).is_err() {
            self.diag.tx_errors += 1;
        }
    }

    /// One bus cycle (steps 1–4 of the module docs), without the estimator.
    fn cycle(&mut self) {
        // 1. Until the SYNC is due.
        let due = self.next_sync_s;
        self.receive_until(due, false);
        let now = self.bus.now_s();
        if now > due + self.config.sync_period_s {
            self.diag.overruns += 1;
            self.next_sync_s = now;
        }
        // 2. RPDOs, then SYNC.
        self.send_rpdos();
        let sync = self.sync.next_frame();
        self.cycle_sync_s = self.bus.now_s();
        for d in self.drives.iter_mut() {
            d.tpdo_seen = 0;
        }
        self.imu_times.seen = 0;
        self.encoder_times.seen = 0;
        self.send(&sync);
        self.next_sync_s += self.config.sync_period_s;
        // 3. The frames the SYNC triggers.
        let window_end = self.cycle_sync_s + self.config.sync_window_s;
        self.receive_until(window_end, true);
        if !self.cycle_complete() {
            self.diag.incomplete_cycles += 1;
        }
        // 4. Measurement and health.
        self.diag.cycles += 1;
        self.build_measurement();
        self.update_trouble();
    }

    /// Compare what is wrong now with the last cycle; log a change (no allocation: the
    /// log has a fixed capacity).
    fn update_trouble(&mut self) {
        let h = self.measurement.health;
        let stale_s = STALE_AFTER_CYCLES * self.config.sync_period_s;
        let mut now = Trouble {
            bus_off: self.diag.bus_off,
            imu_stale: h.imu_age_s > stale_s,
            encoders_stale: h.encoder_age_s > stale_s,
            malformed: h.malformed_frames > 0,
            bus_errors: h.bus_errors > 0,
            ..Trouble::default()
        };
        for m in self.heartbeats.nodes() {
            if m.lost {
                now.heartbeat_lost |= 1u128 << (m.node & 0x7F);
            }
        }
        for (i, d) in h.drives.iter().enumerate() {
            if *d == DriveState::Fault {
                now.drive_faults |= 1 << i;
            }
        }
        if now == self.trouble {
            return;
        }
        let change = TroubleChange {
            t_s: self.measurement.t_s,
            before: self.trouble,
            after: now,
            health: h,
            diagnostics: self.diag,
        };
        self.trouble = now;
        if self.trouble_log.len() < TROUBLE_LOG_CAPACITY {
            self.trouble_log.push(change);
        } else {
            self.trouble_dropped = self.trouble_dropped.saturating_add(1);
        }
    }

    fn cycle_complete(&self) -> bool {
        self.drives
            .iter()
            .filter(|d| d.present)
            .all(|d| d.tpdo_seen.count_ones() as u8 == d.tpdo_count)
            && self.imu_times.complete()
            && self.encoder_times.complete()
    }

    fn receive_until(&mut self, deadline: f64, stop_when_complete: bool) {
        loop {
            if stop_when_complete && self.cycle_complete() {
                return;
            }
            match self.bus.recv_until(deadline) {
                Ok(Some(rx)) => self.on_event(&rx),
                Ok(None) => return,
                Err(BusError::EndOfLog) => return,
                Err(_) => {
                    self.diag.bus_errors = self.diag.bus_errors.saturating_add(1);
                    return;
                }
            }
        }
    }

    fn on_event(&mut self, rx: &Received) {
        match rx.event {
            BusEvent::Error(kind) => {
                self.diag.bus_errors = self.diag.bus_errors.saturating_add(1);
                match kind {
                    BusErrorKind::BusOff => self.diag.bus_off = true,
                    BusErrorKind::Restarted => self.diag.bus_off = false,
                    _ => {}
                }
            }
            BusEvent::Frame(f) => {
                self.frames += 1;
                self.on_frame(rx.t_s, &f);
            }
        }
    }

    fn on_frame(&mut self, t: f64, f: &Frame) {
        let Some(cob) = f.cob_id() else {
            self.diag.unknown_frames += 1;
            return;
        };
        if let Ok(i) = self.routes.binary_search_by_key(&cob, |r| r.0) {
            let route = self.routes[i].1;
            let late = t > self.cycle_sync_s + self.config.sync_window_s;
            if late {
                self.diag.late_frames += 1;
            }
            match route {
                Route::Tpdo { slot, pdo } => self.on_tpdo(t, slot, pdo, f),
                Route::Imu { frame } => {
                    let layout = &self.config.imu.frames[frame];
                    if decode_sensor(layout, f.data(), &mut self.sensors) {
                        self.imu_times.last_t[frame] = Some(t);
                        self.imu_times.seen |= 1 << frame;
                    } else {
                        self.diag.malformed_frames = self.diag.malformed_frames.saturating_add(1);
                    }
                }
                Route::Encoder { frame } => {
                    let layout = &self.config.wheel_encoder.frames[frame];
                    if decode_sensor(layout, f.data(), &mut self.sensors) {
                        self.encoder_times.last_t[frame] = Some(t);
                        self.encoder_times.seen |= 1 << frame;
                    } else {
                        self.diag.malformed_frames = self.diag.malformed_frames.saturating_add(1);
                    }
                }
            }
            return;
        }
        let function = cob & 0x780;
        if function == COB_HEARTBEAT && cob != COB_HEARTBEAT {
            match heartbeat::decode(f) {
                Some((node, state)) => {
                    if self.heartbeats.on_heartbeat(t, node, state) && state == NmtState::BootUp {
                        self.diag.unexpected_boot_ups += 1;
                    }
                }
                None if self.heartbeats.node((cob & 0x7F) as u8).is_some() => {
                    self.diag.malformed_frames = self.diag.malformed_frames.saturating_add(1);
                }
                None => self.diag.unknown_frames += 1,
            }
            return;
        }
        if function == COB_EMCY && cob != COB_EMCY {
            match emcy::decode(f) {
                Some(e) => {
                    self.diag.last_emergency = Some(e);
                }
                None => {
                    self.diag.malformed_frames = self.diag.malformed_frames.saturating_add(1);
                }
            }
            return;
        }
        self.diag.unknown_frames += 1;
    }

    fn on_tpdo(&mut self, t: f64, slot: usize, pdo: usize, f: &Frame) {
        let Some(d) = self.config.drives.iter().find(|d| d.slot == slot) else {
            return;
        };
        let Some(layout) = d.tpdo.get(pdo) else {
            return;
        };
        let rt = &mut self.drives[slot];
        let mut values = rt.feedback;
        if !layout.unpack(f.data(), &mut values) {
            self.diag.malformed_frames = self.diag.malformed_frames.saturating_add(1);
            return;
        }
        if layout
            .objects()
            .iter()
            .any(|m| m.object == crate::bus::DriveObject::Statusword)
        {
            match State402::from_statusword(values.statusword) {
                Some(s) => {
                    if s == State402::Fault && rt.state != Some(State402::Fault) {
                        self.diag.faulted_drive = Some(slot);
                    }
                    rt.state = Some(s);
                }
                None => {
                    self.diag.malformed_frames = self.diag.malformed_frames.saturating_add(1);
                    return;
                }
            }
        }
        rt.feedback = values;
        rt.feedback_t = Some(t);
        rt.tpdo_seen |= 1 << pdo;
    }

    fn joint_targets(&mut self) {
        let c = self.command;
        let alpha = self.sensors.roll.clamp(-1.4, 1.4);
        let geometry = self.geometry;
        let mut clamped = 0u64;
        let mut non_finite = 0u64;
        for d in &self.config.drives {
            let rt = &mut self.drives[d.slot];
            let enabled = rt.state == Some(State402::OperationEnabled) && rt.goal == Goal::Enabled;
            match d.actuator {
                Actuator::Shift => {
                    let (word, was_clamped) = d.scale.position_word(c.shift_target);
                    clamped += u64::from(was_clamped);
                    non_finite += u64::from(!c.shift_target.is_finite());
                    if word != rt.targets.target_position {
                        rt.new_set_point = true;
                    }
                    rt.targets.target_position = word;
                }
                a => {
                    let joint_nm = match a {
                        Actuator::Balancer => c.tau_b,
                        Actuator::BalancerPitch => c.tau_b2,
                        Actuator::Steering => {
                            let psi = d.scale.position(rt.feedback.position);
                            c.tau_sigma * geometry.dsigma_dpsi(psi, alpha)
                        }
                        Actuator::RearWheel => match d.scale {
                            crate::config::Scale::Rotary {
                                wheel_radius_m: Some(r),
                                ..
                            } => c.f_r * r,
                            _ => 0.0,
                        },
                        Actuator::Shift => 0.0,
                    };
                    non_finite += u64::from(!joint_nm.is_finite());
                    let (word, was_clamped) = d.scale.torque_word(joint_nm);
                    clamped += u64::from(was_clamped && joint_nm.is_finite());
                    rt.targets.target_torque = if enabled { word } else { 0 };
                }
            }
        }
        self.diag.clamped_commands += clamped;
        self.diag.non_finite_commands += non_finite;
    }

    fn send_rpdos(&mut self) {
        if self.arming == Arming::Disarmed
            && self
                .drives
                .iter()
                .all(|d| !d.present || d.goal == Goal::Off)
        {
            return;
        }
        self.joint_targets();
        let brake = self.command.brake;
        let slots = DRIVE_SLOTS;
        for slot in 0..slots {
            let rt = &mut self.drives[slot];
            if !rt.present {
                continue;
            }
            let state = rt.state.unwrap_or(State402::NotReadyToSwitchOn);
            let goal = if brake && slot == Actuator::RearWheel.index() && rt.goal == Goal::Enabled {
                Goal::QuickStop
            } else {
                rt.goal
            };
            let mut word = match rt.fault_reset {
                Some(phase) if state == State402::Fault => {
                    rt.fault_reset = Some(phase + 1);
                    cia402::fault_reset_word(phase)
                }
                Some(_) => {
                    rt.fault_reset = None;
                    cia402::next_controlword(state, goal)
                }
                None => cia402::next_controlword(state, goal),
            };
            if rt.mode == DriveMode::ProfilePosition && state == State402::OperationEnabled {
                // Profile position: a new set-point is taken on the rising edge of bit 4;
                // "change set immediately" makes it replace the current one.
                let ack = rt.feedback.statusword & cia402::sw::SET_POINT_ACK != 0;
                if rt.new_set_point && !ack {
                    word |= cw::NEW_SET_POINT | cw::CHANGE_SET_IMMEDIATELY;
                } else if ack {
                    rt.new_set_point = false;
                }
            }
            rt.targets.controlword = word;
        }
        for d in &self.config.drives {
            let values = self.drives[d.slot].targets;
            for p in &d.rpdo {
                let frame = pack_frame(p, &values);
                if self.bus.send(&frame).is_err() {
                    self.diag.tx_errors += 1;
                }
            }
        }
    }

    fn build_measurement(&mut self) {
        let now = self.bus.now_s();
        let t = now - self.t0_s;
        let health = self.health(now);
        let s = self.sensors;
        let pos = |slot: usize, this: &Self| {
            this.config.drives.iter().find(|d| d.slot == slot).map(|d| {
                let fb = this.drives[slot].feedback;
                (d.scale.position(fb.position), d.scale.velocity(fb.velocity))
            })
        };
        let (beta, beta_dot) = pos(0, self).unwrap_or((0.0, 0.0));
        let (psi, psi_dot) = pos(1, self).unwrap_or((0.0, 0.0));
        let (shift, _) = pos(3, self).unwrap_or((self.geometry.nominal_shift_m, 0.0));
        let (beta2, beta2_dot) = pos(4, self).unwrap_or((0.0, 0.0));
        let alpha = s.roll.clamp(-1.4, 1.4);
        self.measurement = Measurement {
            t_s: t,
            imu_roll: s.roll,
            imu_roll_rate: s.roll_rate,
            imu_yaw_rate: s.yaw_rate,
            imu_pitch: s.pitch,
            imu_pitch_rate: s.pitch_rate,
            beta,
            beta_dot,
            beta2,
            beta2_dot,
            phi: self.geometry.phi(psi, alpha),
            phi_dot: self.geometry.phi_dot(psi, psi_dot, alpha),
            wheel_speed: s.wheel_speed,
            shift,
            front_contact: s.front_contact.unwrap_or(true),
            health,
        };
    }

    /// The watchdog: turn ages, heartbeats, drive states and bus errors into [`Health`].
    fn health(&mut self, now: f64) -> Health {
        let lost = self.heartbeats.check(now);
        let losses: u32 = self.heartbeats.nodes().iter().map(|m| m.losses).sum();
        if losses > self.diag.heartbeat_losses {
            self.diag.heartbeat_lost_node = self
                .heartbeats
                .nodes()
                .iter()
                .find(|m| m.lost)
                .map(|m| m.node);
        }
        self.diag.heartbeat_losses = losses;
        let age = |t: Option<f64>| t.map_or(f64::INFINITY, |t| (now - t).max(0.0));
        let imu_age_s = age(self.imu_times.oldest());
        let wheel_encoder_age_s = age(self.encoder_times.oldest());
        let mut encoder_age_s = wheel_encoder_age_s;
        // A joint encoder reports through its drive's TPDOs (slot 0 balancer, 1 steering).
        let joint_age = |slot: usize| {
            let d = &self.drives[slot];
            if d.present { age(d.feedback_t) } else { 0.0 }
        };
        let balancer_encoder_age_s = joint_age(0);
        let steering_encoder_age_s = joint_age(1);
        for slot in [0usize, 1, 3, 4] {
            let d = &self.drives[slot];
            if d.present {
                encoder_age_s = encoder_age_s.max(age(d.feedback_t));
            }
        }
        let mut drives = [DriveState::Unknown; DRIVE_SLOTS];
        for (i, d) in self.drives.iter().enumerate() {
            if d.present {
                drives[i] = d.state.map_or(DriveState::Unknown, State402::drive_state);
                // A drive whose heartbeat is lost cannot be trusted to be enabled.
                if self.heartbeats.node(d.node).is_some_and(|m| m.lost)
                    && drives[i] == DriveState::OperationEnabled
                {
                    drives[i] = DriveState::Unknown;
                }
            }
        }
        Health {
            imu_age_s,
            encoder_age_s,
            balancer_encoder_age_s,
            steering_encoder_age_s,
            wheel_encoder_age_s,
            drives,
            heartbeat_lost: lost,
            bus_errors: self.diag.bus_errors,
            malformed_frames: self.diag.malformed_frames,
            imu_gyro_bias_rad_s: 0.0,
        }
    }

    fn estimate(&mut self, dt: f64) -> Observation {
        let mut o = self.estimator.update(&self.measurement, dt);
        o.t_s = self.measurement.t_s;
        // The plant's health, with what the estimator learnt of the IMU.
        o.health = draisine_engine::Health {
            imu_gyro_bias_rad_s: o.health.imu_gyro_bias_rad_s,
            ..self.measurement.health
        };
        o
    }
}

/// The interpolation time period (0x60C2) for a SYNC period: `value × 10^exp` s with a
/// one-byte value, the finest exponent that fits.
pub fn interpolation_period(period_s: f64) -> (u8, i8) {
    for exp in [-6i8, -5, -4, -3, -2, -1, 0] {
        let v = (period_s / 10f64.powi(i32::from(exp))).round();
        if v <= 255.0 {
            return (v.max(1.0) as u8, exp);
        }
    }
    (255, 0)
}

fn pack_frame(p: &PdoLayout, values: &DriveValues) -> Frame {
    let mut data = [0u8; 8];
    let len = p.pack(values, &mut data);
    Frame::std(p.cob_id, data, len as u8)
}

/// Decode a sensor frame into the latest values; `false` (nothing changed) when its
/// length does not match the layout.
fn decode_sensor(layout: &FrameConfig, data: &[u8], out: &mut SensorValues) -> bool {
    if data.len() != usize::from(layout.len) {
        return false;
    }
    for f in &layout.fields {
        let v = read_field(data, f.byte, f.kind) * f.scale;
        match f.signal {
            SensorSignal::ImuRoll => out.roll = v,
            SensorSignal::ImuRollRate => out.roll_rate = v,
            SensorSignal::ImuYawRate => out.yaw_rate = v,
            SensorSignal::ImuPitch => out.pitch = v,
            SensorSignal::ImuPitchRate => out.pitch_rate = v,
            SensorSignal::WheelSpeed => out.wheel_speed = v,
            SensorSignal::FrontContact => out.front_contact = Some(v != 0.0),
        }
    }
    true
}

impl<B: CanBus> Plant for RobotPlant<B> {
    fn observe(&mut self) -> Observation {
        self.observation
    }

    fn actuate(&mut self, command: &Command) {
        self.command = *command;
    }

    /// Runs the bus cycles that fall within `dt`: with a tick shorter than the SYNC
    /// period, some ticks run no cycle and the next `observe` returns the same sample.
    fn advance(&mut self, dt: f64) -> Result<(), PlantError> {
        let period = self.config.sync_period_s;
        if dt.is_finite() && dt > 0.0 {
            self.pending_s += dt;
        }
        // Tolerance for ticks that sum to a period in floating point.
        while self.pending_s >= period * (1.0 - 1e-6) {
            self.pending_s -= period;
            self.cycle();
            let t = self.measurement.t_s;
            let step = self.last_estimate_t.map_or(period, |last| t - last);
            self.last_estimate_t = Some(t);
            self.observation = self.estimate(step);
        }
        Ok(())
    }
}
