//! Mission logs: what one tick of a run leaves behind ([`TickRecord`]), the [`Recorder`]
//! hook the runtime calls every tick, the MCAP recorder that Foxglove opens with no
//! plugin, the reader (which also recovers truncated files) and the review built on it.

pub mod record;

pub use record::{Event, EventKind, NullRecorder, Recorder, TickRecord};
