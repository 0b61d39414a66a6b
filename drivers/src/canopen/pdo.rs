//! Process data objects (CiA 301 v4.2.0 §7.2.2): mapping from the robot file, the SDO
//! writes that configure it, and packing and unpacking of PDO frames.
//!
//! Communication parameters live at 0x1400+n-1 (RPDO n) and 0x1800+n-1 (TPDO n):
//! sub 1 the COB-ID (bit 31 set: PDO not valid), sub 2 the transmission type (1: on
//! every SYNC, §7.5.2.35 Table 71). Mapping parameters live at 0x1600+n-1 and
//! 0x1A00+n-1: sub 0 the number of entries, sub 1..8 `index << 16 | sub << 8 | bits`
//! (§7.5.2.36). The mapping is changed by the procedure §7.5.2.36 prescribes: make the
//! PDO invalid, set sub 0 to 0, write the entries, set sub 0, make the PDO valid.

use crate::bus::{DriveObject, PdoBus};

/// Direction of a PDO.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PdoKind {
    /// Receive PDO (the node receives: computer → drive).
    Receive,
    /// Transmit PDO (the node transmits: drive → computer).
    Transmit,
}

/// Transmission type "synchronous, every SYNC" (§7.5.2.35).
pub const TRANSMISSION_SYNC_EVERY: u8 = 1;
/// Bit 31 of a PDO COB-ID: the PDO is not valid.
pub const COB_ID_INVALID: u32 = 0x8000_0000;

/// The 32-bit mapping entry of an object (§7.5.2.36).
pub const fn mapping_entry(object: DriveObject) -> u32 {
    let (index, sub, bits) = object.entry();
    ((index as u32) << 16) | ((sub as u32) << 8) | bits as u32
}

/// Why a PDO in the robot file cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PdoError {
    /// More than 8 bytes mapped.
    #[error("PDO {number} maps {bytes} bytes: a CAN frame carries at most 8")]
    TooLong {
        /// PDO number.
        number: u16,
        /// Bytes mapped.
        bytes: usize,
    },
    /// PDO number outside 1..=512.
    #[error("PDO number {0} is outside 1..=512")]
    Number(u16),
    /// COB-ID not an 11-bit identifier or reserved.
    #[error(
        "PDO {number} COB-ID {cob_id:#05X} is not a usable 11-bit PDO identifier (0x181..=0x57F)"
    )]
    CobId {
        /// PDO number.
        number: u16,
        /// The COB-ID.
        cob_id: u16,
    },
    /// An object mapped in the wrong direction (a target in a TPDO, say).
    #[error("PDO {number} maps {object:?}, which is not a {dir} object")]
    Direction {
        /// PDO number.
        number: u16,
        /// The object.
        object: DriveObject,
        /// "receive" or "transmit".
        dir: &'static str,
    },
    /// No objects.
    #[error("PDO {0} maps no objects")]
    Empty(u16),
}

/// One mapped object and where it sits in the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MappedObject {
    /// The object.
    pub object: DriveObject,
    /// First byte.
    pub byte: u8,
    /// Size in bytes.
    pub len: u8,
}

/// A compiled PDO: COB-ID and the byte layout of its objects.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PdoLayout {
    /// PDO number (1-based).
    pub number: u16,
    /// Direction.
    pub kind: PdoKind,
    /// COB-ID.
    pub cob_id: u16,
    entries: [MappedObject; 8],
    n: u8,
    len: u8,
}

const fn is_receive_object(o: DriveObject) -> bool {
    matches!(
        o,
        DriveObject::Controlword
            | DriveObject::TargetTorque
            | DriveObject::TargetPosition
            | DriveObject::ModesOfOperation
    )
}

impl PdoLayout {
    /// Compile a PDO of the robot file.
    pub fn compile(kind: PdoKind, pdo: &PdoBus) -> Result<PdoLayout, PdoError> {
        if pdo.number == 0 || pdo.number > 512 {
            return Err(PdoError::Number(pdo.number));
        }
        if !(0x181..=0x57F).contains(&pdo.cob_id) {
            return Err(PdoError::CobId {
                number: pdo.number,
                cob_id: pdo.cob_id,
            });
        }
        if pdo.objects.is_empty() {
            return Err(PdoError::Empty(pdo.number));
        }
        let bytes: usize = pdo
            .objects
            .iter()
            .map(|o| usize::from(o.entry().2 / 8))
            .sum();
        if bytes > 8 || pdo.objects.len() > 8 {
            return Err(PdoError::TooLong {
                number: pdo.number,
                bytes,
            });
        }
        let mut entries = [MappedObject {
            object: DriveObject::Statusword,
            byte: 0,
            len: 0,
        }; 8];
        let mut byte = 0u8;
        for (i, &object) in pdo.objects.iter().enumerate() {
            let want_rx = kind == PdoKind::Receive;
            if is_receive_object(object) != want_rx {
                return Err(PdoError::Direction {
                    number: pdo.number,
                    object,
                    dir: if want_rx { "receive" } else { "transmit" },
                });
            }
            let len = object.entry().2 / 8;
            entries[i] = MappedObject { object, byte, len };
            byte += len;
        }
        Ok(PdoLayout {
            number: pdo.number,
            kind,
            cob_id: pdo.cob_id,
            entries,
            n: pdo.objects.len() as u8,
            len: byte,
        })
    }

    /// The mapped objects in byte order.
    pub fn objects(&self) -> &[MappedObject] {
        &self.entries[..usize::from(self.n)]
    }

    /// Frame length, bytes.
    pub fn len(&self) -> usize {
        usize::from(self.len)
    }

    /// True when nothing is mapped (never for a compiled layout).
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Index of the communication parameter object.
    pub fn comm_index(&self) -> u16 {
        let base = match self.kind {
            PdoKind::Receive => 0x1400,
            PdoKind::Transmit => 0x1800,
        };
        base + self.number - 1
    }

    /// Index of the mapping parameter object.
    pub fn mapping_index(&self) -> u16 {
        self.comm_index() + 0x200
    }

    /// The SDO writes that set this mapping, in the order §7.5.2.36 prescribes.
    pub fn configuration(&self) -> Vec<SdoWrite> {
        let cob = u32::from(self.cob_id);
        let mut w = vec![
            SdoWrite::u32(self.comm_index(), 1, COB_ID_INVALID | cob),
            SdoWrite::u8(self.mapping_index(), 0, 0),
        ];
        for (i, m) in self.objects().iter().enumerate() {
            w.push(SdoWrite::u32(
                self.mapping_index(),
                i as u8 + 1,
                mapping_entry(m.object),
            ));
        }
        w.push(SdoWrite::u8(self.mapping_index(), 0, self.n));
        w.push(SdoWrite::u8(self.comm_index(), 2, TRANSMISSION_SYNC_EVERY));
        w.push(SdoWrite::u32(self.comm_index(), 1, cob));
        w
    }

    /// Unpack a frame's data into `values`; `false` (and `values` untouched) when the
    /// length does not match the mapping.
    pub fn unpack(&self, data: &[u8], values: &mut DriveValues) -> bool {
        if data.len() != self.len() {
            return false;
        }
        for m in self.objects() {
            let b = usize::from(m.byte);
            let raw = match m.len {
                1 => i64::from(data[b] as i8),
                2 => i64::from(u16::from_le_bytes([data[b], data[b + 1]])),
                _ => i64::from(i32::from_le_bytes([
                    data[b],
                    data[b + 1],
                    data[b + 2],
                    data[b + 3],
                ])),
            };
            values.set(m.object, raw);
        }
        true
    }

    /// Pack `values` into a frame's data; returns the length.
    pub fn pack(&self, values: &DriveValues, out: &mut [u8; 8]) -> usize {
        for m in self.objects() {
            let b = usize::from(m.byte);
            let raw = values.get(m.object);
            match m.len {
                1 => out[b] = raw as u8,
                2 => out[b..b + 2].copy_from_slice(&(raw as u16).to_le_bytes()),
                _ => out[b..b + 4].copy_from_slice(&(raw as i32).to_le_bytes()),
            }
        }
        self.len()
    }
}

/// One SDO write of a configuration (at most 4 bytes: expedited).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SdoWrite {
    /// Object index.
    pub index: u16,
    /// Sub-index.
    pub sub: u8,
    data: [u8; 4],
    len: u8,
}

impl SdoWrite {
    /// A `u8` write.
    pub const fn u8(index: u16, sub: u8, v: u8) -> SdoWrite {
        SdoWrite {
            index,
            sub,
            data: [v, 0, 0, 0],
            len: 1,
        }
    }
    /// An `i8` write.
    pub const fn i8(index: u16, sub: u8, v: i8) -> SdoWrite {
        SdoWrite::u8(index, sub, v as u8)
    }
    /// A `u16` write.
    pub const fn u16(index: u16, sub: u8, v: u16) -> SdoWrite {
        let b = v.to_le_bytes();
        SdoWrite {
            index,
            sub,
            data: [b[0], b[1], 0, 0],
            len: 2,
        }
    }
    /// A `u32` write.
    pub const fn u32(index: u16, sub: u8, v: u32) -> SdoWrite {
        SdoWrite {
            index,
            sub,
            data: v.to_le_bytes(),
            len: 4,
        }
    }
    /// The bytes written.
    pub fn data(&self) -> &[u8] {
        &self.data[..usize::from(self.len)]
    }
}

/// The values of a drive's PDO-mappable objects (CiA 402 raw units).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DriveValues {
    /// 0x6040.
    pub controlword: u16,
    /// 0x6041.
    pub statusword: u16,
    /// 0x6060.
    pub mode: i8,
    /// 0x6061.
    pub mode_display: i8,
    /// 0x6064, counts.
    pub position: i32,
    /// 0x606C, counts/s.
    pub velocity: i32,
    /// 0x6077, ‰ of rated torque.
    pub torque_actual: i16,
    /// 0x6071, ‰ of rated torque.
    pub target_torque: i16,
    /// 0x607A, counts.
    pub target_position: i32,
    /// 0x603F.
    pub error_code: u16,
}

impl DriveValues {
    /// The raw value of an object.
    pub fn get(&self, o: DriveObject) -> i64 {
        match o {
            DriveObject::Controlword => i64::from(self.controlword),
            DriveObject::Statusword => i64::from(self.statusword),
            DriveObject::ModesOfOperation => i64::from(self.mode),
            DriveObject::ModesOfOperationDisplay => i64::from(self.mode_display),
            DriveObject::PositionActual => i64::from(self.position),
            DriveObject::VelocityActual => i64::from(self.velocity),
            DriveObject::TorqueActual => i64::from(self.torque_actual),
            DriveObject::TargetTorque => i64::from(self.target_torque),
            DriveObject::TargetPosition => i64::from(self.target_position),
            DriveObject::ErrorCode => i64::from(self.error_code),
        }
    }

    /// Set an object from its raw value (truncated to the object's type).
    pub fn set(&mut self, o: DriveObject, raw: i64) {
        match o {
            DriveObject::Controlword => self.controlword = raw as u16,
            DriveObject::Statusword => self.statusword = raw as u16,
            DriveObject::ModesOfOperation => self.mode = raw as i8,
            DriveObject::ModesOfOperationDisplay => self.mode_display = raw as i8,
            DriveObject::PositionActual => self.position = raw as i32,
            DriveObject::VelocityActual => self.velocity = raw as i32,
            DriveObject::TorqueActual => self.torque_actual = raw as u16 as i16,
            DriveObject::TargetTorque => self.target_torque = raw as u16 as i16,
            DriveObject::TargetPosition => self.target_position = raw as i32,
            DriveObject::ErrorCode => self.error_code = raw as u16,
        }
    }
}
