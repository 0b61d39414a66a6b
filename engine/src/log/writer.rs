//! [`McapRecorder`]: the [`Recorder`] that writes a run to one MCAP file Foxglove opens
//! with no plugin.
//!
//! What goes in (topics, schemas): the numeric groups of [`crate::log::signals`]
//! (`/state`, `/estimate`, `/reference`, `/tracking`, `/command`, `/limits`, `/health`,
//! protobuf, one message per recorded tick), `/mode` (`draisine.Mode`, at each change and at
//! the end, for the State Transitions panel), `/events` (`foxglove.Log`), `/tf`
//! (`foxglove.FrameTransforms`, at [`LogOptions::scene_rate_hz`], 50 Hz by default: a 3D
//! view needs no more), `/scene/planned_path`, `/scene/driven_path` and `/scene/bicycle`
//! (`foxglove.SceneUpdate`). The mission source and the robot file are attachments; the
//! seed, names and options are the `draisine.run` metadata record, the outcome the
//! `draisine.end` record. Times are seconds since the start of the run, as MCAP
//! nanoseconds.
//!
//! Cost: the tick that records only copies its record into a batch (no encoding, no
//! allocation once the batches have grown to size); a recording thread encodes the
//! batches, compresses the chunks and writes them. Each batch is one chunk, so what the
//! file holds depends only on the ticks, never on how the two threads were scheduled: the
//! same run gives the same file bit for bit.
//!
//! Crash safety: chunks are built in memory and written whole, and a chunk is closed and
//! handed to the operating system every [`LogOptions::flush_interval_s`] of simulated time
//! (0.04 s by default). The tick that closes a batch waits until the recording thread has
//! written the previous one, so at any instant at most two batches are not yet in the
//! file: the one being written and the one being filled. A process killed at any instant
//! therefore loses at most two batches of simulated time, each the flush interval rounded
//! up to a whole tick: 0.08 s at 1 kHz, within issue 5's 0.1 s at any control rate from
//! 100 Hz up.
//!
//! The two threads swap batches without a sleep and a wake-up each time: the side that
//! has to wait spins a little, then yields the core, and sleeps only after a few hundred
//! microseconds (a dry run swaps every few tens of microseconds; the futex round trips of
//! a blocking hand-over were a fifth of both threads' time). On the robot
//! ([`RunInfo::plant`] `"robot"`) a stalled disk must not stall the control loop: a batch
//! that would have to wait is dropped instead, counted in [`LogStats::dropped_batches`]
//! and in the `draisine.end` record (`dropped_batches`); the log then has a gap there,
//! which the review's sampling check reports.
//! Metadata and attachments are written first, so even a file cut short keeps what is
//! needed to re-run it.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Write;
use std::path::Path;
use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError};
use std::thread::JoinHandle;

use crate::log::mcap_out::McapOut;
use foxglove::Encode;
use foxglove::schemas::{FrameTransforms, Log, SceneUpdate, log::Level};

use crate::log::record::{EventKind, Recorder, TickRecord};
use crate::log::scene::{self, BicycleGeometry, seconds_to_ns};
use crate::log::signals::{
    self, GROUPS, KEYFRAME_S, MODE_SCHEMA, MODE_TOPIC, ON_CHANGE, SAMPLING_KEY,
};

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

/// Chunk compression (Foxglove reads both).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LogCompression {
    /// Zstandard (smaller files, about twice the recording thread's time).
    Zstd,
    /// LZ4 (the default: the recording thread keeps up with the simulator).
    #[default]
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
    /// process loses at most twice this much (see the module's doc).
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
            flush_interval_s: 0.04,
            scene_rate_hz: 50.0,
            driven_path_piece_s: 1.0,
            compression: LogCompression::Lz4,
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
    /// What the checks let through only because the operator asked (`draisine sim
    /// --untested-wheelie`), one sentence each: the review shows them first.
    pub warnings: Vec<String>,
}

/// How a run ended, written in the `draisine.end` record.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunEnd {
    /// The outcome (`"completed"`, `"failsafe"`, `"aborted"`, `"diverged"`, ...).
    pub outcome: String,
    /// A sentence for people: why it ended so.
    pub reason: String,
    /// The mission declared this end as expected (the sim summary's `expected`).
    pub expected: bool,
    /// Wall-clock duration of the run, s.
    pub wall_time_s: f64,
}

impl LogCompression {
    /// Every compression, in declaration order.
    pub const ALL: [LogCompression; 3] = [
        LogCompression::Zstd,
        LogCompression::Lz4,
        LogCompression::None,
    ];

    /// The name on the command line and in the run metadata (`"zstd"`, `"lz4"`, `"none"`).
    pub const fn name(self) -> &'static str {
        match self {
            LogCompression::Zstd => "zstd",
            LogCompression::Lz4 => "lz4",
            LogCompression::None => "none",
        }
    }

    /// The compression with this [`LogCompression::name`].
    pub fn from_name(name: &str) -> Option<LogCompression> {
        LogCompression::ALL.into_iter().find(|c| c.name() == name)
    }
}

/// What a recorder wrote.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LogStats {
    /// Ticks seen.
    pub ticks: u64,
    /// Ticks whose numeric groups were written.
    pub ticks_written: u64,
    /// Messages written, all channels (counted by the recording thread: complete once the
    /// log is finished).
    pub messages: u64,
    /// Chunks closed by the flush interval.
    pub flushes: u64,
    /// Simulated time of the last tick, s.
    pub last_t_s: f64,
    /// Batches dropped because the recording thread had not written the one before in
    /// time (on the robot only: a dry run waits instead).
    pub dropped_batches: u64,
    /// Ticks in the dropped batches.
    pub dropped_ticks: u64,
}

/// One tick as the recording thread gets it: the record's values, its borrowed text (a new
/// mode's name, the events' messages) copied into the batch's text.
#[derive(Debug, Clone, Copy)]
struct TickCopy {
    /// The record's values (its `mode` and `events` are left empty: they are below).
    record: TickRecord<'static>,
    /// The new mode's name (a span of the batch's text), when the mode changed at this tick.
    mode: Option<(usize, usize)>,
    /// This tick's events: a span of the batch's events.
    events: (usize, usize),
    /// The numeric groups are written for this tick (decimation).
    groups: bool,
}

/// An event of a [`TickCopy`]: its kind and its message (a span of the batch's text).
#[derive(Debug, Clone, Copy)]
struct EventCopy {
    kind: EventKind,
    message: (usize, usize),
}

/// The ticks of one chunk, handed whole to the recording thread. Batches go back and forth
/// between the threads and keep their capacity, so recording allocates only while they
/// grow to size.
#[derive(Debug, Default)]
struct Batch {
    ticks: Vec<TickCopy>,
    events: Vec<EventCopy>,
    text: String,
}

impl Batch {
    fn with_capacity(ticks: usize) -> Batch {
        Batch {
            ticks: Vec::with_capacity(ticks),
            events: Vec::with_capacity(16),
            text: String::with_capacity(1024),
        }
    }

    fn clear(&mut self) {
        self.ticks.clear();
        self.events.clear();
        self.text.clear();
    }

    fn push_text(&mut self, s: &str) -> (usize, usize) {
        let start = self.text.len();
        self.text.push_str(s);
        (start, self.text.len())
    }

    fn text(&self, span: (usize, usize)) -> &str {
        self.text.get(span.0..span.1).unwrap_or("")
    }
}

/// What the recorder hands its recording thread.
enum Job {
    /// Write these ticks, then close the chunk and hand it to the OS.
    Chunk(Batch),
    /// Write these ticks and end the log (the batches dropped on the robot, for the end
    /// record).
    Close(Batch, RunEnd, u64),
}

/// What the recording thread gives back when it ends: the messages written and the
/// writer, or the first error it met.
type Ended<W> = Result<(u64, W), LogError>;

/// The MCAP [`Recorder`].
///
/// Each tick's record is copied into a batch; every [`LogOptions::flush_interval_s`] of
/// simulated time the batch goes to a recording thread that encodes it, compresses it as
/// one chunk and writes it (see the module's doc for why the file stays deterministic and
/// what a crash loses).
///
/// Writing never fails a tick: the first error is kept, later ticks are skipped, and
/// [`McapRecorder::finish`] returns it.
pub struct McapRecorder<W: Write + Send + 'static = File> {
    options: LogOptions,
    batch: Batch,
    batch_capacity: usize,
    jobs: Option<SyncSender<Job>>,
    /// Batches the recording thread has written, given back empty.
    spare: Receiver<Batch>,
    /// A batch was handed over and has not come back yet (it is not yet in the file).
    in_flight: bool,
    /// On the robot: drop a batch rather than wait for the recording thread (see
    /// [`McapRecorder::hand_over`]).
    drop_when_busy: bool,
    thread: Option<JoinHandle<Ended<W>>>,
    ended: Option<Ended<W>>,
    mode: String,
    next_flush_ns: u64,
    stats: LogStats,
    closed: bool,
    /// Deleting the log this one replaces ([`McapRecorder::create`]), joined at the end.
    cleanup: Option<JoinHandle<()>>,
}

impl McapRecorder<File> {
    /// Create the log file at `path` and write the run's metadata, attachments and static
    /// scene. The file is not buffered: the recorder hands it whole records (a chunk with
    /// its indexes is one write).
    ///
    /// A log already at `path` is replaced: it is first moved aside (to `.NAME.replaced`
    /// beside it) and deleted on a helper thread, because freeing its blocks takes about
    /// 35 ms for an 80 MB log (ext4, measured with `rm` and `truncate`), a quarter of a
    /// 150 s dry run's time, which truncating it in place would make the run wait for.
    pub fn create(path: &Path, info: &RunInfo, options: LogOptions) -> Result<Self, LogError> {
        let cleanup = replace_aside(path);
        let file = File::create(path).map_err(|source| LogError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let mut recorder = McapRecorder::new(file, info, options)?;
        recorder.cleanup = cleanup;
        Ok(recorder)
    }
}

/// Move an existing regular file at `path` aside and delete it on a helper thread
/// ([`McapRecorder::create`]). `None` when there is nothing to replace, or when it cannot
/// be moved (then `File::create` truncates it in place, as before).
fn replace_aside(path: &Path) -> Option<JoinHandle<()>> {
    if !std::fs::symlink_metadata(path).ok()?.is_file() {
        return None;
    }
    let name = path.file_name()?.to_string_lossy();
    let aside = path.with_file_name(format!(".{name}.replaced"));
    std::fs::rename(path, &aside).ok()?;
    std::thread::Builder::new()
        .name("log-cleanup".into())
        .spawn(move || {
            let _ = std::fs::remove_file(&aside);
        })
        .ok()
}

fn encode<T: Encode>(what: &'static str, message: &T, buf: &mut Vec<u8>) -> Result<(), LogError> {
    buf.clear();
    message.encode(buf).map_err(|e| LogError::Encode {
        what,
        reason: e.to_string(),
    })
}

fn add_foxglove_channel<T: Encode, W: Write>(
    writer: &mut McapOut<W>,
    topic: &str,
) -> Result<u16, LogError> {
    let schema = T::get_schema().ok_or_else(|| LogError::Encode {
        what: "schema",
        reason: format!("no schema for {topic}"),
    })?;
    let id = writer.add_schema(&schema.name, &schema.encoding, &schema.data)?;
    writer.add_channel(id, topic, &T::get_message_encoding(), &BTreeMap::new())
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

/// Spin rounds (a doubling number of spin-loop hints each: about 10 µs in all) before
/// [`wait_for`] starts yielding the core.
const SPIN_ROUNDS: u32 = 8;
/// Rounds of yielding the core (each a `sched_yield`, about a microsecond when nothing
/// else wants the core) before [`wait_for`] sleeps.
const YIELD_ROUNDS: u32 = 200;

/// Take the next value from `rx`, waiting for it: spin a little, then yield the core,
/// then sleep until it comes. The two threads hand batches to each other every few tens
/// of microseconds in a dry run; a sleep and the wake-up it needs cost about as much
/// (measured with `perf`: futex wake-ups were a fifth of both threads' time), so a short
/// wait is better spent awake.
fn wait_for<T>(rx: &Receiver<T>) -> Result<T, mpsc::RecvError> {
    for round in 0..SPIN_ROUNDS + YIELD_ROUNDS {
        match rx.try_recv() {
            Ok(v) => return Ok(v),
            Err(TryRecvError::Disconnected) => return Err(mpsc::RecvError),
            Err(TryRecvError::Empty) => {}
        }
        if round < SPIN_ROUNDS {
            for _ in 0..1u32 << round {
                std::hint::spin_loop();
            }
        } else {
            std::thread::yield_now();
        }
    }
    rx.recv()
}

fn thread_gone() -> LogError {
    LogError::Io {
        path: "log".into(),
        source: std::io::Error::other("the log's recording thread stopped"),
    }
}

impl<W: Write + Send + 'static> McapRecorder<W> {
    /// Start a log on any seekable writer (a file, or memory in tests): write the run's
    /// metadata, attachments and static scene, and start the recording thread.
    pub fn new(out: W, info: &RunInfo, options: LogOptions) -> Result<Self, LogError> {
        let sink = Sink::new(out, info, options)?;
        // Ticks per batch at the run's control rate, so a batch never grows in a run.
        let rate = if info.control_rate_hz.is_finite() && info.control_rate_hz > 0.0 {
            info.control_rate_hz
        } else {
            1000.0
        };
        let batch_capacity = ((options.flush_interval_s * rate).ceil() as usize + 2).min(1 << 16);
        // Two batches go round: the one being filled and the one being written. A batch is
        // handed over only once the one before has come back written (the crash bound of
        // the module's doc), so each channel holds at most one batch and neither sending
        // blocks nor allocates.
        let (jobs, jobs_rx) = mpsc::sync_channel::<Job>(1);
        let (spare_tx, spare) = mpsc::sync_channel::<Batch>(1);
        let thread = std::thread::Builder::new()
            .name("draisine-log".into())
            .spawn(move || sink.run(jobs_rx, spare_tx))
            .map_err(|source| LogError::Io {
                path: "log".into(),
                source,
            })?;
        // One blocking wait here, on this (the control) thread, so that a tick's first
        // wait that has to sleep (`wait_for` after its spins and yields: on a loaded
        // machine) allocates nothing: the channel's blocking path makes its thread-local
        // context and its waker list on first use. Nothing can arrive yet (the recording
        // thread gives a batch back only after a hand-over), so this times out: 0.2 ms at
        // the start of a log. (`engine/tests/log_alloc.rs` once saw that allocation under
        // load.)
        let _ = spare.recv_timeout(std::time::Duration::from_micros(200));
        Ok(McapRecorder {
            options,
            batch: Batch::with_capacity(batch_capacity),
            batch_capacity,
            jobs: Some(jobs),
            spare,
            in_flight: false,
            drop_when_busy: info.plant == "robot",
            thread: Some(thread),
            ended: None,
            mode: String::with_capacity(64),
            next_flush_ns: seconds_to_ns(options.flush_interval_s),
            stats: LogStats::default(),
            cleanup: None,
            closed: false,
        })
    }

    /// The options the log was started with.
    pub fn options(&self) -> &LogOptions {
        &self.options
    }

    /// The first error met so far, if any (the recorder stops writing after it). Errors of
    /// the recording thread are known here once it has stopped; [`McapRecorder::finish`]
    /// returns them in any case.
    pub fn error(&self) -> Option<&LogError> {
        match &self.ended {
            Some(Err(e)) => Some(e),
            _ => None,
        }
    }

    /// What has been recorded so far.
    pub fn stats(&self) -> LogStats {
        self.stats
    }

    /// Wait for the recording thread to end and keep what it gives back.
    fn join(&mut self) {
        self.jobs = None;
        if let Some(thread) = self.thread.take() {
            let ended = thread.join().unwrap_or_else(|_| Err(thread_gone()));
            if let Ok((messages, _)) = &ended {
                self.stats.messages = *messages;
            }
            self.ended = Some(ended);
        }
        if let Some(cleanup) = self.cleanup.take() {
            // Deleting the replaced log is best effort: a failure leaves `.NAME.replaced`.
            let _ = cleanup.join();
        }
    }

    /// Hand the current batch to the recording thread and take the one it wrote last.
    ///
    /// The batch before must be written first (the crash bound): in a dry run the tick
    /// waits for it (spinning a little, then yielding the core, then sleeping: at a
    /// thousand times real time a batch is written in tens of microseconds, less than a
    /// sleep and a wake-up cost). With `may_drop` (on the robot, where a stalled disk
    /// must not stall the control loop) a batch that would have to wait is dropped
    /// instead, and counted.
    fn hand_over(&mut self, close: Option<RunEnd>, may_drop: bool) {
        let Some(jobs) = &self.jobs else {
            return;
        };
        let next = if self.in_flight {
            let written = match self.spare.try_recv() {
                Ok(b) => Ok(b),
                Err(TryRecvError::Empty) if may_drop => {
                    self.stats.dropped_batches += 1;
                    self.stats.dropped_ticks += self.batch.ticks.len() as u64;
                    self.batch.clear();
                    // The dropped batch may have held a mode change: the next tick
                    // records its mode again.
                    self.mode.clear();
                    return;
                }
                Err(TryRecvError::Empty) => wait_for(&self.spare),
                Err(TryRecvError::Disconnected) => Err(mpsc::RecvError),
            };
            match written {
                Ok(b) => b,
                Err(_) => {
                    // The thread stopped (an error or a panic): collect why.
                    self.join();
                    return;
                }
            }
        } else {
            // The first hand-over: the second batch of the two.
            Batch::with_capacity(self.batch_capacity)
        };
        let batch = std::mem::replace(&mut self.batch, next);
        let job = match close {
            Some(end) => Job::Close(batch, end, self.stats.dropped_batches),
            None => Job::Chunk(batch),
        };
        self.in_flight = true;
        // The channel's one slot is free: the thread took the last job before giving
        // its batch back, so this never blocks.
        if jobs.send(job).is_err() {
            self.join();
        }
    }

    /// Close the log: the last driven path piece, the final mode sample, the
    /// `draisine.end` record and MCAP's summary section. Returns the first error met while
    /// recording, if any.
    pub fn finish(self, end: &RunEnd) -> Result<LogStats, LogError> {
        self.finish_into_inner(end).map(|(stats, _)| stats)
    }

    /// [`McapRecorder::finish`], handing back the underlying writer (flushed).
    pub fn finish_into_inner(mut self, end: &RunEnd) -> Result<(LogStats, W), LogError> {
        self.close(end);
        match self.ended.take() {
            Some(Ok((_, out))) => Ok((self.stats, out)),
            Some(Err(e)) => Err(e),
            None => Err(thread_gone()),
        }
    }

    /// Write the end of the log in place (the last driven path piece, the final mode
    /// sample, the `draisine.end` record, MCAP's summary section) and wait until it is
    /// written. Later ticks are ignored; errors are kept for [`McapRecorder::finish`].
    pub fn close(&mut self, end: &RunEnd) {
        if self.closed {
            return;
        }
        self.closed = true;
        self.hand_over(Some(end.clone()), false);
        self.join();
    }

    /// True once the log has been closed.
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    /// Record one tick in the log's own form (what [`Recorder::record`] does): copy it into
    /// the batch, and hand the batch over when the flush interval is up.
    pub fn record_tick(&mut self, tick: &TickRecord<'_>) {
        if self.closed || self.jobs.is_none() {
            return;
        }
        let b = &mut self.batch;
        let mode = if self.mode != tick.mode {
            self.mode.clear();
            self.mode.push_str(tick.mode);
            Some(b.push_text(tick.mode))
        } else {
            None
        };
        let first_event = b.events.len();
        for event in tick.events {
            let message = b.push_text(event.message);
            b.events.push(EventCopy {
                kind: event.kind,
                message,
            });
        }
        let groups = self
            .stats
            .ticks
            .is_multiple_of(u64::from(self.options.decimation));
        b.ticks.push(TickCopy {
            record: TickRecord {
                mode: "",
                events: &[],
                ..*tick
            },
            mode,
            events: (first_event, b.events.len()),
            groups,
        });
        self.stats.ticks += 1;
        self.stats.ticks_written += u64::from(groups);
        self.stats.last_t_s = tick.t_s;
        // Schedules run on integer nanoseconds so that 0.3 - 0.2 < 0.1 in floating point
        // does not push a flush one tick late.
        let t_ns = seconds_to_ns(tick.t_s);
        if t_ns >= self.next_flush_ns {
            self.next_flush_ns = t_ns + seconds_to_ns(self.options.flush_interval_s);
            self.stats.flushes += 1;
            self.hand_over(None, self.drop_when_busy);
        }
    }
}

impl<W: Write + Send + 'static> Drop for McapRecorder<W> {
    /// A recorder dropped without [`McapRecorder::finish`] writes what it holds and MCAP's
    /// summary (no `draisine.end` record: the log reads as a run that did not end).
    fn drop(&mut self) {
        if !self.closed && self.jobs.is_some() {
            self.hand_over(None, false);
        }
        self.join();
    }
}

impl<W: Write + Send + 'static> Recorder for McapRecorder<W> {
    fn record(&mut self, tick: &TickRecord<'_>) {
        self.record_tick(tick);
    }
}

/// What a group written on change last held (see [`signals::ON_CHANGE`]).
#[derive(Debug, Clone, Copy, Default)]
struct Held {
    values: [f64; 16],
    n: usize,
    /// The last recorded tick, ns (`None` before the first).
    seen_ns: Option<u64>,
    /// The tick of the last message written, ns.
    written_ns: u64,
    /// When a message is due even without a change, ns.
    next_key_ns: u64,
}

impl Held {
    /// The held values, when the last recorded tick was not written (so a change, or the
    /// end of the log, must write them at that tick first).
    fn unwritten(&self) -> Option<(u64, [f64; 16], usize)> {
        self.seen_ns
            .filter(|&t| t != self.written_ns)
            .map(|t| (t, self.values, self.n))
    }
}

/// The recording thread's side: the MCAP writer and the state of the scene channels.
struct Sink<W: Write> {
    writer: McapOut<W>,
    options: LogOptions,
    geometry: BicycleGeometry,
    group_channels: [u16; GROUPS.len()],
    /// Per group: what a group written on change last held.
    held: [Held; GROUPS.len()],
    mode_channel: u16,
    events_channel: u16,
    tf_channel: u16,
    driven_channel: u16,
    sequence: u32,
    messages: u64,
    buf: Vec<u8>,
    mode: String,
    next_scene_ns: u64,
    driven: Vec<[f64; 2]>,
    driven_piece: u32,
    driven_piece_start_s: f64,
    last_t_s: f64,
    ticks: u64,
}

impl<W: Write> Sink<W> {
    fn new(out: W, info: &RunInfo, options: LogOptions) -> Result<Self, LogError> {
        options.check()?;
        let library = format!("draisine {}", env!("CARGO_PKG_VERSION"));
        let mut writer = McapOut::new(out, &library, options.compression)?;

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
        put("compression", options.compression.name().to_string());
        put(
            "geometry",
            serde_json::to_string(&info.geometry).unwrap_or_default(),
        );
        put("draisine_version", env!("CARGO_PKG_VERSION").to_string());
        put(
            "warnings",
            serde_json::to_string(&info.warnings).unwrap_or_default(),
        );
        writer.write_metadata(RUN_METADATA, &run)?;
        for (name, source) in [
            (MISSION_ATTACHMENT, &info.mission_source),
            (ROBOT_ATTACHMENT, &info.robot_source),
        ] {
            writer.attach(name, "text/plain", 0, source.as_bytes())?;
        }

        let mut group_channels = [0u16; GROUPS.len()];
        for (slot, group) in group_channels.iter_mut().zip(GROUPS.iter()) {
            let schema = signals::flat_descriptor(group.schema_name, group.fields);
            let schema_id = writer.add_schema(group.schema_name, "protobuf", &schema)?;
            let mut meta = BTreeMap::new();
            meta.insert("description".to_string(), group.description.to_string());
            if group.on_change {
                meta.insert(SAMPLING_KEY.to_string(), ON_CHANGE.to_string());
            }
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

        let mut sink = Sink {
            writer,
            options,
            geometry: info.geometry,
            group_channels,
            held: [Held::default(); GROUPS.len()],
            mode_channel,
            events_channel,
            tf_channel,
            driven_channel,
            sequence: 0,
            messages: 0,
            buf: Vec::with_capacity(1024),
            mode: String::new(),
            next_scene_ns: 0,
            driven: Vec::new(),
            driven_piece: 0,
            driven_piece_start_s: 0.0,
            last_t_s: 0.0,
            ticks: 0,
        };
        let mut buf = Vec::new();
        encode(
            "planned path",
            &scene::planned_path(0.0, &info.planned_path),
            &mut buf,
        )?;
        sink.write(planned_channel, 0.0, &buf)?;
        encode(
            "bicycle",
            &scene::bicycle_model(0.0, &info.geometry),
            &mut buf,
        )?;
        sink.write(bicycle_channel, 0.0, &buf)?;
        sink.writer.flush()?;
        Ok(sink)
    }

    /// The thread's loop: write each batch, give it back, until the log is closed (or the
    /// recorder dropped). After an error, batches are only given back.
    fn run(mut self, jobs: Receiver<Job>, spare: SyncSender<Batch>) -> Ended<W> {
        let mut error = None;
        // The recorder hands the next batch over soon after this one is given back: wait
        // for it the way the recorder waits for a written batch.
        while let Ok(job) = wait_for(&jobs) {
            let (mut batch, end) = match job {
                Job::Chunk(b) => (b, None),
                Job::Close(b, end, dropped) => (b, Some((end, dropped))),
            };
            if error.is_none() {
                let mut result = self.write_batch(&batch);
                if result.is_ok() {
                    result = match &end {
                        None => self.writer.flush(),
                        Some((end, dropped)) => self.close(end, *dropped),
                    };
                }
                error = result.err();
            }
            if end.is_some() {
                return match error {
                    Some(e) => Err(e),
                    None => Ok((self.messages, self.writer.into_inner())),
                };
            }
            batch.clear();
            // The recorder may be gone already (it dropped): nothing to give back then.
            // Its one slot is free: the recorder took the last batch before handing
            // this one over.
            let _ = spare.send(batch);
        }
        // The recorder was dropped without closing: the summary section makes the file
        // whole (it has no `draisine.end` record, so it reads as a run that did not end).
        if error.is_none() {
            error = self.writer.finish().err();
        }
        match error {
            Some(e) => Err(e),
            None => Err(LogError::Option("the log was not closed".into())),
        }
    }

    fn write(&mut self, channel: u16, t_s: f64, data: &[u8]) -> Result<(), LogError> {
        let ns = seconds_to_ns(t_s);
        self.sequence = self.sequence.wrapping_add(1);
        self.writer
            .write_message(channel, self.sequence, ns, data)?;
        self.messages += 1;
        Ok(())
    }

    /// Write a numeric group's message, encoded straight into the chunk.
    fn write_values(&mut self, channel: u16, ns: u64, values: &[f64]) -> Result<(), LogError> {
        self.sequence = self.sequence.wrapping_add(1);
        self.writer
            .write_message_with(channel, self.sequence, ns, |b| {
                signals::append_flat(b, values)
            })?;
        self.messages += 1;
        Ok(())
    }

    /// One recorded tick of group `i`, written on change (see [`signals::ON_CHANGE`]).
    fn write_on_change(
        &mut self,
        i: usize,
        channel: u16,
        ns: u64,
        values: &[f64; 16],
        n: usize,
    ) -> Result<(), LogError> {
        let held = self.held[i];
        let changed = held.seen_ns.is_none()
            || held.n != n
            || values[..n]
                .iter()
                .zip(&held.values[..n])
                .any(|(a, b)| a.to_bits() != b.to_bits());
        if changed || ns >= held.next_key_ns {
            if changed && let Some((t, old, m)) = held.unwritten() {
                self.write_values(channel, t, &old[..m])?;
            }
            self.write_values(channel, ns, &values[..n])?;
            self.held[i].written_ns = ns;
            self.held[i].next_key_ns = ns + seconds_to_ns(KEYFRAME_S);
        }
        let h = &mut self.held[i];
        h.values = *values;
        h.n = n;
        h.seen_ns = Some(ns);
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

    fn write_batch(&mut self, batch: &Batch) -> Result<(), LogError> {
        for tick in &batch.ticks {
            self.write_tick(batch, tick)?;
        }
        Ok(())
    }

    fn write_tick(&mut self, batch: &Batch, tick: &TickCopy) -> Result<(), LogError> {
        let t = tick.record.t_s;
        if let Some(span) = tick.mode {
            self.mode.clear();
            self.mode.push_str(batch.text(span));
            signals::encode_mode(&mut self.buf, &self.mode);
            self.write_buf(self.mode_channel, t)?;
        }
        for event in batch
            .events
            .get(tick.events.0..tick.events.1)
            .unwrap_or(&[])
        {
            let log = Log {
                timestamp: Some(scene::timestamp(t)),
                level: event_level(event.kind) as i32,
                message: batch.text(event.message).to_string(),
                name: event.kind.name().to_string(),
                file: String::new(),
                line: 0,
            };
            encode("event", &log, &mut self.buf)?;
            self.write_buf(self.events_channel, t)?;
        }
        if tick.groups {
            let ns = seconds_to_ns(t);
            for (i, (group, channel)) in GROUPS.iter().zip(self.group_channels).enumerate() {
                let mut values = [0.0; 16];
                let Some(n) = signals::group_values(group, &tick.record, &mut values) else {
                    continue;
                };
                if group.on_change {
                    self.write_on_change(i, channel, ns, &values, n)?;
                } else {
                    self.write_values(channel, ns, &values[..n])?;
                }
            }
        }
        let t_ns = seconds_to_ns(t);
        if t_ns >= self.next_scene_ns {
            let o = tick
                .record
                .truth
                .as_ref()
                .unwrap_or(&tick.record.observation);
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
        self.ticks += 1;
        self.last_t_s = t;
        Ok(())
    }

    /// The end of the log: the last driven path piece, the final mode sample, the
    /// `draisine.end` record, MCAP's summary section.
    fn close(&mut self, end: &RunEnd, dropped_batches: u64) -> Result<(), LogError> {
        let t = self.last_t_s;
        // Groups written on change end with their values at the last recorded tick.
        for (i, channel) in self.group_channels.into_iter().enumerate() {
            if let Some((t, values, n)) = self.held[i].unwritten() {
                self.write_values(channel, t, &values[..n])?;
                self.held[i].written_ns = t;
            }
        }
        self.write_driven_piece(t)?;
        if !self.mode.is_empty() {
            let mode = std::mem::take(&mut self.mode);
            signals::encode_mode(&mut self.buf, &mode);
            self.write_buf(self.mode_channel, t)?;
        }
        let mut meta = BTreeMap::new();
        meta.insert("outcome".to_string(), end.outcome.clone());
        meta.insert("reason".to_string(), end.reason.clone());
        meta.insert("expected".to_string(), end.expected.to_string());
        meta.insert("sim_time_s".to_string(), t.to_string());
        if end.wall_time_s.is_finite() {
            meta.insert("wall_time_s".to_string(), end.wall_time_s.to_string());
        }
        meta.insert("ticks".to_string(), self.ticks.to_string());
        meta.insert("dropped_batches".to_string(), dropped_batches.to_string());
        self.writer.write_metadata(END_METADATA, &meta)?;
        self.writer.finish()?;
        Ok(())
    }
}
