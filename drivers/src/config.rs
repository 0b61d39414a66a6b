//! The robot file's `bus` section, checked and compiled into the form the cycle uses.
//!
//! Every check happens here, before the bus is touched: node ids, COB-ID collisions,
//! PDO mappings against the drive modes, scaling, sensor frame layouts, timing (the
//! sync window inside the period, heartbeats), and the bus load of one cycle.

use std::f64::consts::TAU;

use crate::bus::{
    BusSection, DriveBus, DriveMode, DriveObject, DriveScaling, FieldKind, SensorBus, SensorFrame,
    SensorSignal,
};
use draisine_engine::scenario::Actuator;

use crate::canopen::pdo::{PdoError, PdoKind, PdoLayout};
use crate::canopen::{COB_EMCY, COB_HEARTBEAT, COB_SDO_RX, COB_SDO_TX, COB_SYNC, valid_node_id};
use crate::frame::Frame;
use crate::transport::frame_bits_worst;

/// A problem with the robot file's `bus` section; says where (`what`) and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("robot file, bus section, {what}: {why}")]
pub struct ConfigError {
    /// Where in the section (`drives[1] (steering)`, `imu.frames[0].fields[2]`).
    pub what: String,
    /// What is wrong and what is expected.
    pub why: String,
}

fn cfg_err(what: impl Into<String>, why: impl Into<String>) -> ConfigError {
    ConfigError {
        what: what.into(),
        why: why.into(),
    }
}

/// Scaling of one drive, precomputed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scale {
    /// A rotary joint.
    Rotary {
        /// Joint rad per encoder count (negative when inverted).
        rad_per_count: f64,
        /// Joint N·m per ‰ of rated motor torque (negative when inverted).
        nm_per_permille: f64,
        /// Driver-side joint torque limit, N·m.
        max_joint_torque_nm: f64,
        /// Wheel radius for the rear wheel, m.
        wheel_radius_m: Option<f64>,
    },
    /// A linear joint.
    Linear {
        /// Counts per metre.
        counts_per_m: f64,
        /// Position at count 0, m.
        offset_m: f64,
        /// Smallest target, m.
        min_m: f64,
        /// Largest target, m.
        max_m: f64,
    },
}

impl Scale {
    /// Joint position (rad or m) for a position in counts.
    pub fn position(&self, counts: i32) -> f64 {
        match *self {
            Scale::Rotary { rad_per_count, .. } => f64::from(counts) * rad_per_count,
            Scale::Linear {
                counts_per_m,
                offset_m,
                ..
            } => offset_m + f64::from(counts) / counts_per_m,
        }
    }

    /// Joint velocity (rad/s or m/s) for counts per second.
    pub fn velocity(&self, counts_per_s: i32) -> f64 {
        match *self {
            Scale::Rotary { rad_per_count, .. } => f64::from(counts_per_s) * rad_per_count,
            Scale::Linear { counts_per_m, .. } => f64::from(counts_per_s) / counts_per_m,
        }
    }

    /// The target torque word (‰ of rated) for a joint torque, clamped to the driver's
    /// limit and to the i16 range. Non-finite torque gives 0. Returns the word and
    /// whether it was clamped.
    pub fn torque_word(&self, joint_nm: f64) -> (i16, bool) {
        let Scale::Rotary {
            nm_per_permille,
            max_joint_torque_nm,
            ..
        } = *self
        else {
            return (0, false);
        };
        if !joint_nm.is_finite() {
            return (0, true);
        }
        let limited = joint_nm.clamp(-max_joint_torque_nm, max_joint_torque_nm);
        let word = (limited / nm_per_permille).round();
        let clamped_word = word.clamp(f64::from(i16::MIN), f64::from(i16::MAX));
        (
            clamped_word as i16,
            limited != joint_nm || clamped_word != word,
        )
    }

    /// Joint torque, N·m, for a torque word (‰ of rated).
    pub fn torque(&self, word: i16) -> f64 {
        match *self {
            Scale::Rotary {
                nm_per_permille, ..
            } => f64::from(word) * nm_per_permille,
            Scale::Linear { .. } => 0.0,
        }
    }

    /// The target position in counts for a joint position, clamped to the limits.
    pub fn position_word(&self, target: f64) -> (i32, bool) {
        match *self {
            Scale::Linear {
                counts_per_m,
                offset_m,
                min_m,
                max_m,
            } => {
                // A non-finite target goes to the lower end: a defined, reachable position.
                let target = if target.is_finite() { target } else { min_m };
                let t = target.clamp(min_m, max_m);
                let counts = ((t - offset_m) * counts_per_m).round();
                let c = counts.clamp(f64::from(i32::MIN), f64::from(i32::MAX));
                (c as i32, t != target)
            }
            Scale::Rotary { rad_per_count, .. } => {
                if !target.is_finite() {
                    return (0, true);
                }
                let c = (target / rad_per_count)
                    .round()
                    .clamp(f64::from(i32::MIN), f64::from(i32::MAX));
                (c as i32, false)
            }
        }
    }
}

/// One drive, compiled.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveConfig {
    /// The actuator.
    pub actuator: Actuator,
    /// Slot in the drive arrays ([`Actuator::index`]).
    pub slot: usize,
    /// Node id.
    pub node_id: u8,
    /// Mode of operation.
    pub mode: DriveMode,
    /// Heartbeat period to set, ms.
    pub heartbeat_period_ms: u16,
    /// Heartbeat consumer time, s.
    pub heartbeat_timeout_s: f64,
    /// Scaling.
    pub scale: Scale,
    /// Receive PDOs.
    pub rpdo: Vec<PdoLayout>,
    /// Transmit PDOs.
    pub tpdo: Vec<PdoLayout>,
    /// The scaling as written in the robot file (for the emulator's drives).
    pub scaling: DriveScaling,
}

/// One sensor field, compiled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldConfig {
    /// Signal.
    pub signal: SensorSignal,
    /// First byte.
    pub byte: u8,
    /// Type.
    pub kind: FieldKind,
    /// SI per LSB.
    pub scale: f64,
}

/// One sensor frame, compiled.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameConfig {
    /// COB-ID.
    pub cob_id: u16,
    /// Required length.
    pub len: u8,
    /// Fields.
    pub fields: Vec<FieldConfig>,
}

/// A sensor node, compiled.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorConfig {
    /// Node id.
    pub node_id: u8,
    /// Heartbeat period to set, ms.
    pub heartbeat_period_ms: u16,
    /// Heartbeat consumer time, s.
    pub heartbeat_timeout_s: f64,
    /// Frames.
    pub frames: Vec<FrameConfig>,
}

/// The compiled bus section.
#[derive(Debug, Clone, PartialEq)]
pub struct BusConfig {
    /// Bit rate, bit/s.
    pub bitrate_bps: u32,
    /// SYNC period, s.
    pub sync_period_s: f64,
    /// Synchronous window, s.
    pub sync_window_s: f64,
    /// Drives, in the robot file's order.
    pub drives: Vec<DriveConfig>,
    /// The IMU.
    pub imu: SensorConfig,
    /// The wheel encoder.
    pub wheel_encoder: SensorConfig,
    /// Worst-case bits on the bus in one cycle (SYNC, PDOs, sensor frames, heartbeats
    /// averaged over the cycle).
    pub cycle_bits: f64,
}

impl BusConfig {
    /// The drive for an actuator.
    pub fn drive(&self, a: Actuator) -> Option<&DriveConfig> {
        self.drives.iter().find(|d| d.actuator == a)
    }

    /// Bus load of one cycle, 0..1 (worst-case stuffing).
    pub fn bus_load(&self) -> f64 {
        self.cycle_bits / (f64::from(self.bitrate_bps) * self.sync_period_s)
    }

    /// Check and compile a bus section.
    pub fn compile(bus: &BusSection) -> Result<BusConfig, ConfigError> {
        if !(10_000..=1_000_000).contains(&bus.bitrate_bps) {
            return Err(cfg_err(
                "bitrate_bps",
                format!(
                    "{} bit/s is not a classic CAN bit rate (10 000 ..= 1 000 000)",
                    bus.bitrate_bps
                ),
            ));
        }
        if !(bus.sync_period_s.is_finite() && (1e-4..=0.1).contains(&bus.sync_period_s)) {
            return Err(cfg_err(
                "sync_period_s",
                format!("{} s is outside 0.0001 ..= 0.1 s", bus.sync_period_s),
            ));
        }
        if !(bus.sync_window_s.is_finite()
            && bus.sync_window_s > 0.0
            && bus.sync_window_s < bus.sync_period_s)
        {
            return Err(cfg_err(
                "sync_window_s",
                format!(
                    "{} s must be above 0 and below the SYNC period ({} s)",
                    bus.sync_window_s, bus.sync_period_s
                ),
            ));
        }
        let mut drives = Vec::new();
        for (i, d) in bus.drives.iter().enumerate() {
            let what = format!("drives[{i}] ({:?})", d.actuator);
            if drives
                .iter()
                .any(|o: &DriveConfig| o.actuator == d.actuator)
            {
                return Err(cfg_err(what, "a second drive for the same actuator"));
            }
            drives.push(compile_drive(d, &what)?);
        }
        for required in [Actuator::Balancer, Actuator::Steering, Actuator::RearWheel] {
            if !drives.iter().any(|d| d.actuator == required) {
                return Err(cfg_err(
                    "drives",
                    format!("no drive for the {required:?} actuator: every robot has one"),
                ));
            }
        }
        let imu = compile_sensor(&bus.imu, "imu")?;
        let wheel_encoder = compile_sensor(&bus.wheel_encoder, "wheel_encoder")?;
        for (signal, sensor, name) in [
            (SensorSignal::ImuRoll, &imu, "imu"),
            (SensorSignal::ImuRollRate, &imu, "imu"),
            (SensorSignal::WheelSpeed, &wheel_encoder, "wheel_encoder"),
        ] {
            if !sensor
                .frames
                .iter()
                .any(|f| f.fields.iter().any(|x| x.signal == signal))
            {
                return Err(cfg_err(
                    name,
                    format!("no field carries {signal:?}, which the estimator needs"),
                ));
            }
        }
        let mut config = BusConfig {
            bitrate_bps: bus.bitrate_bps,
            sync_period_s: bus.sync_period_s,
            sync_window_s: bus.sync_window_s,
            drives,
            imu,
            wheel_encoder,
            cycle_bits: 0.0,
        };
        config.check_ids()?;
        config.cycle_bits = config.worst_cycle_bits();
        if config.bus_load() > 1.0 {
            return Err(cfg_err(
                "drives, imu, wheel_encoder",
                format!(
                    "one cycle needs up to {:.0} bits, {:.0}% of what {} bit/s carries in {} s: \
                     lengthen the SYNC period, raise the bit rate or map fewer objects",
                    config.cycle_bits,
                    100.0 * config.bus_load(),
                    config.bitrate_bps,
                    config.sync_period_s
                ),
            ));
        }
        Ok(config)
    }

    fn nodes(&self) -> impl Iterator<Item = (u8, String)> + '_ {
        self.drives
            .iter()
            .map(|d| (d.node_id, format!("drive {:?}", d.actuator)))
            .chain([
                (self.imu.node_id, "imu".to_string()),
                (self.wheel_encoder.node_id, "wheel_encoder".to_string()),
            ])
    }

    fn check_ids(&self) -> Result<(), ConfigError> {
        let mut used: Vec<(u16, String)> = vec![(COB_SYNC, "SYNC".into())];
        let mut claim = |cob: u16, who: String| -> Result<(), ConfigError> {
            if let Some((_, other)) = used.iter().find(|(c, _)| *c == cob) {
                return Err(cfg_err(
                    who,
                    format!("COB-ID {cob:#05X} is already used by {other}"),
                ));
            }
            used.push((cob, who));
            Ok(())
        };
        let mut nodes: Vec<(u8, String)> = Vec::new();
        for (id, who) in self.nodes() {
            if let Some((_, other)) = nodes.iter().find(|(n, _)| *n == id) {
                return Err(cfg_err(
                    who,
                    format!("node id {id} is already used by {other}"),
                ));
            }
            nodes.push((id, who));
        }
        for (id, who) in &nodes {
            let id16 = u16::from(*id);
            claim(COB_EMCY + id16, format!("{who} EMCY"))?;
            claim(COB_SDO_TX + id16, format!("{who} SDO response"))?;
            claim(COB_SDO_RX + id16, format!("{who} SDO request"))?;
            claim(COB_HEARTBEAT + id16, format!("{who} heartbeat"))?;
        }
        for d in &self.drives {
            for p in d.rpdo.iter().chain(&d.tpdo) {
                claim(
                    p.cob_id,
                    format!("drive {:?} {:?} PDO {}", d.actuator, p.kind, p.number),
                )?;
            }
        }
        for (s, name) in [(&self.imu, "imu"), (&self.wheel_encoder, "wheel_encoder")] {
            for (i, f) in s.frames.iter().enumerate() {
                claim(f.cob_id, format!("{name}.frames[{i}]"))?;
            }
        }
        Ok(())
    }

    fn worst_cycle_bits(&self) -> f64 {
        let bits = |cob: u16, len: usize| -> f64 {
            let f = Frame::std(cob, [0; 8], len as u8);
            f64::from(frame_bits_worst(&f))
        };
        let mut total = bits(COB_SYNC, 0);
        for d in &self.drives {
            for p in d.rpdo.iter().chain(&d.tpdo) {
                total += bits(p.cob_id, p.len());
            }
            if d.heartbeat_period_ms > 0 {
                total +=
                    bits(0x700, 1) * self.sync_period_s / (f64::from(d.heartbeat_period_ms) * 1e-3);
            }
        }
        for s in [&self.imu, &self.wheel_encoder] {
            for f in &s.frames {
                total += bits(f.cob_id, usize::from(f.len));
            }
            if s.heartbeat_period_ms > 0 {
                total +=
                    bits(0x700, 1) * self.sync_period_s / (f64::from(s.heartbeat_period_ms) * 1e-3);
            }
        }
        total
    }
}

fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

fn heartbeat(period_ms: u16, timeout_ms: u16, what: &str) -> Result<f64, ConfigError> {
    if period_ms == 0 {
        return Err(cfg_err(
            what,
            "heartbeat_period_ms is 0: every node must send a heartbeat so its loss is seen",
        ));
    }
    if timeout_ms <= period_ms {
        return Err(cfg_err(
            what,
            format!(
                "heartbeat_timeout_ms ({timeout_ms}) must exceed heartbeat_period_ms ({period_ms}), \
                 or every jitter counts as a loss"
            ),
        ));
    }
    Ok(f64::from(timeout_ms) * 1e-3)
}

fn compile_drive(d: &DriveBus, what: &str) -> Result<DriveConfig, ConfigError> {
    if !valid_node_id(d.node_id) {
        return Err(cfg_err(
            what,
            format!("node_id {} is outside 1..=127", d.node_id),
        ));
    }
    let heartbeat_timeout_s = heartbeat(d.heartbeat_period_ms, d.heartbeat_timeout_ms, what)?;
    let scale = match d.scaling {
        DriveScaling::Rotary {
            rated_torque_nm,
            gear_ratio,
            encoder_counts_per_rev,
            max_joint_torque_nm,
            wheel_radius_m,
            invert,
        } => {
            if !positive(rated_torque_nm) || !positive(gear_ratio) || encoder_counts_per_rev == 0 {
                return Err(cfg_err(
                    what,
                    "rated_torque_nm, gear_ratio and encoder_counts_per_rev must be positive",
                ));
            }
            if !positive(max_joint_torque_nm) {
                return Err(cfg_err(what, "max_joint_torque_nm must be positive"));
            }
            let peak = rated_torque_nm * gear_ratio * f64::from(i16::MAX) / 1000.0;
            if max_joint_torque_nm > peak {
                return Err(cfg_err(
                    what,
                    format!(
                        "max_joint_torque_nm {max_joint_torque_nm} N·m exceeds what a torque \
                         target can express ({peak:.1} N·m = 32.767 × rated × gear)"
                    ),
                ));
            }
            match (d.actuator, wheel_radius_m) {
                (Actuator::RearWheel, Some(r)) if positive(r) => {}
                (Actuator::RearWheel, _) => {
                    return Err(cfg_err(
                        what,
                        "the rear wheel drive needs a positive wheel_radius_m (F_r = torque / r)",
                    ));
                }
                (_, Some(_)) => {
                    return Err(cfg_err(what, "wheel_radius_m is for the rear wheel only"));
                }
                _ => {}
            }
            if d.actuator == Actuator::Shift {
                return Err(cfg_err(
                    what,
                    "the shift actuator is a linear motor: use Linear scaling",
                ));
            }
            let sign = if invert { -1.0 } else { 1.0 };
            Scale::Rotary {
                rad_per_count: sign * TAU / (f64::from(encoder_counts_per_rev) * gear_ratio),
                nm_per_permille: sign * rated_torque_nm * gear_ratio / 1000.0,
                max_joint_torque_nm,
                wheel_radius_m,
            }
        }
        DriveScaling::Linear {
            counts_per_m,
            offset_m,
            min_m,
            max_m,
        } => {
            if d.actuator != Actuator::Shift {
                return Err(cfg_err(
                    what,
                    "Linear scaling is for the shift actuator (the linear motor) only",
                ));
            }
            let finite = [counts_per_m, offset_m, min_m, max_m]
                .iter()
                .all(|v| v.is_finite());
            if !finite || counts_per_m == 0.0 || min_m >= max_m {
                return Err(cfg_err(
                    what,
                    "counts_per_m must be non-zero and min_m < max_m, all finite",
                ));
            }
            Scale::Linear {
                counts_per_m,
                offset_m,
                min_m,
                max_m,
            }
        }
    };
    match (d.actuator, d.mode) {
        (Actuator::Shift, DriveMode::CyclicSynchronousTorque) => {
            return Err(cfg_err(
                what,
                "the shift actuator takes position targets: use CyclicSynchronousPosition or ProfilePosition",
            ));
        }
        (Actuator::Shift, _) => {}
        (_, DriveMode::CyclicSynchronousTorque) => {}
        (_, m) => {
            return Err(cfg_err(
                what,
                format!("{m:?}: the torque actuators run in CyclicSynchronousTorque"),
            ));
        }
    }
    let pdo = |kind, p| -> Result<PdoLayout, ConfigError> {
        PdoLayout::compile(kind, p).map_err(|e: PdoError| cfg_err(what, e.to_string()))
    };
    let rpdo = d
        .rpdo
        .iter()
        .map(|p| pdo(PdoKind::Receive, p))
        .collect::<Result<Vec<_>, _>>()?;
    let tpdo = d
        .tpdo
        .iter()
        .map(|p| pdo(PdoKind::Transmit, p))
        .collect::<Result<Vec<_>, _>>()?;
    let maps = |list: &[PdoLayout], o: DriveObject| {
        list.iter()
            .filter(|p| p.objects().iter().any(|m| m.object == o))
            .count()
    };
    let target = if d.mode == DriveMode::CyclicSynchronousTorque {
        DriveObject::TargetTorque
    } else {
        DriveObject::TargetPosition
    };
    for (list, o, dir) in [
        (&rpdo, DriveObject::Controlword, "an RPDO"),
        (&rpdo, target, "an RPDO"),
        (&tpdo, DriveObject::Statusword, "a TPDO"),
        (&tpdo, DriveObject::PositionActual, "a TPDO"),
    ] {
        match maps(list, o) {
            1 => {}
            0 => {
                return Err(cfg_err(
                    what,
                    format!("{dir} must map {o:?} for {:?}", d.mode),
                ));
            }
            _ => return Err(cfg_err(what, format!("{o:?} is mapped twice"))),
        }
    }
    Ok(DriveConfig {
        actuator: d.actuator,
        slot: d.actuator.index(),
        node_id: d.node_id,
        mode: d.mode,
        heartbeat_period_ms: d.heartbeat_period_ms,
        heartbeat_timeout_s,
        scale,
        rpdo,
        tpdo,
        scaling: d.scaling.clone(),
    })
}

fn compile_frame(f: &SensorFrame, what: &str) -> Result<FrameConfig, ConfigError> {
    if f.cob_id == 0 || f.cob_id > 0x7FF {
        return Err(cfg_err(
            what,
            format!("cob_id {:#X} is not an 11-bit identifier", f.cob_id),
        ));
    }
    if f.len == 0 || f.len > 8 {
        return Err(cfg_err(what, format!("len {} is outside 1..=8", f.len)));
    }
    let mut fields = Vec::new();
    let mut used = 0u64;
    for (i, x) in f.fields.iter().enumerate() {
        let fw = format!("{what}.fields[{i}] ({:?})", x.signal);
        let end = u16::from(x.byte) + u16::from(x.kind.size_bytes());
        if end > u16::from(f.len) {
            return Err(cfg_err(
                fw,
                format!(
                    "bytes {}..{end} do not fit in a {}-byte frame",
                    x.byte, f.len
                ),
            ));
        }
        let bits: u64 = match x.kind {
            FieldKind::Bit(b) if b > 7 => {
                return Err(cfg_err(fw, format!("bit {b} is outside 0..=7")));
            }
            FieldKind::Bit(b) => 1 << (u64::from(x.byte) * 8 + u64::from(b)),
            k => ((1u64 << (8 * u64::from(k.size_bytes()))) - 1) << (u64::from(x.byte) * 8),
        };
        if used & bits != 0 {
            return Err(cfg_err(fw, "overlaps another field"));
        }
        used |= bits;
        let is_bit = matches!(x.kind, FieldKind::Bit(_));
        if (x.signal == SensorSignal::FrontContact) != is_bit {
            return Err(cfg_err(
                fw,
                "FrontContact is a Bit field, and only FrontContact is",
            ));
        }
        if !(x.scale.is_finite() && x.scale != 0.0) {
            return Err(cfg_err(fw, "scale must be finite and non-zero"));
        }
        fields.push(FieldConfig {
            signal: x.signal,
            byte: x.byte,
            kind: x.kind,
            scale: x.scale,
        });
    }
    if fields.is_empty() {
        return Err(cfg_err(what, "a frame without fields"));
    }
    Ok(FrameConfig {
        cob_id: f.cob_id,
        len: f.len,
        fields,
    })
}

fn compile_sensor(s: &SensorBus, what: &str) -> Result<SensorConfig, ConfigError> {
    if !valid_node_id(s.node_id) {
        return Err(cfg_err(
            what,
            format!("node_id {} is outside 1..=127", s.node_id),
        ));
    }
    let heartbeat_timeout_s = heartbeat(s.heartbeat_period_ms, s.heartbeat_timeout_ms, what)?;
    if s.frames.is_empty() {
        return Err(cfg_err(what, "no frames"));
    }
    let frames = s
        .frames
        .iter()
        .enumerate()
        .map(|(i, f)| compile_frame(f, &format!("{what}.frames[{i}]")))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(SensorConfig {
        node_id: s.node_id,
        heartbeat_period_ms: s.heartbeat_period_ms,
        heartbeat_timeout_s,
        frames,
    })
}

/// Read a raw field from frame data (the length was checked against the layout).
pub fn read_field(data: &[u8], byte: u8, kind: FieldKind) -> f64 {
    let b = usize::from(byte);
    let get = |i: usize| data.get(b + i).copied().unwrap_or(0);
    match kind {
        FieldKind::U8 => f64::from(get(0)),
        FieldKind::I8 => f64::from(get(0) as i8),
        FieldKind::U16 => f64::from(u16::from_le_bytes([get(0), get(1)])),
        FieldKind::I16 => f64::from(i16::from_le_bytes([get(0), get(1)])),
        FieldKind::U32 => f64::from(u32::from_le_bytes([get(0), get(1), get(2), get(3)])),
        FieldKind::I32 => f64::from(i32::from_le_bytes([get(0), get(1), get(2), get(3)])),
        FieldKind::Bit(bit) => f64::from((get(0) >> (bit & 7)) & 1),
    }
}

/// Write a value (SI) into frame data as a raw field: `raw = round(value / scale)`,
/// saturated to the type (the emulated sensors' side).
pub fn write_field(data: &mut [u8; 8], byte: u8, kind: FieldKind, scale: f64, value: f64) {
    let b = usize::from(byte);
    let raw = if value.is_finite() {
        (value / scale).round()
    } else {
        0.0
    };
    let mut put = |bytes: &[u8]| {
        for (i, v) in bytes.iter().enumerate() {
            if let Some(slot) = data.get_mut(b + i) {
                *slot = *v;
            }
        }
    };
    match kind {
        FieldKind::U8 => put(&[raw.clamp(0.0, 255.0) as u8]),
        FieldKind::I8 => put(&[(raw.clamp(-128.0, 127.0) as i8) as u8]),
        FieldKind::U16 => put(&(raw.clamp(0.0, 65535.0) as u16).to_le_bytes()),
        FieldKind::I16 => put(&(raw.clamp(-32768.0, 32767.0) as i16).to_le_bytes()),
        FieldKind::U32 => put(&(raw.clamp(0.0, f64::from(u32::MAX)) as u32).to_le_bytes()),
        FieldKind::I32 => {
            put(&(raw.clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32).to_le_bytes())
        }
        FieldKind::Bit(bit) => {
            if let Some(slot) = data.get_mut(b) {
                let mask = 1u8 << (bit & 7);
                if value != 0.0 {
                    *slot |= mask;
                } else {
                    *slot &= !mask;
                }
            }
        }
    }
}
