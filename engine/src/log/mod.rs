//! Mission logs: what one tick of a run leaves behind ([`TickRecord`]), the [`Recorder`]
//! hook the runtime calls every tick, the MCAP recorder that Foxglove opens with no
//! plugin ([`McapRecorder`]), the reader that reads every channel back and recovers
//! truncated files ([`LogReader`]), and the review built on it.

mod cpus;
pub mod figures;
pub mod mcap_out;
pub mod reader;
pub mod record;
pub mod review;
mod ring;
pub mod scene;
pub mod signals;
pub mod synthetic;
pub mod writer;

#[cfg(test)]
mod tests;

pub use reader::{LogReader, Recovery, SignalTable, repair};
pub use record::{Event, EventKind, NullRecorder, Recorder, TickRecord};
pub use review::Summary;
pub use scene::BicycleGeometry;
pub use writer::{
    LogCompression, LogError, LogOptions, LogStats, LogWriter, McapRecorder, RunEnd, RunInfo,
};
