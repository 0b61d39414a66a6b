//! The `bus` section of a robot file: how the robot's drives and sensors sit on its CAN bus.
//!
//! The robot is wired as a CANopen network (CiA 301) with CiA 402 drives:
//!
//! - the computer is the NMT master and the SYNC producer; every cycle it sends the
//!   drives' receive PDOs (controlword and target) and then a SYNC; the drives apply the
//!   targets on the SYNC and answer with their transmit PDOs (statusword, position,
//!   velocity); the IMU and the wheel encoder answer the same SYNC with their frames;
//! - every node sends a heartbeat; the computer consumes them with a timeout;
//! - PDO mappings are written by SDO at start-up from this section, so the section is
//!   the one source of truth for what each PDO byte means.
//!
//! Units: SI with the unit in the field name, except where the CANopen object itself has a
//! unit (heartbeat times are whole milliseconds in objects 0x1016/0x1017). Everything here
//! is checked by [`crate::config`] before the bus is touched; the simulator skips the
//! section, and the engine learns of it only through [`BusNodes`], the
//! [`FaultTarget`] its mission checks ask what the bus can inject.

use serde::{Deserialize, Serialize};

use draisine_engine::robot::{RobotError, load_with};
use draisine_engine::scenario::{Actuator, FaultTarget, Refusal};
use draisine_engine::source::SourceFile;

/// The robot's CAN bus layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusSection {
    /// Bit rate, bit/s (set on the interface with `ip link`; the emulator uses it for
    /// frame timing and the drivers check the cycle's frames fit in a SYNC period).
    pub bitrate_bps: u32,
    /// SYNC period, s: the control cycle on the robot (object 0x1006 holds it in µs).
    pub sync_period_s: f64,
    /// Time after a SYNC within which the transmit PDOs and sensor frames of that cycle
    /// must arrive, s (the synchronous window, object 0x1007). Frames of a cycle that come
    /// later are used in the next cycle.
    pub sync_window_s: f64,
    /// The CiA 402 drives.
    pub drives: Vec<DriveBus>,
    /// The inertial measurement unit.
    pub imu: SensorBus,
    /// The rear wheel encoder (and the front wheel contact switch, if fitted).
    pub wheel_encoder: SensorBus,
}

/// One CiA 402 drive.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveBus {
    /// The actuator this drive moves.
    pub actuator: Actuator,
    /// CANopen node id, 1..=127.
    pub node_id: u8,
    /// Mode of operation (object 0x6060).
    pub mode: DriveMode,
    /// Heartbeat period the drive is told to produce, ms (object 0x1017).
    pub heartbeat_period_ms: u16,
    /// The drive's heartbeat counts as lost after this long without one, ms.
    pub heartbeat_timeout_ms: u16,
    /// How drive units map to the joint's SI units.
    pub scaling: DriveScaling,
    /// Receive PDOs (computer → drive), in PDO number order.
    pub rpdo: Vec<PdoBus>,
    /// Transmit PDOs (drive → computer), in PDO number order.
    pub tpdo: Vec<PdoBus>,
}

/// CiA 402 modes of operation this robot uses (object 0x6060 values).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum DriveMode {
    /// Cyclic synchronous torque (10): a torque target every SYNC.
    CyclicSynchronousTorque,
    /// Cyclic synchronous position (8): a position target every SYNC.
    CyclicSynchronousPosition,
    /// Profile position (1): a position target taken on a new-set-point handshake.
    ProfilePosition,
}

/// Scaling between a drive's units and the joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum DriveScaling {
    /// A rotary motor behind a gear. Torque targets (0x6071) and actual torque (0x6077)
    /// are in thousandths of the motor's rated torque (0x6076); position (0x6064) in
    /// encoder counts of the motor shaft; velocity (0x606C) in counts per second.
    Rotary {
        /// Motor rated torque, N·m (0x6076 holds it in mN·m).
        rated_torque_nm: f64,
        /// Motor turns per joint turn (joint torque = motor torque × ratio).
        gear_ratio: f64,
        /// Encoder counts per motor turn (after quadrature).
        encoder_counts_per_rev: u32,
        /// Largest joint torque the driver ever sends, N·m, whatever the engine asks.
        max_joint_torque_nm: f64,
        /// Radius of the wheel the joint turns, m (the rear wheel: `F_r` = torque / r).
        #[serde(default)]
        wheel_radius_m: Option<f64>,
        /// The motor turns the joint the negative way (mounting).
        #[serde(default)]
        invert: bool,
    },
    /// A linear motor (the flywheel balancer's mass shift), position-controlled.
    Linear {
        /// Position counts per metre.
        counts_per_m: f64,
        /// Joint position (balancer mass from the joint, m) at count 0.
        offset_m: f64,
        /// Smallest position target the driver sends, m.
        min_m: f64,
        /// Largest position target the driver sends, m.
        max_m: f64,
    },
}

/// One PDO: its number (1..=4 for the standard COB-ID set), COB-ID and mapped objects.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PdoBus {
    /// PDO number, 1..=512 (RPDO n: objects 0x1400+n-1 / 0x1600+n-1; TPDO n: 0x1800+n-1 /
    /// 0x1A00+n-1).
    pub number: u16,
    /// 11-bit COB-ID (CiA 301 pre-defined set: TPDO1 0x180+id, RPDO1 0x200+id, …).
    pub cob_id: u16,
    /// Mapped objects, in byte order (at most 8 bytes in all).
    pub objects: Vec<DriveObject>,
}

/// Drive objects that may be mapped into a PDO (CiA 402 object dictionary).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum DriveObject {
    /// 0x6040 controlword, u16.
    Controlword,
    /// 0x6041 statusword, u16.
    Statusword,
    /// 0x6060 modes of operation, i8.
    ModesOfOperation,
    /// 0x6061 modes of operation display, i8.
    ModesOfOperationDisplay,
    /// 0x6064 position actual value, i32.
    PositionActual,
    /// 0x606C velocity actual value, i32.
    VelocityActual,
    /// 0x6077 torque actual value, i16.
    TorqueActual,
    /// 0x6071 target torque, i16.
    TargetTorque,
    /// 0x607A target position, i32.
    TargetPosition,
    /// 0x603F error code, u16.
    ErrorCode,
}

impl DriveObject {
    /// Object index, sub-index and size in bits (CiA 402-2 object dictionary).
    pub const fn entry(self) -> (u16, u8, u8) {
        match self {
            DriveObject::Controlword => (0x6040, 0, 16),
            DriveObject::Statusword => (0x6041, 0, 16),
            DriveObject::ModesOfOperation => (0x6060, 0, 8),
            DriveObject::ModesOfOperationDisplay => (0x6061, 0, 8),
            DriveObject::PositionActual => (0x6064, 0, 32),
            DriveObject::VelocityActual => (0x606C, 0, 32),
            DriveObject::TorqueActual => (0x6077, 0, 16),
            DriveObject::TargetTorque => (0x6071, 0, 16),
            DriveObject::TargetPosition => (0x607A, 0, 32),
            DriveObject::ErrorCode => (0x603F, 0, 16),
        }
    }

    /// The object with this index and sub-index, if it is one of these.
    pub fn from_entry(index: u16, sub: u8) -> Option<DriveObject> {
        const ALL: [DriveObject; 10] = [
            DriveObject::Controlword,
            DriveObject::Statusword,
            DriveObject::ModesOfOperation,
            DriveObject::ModesOfOperationDisplay,
            DriveObject::PositionActual,
            DriveObject::VelocityActual,
            DriveObject::TorqueActual,
            DriveObject::TargetTorque,
            DriveObject::TargetPosition,
            DriveObject::ErrorCode,
        ];
        ALL.into_iter().find(|o| {
            let (i, s, _) = o.entry();
            i == index && s == sub
        })
    }
}

/// A sensor node (not a CiA 402 drive) that answers SYNC with fixed-layout frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorBus {
    /// CANopen node id, 1..=127 (NMT and heartbeat).
    pub node_id: u8,
    /// Heartbeat period the node is told to produce, ms (object 0x1017).
    pub heartbeat_period_ms: u16,
    /// The node's heartbeat counts as lost after this long without one, ms.
    pub heartbeat_timeout_ms: u16,
    /// The frames the node sends after each SYNC.
    pub frames: Vec<SensorFrame>,
}

/// One frame of a sensor node: its COB-ID, length and fields.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorFrame {
    /// 11-bit COB-ID.
    pub cob_id: u16,
    /// Data length the frame must have, bytes (a frame of another length is malformed).
    pub len: u8,
    /// The fields, little-endian as in CANopen.
    pub fields: Vec<SensorField>,
}

/// One field of a sensor frame: `value_si = raw × scale`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorField {
    /// What the field measures.
    pub signal: SensorSignal,
    /// First byte of the field.
    pub byte: u8,
    /// Raw type.
    pub kind: FieldKind,
    /// SI units per raw unit (rad, rad/s or m/s per LSB; 1 for a bit).
    pub scale: f64,
}

/// Signals a sensor frame can carry (the raw sensor side of `Measurement`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SensorSignal {
    /// IMU roll angle, rad.
    ImuRoll,
    /// IMU roll rate, rad/s.
    ImuRollRate,
    /// IMU yaw rate, rad/s.
    ImuYawRate,
    /// IMU pitch angle, rad.
    ImuPitch,
    /// IMU pitch rate, rad/s.
    ImuPitchRate,
    /// Rear wheel speed, m/s.
    WheelSpeed,
    /// Front wheel contact (a bit; set when the wheel is down).
    FrontContact,
}

impl SensorSignal {
    /// Whether the IMU measures it.
    pub fn is_imu(self) -> bool {
        matches!(
            self,
            SensorSignal::ImuRoll
                | SensorSignal::ImuRollRate
                | SensorSignal::ImuYawRate
                | SensorSignal::ImuPitch
                | SensorSignal::ImuPitchRate
        )
    }
}

/// Raw field types, little-endian.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FieldKind {
    /// Unsigned byte.
    U8,
    /// Signed byte.
    I8,
    /// Unsigned 16-bit.
    U16,
    /// Signed 16-bit.
    I16,
    /// Unsigned 32-bit.
    U32,
    /// Signed 32-bit.
    I32,
    /// One bit (0..=7) of the byte.
    Bit(u8),
}

impl FieldKind {
    /// Size in bytes.
    pub const fn size_bytes(self) -> u8 {
        match self {
            FieldKind::U8 | FieldKind::I8 | FieldKind::Bit(_) => 1,
            FieldKind::U16 | FieldKind::I16 => 2,
            FieldKind::U32 | FieldKind::I32 => 4,
        }
    }
}

/// The `bus` section of a robot file (the other sections are skipped).
#[derive(Deserialize)]
#[serde(rename = "Robot")]
struct BusOfRobot {
    #[serde(default)]
    bus: Option<BusSection>,
}

/// The `bus` section of a robot file, `None` when it has none; syntax and type errors
/// located at file:line:col (the values are checked by [`crate::config`]).
pub fn load_source(file: &SourceFile) -> Result<Option<BusSection>, RobotError> {
    load_with(file, |_: &BusOfRobot| Vec::new()).map(|r| r.bus)
}

/// [`load_source`] of a robot file's text; `name` names the file in errors.
pub fn load_str(text: &str, name: &str) -> Result<Option<BusSection>, RobotError> {
    load_source(&SourceFile::new(name, text))
}

/// [`load_source`] of the robot file at `path`.
pub fn load_file(path: &std::path::Path) -> Result<Option<BusSection>, RobotError> {
    load_source(&SourceFile::read(path)?)
}

/// The nodes of the robot's CAN bus (its robot file's `bus` section), so that a mission's
/// node faults are checked against the robot before anything runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BusNodes {
    /// The node ids present: bit `id % 64` of word `id / 64` (CANopen ids are 1..=127).
    pub nodes: [u64; 2],
    /// The actuators that have a drive on the bus: bit [`Actuator::index`].
    pub drives: u8,
}

impl BusNodes {
    /// The nodes of a robot file's bus section.
    pub fn of(bus: &BusSection) -> BusNodes {
        BusNodes::new(
            bus.drives
                .iter()
                .map(|d| d.node_id)
                .chain([bus.imu.node_id, bus.wheel_encoder.node_id]),
            bus.drives.iter().map(|d| d.actuator),
        )
    }

    /// The bus of these node ids, with drives for these actuators.
    pub fn new(
        ids: impl IntoIterator<Item = u8>,
        drives: impl IntoIterator<Item = Actuator>,
    ) -> BusNodes {
        let mut b = BusNodes::default();
        // Ids outside CANopen's 1..=127 are the drivers' configuration error to report
        // (drivers::config); they name no node here.
        for id in ids.into_iter().filter(|&id| id < 128) {
            b.nodes[usize::from(id / 64)] |= 1 << (id % 64);
        }
        for a in drives {
            b.drives |= 1 << a.index();
        }
        b
    }

    /// Every CANopen node and every drive: the target of a robot file without a `bus`
    /// section (its faults are checked against the protocol's rules only; nothing runs
    /// them without a bus).
    pub fn every() -> BusNodes {
        BusNodes {
            nodes: [!1, u64::MAX],
            drives: u8::MAX,
        }
    }

    /// Whether node `id` is on the bus.
    pub fn has_node(&self, id: u8) -> bool {
        id < 128 && self.nodes[usize::from(id / 64)] & (1 << (id % 64)) != 0
    }

    /// Whether `actuator` has a drive on the bus.
    pub fn has_drive(&self, actuator: Actuator) -> bool {
        self.drives & (1 << actuator.index()) != 0
    }

    /// The node ids present, in increasing order.
    pub fn node_ids(&self) -> impl Iterator<Item = u8> + '_ {
        (1..128u8).filter(|&id| self.has_node(id))
    }
}

/// The EMCY error code a drive fault sends when the mission gives none: 0x1000, generic
/// error (CiA 301 §7.2.7.1).
pub const DEFAULT_EMCY_CODE: u16 = 0x1000;

impl FaultTarget for BusNodes {
    /// A CANopen node id (1..=127, CiA 301 §7.2.8.2) of a node on the bus.
    fn node(&self, id: i64) -> Result<u8, Refusal> {
        let help = "the node ids are in the robot file's `bus` section";
        match u8::try_from(id) {
            Ok(id) if (1..=127).contains(&id) => {
                if self.has_node(id) {
                    return Ok(id);
                }
                let known: Vec<String> = self.node_ids().map(|id| id.to_string()).collect();
                Err(Refusal::new(
                    format!(
                        "node {id} is not on the robot's bus (its nodes: {})",
                        known.join(", ")
                    ),
                    help,
                ))
            }
            _ => Err(Refusal::new(
                format!("a CANopen node id lies in 1..=127, found {id}"),
                help,
            )),
        }
    }

    fn drive(&self, actuator: Actuator) -> Result<(), Refusal> {
        if self.has_drive(actuator) {
            Ok(())
        } else {
            Err(Refusal::new(
                format!("the robot's bus has no {actuator:?} drive"),
                "a drive fault names an actuator with a drive in the robot file's `bus` section",
            ))
        }
    }

    /// The EMCY error code (CiA 301 §7.2.7.1): non-zero, 16 bits; [`DEFAULT_EMCY_CODE`]
    /// when none is given.
    fn drive_fault_code(&self, code: Option<i64>) -> Result<u16, Refusal> {
        match code {
            None => Ok(DEFAULT_EMCY_CODE),
            Some(c) => match u16::try_from(c) {
                Ok(v) if v != 0 => Ok(v),
                _ => Err(Refusal::new(
                    format!("an EMCY error code is a non-zero 16-bit number, found {c}"),
                    "CiA 301 §7.2.7.1, e.g. `0x2310` (continuous over-current); 0x0000 means \"no error\"",
                )),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The robot file's bus (passol.ron: drives 1–4, IMU 10, wheel encoder 11), and an id
    /// outside CANopen's range names no node (before, 200 set node 72's bit).
    #[test]
    fn bus_nodes_are_the_robot_files() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../missions/robots/passol.ron");
        let bus = load_file(&path).expect("passol.ron loads");
        let mut bus = bus.expect("passol.ron has a bus section");
        let b = BusNodes::of(&bus);
        assert_eq!(b.node_ids().collect::<Vec<_>>(), [1, 2, 3, 4, 10, 11]);
        assert!(b.has_drive(Actuator::Balancer) && !b.has_drive(Actuator::BalancerPitch));
        bus.imu.node_id = 200;
        let b = BusNodes::of(&bus);
        assert_eq!(b.node_ids().collect::<Vec<_>>(), [1, 2, 3, 4, 11]);
        assert!(!b.has_node(200) && !b.has_node(72));
    }

    /// Without a bus section every CANopen id (1..=127, CiA 301 §7.2.8.2) and every drive
    /// is there to fault; the protocol's ranges still hold, and a drive fault without a
    /// code sends the generic error 0x1000.
    #[test]
    fn every_node_keeps_canopen_rules() {
        let b = BusNodes::every();
        assert_eq!(b.node_ids().count(), 127);
        assert_eq!(b.node(1), Ok(1));
        assert_eq!(b.node(127), Ok(127));
        for bad in [0, 128, 200, -1] {
            let r = b.node(bad).expect_err("outside 1..=127");
            assert!(r.reason.contains("1..=127"), "{}", r.reason);
        }
        assert!(b.drive(Actuator::BalancerPitch).is_ok());
        assert_eq!(b.drive_fault_code(None), Ok(0x1000));
        assert_eq!(b.drive_fault_code(Some(0x2310)), Ok(0x2310));
        assert!(b.drive_fault_code(Some(0)).is_err());
        assert!(b.drive_fault_code(Some(0x1_0000)).is_err());
    }
}
