//! The SYNC producer (CiA 301 v4.2.0 §7.2.5): one frame on COB-ID 0x080 each
//! communication cycle period (object 0x1006, µs), with an optional one-byte counter
//! 1..=max (object 0x1019, synchronous counter overflow value) that restarts at 1.

use super::COB_SYNC;
use crate::frame::Frame;

/// Produces SYNC frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SyncProducer {
    counter: u8,
    overflow: u8,
}

impl SyncProducer {
    /// A producer without a counter (the SYNC has no data), as most drives expect.
    pub const fn without_counter() -> SyncProducer {
        SyncProducer {
            counter: 0,
            overflow: 0,
        }
    }

    /// A producer with a counter that runs 1..=`overflow` (2..=240, §7.5.2.22).
    pub const fn with_counter(overflow: u8) -> SyncProducer {
        let overflow = if overflow < 2 {
            2
        } else if overflow > 240 {
            240
        } else {
            overflow
        };
        SyncProducer {
            counter: 0,
            overflow,
        }
    }

    /// The next SYNC frame.
    pub fn next_frame(&mut self) -> Frame {
        if self.overflow == 0 {
            return Frame::std(COB_SYNC, [0; 8], 0);
        }
        self.counter = if self.counter >= self.overflow {
            1
        } else {
            self.counter + 1
        };
        Frame::std(COB_SYNC, [self.counter, 0, 0, 0, 0, 0, 0, 0], 1)
    }
}

/// Decode a SYNC frame: `Some(None)` without a counter, `Some(Some(c))` with one,
/// `None` when the frame is not a well-formed SYNC.
pub fn decode(frame: &Frame) -> Option<Option<u8>> {
    if frame.cob_id() != Some(COB_SYNC) {
        return None;
    }
    match frame.data() {
        [] => Some(None),
        [c] if *c >= 1 && *c <= 240 => Some(Some(*c)),
        _ => None,
    }
}
