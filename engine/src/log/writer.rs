//! [`McapRecorder`]: the [`Recorder`] that writes a run to one MCAP file Foxglove opens
//! with no plugin.
//!
//! What goes in (topics, schemas): the numeric groups of [`crate::log::signals`]
//! (`/state`, `/estimate`, `/reference`, `/tracking`, `/command`, `/limits`, `/health`,
//! protobuf, one message per recorded tick), `/mode` (`draisine.Mode`, at each change and at
//! the end, for the State Transitions panel), `/events` (`foxglove.Log`), `/tf`
//! (`foxglove.FrameTransforms`), `/scene/planned_path`, `/scene/driven_path` and
//! `/scene/bicycle` (`foxglove.SceneUpdate`). The mission source and the robot file are
//! attachments; the seed, names and options are the `draisine.run` metadata record, the
//! outcome the `draisine.end` record. Times are seconds since the start of the run, as
//! MCAP nanoseconds.
//!
//! Crash safety: chunks are built in memory and written whole, and the recorder closes a
//! chunk and hands it to the operating system every [`LogOptions::flush_interval_s`] of
//! simulated time (0.1 s by default), so a process killed at any instant leaves a file whose
//! complete chunks hold everything up to the last flush. Metadata and attachments are
//! written first, so even a file cut short keeps what is needed to re-run it.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use foxglove::Encode;
use foxglove::schemas::{FrameTransforms, Log, SceneUpdate, log::Level};
use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, WriteOptions, Writer};

use crate::log::record::{EventKind, Recorder, TickRecord};
use crate::log::scene::{self, BicycleGeometry, seconds_to_ns};
use crate::log::signals::{self, GROUPS, MODE_SCHEMA, MODE_TOPIC};

/// Topic of the events channel (`foxglove.Log`).
pub const EVENTS_TOPIC: &str = "/events";
/// Topic of the frame transforms (`foxglove.FrameTransforms`).
pub const TF_TOPIC: &str = "/tf";
/// Topic of the planned path (`foxglove.SceneUpdate`).
pub const PLANNED_PATH_TOPIC: &str = "/scene/planned_path";
/// Topic of the driven path (`foxglove.SceneUpdate`).
pub const DRIVEN_PATH_TOPIC: &str = "/scene/driven_path";
/// Topic of the bicycle model (`foxglove.SceneUpdate`).
pub const BICYCLE_TOPIC: &str = "/scene/bicycle";
/// Name of the metadata record written at the start of a run.
pub const RUN_METADATA: &str = "draisine.run";
/// Name of the metadata record written when a run finishes normally.
pub const END_METADATA: &str = "draisine.end";
/// Name of the mission source attachment.
pub const MISSION_ATTACHMENT: &str = "mission.ron";
/// Name of the robot file attachment.
pub const ROBOT_ATTACHMENT: &str = "robot.ron";

/// A log could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file could not be created, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The MCAP library refused a record.
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A message could not be encoded.
    #[error("encoding a {what} message: {reason}")]
    Encode {
        /// Which message.
        what: &'static str,
        /// Why.
        reason: String,
    },
    /// The file is not an MCAP file, or nothing in it could be read.
    #[error("{path}: not a readable MCAP log: {reason}")]
    NotALog {
        /// The file.
        path: String,
        /// What was wrong.
        reason: String,
    },
    /// An option was out of its range.
    #[error("invalid log option: {0}")]
    Option(String),
}

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LogCompression {
    /// Zstandard (smaller files; the default).
    #[default]
    Zstd,
    /// LZ4 (faster, larger).
    Lz4,
    /// No compression.
    None,
}

/// How a run is logged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LogOptions {
    /// Record the numeric groups every `decimation`-th tick (1: the full control rate).
    /// Events and mode changes are always recorded.
    pub decimation: u32,
    /// Close a chunk and hand it to the OS after this much simulated time, s: a killed
    /// process loses at most this much.
    pub flush_interval_s: f64,
    /// Rate of the frame transforms for the 3D panel, Hz (a display needs no more).
    pub scene_rate_hz: f64,
    /// Length of one piece of the driven path scene entity, s.
    pub driven_path_piece_s: f64,
    /// Chunk compression.
    pub compression: LogCompression,
}

impl Default for LogOptions {
    fn default() -> Self {
        LogOptions {
            decimation: 1,
            flush_interval_s: 0.1,
            scene_rate_hz: 50.0,
            driven_path_piece_s: 1.0,
            compression: LogCompression::Zstd,
        }
    }
}

impl LogOptions {
    fn check(&self) -> Result<(), LogError> {
        if self.decimation == 0 {
            return Err(LogError::Option("decimation must be at least 1".into()));
        }
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(self.flush_interval_s) {
            return Err(LogError::Option(
                "the flush interval must be positive".into(),
            ));
        }
        if !positive(self.scene_rate_hz) {
            return Err(LogError::Option("the scene rate must be positive".into()));
        }
        if !positive(self.driven_path_piece_s) {
            return Err(LogError::Option(
                "the driven path piece length must be positive".into(),
            ));
        }
        Ok(())
    }
}

/// What a log says about its run, so that it can be re-run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunInfo {
    /// The mission's name.
    pub mission_name: String,
    /// Where the mission was read from.
    pub mission_path: String,
    /// The mission file's text.
    pub mission_source: String,
    /// The robot's name.
    pub robot_name: String,
    /// Where the robot file was read from.
    pub robot_path: String,
    /// The robot file's text.
    pub robot_source: String,
    /// The seed of the run's random numbers.
    pub seed: u64,
    /// The control rate, Hz.
    pub control_rate_hz: f64,
    /// `"sim"` or `"robot"`.
    pub plant: String,
    /// The command line that produced the run.
    pub command_line: String,
    /// The planned path of the rear contact in the plane, m.
    pub planned_path: Vec<[f64; 2]>,
    /// Dimensions of the drawn bicycle.
    pub geometry: BicycleGeometry,
}

/// How a run ended, written in the `draisine.end` record.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunEnd {
    /// The outcome (`"completed"`, `"failsafe"`, `"aborted"`, `"diverged"`, ...).
    pub outcome: String,
    /// A sentence for people: why it ended so.
    pub reason: String,
    /// Wall-clock duration of the run, s.
    pub wall_time_s: f64,
}

/// What a recorder wrote.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LogStats {
    /// Ticks seen.
    pub ticks: u64,
    /// Ticks whose numeric groups were written.
    pub ticks_written: u64,
    /// Messages written, all channels.
    pub messages: u64,
    /// Chunks closed by the flush interval.
    pub flushes: u64,
    /// Simulated time of the last tick, s.
    pub last_t_s: f64,
}

/// The MCAP [`Recorder`].
///
/// Writing never fails a tick: the first error is kept, later ticks are skipped, and
/// [`McapRecorder::finish`] returns it.
pub struct McapRecorder<W: Write + Seek = BufWriter<File>> {
    writer: Writer<W>,
    options: LogOptions,
    geometry: BicycleGeometry,
    group_channels: [u16; GROUPS.len()],
    mode_channel: u16,
    events_channel: u16,
    tf_channel: u16,
    driven_channel: u16,
    sequence: u32,
    buf: Vec<u8>,
    mode: String,
    next_flush_ns: u64,
    next_scene_ns: u64,
    driven: Vec<[f64; 2]>,
    driven_piece: u32,
    driven_piece_start_s: f64,
    stats: LogStats,
    error: Option<LogError>,
    closed: bool,
}

impl McapRecorder<BufWriter<File>> {
    /// Create the log file at `path` and write the run's metadata, attachments and static
    /// scene.
    pub fn create(path: &Path, info: &RunInfo, options: LogOptions) -> Result<Self, LogError> {
        let file = File::create(path).map_err(|source| LogError::Io {
            path: path.display().to_string(),
            source,
        })?;
        McapRecorder::new(BufWriter::with_capacity(1 << 16, file), info, options)
    }
}

fn encode<T: Encode>(what: &'static str, message: &T, buf: &mut Vec<u8>) -> Result<(), LogError> {
    buf.clear();
    message.encode(buf).map_err(|e| LogError::Encode {
        what,
        reason: e.to_string(),
    })
}

fn add_foxglove_channel<T: Encode, W: Write + Seek>(
    writer: &mut Writer<W>,
    topic: &str,
) -> Result<u16, LogError> {
    let schema = T::get_schema().ok_or_else(|| LogError::Encode {
        what: "schema",
        reason: format!("no schema for {topic}"),
    })?;
    let id = writer.add_schema(&schema.name, &schema.encoding, &schema.data)?;
    Ok(writer.add_channel(id, topic, &T::get_message_encoding(), &BTreeMap::new())?)
}

/// The Foxglove log level of an event.
pub fn event_level(kind: EventKind) -> Level {
    match kind {
        EventKind::Transition | EventKind::SegmentDone | EventKind::Scenario | EventKind::Info => {
            Level::Info
        }
        EventKind::Failsafe | EventKind::Chattering | EventKind::Warning => Level::Warning,
        EventKind::Error => Level::Error,
    }
}

impl<W: Write + Seek> McapRecorder<W> {
    /// Start a log on any seekable writer (a file, or memory in tests).
    pub fn new(out: W, info: &RunInfo, options: LogOptions) -> Result<Self, LogError> {
        options.check()?;
        let compression = match options.compression {
            LogCompression::Zstd => Some(mcap::Compression::Zstd),
            LogCompression::Lz4 => Some(mcap::Compression::Lz4),
            LogCompression::None => None,
        };
        let mut writer = WriteOptions::new()
            .profile("")
            .library(format!("draisine {}", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            // Chunks are built in memory and written whole (no placeholder header patched
            // later), so a killed process never leaves a half-chunk that looks complete.
            .disable_seeking(true)
            .chunk_size(Some(1 << 20))
            .create(out)?;

        let mut run = BTreeMap::new();
        let mut put = |k: &str, v: String| {
            run.insert(k.to_string(), v);
        };
        put("mission", info.mission_name.clone());
        put("mission_path", info.mission_path.clone());
        put("robot", info.robot_name.clone());
        put("robot_path", info.robot_path.clone());
        put("seed", info.seed.to_string());
        put("control_rate_hz", info.control_rate_hz.to_string());
        put("plant", info.plant.clone());
        put("command_line", info.command_line.clone());
        put("decimation", options.decimation.to_string());
        put("flush_interval_s", options.flush_interval_s.to_string());
        put("scene_rate_hz", options.scene_rate_hz.to_string());
        put(
            "geometry",
            serde_json::to_string(&info.geometry).unwrap_or_default(),
        );
        put("draisine_version", env!("CARGO_PKG_VERSION").to_string());
        writer.write_metadata(&Metadata {
            name: RUN_METADATA.to_string(),
            metadata: run,
        })?;
        for (name, source) in [
            (MISSION_ATTACHMENT, &info.mission_source),
            (ROBOT_ATTACHMENT, &info.robot_source),
        ] {
            writer.attach(&Attachment {
                log_time: 0,
                create_time: 0,
                name: name.to_string(),
                media_type: "text/plain".to_string(),
                data: std::borrow::Cow::Borrowed(source.as_bytes()),
            })?;
        }

        let mut group_channels = [0u16; GROUPS.len()];
        for (slot, group) in group_channels.iter_mut().zip(GROUPS.iter()) {
            let schema = signals::flat_descriptor(group.schema_name, group.fields);
            let schema_id = writer.add_schema(group.schema_name, "protobuf", &schema)?;
            let mut meta = BTreeMap::new();
            meta.insert("description".to_string(), group.description.to_string());
            *slot = writer.add_channel(schema_id, group.topic, "protobuf", &meta)?;
        }
        let mode_schema =
            writer.add_schema(MODE_SCHEMA, "protobuf", &signals::mode_descriptor())?;
        let mode_channel =
            writer.add_channel(mode_schema, MODE_TOPIC, "protobuf", &BTreeMap::new())?;
        let events_channel = add_foxglove_channel::<Log, W>(&mut writer, EVENTS_TOPIC)?;
        let tf_channel = add_foxglove_channel::<FrameTransforms, W>(&mut writer, TF_TOPIC)?;
        let planned_channel =
            add_foxglove_channel::<SceneUpdate, W>(&mut writer, PLANNED_PATH_TOPIC)?;
        let driven_channel =
            add_foxglove_channel::<SceneUpdate, W>(&mut writer, DRIVEN_PATH_TOPIC)?;
        let bicycle_channel = add_foxglove_channel::<SceneUpdate, W>(&mut writer, BICYCLE_TOPIC)?;

        let mut recorder = McapRecorder {
            writer,
            options,
            geometry: info.geometry,
            group_channels,
            mode_channel,
            events_channel,
            tf_channel,
            driven_channel,
            sequence: 0,
            buf: Vec::with_capacity(1024),
            mode: String::new(),
            next_flush_ns: seconds_to_ns(options.flush_interval_s),
            next_scene_ns: 0,
            driven: Vec::new(),
            driven_piece: 0,
            driven_piece_start_s: 0.0,
            stats: LogStats::default(),
            error: None,
            closed: false,
        };
        let mut buf = Vec::new();
        encode(
            "planned path",
            &scene::planned_path(0.0, &info.planned_path),
            &mut buf,
        )?;
        recorder.write(planned_channel, 0.0, &buf)?;
        encode(
            "bicycle",
            &scene::bicycle_model(0.0, &info.geometry),
            &mut buf,
        )?;
        recorder.write(bicycle_channel, 0.0, &buf)?;
        recorder.writer.flush()?;
        Ok(recorder)
    }

    fn write(&mut self, channel: u16, t_s: f64, data: &[u8]) -> Result<(), LogError> {
        let ns = seconds_to_ns(t_s);
        self.sequence = self.sequence.wrapping_add(1);
        self.writer.write_to_known_channel(
            &MessageHeader {
                channel_id: channel,
                sequence: self.sequence,
                log_time: ns,
                publish_time: ns,
            },
            data,
        )?;
        self.stats.messages += 1;
        Ok(())
    }

    /// Write the buffer's contents (taken out and put back, so it keeps its capacity).
    fn write_buf(&mut self, channel: u16, t_s: f64) -> Result<(), LogError> {
        let buf = std::mem::take(&mut self.buf);
        let result = self.write(channel, t_s, &buf);
        self.buf = buf;
        result
    }

    fn write_driven_piece(&mut self, t_s: f64) -> Result<(), LogError> {
        if self.driven.len() < 2 {
            return Ok(());
        }
        let update = scene::driven_path_piece(t_s, self.driven_piece, &self.driven);
        encode("driven path", &update, &mut self.buf)?;
        self.write_buf(self.driven_channel, t_s)?;
        self.driven_piece += 1;
        // The next piece starts where this one ended, so the drawn path has no gaps.
        let last = self.driven[self.driven.len() - 1];
        self.driven.clear();
        self.driven.push(last);
        Ok(())
    }

    fn try_record(&mut self, tick: &TickRecord<'_>) -> Result<(), LogError> {
        let t = tick.t_s;
        if self.mode != tick.mode {
            self.mode.clear();
            self.mode.push_str(tick.mode);
            signals::encode_mode(&mut self.buf, tick.mode);
            self.write_buf(self.mode_channel, t)?;
        }
        for event in tick.events {
            let log = Log {
                timestamp: Some(scene::timestamp(t)),
                level: event_level(event.kind) as i32,
                message: event.message.to_string(),
                name: event.kind.name().to_string(),
                file: String::new(),
                line: 0,
            };
            encode("event", &log, &mut self.buf)?;
            self.write_buf(self.events_channel, t)?;
        }
        let decimation = u64::from(self.options.decimation);
        if self.stats.ticks.is_multiple_of(decimation) {
            for (group, channel) in GROUPS.iter().zip(self.group_channels) {
                let mut values = [0.0; 16];
                if let Some(n) = signals::group_values(group, tick, &mut values) {
                    signals::encode_flat(&mut self.buf, &values[..n]);
                    self.write_buf(channel, t)?;
                }
            }
            self.stats.ticks_written += 1;
        }
        // Schedules run on integer nanoseconds so that 0.3 - 0.2 < 0.1 in floating point
        // does not push a flush one tick late.
        let t_ns = seconds_to_ns(t);
        if t_ns >= self.next_scene_ns {
            let o = tick.truth.as_ref().unwrap_or(&tick.observation);
            let tf = scene::frame_transforms(t, o, &self.geometry);
            encode("frame transforms", &tf, &mut self.buf)?;
            self.write_buf(self.tf_channel, t)?;
            self.driven.push([o.x, o.y]);
            self.next_scene_ns = t_ns + seconds_to_ns(1.0 / self.options.scene_rate_hz);
            if t - self.driven_piece_start_s >= self.options.driven_path_piece_s {
                self.write_driven_piece(t)?;
                self.driven_piece_start_s = t;
            }
        }
        self.stats.ticks += 1;
        self.stats.last_t_s = t;
        if t_ns >= self.next_flush_ns {
            self.writer.flush()?;
            self.next_flush_ns = t_ns + seconds_to_ns(self.options.flush_interval_s);
            self.stats.flushes += 1;
        }
        Ok(())
    }

    /// The first error met so far, if any (the recorder stops writing after it).
    pub fn error(&self) -> Option<&LogError> {
        self.error.as_ref()
    }

    /// What has been written so far.
    pub fn stats(&self) -> LogStats {
        self.stats
    }

    /// Close the log: the last driven path piece, the final mode sample, the
    /// `draisine.end` record and MCAP's summary section. Returns the first error met while
    /// recording, if any.
    pub fn finish(self, end: &RunEnd) -> Result<LogStats, LogError> {
        self.finish_into_inner(end).map(|(stats, _)| stats)
    }

    /// [`McapRecorder::finish`], handing back the underlying writer (flushed).
    pub fn finish_into_inner(mut self, end: &RunEnd) -> Result<(LogStats, W), LogError> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        if !self.closed {
            self.close(end)?;
        }
        let mut out = self.writer.into_inner();
        out.flush().map_err(|source| LogError::Io {
            path: "log".into(),
            source,
        })?;
        Ok((self.stats, out))
    }

    /// Write the end of the log in place (the last driven path piece, the final mode
    /// sample, the `draisine.end` record, MCAP's summary section). Later ticks are ignored.
    pub fn close(&mut self, end: &RunEnd) -> Result<(), LogError> {
        if self.closed {
            return Ok(());
        }
        self.closed = true;
        let t = self.stats.last_t_s;
        self.write_driven_piece(t)?;
        if !self.mode.is_empty() {
            let mode = std::mem::take(&mut self.mode);
            signals::encode_mode(&mut self.buf, &mode);
            self.write_buf(self.mode_channel, t)?;
        }
        let mut meta = BTreeMap::new();
        meta.insert("outcome".to_string(), end.outcome.clone());
        meta.insert("reason".to_string(), end.reason.clone());
        meta.insert("sim_time_s".to_string(), t.to_string());
        if end.wall_time_s.is_finite() {
            meta.insert("wall_time_s".to_string(), end.wall_time_s.to_string());
        }
        meta.insert("ticks".to_string(), self.stats.ticks.to_string());
        self.writer.write_metadata(&Metadata {
            name: END_METADATA.to_string(),
            metadata: meta,
        })?;
        self.writer.finish()?;
        Ok(())
    }

    /// Keep the first error (the recorder stops writing after it).
    pub(crate) fn keep_error(&mut self, result: Result<(), LogError>) {
        if let Err(e) = result
            && self.error.is_none()
        {
            self.error = Some(e);
        }
    }

    /// True once the log has been closed.
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    /// Record one tick in the log's own form (what [`Recorder::record`] does).
    pub fn record_tick(&mut self, tick: &TickRecord<'_>) {
        if self.error.is_some() || self.closed {
            return;
        }
        let result = self.try_record(tick);
        self.keep_error(result);
    }
}

impl<W: Write + Seek> Recorder for McapRecorder<W> {
    fn record(&mut self, tick: &TickRecord<'_>) {
        self.record_tick(tick);
    }
}
