//! The robot emulator: emulated CiA 402 drives, IMU and wheel encoder on the emulated
//! bus, answering NMT, SDO, SYNC and PDOs as real nodes do, with the physics behind them
//! supplied through [`EmulatedPhysics`].
//!
//! Each emulated node keeps its own object dictionary: the PDO mappings, heartbeat
//! periods, mode and torque limit it uses are the ones the computer wrote by SDO, not
//! read from the robot file; only what a vendor would set in the drive itself (rated
//! torque, encoder, gear, node id) comes from the robot file. On each SYNC the nodes
//! apply the RPDO data they latched, the physics is advanced over the elapsed interval
//! with the actuation held since the previous SYNC, and the nodes sample it and send
//! their TPDOs and sensor frames.
//!
//! Faults ([`NodeFault`]): a drive going to fault (with its EMCY), a silent node (dead:
//! no frames at all), a node that stops only its heartbeat. Bus faults (loss, delay,
//! malformed frames, bus-off) are the emulated bus's ([`crate::transport::emulated`]).

use crate::bus::{DriveObject, DriveScaling, SensorSignal};
use draisine_engine::scenario::Actuator;
use draisine_engine::{Command, Measurement, PlantError};

use crate::canopen::emcy::Emergency;
use crate::canopen::heartbeat;
use crate::canopen::nmt::{self, NmtCommand, NmtState};
use crate::canopen::pdo::{COB_ID_INVALID, DriveValues};
use crate::canopen::sdo::{AbortCode, ObjectDictionary, SdoServer};
use crate::canopen::{COB_SYNC, sync};
use crate::cia402::{self, DeviceStateMachine, State402, cw, sw};
use crate::config::{BusConfig, Scale, SensorConfig, write_field};
use crate::fault::{NodeFault, NodeFaultKind};
use crate::frame::Frame;
use crate::geometry::SteeringGeometry;
use crate::transport::emulated::{EmulatedNodes, Outbox};

/// The physics behind the emulated robot: the simulator's model, or a simpler one in
/// tests. The lead implements it with `draisine-sim`'s plant.
pub trait EmulatedPhysics {
    /// Advance by `dt` seconds with this actuation held (SI, the thesis' inputs:
    /// `tau_b`, `tau_sigma`, `F_r`, `tau_b2`, `shift_target`; `brake` is never set: a
    /// braking rear drive sends its braking force as `f_r`), and return what ideal
    /// sensors read at the new time. Only the sensor fields of the [`Measurement`] are
    /// used (`t_s` and `health` are ignored).
    fn step(&mut self, actuation: &Command, dt: f64) -> Result<Measurement, PlantError>;
    /// What the sensors read now, before any step.
    fn measure(&self) -> Measurement;
    /// The true state, where the physics is a model that knows it (`None` by default).
    fn truth(&self) -> Option<draisine_engine::Observation> {
        None
    }
}

/// Time a node takes to answer a SYNC or an SDO request, s (a typical drive's
/// processing latency; it orders nothing, only delays).
pub const NODE_LATENCY_S: f64 = 50e-6;
/// SYNC periods without a SYNC after which an enabled emulated drive faults
/// (EMCY 0x8100, communication), as drives with SYNC monitoring do.
pub const SYNC_LOSS_PERIODS: f64 = 10.0;

/// An emulated IMU sends a frame only for a sample its sensor model took: when the
/// simulated IMU's newest sample is older than this many SYNC periods (a dropout or a
/// freeze in the scenario), its frames stop, as a real IMU's do. A healthy IMU's age is
/// its latency plus at most one sample period (2 + 2 ms for passol.ron's 500 Hz IMU
/// against a 2 ms SYNC), so 5 periods never withholds a sample that was taken. The
/// encoders (1 kHz in passol.ron) are withheld by the same bound.
pub const IMU_STALE_PERIODS: f64 = 5.0;
/// Braking gain of the rear drive's quick stop, N·m per rad/s of wheel speed (up to
/// its torque limit): a quick stop that stops a 60 kg robot from 3 m/s in about 1 s.
pub const QUICK_STOP_GAIN_NM_PER_RAD_S: f64 = 30.0;

#[derive(Debug, Clone, Copy, Default)]
struct PdoSlot {
    cob: u32,
    transmission: u8,
    entries: [u32; 8],
    n: u8,
}

impl PdoSlot {
    fn valid(&self) -> bool {
        self.cob & COB_ID_INVALID == 0 && self.n > 0
    }
}

#[derive(Debug, Clone, Copy)]
struct NodeCommon {
    node: u8,
    nmt: NmtState,
    heartbeat_ms: u16,
    next_heartbeat_s: f64,
    boot_at_s: Option<f64>,
    reschedule: bool,
}

impl NodeCommon {
    fn new(node: u8) -> NodeCommon {
        NodeCommon {
            node,
            nmt: NmtState::Unknown,
            heartbeat_ms: 0,
            next_heartbeat_s: f64::INFINITY,
            boot_at_s: Some(0.001),
            reschedule: false,
        }
    }

    /// Apply an NMT command; returns true when the node resets (and will boot again).
    fn nmt(&mut self, t: f64, cmd: NmtCommand) -> bool {
        match cmd {
            NmtCommand::Start => {
                if self.nmt != NmtState::Unknown {
                    self.nmt = NmtState::Operational;
                }
                false
            }
            NmtCommand::Stop => {
                self.nmt = NmtState::Stopped;
                false
            }
            NmtCommand::EnterPreOperational => {
                self.nmt = NmtState::PreOperational;
                false
            }
            NmtCommand::ResetNode | NmtCommand::ResetCommunication => {
                self.nmt = NmtState::Unknown;
                self.heartbeat_ms = 0;
                self.next_heartbeat_s = f64::INFINITY;
                // Boot time grows with the node id so boot-ups do not all collide.
                self.boot_at_s = Some(t + 0.002 + f64::from(self.node) * 20e-6);
                true
            }
        }
    }

    fn wakeup(&self) -> f64 {
        self.boot_at_s
            .unwrap_or(f64::INFINITY)
            .min(self.next_heartbeat_s)
    }

    fn advance(&mut self, t: f64, out: &mut Outbox, silent: bool, no_heartbeat: bool) {
        if self.reschedule {
            // The producer time was written (object 0x1017): the first heartbeat follows
            // one period after the write.
            self.reschedule = false;
            self.schedule_heartbeat(t);
        }
        if let Some(b) = self.boot_at_s
            && t >= b
        {
            self.boot_at_s = None;
            self.nmt = NmtState::PreOperational;
            if !silent {
                out.push(b, heartbeat::frame(self.node, NmtState::BootUp));
            }
            self.schedule_heartbeat(b);
        }
        while t >= self.next_heartbeat_s {
            let due = self.next_heartbeat_s;
            if !silent && !no_heartbeat {
                out.push(due, heartbeat::frame(self.node, self.nmt));
            }
            self.next_heartbeat_s = due + f64::from(self.heartbeat_ms) * 1e-3;
        }
    }

    fn schedule_heartbeat(&mut self, from: f64) {
        self.next_heartbeat_s = if self.heartbeat_ms == 0 {
            f64::INFINITY
        } else {
            from + f64::from(self.heartbeat_ms) * 1e-3
        };
    }
}

/// An emulated CiA 402 drive.
#[derive(Debug, Clone)]
struct EmulatedDrive {
    common: NodeCommon,
    actuator: Actuator,
    scale: Scale,
    rated_torque_mnm: u32,
    sdo: SdoServer,
    machine: DeviceStateMachine,
    mode: i8,
    max_torque_permille: u16,
    interpolation: (u8, i8),
    rpdo: [PdoSlot; 4],
    tpdo: [PdoSlot; 4],
    latched: DriveValues,
    applied: DriveValues,
    feedback: DriveValues,
    error_code: u16,
    last_sync_s: f64,
    wheel_angle_rad: f64,
    set_point_ack: bool,
    pp_target: i32,
}

impl ObjectDictionary for EmulatedDrive {
    fn read(&self, index: u16, sub: u8, buf: &mut [u8; 64]) -> Result<usize, AbortCode> {
        let put = |buf: &mut [u8; 64], b: &[u8]| {
            buf[..b.len()].copy_from_slice(b);
            Ok(b.len())
        };
        match (index, sub) {
            // Device type: profile 402, servo drive (CiA 402-2: additional info 0x0002).
            (0x1000, 0) => put(buf, &(0x0002_0192u32).to_le_bytes()),
            (0x1001, 0) => put(buf, &[u8::from(self.machine.state() == State402::Fault)]),
            (0x1017, 0) => put(buf, &self.common.heartbeat_ms.to_le_bytes()),
            (0x6040, 0) => put(buf, &self.applied.controlword.to_le_bytes()),
            (0x6041, 0) => put(buf, &self.statusword().to_le_bytes()),
            (0x603F, 0) => put(buf, &self.error_code.to_le_bytes()),
            (0x6060, 0) => put(buf, &[self.mode as u8]),
            (0x6061, 0) => put(buf, &[self.mode as u8]),
            (0x6072, 0) => put(buf, &self.max_torque_permille.to_le_bytes()),
            (0x6076, 0) => put(buf, &self.rated_torque_mnm.to_le_bytes()),
            (0x60C2, 1) => put(buf, &[self.interpolation.0]),
            (0x60C2, 2) => put(buf, &[self.interpolation.1 as u8]),
            (0x1400..=0x1403, _) | (0x1800..=0x1803, _) => {
                let p = self.pdo_slot(index)?;
                match sub {
                    1 => put(buf, &p.cob.to_le_bytes()),
                    2 => put(buf, &[p.transmission]),
                    _ => Err(AbortCode::NO_SUB_INDEX),
                }
            }
            (0x1600..=0x1603, _) | (0x1A00..=0x1A03, _) => {
                let p = self.pdo_slot(index - 0x200)?;
                match sub {
                    0 => put(buf, &[p.n]),
                    1..=8 => put(buf, &p.entries[usize::from(sub - 1)].to_le_bytes()),
                    _ => Err(AbortCode::NO_SUB_INDEX),
                }
            }
            _ => Err(AbortCode::NO_OBJECT),
        }
    }

    fn write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), AbortCode> {
        let u8v = |d: &[u8]| match d {
            [v] => Ok(*v),
            _ => Err(AbortCode::LENGTH_MISMATCH),
        };
        let u16v = |d: &[u8]| match d {
            [a, b] => Ok(u16::from_le_bytes([*a, *b])),
            _ => Err(AbortCode::LENGTH_MISMATCH),
        };
        let u32v = |d: &[u8]| match d {
            [a, b, c, e] => Ok(u32::from_le_bytes([*a, *b, *c, *e])),
            _ => Err(AbortCode::LENGTH_MISMATCH),
        };
        let pre_op = self.common.nmt == NmtState::PreOperational;
        match (index, sub) {
            (0x1000, _) | (0x6041, _) | (0x6076, _) | (0x6061, _) => Err(AbortCode::READ_ONLY),
            (0x1017, 0) => {
                self.common.heartbeat_ms = u16v(data)?;
                self.common.reschedule = true;
                Ok(())
            }
            (0x6060, 0) => {
                let m = u8v(data)? as i8;
                if !matches!(
                    m,
                    cia402::mode::PROFILE_POSITION
                        | cia402::mode::CYCLIC_SYNC_POSITION
                        | cia402::mode::CYCLIC_SYNC_TORQUE
                ) {
                    return Err(AbortCode::INVALID_VALUE);
                }
                self.mode = m;
                Ok(())
            }
            (0x6072, 0) => {
                self.max_torque_permille = u16v(data)?;
                Ok(())
            }
            (0x60C2, 1) => {
                self.interpolation.0 = u8v(data)?;
                Ok(())
            }
            (0x60C2, 2) => {
                self.interpolation.1 = u8v(data)? as i8;
                Ok(())
            }
            (0x1400..=0x1403, _) | (0x1800..=0x1803, _) => {
                let comm = index;
                match sub {
                    1 => {
                        let v = u32v(data)?;
                        let p = self.pdo_slot_mut(comm)?;
                        // A valid PDO's COB-ID may not change (CiA 301 §7.5.2.35).
                        if p.valid() && v & COB_ID_INVALID == 0 && v != p.cob {
                            return Err(AbortCode::INVALID_VALUE);
                        }
                        p.cob = v;
                        Ok(())
                    }
                    2 => {
                        let v = u8v(data)?;
                        self.pdo_slot_mut(comm)?.transmission = v;
                        Ok(())
                    }
                    _ => Err(AbortCode::NO_SUB_INDEX),
                }
            }
            (0x1600..=0x1603, _) | (0x1A00..=0x1A03, _) => {
                if !pre_op {
                    return Err(AbortCode::DEVICE_STATE);
                }
                let receive = index < 0x1A00;
                let p = self.pdo_slot_mut(index - 0x200)?;
                if p.cob & COB_ID_INVALID == 0 {
                    // Mapping may change only while the PDO is invalid (§7.5.2.36).
                    return Err(AbortCode::DEVICE_STATE);
                }
                match sub {
                    0 => {
                        let n = u8v(data)?;
                        if n > 8 {
                            return Err(AbortCode::PDO_TOO_LONG);
                        }
                        let bits: u32 = p.entries[..usize::from(n)].iter().map(|e| e & 0xFF).sum();
                        if bits > 64 {
                            return Err(AbortCode::PDO_TOO_LONG);
                        }
                        p.n = n;
                        Ok(())
                    }
                    1..=8 => {
                        if p.n != 0 {
                            return Err(AbortCode::DEVICE_STATE);
                        }
                        let e = u32v(data)?;
                        let object = DriveObject::from_entry((e >> 16) as u16, (e >> 8) as u8)
                            .ok_or(AbortCode::NOT_MAPPABLE)?;
                        if object.entry().2 != (e & 0xFF) as u8 {
                            return Err(AbortCode::NOT_MAPPABLE);
                        }
                        let rx_obj = matches!(
                            object,
                            DriveObject::Controlword
                                | DriveObject::TargetTorque
                                | DriveObject::TargetPosition
                                | DriveObject::ModesOfOperation
                        );
                        if rx_obj != receive {
                            return Err(AbortCode::NOT_MAPPABLE);
                        }
                        p.entries[usize::from(sub - 1)] = e;
                        Ok(())
                    }
                    _ => Err(AbortCode::NO_SUB_INDEX),
                }
            }
            (0x6040, 0) => {
                let word = u16v(data)?;
                self.latched.controlword = word;
                Ok(())
            }
            _ => Err(AbortCode::NO_OBJECT),
        }
    }
}

impl EmulatedDrive {
    fn new(actuator: Actuator, node: u8, scale: Scale, scaling: &DriveScaling) -> EmulatedDrive {
        let rated_torque_mnm = match scaling {
            DriveScaling::Rotary {
                rated_torque_nm, ..
            } => (rated_torque_nm * 1000.0).round() as u32,
            DriveScaling::Linear { .. } => 0,
        };
        EmulatedDrive {
            common: NodeCommon::new(node),
            actuator,
            scale,
            rated_torque_mnm,
            sdo: SdoServer::new(node),
            machine: DeviceStateMachine::new(),
            mode: 0,
            max_torque_permille: 1000,
            interpolation: (1, -3),
            rpdo: [PdoSlot::default(); 4],
            tpdo: [PdoSlot::default(); 4],
            latched: DriveValues::default(),
            applied: DriveValues::default(),
            feedback: DriveValues::default(),
            error_code: 0,
            last_sync_s: 0.0,
            wheel_angle_rad: 0.0,
            set_point_ack: false,
            pp_target: 0,
        }
    }

    fn reset_communication(&mut self) {
        let id = u32::from(self.common.node);
        // Pre-defined connection set defaults (CiA 301 §7.3.5): PDOs 1..4, valid.
        for (i, p) in self.rpdo.iter_mut().enumerate() {
            *p = PdoSlot {
                cob: (0x200 + 0x100 * i as u32 + id) | COB_ID_INVALID,
                transmission: 0xFF,
                ..PdoSlot::default()
            };
        }
        for (i, p) in self.tpdo.iter_mut().enumerate() {
            *p = PdoSlot {
                cob: (0x180 + 0x100 * i as u32 + id) | COB_ID_INVALID,
                transmission: 0xFF,
                ..PdoSlot::default()
            };
        }
        self.machine = DeviceStateMachine::new();
        self.latched = DriveValues::default();
        self.applied = DriveValues::default();
    }

    fn pdo_slot(&self, comm_index: u16) -> Result<&PdoSlot, AbortCode> {
        let i = usize::from(comm_index & 0x3);
        if comm_index & 0xFF00 == 0x1400 {
            Ok(&self.rpdo[i])
        } else {
            Ok(&self.tpdo[i])
        }
    }

    fn pdo_slot_mut(&mut self, comm_index: u16) -> Result<&mut PdoSlot, AbortCode> {
        let i = usize::from(comm_index & 0x3);
        if comm_index & 0xFF00 == 0x1400 {
            Ok(&mut self.rpdo[i])
        } else {
            Ok(&mut self.tpdo[i])
        }
    }

    fn statusword(&self) -> u16 {
        let mut w = self.machine.state().statusword_bits() | sw::REMOTE;
        if self.set_point_ack {
            w |= sw::SET_POINT_ACK;
        }
        w
    }

    fn fault(&mut self, t: f64, code: u16, out: &mut Outbox, silent: bool) {
        if self.machine.state() == State402::Fault {
            return;
        }
        self.machine.fault();
        self.error_code = code;
        if !silent {
            let e = Emergency {
                node: self.common.node,
                code,
                register: 0x01,
                manufacturer: [0; 5],
            };
            out.push(t + NODE_LATENCY_S, e.frame());
        }
    }

    /// An RPDO frame arrived: latch its data for the next SYNC.
    fn on_rpdo(&mut self, frame: &Frame) -> bool {
        let Some(cob) = frame.cob_id() else {
            return false;
        };
        for p in &self.rpdo {
            if p.valid() && p.cob == u32::from(cob) {
                let mut byte = 0usize;
                let data = frame.data();
                let len: usize = p.entries[..usize::from(p.n)]
                    .iter()
                    .map(|e| (e & 0xFF) as usize / 8)
                    .sum();
                if data.len() != len {
                    // CiA 301: an RPDO of the wrong length is not processed (EMCY 0x8210).
                    return true;
                }
                for e in &p.entries[..usize::from(p.n)] {
                    let Some(o) = DriveObject::from_entry((e >> 16) as u16, (e >> 8) as u8) else {
                        continue;
                    };
                    let n = (e & 0xFF) as usize / 8;
                    let raw = match n {
                        1 => i64::from(data[byte] as i8),
                        2 => i64::from(u16::from_le_bytes([data[byte], data[byte + 1]])),
                        _ => i64::from(i32::from_le_bytes([
                            data[byte],
                            data[byte + 1],
                            data[byte + 2],
                            data[byte + 3],
                        ])),
                    };
                    self.latched.set(o, raw);
                    byte += n;
                }
                return true;
            }
        }
        false
    }

    /// On SYNC: apply the latched targets (the controlword drives the state machine).
    fn apply_sync(&mut self) {
        let previous_cw = self.applied.controlword;
        self.applied = self.latched;
        self.machine.apply(self.applied.controlword);
        if self.mode == cia402::mode::PROFILE_POSITION {
            let rising = self.applied.controlword & cw::NEW_SET_POINT != 0
                && previous_cw & cw::NEW_SET_POINT == 0;
            if rising && self.machine.state() == State402::OperationEnabled {
                self.pp_target = self.applied.target_position;
                self.set_point_ack = true;
            }
            if self.applied.controlword & cw::NEW_SET_POINT == 0 {
                self.set_point_ack = false;
            }
        } else {
            self.pp_target = self.applied.target_position;
        }
    }

    /// The joint torque this drive produces, N·m (0 unless enabled).
    fn joint_torque(&self, wheel_speed_rad_s: f64) -> f64 {
        let Scale::Rotary {
            nm_per_permille, ..
        } = self.scale
        else {
            return 0.0;
        };
        let limit = f64::from(self.max_torque_permille);
        match self.machine.state() {
            State402::OperationEnabled if self.mode == cia402::mode::CYCLIC_SYNC_TORQUE => {
                let permille = f64::from(self.applied.target_torque).clamp(-limit, limit);
                permille * nm_per_permille
            }
            State402::QuickStopActive => {
                // Quick stop option code 6: brake on the quick-stop ramp, stay in quick stop.
                let max = limit * nm_per_permille.abs();
                (-QUICK_STOP_GAIN_NM_PER_RAD_S * wheel_speed_rad_s).clamp(-max, max)
            }
            _ => 0.0,
        }
    }

    fn sample(&mut self, position: f64, velocity: f64) {
        let (p, _) = self.scale.position_word(position);
        let pos = match self.scale {
            Scale::Rotary { rad_per_count, .. } => {
                (position / rad_per_count).round().clamp(-2.1e9, 2.1e9) as i32
            }
            Scale::Linear { .. } => p,
        };
        let vel = match self.scale {
            Scale::Rotary { rad_per_count, .. } => velocity / rad_per_count,
            Scale::Linear { counts_per_m, .. } => velocity * counts_per_m,
        };
        self.feedback = DriveValues {
            statusword: self.statusword(),
            mode_display: self.mode,
            position: pos,
            velocity: vel.round().clamp(-2.1e9, 2.1e9) as i32,
            torque_actual: 0,
            error_code: self.error_code,
            ..DriveValues::default()
        };
    }

    fn send_tpdos(&self, t: f64, out: &mut Outbox) {
        for p in &self.tpdo {
            if !p.valid() || p.transmission == 0 || p.transmission > 240 {
                continue;
            }
            let mut data = [0u8; 8];
            let mut byte = 0usize;
            for e in &p.entries[..usize::from(p.n)] {
                let Some(o) = DriveObject::from_entry((e >> 16) as u16, (e >> 8) as u8) else {
                    continue;
                };
                let n = (e & 0xFF) as usize / 8;
                let raw = self.feedback.get(o);
                match n {
                    1 => data[byte] = raw as u8,
                    2 => data[byte..byte + 2].copy_from_slice(&(raw as u16).to_le_bytes()),
                    _ => data[byte..byte + 4].copy_from_slice(&(raw as i32).to_le_bytes()),
                }
                byte += n;
            }
            out.push(
                t + NODE_LATENCY_S,
                Frame::std((p.cob & 0x7FF) as u16, data, byte as u8),
            );
        }
    }
}

/// An emulated sensor node (IMU or wheel encoder) with a fixed frame layout.
#[derive(Debug, Clone)]
struct EmulatedSensor {
    common: NodeCommon,
    sdo: SdoServer,
    layout: SensorConfig,
}

impl ObjectDictionary for NodeCommon {
    fn read(&self, index: u16, sub: u8, buf: &mut [u8; 64]) -> Result<usize, AbortCode> {
        match (index, sub) {
            // Device type: a generic I/O device (CiA 401 is not claimed): profile 0.
            (0x1000, 0) => {
                buf[..4].copy_from_slice(&0u32.to_le_bytes());
                Ok(4)
            }
            (0x1017, 0) => {
                buf[..2].copy_from_slice(&self.heartbeat_ms.to_le_bytes());
                Ok(2)
            }
            _ => Err(AbortCode::NO_OBJECT),
        }
    }
    fn write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), AbortCode> {
        match (index, sub, data) {
            (0x1017, 0, [a, b]) => {
                self.heartbeat_ms = u16::from_le_bytes([*a, *b]);
                self.reschedule = true;
                Ok(())
            }
            (0x1017, 0, _) => Err(AbortCode::LENGTH_MISMATCH),
            (0x1000, _, _) => Err(AbortCode::READ_ONLY),
            _ => Err(AbortCode::NO_OBJECT),
        }
    }
}

const MAX_NODE_FAULTS: usize = 32;

/// The emulated robot: drives and sensors on the emulated bus, the physics behind them.
pub struct RobotEmulator<P: EmulatedPhysics> {
    physics: P,
    geometry: SteeringGeometry,
    drives: Vec<EmulatedDrive>,
    sensors: Vec<EmulatedSensor>,
    truth: Measurement,
    actuation: Command,
    physics_t_s: f64,
    sync_period_s: f64,
    last_sync_s: Option<f64>,
    faults: Vec<NodeFault>,
    physics_error: Option<PlantError>,
    syncs: u64,
}

impl<P: EmulatedPhysics> std::fmt::Debug for RobotEmulator<P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotEmulator")
            .field("physics_t_s", &self.physics_t_s)
            .field("syncs", &self.syncs)
            .finish_non_exhaustive()
    }
}

impl<P: EmulatedPhysics> RobotEmulator<P> {
    /// Emulated nodes for the robot file's bus section (`config`), with `physics` behind.
    pub fn new(config: &BusConfig, geometry: SteeringGeometry, physics: P) -> RobotEmulator<P> {
        let drives = config
            .drives
            .iter()
            .map(|d| {
                let mut e = EmulatedDrive::new(d.actuator, d.node_id, d.scale, &d.scaling);
                e.reset_communication();
                e
            })
            .collect();
        let sensors = [&config.imu, &config.wheel_encoder]
            .into_iter()
            .map(|s| EmulatedSensor {
                common: NodeCommon::new(s.node_id),
                sdo: SdoServer::new(s.node_id),
                layout: s.clone(),
            })
            .collect();
        let truth = physics.measure();
        RobotEmulator {
            physics,
            geometry,
            drives,
            sensors,
            truth,
            // Until a drive is enabled the linear motor holds where it is.
            actuation: Command {
                shift_target: truth.shift,
                ..Command::default()
            },
            physics_t_s: 0.0,
            sync_period_s: config.sync_period_s,
            last_sync_s: None,
            faults: Vec::with_capacity(MAX_NODE_FAULTS),
            physics_error: None,
            syncs: 0,
        }
    }

    /// Schedule a node fault (at most 32; `false` when full).
    pub fn inject(&mut self, fault: NodeFault) -> bool {
        if self.faults.len() < MAX_NODE_FAULTS {
            self.faults.push(fault);
            true
        } else {
            false
        }
    }

    /// The physics.
    pub fn physics(&self) -> &P {
        &self.physics
    }

    /// The physics, mutably (to set an initial condition once the robot is up, as a hand
    /// lets go of it).
    pub fn physics_mut(&mut self) -> &mut P {
        &mut self.physics
    }

    /// The physics' first failure, if any (the emulated nodes stop answering then).
    pub fn physics_error(&self) -> Option<&PlantError> {
        self.physics_error.as_ref()
    }

    /// What ideal sensors read at the last SYNC.
    pub fn truth(&self) -> &Measurement {
        &self.truth
    }

    /// The actuation the drives produce now (SI).
    pub fn actuation(&self) -> &Command {
        &self.actuation
    }

    /// The CiA 402 state of the emulated drive for `actuator`.
    pub fn drive_state(&self, actuator: Actuator) -> Option<State402> {
        self.drives
            .iter()
            .find(|d| d.actuator == actuator)
            .map(|d| d.machine.state())
    }

    /// SYNCs received.
    pub fn syncs(&self) -> u64 {
        self.syncs
    }

    fn silent(&self, node: u8, t: f64) -> bool {
        self.physics_error.is_some()
            || self
                .faults
                .iter()
                .any(|f| t >= f.from_s && t < f.until_s && f.kind == NodeFaultKind::Silent { node })
    }

    fn no_heartbeat(&self, node: u8, t: f64) -> bool {
        self.faults.iter().any(|f| {
            t >= f.from_s && t < f.until_s && f.kind == NodeFaultKind::NoHeartbeat { node }
        })
    }

    fn rear_radius(&self) -> Option<f64> {
        self.drives.iter().find_map(|d| match d.scale {
            Scale::Rotary {
                wheel_radius_m: Some(r),
                ..
            } if d.actuator == Actuator::RearWheel => Some(r),
            _ => None,
        })
    }

    fn step_physics(&mut self, t: f64) {
        let dt = t - self.physics_t_s;
        if dt <= 0.0 || self.physics_error.is_some() {
            return;
        }
        match self.physics.step(&self.actuation, dt) {
            Ok(m) => self.truth = m,
            Err(e) => self.physics_error = Some(e),
        }
        self.physics_t_s = t;
    }

    /// The actuation (SI) the drives' torques amount to, by the inverse of the drivers'
    /// scaling: `tau_sigma = tau_psi / (dsigma/dpsi)`, `F_r = tau_wheel / r`.
    fn compute_actuation(&mut self) {
        let alpha = self.truth.imu_roll.clamp(-1.4, 1.4);
        let wheel_speed = self.truth.wheel_speed;
        let r = self.rear_radius().unwrap_or(1.0);
        let mut a = Command::default();
        let psi = self.psi();
        for d in &self.drives {
            match d.actuator {
                Actuator::Balancer => a.tau_b = d.joint_torque(0.0),
                Actuator::BalancerPitch => a.tau_b2 = d.joint_torque(0.0),
                Actuator::Steering => {
                    a.tau_sigma = d.joint_torque(0.0) / self.geometry.dsigma_dpsi(psi, alpha)
                }
                Actuator::RearWheel => a.f_r = d.joint_torque(wheel_speed / r) / r,
                Actuator::Shift => {
                    if matches!(
                        d.machine.state(),
                        State402::OperationEnabled | State402::QuickStopActive
                    ) {
                        a.shift_target = d.scale.position(d.pp_target);
                    } else {
                        a.shift_target = self.truth.shift;
                    }
                }
            }
        }
        self.actuation = a;
    }

    /// Steering shaft angle from the true `phi` by (2.3).
    fn psi(&self) -> f64 {
        let alpha = self.truth.imu_roll.clamp(-1.4, 1.4);
        (self.truth.phi.tan() * alpha.cos() / self.geometry.head_angle_rad.sin()).atan()
    }

    fn psi_dot(&self) -> f64 {
        // Inverse of SteeringGeometry::phi_dot at constant roll.
        let alpha = self.truth.imu_roll.clamp(-1.4, 1.4);
        let psi = self.psi();
        self.truth.phi_dot * alpha.cos() * psi.cos().powi(2)
            / (self.geometry.head_angle_rad.sin() * self.truth.phi.cos().powi(2))
    }

    fn on_sync(&mut self, t: f64, out: &mut Outbox) {
        self.syncs += 1;
        self.step_physics(t);
        let dt_sync = self.last_sync_s.map_or(0.0, |l| t - l);
        self.last_sync_s = Some(t);
        let psi = self.psi();
        let psi_dot = self.psi_dot();
        let truth = self.truth;
        let r = self.rear_radius().unwrap_or(1.0);
        // A dropped or frozen encoder (the simulator's sensor fault) sends no new sample,
        // as the IMU below: its drive's TPDOs (a joint encoder) or its node's frames (the
        // wheel encoder) stop, so the computer's per-stream age grows as in `sim`.
        let stale_s = IMU_STALE_PERIODS * self.sync_period_s;
        let balancer_stale = truth.health.balancer_encoder_age_s > stale_s;
        let steering_stale = truth.health.steering_encoder_age_s > stale_s;
        let wheel_stale = truth.health.wheel_encoder_age_s > stale_s;
        for i in 0..self.drives.len() {
            let node = self.drives[i].common.node;
            let silent = self.silent(node, t);
            let d = &mut self.drives[i];
            d.last_sync_s = t;
            if d.common.nmt != NmtState::Operational {
                continue;
            }
            d.apply_sync();
            let (pos, vel) = match d.actuator {
                Actuator::Balancer => (truth.beta, truth.beta_dot),
                Actuator::BalancerPitch => (truth.beta2, truth.beta2_dot),
                Actuator::Steering => (psi, psi_dot),
                Actuator::Shift => (truth.shift, 0.0),
                Actuator::RearWheel => {
                    d.wheel_angle_rad += truth.wheel_speed / r * dt_sync;
                    (d.wheel_angle_rad, truth.wheel_speed / r)
                }
            };
            d.sample(pos, vel);
            let stale = match d.actuator {
                Actuator::Balancer | Actuator::BalancerPitch => balancer_stale,
                Actuator::Steering => steering_stale,
                _ => false,
            };
            if !silent && !stale {
                d.send_tpdos(t, out);
            }
        }
        let imu_stale = truth.health.imu_age_s > stale_s;
        for i in 0..self.sensors.len() {
            let node = self.sensors[i].common.node;
            if self.sensors[i].common.nmt != NmtState::Operational || self.silent(node, t) {
                continue;
            }
            for f in &self.sensors[i].layout.frames {
                let imu_frame = f.fields.iter().any(|x| x.signal.is_imu());
                let wheel_frame = f
                    .fields
                    .iter()
                    .any(|x| x.signal == SensorSignal::WheelSpeed);
                if (imu_frame && imu_stale) || (wheel_frame && wheel_stale) {
                    continue;
                }
                let mut data = [0u8; 8];
                for x in &f.fields {
                    let v = match x.signal {
                        SensorSignal::ImuRoll => truth.imu_roll,
                        SensorSignal::ImuRollRate => truth.imu_roll_rate,
                        SensorSignal::ImuYawRate => truth.imu_yaw_rate,
                        SensorSignal::ImuPitch => truth.imu_pitch,
                        SensorSignal::ImuPitchRate => truth.imu_pitch_rate,
                        SensorSignal::WheelSpeed => truth.wheel_speed,
                        SensorSignal::FrontContact => f64::from(u8::from(truth.front_contact)),
                    };
                    write_field(&mut data, x.byte, x.kind, x.scale, v);
                }
                out.push(t + NODE_LATENCY_S, Frame::std(f.cob_id, data, f.len));
            }
        }
        self.compute_actuation();
    }

    fn apply_faults(&mut self, t: f64, out: &mut Outbox) {
        for k in 0..self.faults.len() {
            let f = self.faults[k];
            if let NodeFaultKind::DriveFault {
                actuator,
                code: emcy_code,
            } = f.kind
                && t >= f.from_s
                && t < f.until_s
            {
                let silent = self
                    .drives
                    .iter()
                    .find(|d| d.actuator == actuator)
                    .is_some_and(|d| self.silent(d.common.node, t));
                if let Some(d) = self.drives.iter_mut().find(|d| d.actuator == actuator) {
                    d.fault(f.from_s.max(d.last_sync_s), emcy_code, out, silent);
                }
                // A one-shot fault: it stays until the computer resets the drive.
                self.faults[k].until_s = f.from_s;
            }
        }
        // SYNC monitoring of enabled drives.
        if let Some(last) = self.last_sync_s
            && t - last > SYNC_LOSS_PERIODS * self.sync_period_s
        {
            for i in 0..self.drives.len() {
                let silent = self.silent(self.drives[i].common.node, t);
                let d = &mut self.drives[i];
                if matches!(
                    d.machine.state(),
                    State402::OperationEnabled | State402::QuickStopActive
                ) {
                    d.fault(t, 0x8100, out, silent);
                }
            }
            self.compute_actuation();
        }
    }
}

impl<P: EmulatedPhysics> EmulatedNodes for RobotEmulator<P> {
    fn inject_fault(&mut self, fault: NodeFault) -> bool {
        self.inject(fault)
    }

    fn truth(&self) -> Option<draisine_engine::Observation> {
        self.physics.truth()
    }

    fn on_frame(&mut self, t_s: f64, frame: &Frame, out: &mut Outbox) {
        if let Some((cmd, node)) = nmt::decode_command(frame) {
            for d in &mut self.drives {
                if (node == 0 || node == d.common.node) && d.common.nmt(t_s, cmd) {
                    d.reset_communication();
                }
            }
            for s in &mut self.sensors {
                if node == 0 || node == s.common.node {
                    s.common.nmt(t_s, cmd);
                }
            }
            return;
        }
        if sync::decode(frame).is_some() && frame.cob_id() == Some(COB_SYNC) {
            self.on_sync(t_s, out);
            return;
        }
        for i in 0..self.drives.len() {
            let node = self.drives[i].common.node;
            let silent = self.silent(node, t_s);
            let d = &mut self.drives[i];
            if d.common.nmt == NmtState::Unknown || silent {
                continue;
            }
            let mut server = d.sdo.clone();
            if let Some(reply) = server.on_frame(frame, d) {
                d.sdo = server;
                out.push(t_s + NODE_LATENCY_S, reply);
                return;
            }
            d.sdo = server;
            if d.common.nmt == NmtState::Operational && d.on_rpdo(frame) {
                return;
            }
        }
        for i in 0..self.sensors.len() {
            let node = self.sensors[i].common.node;
            let silent = self.silent(node, t_s);
            let s = &mut self.sensors[i];
            if s.common.nmt == NmtState::Unknown || silent {
                continue;
            }
            if let Some(reply) = s.sdo.on_frame(frame, &mut s.common) {
                out.push(t_s + NODE_LATENCY_S, reply);
                return;
            }
        }
    }

    fn advance_to(&mut self, t_s: f64, out: &mut Outbox) {
        self.apply_faults(t_s, out);
        for i in 0..self.drives.len() {
            let node = self.drives[i].common.node;
            let (silent, nohb) = (self.silent(node, t_s), self.no_heartbeat(node, t_s));
            self.drives[i].common.advance(t_s, out, silent, nohb);
        }
        for i in 0..self.sensors.len() {
            let node = self.sensors[i].common.node;
            let (silent, nohb) = (self.silent(node, t_s), self.no_heartbeat(node, t_s));
            self.sensors[i].common.advance(t_s, out, silent, nohb);
        }
        // Keep the world moving when no SYNC comes (bus-off, a stalled computer).
        if t_s - self.physics_t_s > SYNC_LOSS_PERIODS * self.sync_period_s {
            self.step_physics(t_s);
            self.compute_actuation();
        }
    }

    fn next_wakeup_s(&self) -> f64 {
        let mut w = f64::INFINITY;
        for d in &self.drives {
            w = w.min(d.common.wakeup());
        }
        for s in &self.sensors {
            w = w.min(s.common.wakeup());
        }
        for f in &self.faults {
            if let NodeFaultKind::DriveFault { .. } = f.kind
                && f.until_s > f.from_s
            {
                w = w.min(f.from_s);
            }
        }
        w
    }
}
