//! CAN frames as the drivers see them: a plain copyable value, no allocation.

use std::fmt;

/// Largest standard (11-bit) identifier.
pub const MAX_STANDARD_ID: u32 = 0x7FF;
/// Largest extended (29-bit) identifier.
pub const MAX_EXTENDED_ID: u32 = 0x1FFF_FFFF;

/// A classic CAN 2.0 frame (data or remote), up to 8 data bytes.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Frame {
    id: u32,
    extended: bool,
    remote: bool,
    len: u8,
    data: [u8; 8],
}

/// Why a frame could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The identifier does not fit its format.
    #[error("CAN identifier {id:#X} does not fit in {bits} bits")]
    IdTooLarge {
        /// The identifier.
        id: u32,
        /// 11 or 29.
        bits: u8,
    },
    /// More than 8 data bytes.
    #[error("a classic CAN frame carries at most 8 data bytes, not {0}")]
    TooLong(usize),
}

impl Frame {
    /// A data frame with an 11-bit identifier.
    pub fn new(id: u16, data: &[u8]) -> Result<Frame, FrameError> {
        Frame::with_id(u32::from(id), false, data)
    }

    /// A data frame with an 11-bit (`extended == false`) or 29-bit identifier.
    pub fn with_id(id: u32, extended: bool, data: &[u8]) -> Result<Frame, FrameError> {
        let (max, bits) = if extended {
            (MAX_EXTENDED_ID, 29)
        } else {
            (MAX_STANDARD_ID, 11)
        };
        if id > max {
            return Err(FrameError::IdTooLarge { id, bits });
        }
        if data.len() > 8 {
            return Err(FrameError::TooLong(data.len()));
        }
        let mut bytes = [0u8; 8];
        bytes[..data.len()].copy_from_slice(data);
        Ok(Frame {
            id,
            extended,
            remote: false,
            len: data.len() as u8,
            data: bytes,
        })
    }

    /// A remote transmission request with a data length code `len` (0..=8).
    pub fn remote(id: u32, extended: bool, len: u8) -> Result<Frame, FrameError> {
        let mut f = Frame::with_id(id, extended, &[])?;
        if len > 8 {
            return Err(FrameError::TooLong(usize::from(len)));
        }
        f.remote = true;
        f.len = len;
        Ok(f)
    }

    /// Build a standard data frame from a fixed array. Infallible for ids ≤ 0x7FF: the id
    /// is masked to 11 bits (callers pass protocol constants).
    pub const fn std(id: u16, data: [u8; 8], len: u8) -> Frame {
        Frame {
            id: (id as u32) & MAX_STANDARD_ID,
            extended: false,
            remote: false,
            len: if len > 8 { 8 } else { len },
            data,
        }
    }

    /// The identifier (11 or 29 bits).
    pub const fn id(&self) -> u32 {
        self.id
    }
    /// True for a 29-bit identifier.
    pub const fn is_extended(&self) -> bool {
        self.extended
    }
    /// True for a remote transmission request.
    pub const fn is_remote(&self) -> bool {
        self.remote
    }
    /// Data length (the DLC for a remote frame).
    pub const fn len(&self) -> usize {
        self.len as usize
    }
    /// True when the frame has no data bytes.
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// The data bytes (empty for a remote frame).
    pub fn data(&self) -> &[u8] {
        if self.remote {
            &[]
        } else {
            &self.data[..self.len as usize]
        }
    }
    /// The 11-bit COB-ID of a standard data frame, `None` for extended or remote frames
    /// (CANopen uses standard data frames only).
    pub const fn cob_id(&self) -> Option<u16> {
        if self.extended || self.remote {
            None
        } else {
            Some(self.id as u16)
        }
    }
}

impl fmt::Debug for Frame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}

/// The candump compact form: `123#DEADBEEF`, `12345678#00`, `123#R`.
impl fmt::Display for Frame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.extended {
            write!(f, "{:08X}#", self.id)?;
        } else {
            write!(f, "{:03X}#", self.id)?;
        }
        if self.remote {
            write!(f, "R")?;
            if self.len > 0 {
                write!(f, "{}", self.len)?;
            }
            return Ok(());
        }
        for b in self.data() {
            write!(f, "{b:02X}")?;
        }
        Ok(())
    }
}

/// What the bus delivers: a frame, or a controller error state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BusEvent {
    /// A frame.
    Frame(Frame),
    /// A CAN error frame or controller state change (SocketCAN's error frames).
    Error(BusErrorKind),
}

/// Kinds of bus errors, from SocketCAN's error classes (`linux/can/error.h`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BusErrorKind {
    /// The controller went bus-off: it no longer sends or receives.
    BusOff,
    /// Error-passive or error-warning state (error counters high).
    ErrorPassive,
    /// A protocol violation (bit, stuff, form, CRC error) or missing ACK.
    Protocol,
    /// Receive overflow: frames were lost.
    Overflow,
    /// The controller restarted after bus-off.
    Restarted,
    /// Another error class.
    Other(u32),
}

/// A received bus event with its arrival time on the bus clock, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Received {
    /// Arrival time, s (bus clock: simulated for the emulator, monotonic for SocketCAN,
    /// recorded for a replay).
    pub t_s: f64,
    /// What arrived.
    pub event: BusEvent,
}
