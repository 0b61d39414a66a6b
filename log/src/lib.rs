//! # draisine-log
//!
//! Mission logs: the MCAP recorder that Foxglove opens with no plugin ([`McapRecorder`], a
//! [`draisine_engine::record::Recorder`]), the schemas of its channels ([`signals`],
//! [`scene`]), and the reader that reads every channel back and recovers truncated files
//! ([`LogReader`]). What a log says — summary, events, figures — is `draisine-review`'s.

mod cpus;
pub mod mcap_out;
pub mod partial;
pub mod reader;
mod ring;
pub mod scene;
pub mod signals;
pub mod synthetic;
pub mod writer;

#[cfg(test)]
mod tests;

pub use reader::{LogReader, Recovery, SignalTable, repair};
pub use scene::BicycleGeometry;
pub use writer::{LogCompression, LogError, LogOptions, LogStats, McapRecorder, RunEnd, RunInfo};
