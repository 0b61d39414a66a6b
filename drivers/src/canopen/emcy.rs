//! Emergency messages (CiA 301 v4.2.0 §7.2.7.3.1): 8 bytes on COB-ID 0x080+id: the
//! emergency error code (u16, LE), the error register (object 0x1001) and five
//! manufacturer-specific bytes. Error code classes after §7.2.7.1, Table 21; the
//! CiA 402 codes (0x2310, 0x3210, 0x4310, 0x5441, 0x7305, 0x8611) refine them.

use super::COB_EMCY;
use crate::frame::Frame;

/// One emergency message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Emergency {
    /// The sending node.
    pub node: u8,
    /// Emergency error code; 0x0000 means "error reset or no error".
    pub code: u16,
    /// Error register (object 0x1001).
    pub register: u8,
    /// Manufacturer-specific bytes.
    pub manufacturer: [u8; 5],
}

impl Emergency {
    /// True for 0x0000: the node reports its errors are gone.
    pub const fn is_reset(&self) -> bool {
        self.code == 0
    }

    /// The class of the error code (Table 21).
    pub const fn class(&self) -> &'static str {
        class_of(self.code)
    }

    /// The frame carrying this message.
    pub fn frame(&self) -> Frame {
        let c = self.code.to_le_bytes();
        let m = self.manufacturer;
        Frame::std(
            COB_EMCY + u16::from(self.node),
            [c[0], c[1], self.register, m[0], m[1], m[2], m[3], m[4]],
            8,
        )
    }
}

/// The meaning of an emergency error code: its class (CiA 301 Table 21), and the CiA 301
/// and CiA 402 codes a drive on this robot may send.
pub const fn class_of(code: u16) -> &'static str {
    match code {
        0x0000 => "error reset or no error",
        0x8110 => "CAN overrun (objects lost)",
        0x8120 => "CAN in error passive mode",
        0x8130 => "life guard error or heartbeat error",
        0x8140 => "recovered from bus off",
        0x8150 => "CAN-ID collision",
        0x8210 => "PDO not processed due to length error",
        0x8220 => "PDO length exceeded",
        0x8611 => "following error (CiA 402)",
        0x2310 => "continuous over-current (CiA 402)",
        0x3210 => "DC link over-voltage (CiA 402)",
        0x3220 => "DC link under-voltage (CiA 402)",
        0x4310 => "excess temperature device (CiA 402)",
        0x5441 => "safe torque off active (CiA 402)",
        0x7305 => "incremental sensor 1 fault (CiA 402)",
        _ => match code & 0xFF00 {
            0x1000 => "generic error",
            0x2000..=0x2F00 => "current",
            0x3000..=0x3F00 => "voltage",
            0x4000..=0x4F00 => "temperature",
            0x5000 => "device hardware",
            0x6000..=0x6F00 => "device software",
            0x7000 => "additional modules",
            0x8000..=0x8F00 => "monitoring",
            0x9000 => "external error",
            0xF000 => "additional functions",
            0xFF00 => "device specific",
            _ => "reserved",
        },
    }
}

/// Decode an EMCY frame. `None` for a frame that is not a well-formed EMCY (COB-ID
/// 0x081..=0x0FF, 8 data bytes).
pub fn decode(frame: &Frame) -> Option<Emergency> {
    let cob = frame.cob_id()?;
    if cob & 0x780 != COB_EMCY || cob == COB_EMCY {
        return None;
    }
    match *frame.data() {
        [c0, c1, register, m0, m1, m2, m3, m4] => Some(Emergency {
            node: (cob & 0x7F) as u8,
            code: u16::from_le_bytes([c0, c1]),
            register,
            manufacturer: [m0, m1, m2, m3, m4],
        }),
        _ => None,
    }
}
