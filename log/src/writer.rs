//! [`McapRecorder`]: the [`Recorder`] that writes a run to one MCAP file Foxglove opens
//! with no plugin.
//!
//! What goes in (topics, schemas): the numeric groups of [`crate::signals`]
//! (`/state`, `/estimate`, `/reference`, `/tracking`, `/command`, `/limits`, `/health`,
//! protobuf, one message per recorded tick), `/mode` (`draisine.Mode`, at each change and at
//! the end, for the State Transitions panel), `/events` (`foxglove.Log`: `name` the event's
//! kind, `message` its text, `file` the name of its cause where it has one — a failsafe's
//! name, `invariant of MODE`, `time_limit` — empty otherwise and in older logs), `/tf`
//! (`foxglove.FrameTransforms`, at [`LogOptions::scene_rate_hz`], 50 Hz by default: a 3D
//! view needs no more), `/scene/planned_path`, `/scene/driven_path` and `/scene/bicycle`
//! (`foxglove.SceneUpdate`). The mission source and the robot file are attachments; the
//! seed, names and options are the `draisine.run` metadata record, the outcome the
//! `draisine.end` record. Times are seconds since the start of the run, as MCAP
//! nanoseconds.
//!
//! Cost: the tick that records only copies its record into the slot being filled of a
//! shared ring (`log/ring.rs`: no encoding, no allocation); a writer encodes the
//! slots, compresses each as one chunk and writes it. Each slot is one chunk, so what the
//! file holds depends only on the ticks, never on how the two sides were scheduled: the
//! same run gives the same file bit for bit, whoever writes it.
//!
//! Who writes: for a log file ([`McapRecorder::create`]), a writer process forked from the
//! run's when the log is created (a recording thread where no process can be started);
//! for any other writer ([`McapRecorder::new`]: memory, in tests), a recording thread.
//!
//! Why this writer and not one thread with the `mcap` crate's `Writer` (the simpler one, a
//! build made to compare and not kept; docs/measurements.md has the figures): in
//! `scripts/log-cost.py --cpu --against` that one took 2.2
//! times the CPU time of the whole logged `draisine sim` command on standstill, path-tour
//! and disaster-area alike (and 2.2 times the instructions of standstill under callgrind),
//! far past the 10 % that would have let the simpler writer stay. The `mcap` crate feeds
//! every field of a record through its LZ4 frame encoder (a checksum update and a
//! compressor call per write), which the own framing of `log/mcap_out.rs` avoids by
//! compressing a chunk in one call, and the forked process with its shared ring lets a
//! dry run hand chunks over without waiting while a killed run still loses at most one
//! flush interval.
//!
//! Crash safety: a chunk is closed and handed over every [`LogOptions::flush_interval_s`]
//! of simulated time (0.04 s by default), and written whole.
//! - A writer process shares the ring with the run and outlives it: when the run's process
//!   is killed (a crash, SIGKILL, an abort), it writes every slot the run handed over,
//!   then MCAP's summary section (the file is whole, with no `draisine.end` record: it
//!   reads as a run that did not end), and exits; until then it holds an exclusive
//!   `flock` on the file, which [`crate::LogReader::open`] waits for. Only the slot
//!   being filled is lost: at most one flush interval. So the run need not wait for the
//!   writer: it hands over up to 63 slots ahead of it (2.5 s of simulated time at the
//!   default interval), and waits only when they are all unwritten. (Were both processes
//!   killed at once, a whole process group, what the writer had not written of those
//!   would be lost too, and the chunks it held: while it is behind, it writes its chunks
//!   256 KiB at a time, which the kernel takes at half the cost of one chunk at a time.)
//! - A recording thread dies with the run. The tick that closes a batch therefore waits
//!   until the thread has written the previous one, so at any instant at most two batches
//!   are not yet in the file: the one being written and the one being filled. A process
//!   killed at any instant loses at most two batches of simulated time, each the flush
//!   interval rounded up to a whole tick: 0.08 s at 1 kHz, within issue 5's 0.1 s at any
//!   control rate from 100 Hz up.
//!
//! The two sides meet without a sleep and a wake-up each time: the side that has to wait
//! spins a little, then yields the core, and sleeps only after a few hundred microseconds
//! (a dry run hands over a slot every few tens of microseconds; the futex round trips of a
//! blocking hand-over were a fifth of both threads' time). The writer keeps off the core
//! the run was on when the log was created (`log/cpus.rs`: left free, it often shared the
//! run's core, and a logged run took far longer whenever it did). On the robot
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
use std::sync::Arc;
use std::thread::JoinHandle;

use crate::cpus::WriterCpus;
use crate::mcap_out::McapOut;
use crate::partial::{self, Partial};
use foxglove::Encode;
use foxglove::schemas::{FrameTransforms, Log, SceneUpdate, log::Level};

use crate::ring::{ENDED, FAILED, Filling, RUNNING, Ring, SlotEnd, SlotKind, SlotRef, TickCopy};
use crate::scene::{self, BicycleGeometry, seconds_to_ns};
use crate::signals::{self, GROUPS, KEYFRAME_S, MODE_SCHEMA, MODE_TOPIC, ON_CHANGE, SAMPLING_KEY};
use draisine_engine::record::{EventKind, Recorder, TickRecord};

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
    /// Writing stopped at an error; what was written is kept in the partial file
    /// ([`crate::partial`]), and nothing is at the log's name.
    #[error("{error}; the log was not completed: what was written is kept in {partial}")]
    Kept {
        /// The error.
        error: String,
        /// The partial file.
        partial: String,
    },
    /// An option was out of its range.
    #[error("invalid log option: {0}")]
    Option(String),
    /// The writer process stopped at an error (its text), or ended before the log was
    /// closed.
    #[error("the log's writer process: {0}")]
    Writer(String),
}

/// Chunk compression (Foxglove reads both).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LogCompression {
    /// Zstandard (smaller files, about twice the writer's time).
    Zstd,
    /// LZ4 (the default: the writer keeps about the simulator's pace).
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
    /// Close a chunk and hand it to the writer after this much simulated time, s: a killed
    /// run loses at most this much with a writer process, twice this much with a
    /// recording thread (see the module's doc).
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
    /// Each option in its range ([`McapRecorder::create`] checks them before it touches
    /// the file).
    pub fn check(&self) -> Result<(), LogError> {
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
    /// Messages written, all channels (counted by the writer: complete once the
    /// log is finished).
    pub messages: u64,
    /// Chunks closed by the flush interval.
    pub flushes: u64,
    /// Simulated time of the last tick, s.
    pub last_t_s: f64,
    /// Batches dropped because the writer had not caught up in time (as many slots
    /// unwritten as the crash bound allows; on the robot only: a dry run waits instead).
    pub dropped_batches: u64,
    /// Ticks in the dropped batches.
    pub dropped_ticks: u64,
}

/// Who writes the log: a thread of this process, or a process forked from it.
enum Writer<W> {
    /// The recording thread ([`McapRecorder::new`]).
    Thread(JoinHandle<Ended<W>>),
    /// The writer process ([`McapRecorder::create`]); `out` is this process's handle on
    /// the same file, given back by [`McapRecorder::finish_into_inner`].
    Process {
        pid: libc::pid_t,
        out: W,
        /// The process has been waited for (its exit seen while waiting for room).
        reaped: bool,
    },
}

/// What the writer gives back when it ends: the messages written and the writer, or the
/// first error it met.
type Ended<W> = Result<(u64, W), LogError>;

/// Slots of the ring a writer process reads (a recording thread's has two).
const PROCESS_SLOTS: usize = 64;
/// Bytes of chunks a writer process that is behind holds before it writes them (see
/// [`McapOut::hold`]): it writes them together once it has caught up or holds this much.
/// Its chunks reach the OS later than a thread's would, which costs nothing when the run
/// is killed (the writer process writes them then) and loses them only with the writer
/// process itself (see the module's doc).
const PROCESS_HOLD: usize = 256 * 1024;
/// Ticks one slot holds at most; a longer flush interval closes a chunk when it is full.
const MAX_SLOT_TICKS: usize = 4096;

/// The MCAP [`Recorder`].
///
/// Each tick's record is copied into the slot being filled of a shared ring; every
/// [`LogOptions::flush_interval_s`] of simulated time the slot is handed to the writer
/// (a process or a thread, see the module's doc), which encodes it, compresses it as one
/// chunk and writes it.
///
/// Writing never fails a tick: the first error is kept, later ticks are skipped, and
/// [`McapRecorder::finish`] returns it.
pub struct McapRecorder<W: Write + Send + 'static = File> {
    options: LogOptions,
    ring: Arc<Ring>,
    /// The slot being filled.
    fill: Filling,
    /// Slots handed over and not yet written, at most (the crash bound: see the module's
    /// doc).
    max_in_flight: u64,
    /// On the robot: drop a batch rather than wait for the writer (see
    /// [`McapRecorder::hand_over`]).
    drop_when_busy: bool,
    writer: Option<Writer<W>>,
    ended: Option<Ended<W>>,
    mode: String,
    next_flush_ns: u64,
    stats: LogStats,
    closed: bool,
}

impl McapRecorder<File> {
    /// Create the log file at `path` and start its writer process (a thread where no
    /// process can be started), which first writes the run's metadata, attachments and
    /// static scene. The file is not buffered: the writer hands it whole records (a chunk
    /// with its indexes is one write).
    ///
    /// A writer process writes that start while the run begins (see `fork_writer`): an
    /// error there (a full disk) comes back from a later hand-over and from
    /// [`McapRecorder::finish`]. On the robot ([`RunInfo::plant`] `"robot"`) this waits
    /// until the start is written and returns its error, so that a run whose log cannot
    /// be written does not start. Errors in the options and in creating the file are
    /// returned here in every case.
    ///
    /// The log is written as `NAME.partial-PID` beside `path` and renamed to `path` once
    /// it is whole, closed or abandoned ([`crate::partial`]): a log already at `path`
    /// stays there until then, and a run that fails, or another writing the same path at
    /// the same time, never leaves a half or mixed file at it. The writer process of a
    /// killed run makes its file whole and renames it too; a `.partial-PID` file is left
    /// only when the writer itself was killed or stopped at an error (which names it).
    /// The replaced log is deleted after the rename, off the run's path (freeing an 80 MB
    /// log's blocks takes a quarter of a 150 s dry run's time, `docs/measurements.md`).
    pub fn create(path: &Path, info: &RunInfo, options: LogOptions) -> Result<Self, LogError> {
        let io = |source| LogError::Io {
            path: path.display().to_string(),
            source,
        };
        // Before anything is done to the file: bad options leave an earlier log whole.
        options.check()?;
        let (file, place) = partial::create(path).map_err(io)?;
        let discard = |e: LogError| {
            if let Some(p) = &place {
                p.discard();
            }
            e
        };
        let own = file.try_clone().map_err(io).map_err(discard)?;
        let ring = Arc::new(
            Ring::new(PROCESS_SLOTS, slot_ticks(info, &options))
                .map_err(io)
                .map_err(discard)?,
        );
        let writer = match fork_writer(file, info, options, &ring, place.clone()) {
            Ok(pid) => Writer::Process {
                pid,
                out: own,
                reaped: false,
            },
            Err(failed) => {
                let (file, e) = *failed;
                // Out of processes or memory: the log is still written, with the
                // recording thread's crash bound.
                tracing::warn!(
                    "could not start the log's writer process ({e}): a thread writes it"
                );
                let mut sink = Sink::new(file, info, options).map_err(discard)?;
                sink.place = place.clone();
                Writer::Thread(spawn_thread(sink, &ring).map_err(discard)?)
            }
        };
        let mut recorder = McapRecorder::started(options, info, ring, writer);
        if recorder.drop_when_busy {
            // On the robot the run starts only once its log has its header,
            // metadata and attachments: a log that cannot be written stops it
            // here, before anything moves.
            recorder.wait_started()?;
        }
        Ok(recorder)
    }
}

/// Ticks one slot holds for a run at `info`'s control rate: a whole flush interval, so
/// that a chunk closes only when its interval is up.
fn slot_ticks(info: &RunInfo, options: &LogOptions) -> usize {
    let rate = if info.control_rate_hz.is_finite() && info.control_rate_hz > 0.0 {
        info.control_rate_hz
    } else {
        1000.0
    };
    ((options.flush_interval_s * rate).ceil() as usize + 2).clamp(2, MAX_SLOT_TICKS)
}

/// Fork the writer process: it writes the log's start ([`Sink::new`]: the header, the
/// run's metadata and attachments, the schemas, channels and static scene), then runs
/// [`Sink::drain`] on the shared ring until the log is closed, or until this process is
/// gone and nothing is left to write, then exits.
///
/// Writing the start in the child takes it off the run's path, where it was a twentieth
/// of a 10 s standstill's dry run (`docs/measurements.md`). A failure there is
/// reported through the ring, like any later write error: the recorder sees it at its
/// next hand-over, [`McapRecorder::finish`] returns it, and on the robot
/// [`McapRecorder::create`] waits for the start to be written ([`Ring::started`]).
///
/// What the child does between `fork` and its exit is only the writer's own work
/// (encoding, compressing, writing the file it was handed, allocating: glibc's `fork`
/// leaves the allocator usable in the child), never a lock another thread of this process
/// could hold at the fork: it prints nothing, and leaves with `_exit`, so no destructor or
/// exit handler of this process runs twice. (Only a panic, a bug, would take the panic
/// hook's lock and print; it is caught and reported through the ring. Setting a silent
/// hook in the child would itself take that lock, which another thread may hold: a test
/// harness's, for one, hung there.) It ignores
/// SIGINT, SIGTERM and SIGHUP: a Ctrl-C or a closed terminal stops the run, and the writer
/// then still writes what the run handed over and makes the file whole.
fn fork_writer(
    file: File,
    info: &RunInfo,
    options: LogOptions,
    ring: &Arc<Ring>,
    place: Option<Partial>,
) -> Result<libc::pid_t, Box<(File, std::io::Error)>> {
    use std::os::unix::io::AsRawFd;
    let log_fd = file.as_raw_fd();
    // SAFETY: getpid cannot fail.
    let parent = unsafe { libc::getpid() };
    // Readers wait for this lock (`LogReader::open`): the file is being written until the
    // writer process releases it, once the file is whole. Taken here, before the fork, on
    // the open file the child inherits, so that there is no moment between the fork and
    // the child's start when a reader could find the file unlocked. (Best effort: some
    // file systems refuse.)
    // SAFETY: flock on the log's descriptor, which this process holds.
    unsafe { libc::flock(log_fd, libc::LOCK_EX | libc::LOCK_NB) };
    let cpus = WriterCpus::off_this_one();
    // SAFETY: the child only runs the writer (see above) and ends with `_exit`.
    let pid = unsafe { libc::fork() };
    if pid < 0 {
        let e = std::io::Error::last_os_error();
        // SAFETY: as above; the thread that writes instead takes no lock.
        unsafe { libc::flock(log_fd, libc::LOCK_UN) };
        return Err(Box::new((file, e)));
    }
    if pid == 0 {
        // SAFETY: setting signal dispositions and the process name, in the child.
        unsafe {
            libc::signal(libc::SIGINT, libc::SIG_IGN);
            libc::signal(libc::SIGTERM, libc::SIG_IGN);
            libc::signal(libc::SIGHUP, libc::SIG_IGN);
            libc::prctl(libc::PR_SET_NAME, c"draisine-log".as_ptr());
            close_other_descriptors(log_fd);
        }
        cpus.apply();
        let ended = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            match Sink::new(file, info, options) {
                Ok(mut sink) => {
                    sink.place = place;
                    sink.writer.hold(PROCESS_HOLD);
                    ring.set_started();
                    sink.drain(ring, Some(parent))
                }
                Err(e) => {
                    // Nothing worth keeping was written.
                    if let Some(p) = &place {
                        p.discard();
                    }
                    ring.set_ended(0, Some(&e.to_string()));
                    Err(e)
                }
            }
        }));
        // SAFETY: releases the lock taken before the fork while the descriptor is still
        // open (the run's process may hold the same open file, so closing it would not
        // release it).
        unsafe { libc::flock(log_fd, libc::LOCK_UN) };
        let code = match ended {
            Ok(Ok(_)) => 0,
            // The error is in the ring already.
            Ok(Err(_)) => 1,
            Err(_) => {
                ring.set_ended(0, Some("the log's writer process panicked"));
                2
            }
        };
        // SAFETY: ends the child without running this process's destructors twice.
        unsafe { libc::_exit(code) }
    }
    // This process's descriptor of the file closes (the recorder keeps its own).
    drop(file);
    Ok(pid)
}

/// Collect the writer process `pid` if it has exited; true if it has.
fn try_reap(pid: libc::pid_t) -> bool {
    let mut status = 0;
    // SAFETY: asks about our own child without blocking.
    unsafe { libc::waitpid(pid, &mut status, libc::WNOHANG) == pid }
}

/// Collect the writer process `pid` once it exits, on a helper thread (or here, when no
/// thread can be started), so that it leaves no zombie behind.
fn reap_later(pid: libc::pid_t) {
    fn wait(pid: libc::pid_t) {
        let mut status = 0;
        // SAFETY: waits for our own child; retried when a signal interrupts it.
        while unsafe { libc::waitpid(pid, &mut status, 0) } < 0
            && std::io::Error::last_os_error().kind() == std::io::ErrorKind::Interrupted
        {}
    }
    let spawned = std::thread::Builder::new()
        .name("log-reaper".into())
        .spawn(move || wait(pid));
    if spawned.is_err() {
        wait(pid);
    }
}

/// Close every descriptor but the standard three and `keep` (the log file), in the writer
/// process: it must not hold what the run's process opened (a CAN socket, the other end
/// of a pipe somebody waits on to close), which would outlive the run by as long as the
/// writer takes. The standard streams stay: a pipeline reading the run's output ends
/// once its log is written.
///
/// # Safety
/// Only in the forked writer process, which uses no other descriptor.
unsafe fn close_other_descriptors(keep: libc::c_int) {
    let keep = keep.max(0) as libc::c_uint;
    for (first, last) in [
        (3, keep.saturating_sub(1)),
        ((keep + 1).max(3), libc::c_uint::MAX),
    ] {
        if first > last {
            continue;
        }
        // SAFETY: closes descriptors this process does not use (see above).
        let closed = unsafe { libc::syscall(libc::SYS_close_range, first, last, 0) } == 0;
        if !closed {
            // A kernel before 5.9: the descriptors a process usually has.
            for fd in first..=last.min(4095) {
                // SAFETY: as above.
                unsafe { libc::close(fd as libc::c_int) };
            }
        }
    }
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
        EventKind::Transition
        | EventKind::SegmentDone
        | EventKind::FrontWheelLifted
        | EventKind::Landed
        | EventKind::Finished
        | EventKind::Scenario
        | EventKind::Info => Level::Info,
        EventKind::Failsafe
        | EventKind::Invariant
        | EventKind::Abort
        | EventKind::Chattering
        | EventKind::Clamped
        | EventKind::TimeLimit
        | EventKind::Drivers
        | EventKind::Warning => Level::Warning,
        EventKind::PlantError | EventKind::Error => Level::Error,
    }
}

/// Spin rounds (a doubling number of spin-loop hints each: about 10 µs in all) before
/// [`Waiting`] starts yielding the core.
const SPIN_ROUNDS: u32 = 8;
/// Rounds of yielding the core (each a `sched_yield`, about a microsecond when nothing
/// else wants the core) before [`Waiting`] sleeps.
const YIELD_ROUNDS: u32 = 200;
/// Sleeps of [`SHORT_SLEEP`] before [`Waiting`] sleeps [`LONG_SLEEP`] at a time.
const SHORT_SLEEPS: u32 = 20;
const SHORT_SLEEP: std::time::Duration = std::time::Duration::from_micros(50);
const LONG_SLEEP: std::time::Duration = std::time::Duration::from_millis(1);

/// How a side of the ring waits for the other: spin a little, then yield the core, then
/// sleep. In a dry run the two sides meet every few tens of microseconds, less than a
/// sleep and its wake-up cost (measured with `perf`: futex wake-ups were a fifth of both
/// threads' time when the hand-over blocked), so a short wait is better spent awake; on
/// the robot, which runs in real time, an idle writer sleeps a millisecond at a time.
struct Waiting {
    round: u32,
}

impl Waiting {
    fn new() -> Waiting {
        Waiting { round: 0 }
    }

    /// Wait a little more. Returns true once the waiting has come to sleeping (the time to
    /// check that the other side is still there).
    fn pause(&mut self) -> bool {
        let round = self.round;
        self.round = self.round.saturating_add(1);
        if round < SPIN_ROUNDS {
            for _ in 0..1u32 << round {
                std::hint::spin_loop();
            }
            false
        } else if round < SPIN_ROUNDS + YIELD_ROUNDS {
            std::thread::yield_now();
            false
        } else {
            let sleeps = round - SPIN_ROUNDS - YIELD_ROUNDS;
            std::thread::sleep(if sleeps < SHORT_SLEEPS {
                SHORT_SLEEP
            } else {
                LONG_SLEEP
            });
            true
        }
    }
}

/// Start the recording thread on `ring`.
fn spawn_thread<W: Write + Send + 'static>(
    sink: Sink<W>,
    ring: &Arc<Ring>,
) -> Result<JoinHandle<Ended<W>>, LogError> {
    let ring = Arc::clone(ring);
    // The sink has written the log's start.
    ring.set_started();
    let cpus = WriterCpus::off_this_one();
    std::thread::Builder::new()
        .name("draisine-log".into())
        .spawn(move || {
            cpus.apply();
            sink.drain(&ring, None)
        })
        .map_err(|source| LogError::Io {
            path: "log".into(),
            source,
        })
}

fn thread_gone() -> LogError {
    LogError::Io {
        path: "log".into(),
        source: std::io::Error::other("the log's recording thread stopped"),
    }
}

impl<W: Write + Send + 'static> McapRecorder<W> {
    /// Start a log on any writer (a file, or memory in tests): write the run's metadata,
    /// attachments and static scene, and start the recording thread.
    pub fn new(out: W, info: &RunInfo, options: LogOptions) -> Result<Self, LogError> {
        let sink = Sink::new(out, info, options)?;
        let io = |source| LogError::Io {
            path: "log".into(),
            source,
        };
        // Two slots: the one being filled and the one being written (the crash bound of
        // the module's doc for a writer that dies with this process).
        let ring = Arc::new(Ring::new(2, slot_ticks(info, &options)).map_err(io)?);
        let thread = spawn_thread(sink, &ring)?;
        Ok(McapRecorder::started(
            options,
            info,
            ring,
            Writer::Thread(thread),
        ))
    }

    fn started(options: LogOptions, info: &RunInfo, ring: Arc<Ring>, writer: Writer<W>) -> Self {
        // A writer that dies with this process may hold one slot (the ring's other);
        // a writer process, every slot but the one being filled.
        let max_in_flight = match writer {
            Writer::Thread(_) => 1,
            Writer::Process { .. } => ring.slots() - 1,
        };
        let fill = ring.start();
        McapRecorder {
            options,
            ring,
            fill,
            max_in_flight,
            drop_when_busy: info.plant == "robot",
            writer: Some(writer),
            ended: None,
            mode: String::with_capacity(64),
            next_flush_ns: seconds_to_ns(options.flush_interval_s),
            stats: LogStats::default(),
            closed: false,
        }
    }

    /// The options the log was started with.
    pub fn options(&self) -> &LogOptions {
        &self.options
    }

    /// The first error met so far, if any (the recorder stops writing after it). Errors of
    /// the writer are known here once it has stopped; [`McapRecorder::finish`] returns
    /// them in any case.
    pub fn error(&self) -> Option<&LogError> {
        match &self.ended {
            Some(Err(e)) => Some(e),
            _ => None,
        }
    }

    /// The writer process's id, if a process writes this log.
    #[cfg(test)]
    pub(crate) fn writer_pid(&self) -> Option<libc::pid_t> {
        match self.writer {
            Some(Writer::Process { pid, .. }) => Some(pid),
            _ => None,
        }
    }

    /// What has been recorded so far.
    pub fn stats(&self) -> LogStats {
        self.stats
    }

    /// The writer has stopped (an error, a panic, a killed process) although the log is
    /// not closed: nothing handed over now would be written.
    fn writer_stopped(&mut self) -> bool {
        if self.ring.state() != RUNNING {
            return true;
        }
        match &mut self.writer {
            None => true,
            Some(Writer::Thread(handle)) => handle.is_finished(),
            Some(Writer::Process { pid, reaped, .. }) => {
                *reaped = *reaped || try_reap(*pid);
                *reaped
            }
        }
    }

    /// Wait until the writer has written the log's start, or has stopped: its error then
    /// (a log that cannot be written, `/dev/full`, a full disk). `create` does this on
    /// the robot; a command that must not start a run whose log cannot be written calls
    /// it before the first tick.
    pub fn wait_started(&mut self) -> Result<(), LogError> {
        let mut waiting = Waiting::new();
        while !self.ring.started() && self.ring.state() == RUNNING {
            if waiting.pause() && self.writer_stopped() {
                break;
            }
        }
        if self.ring.started() && self.ring.state() == RUNNING {
            return Ok(());
        }
        self.join();
        match self.ended.take() {
            Some(Err(e)) => Err(e),
            _ => Err(LogError::Writer(
                "the writer process ended before the log was started".into(),
            )),
        }
    }

    /// Wait for the writer to end and keep what it gives back.
    fn join(&mut self) {
        let ended = match self.writer.take() {
            None => None,
            Some(Writer::Thread(thread)) => {
                Some(thread.join().unwrap_or_else(|_| Err(thread_gone())))
            }
            Some(Writer::Process {
                pid,
                out,
                mut reaped,
            }) => {
                // Wait for the writer to say it has ended (the file is whole then), not for
                // its exit: tearing down its copy of this process's memory takes up to a
                // few milliseconds more (a third of a 10 s dry run's time).
                let mut waiting = Waiting::new();
                while self.ring.state() == RUNNING && !reaped {
                    if waiting.pause() {
                        reaped = try_reap(pid);
                    }
                }
                if !reaped {
                    reap_later(pid);
                }
                Some(match self.ring.state() {
                    ENDED => Ok((self.ring.messages(), out)),
                    FAILED => Err(LogError::Writer(self.ring.error())),
                    _ => Err(LogError::Writer(
                        "the writer process ended before the log was closed".into(),
                    )),
                })
            }
        };
        if let Some(ended) = ended {
            if let Ok((messages, _)) = &ended {
                self.stats.messages = *messages;
            }
            self.ended = Some(ended);
        }
    }

    /// Hand the slot being filled to the writer (as `kind`, with the end record's fields
    /// for [`SlotKind::Close`]) and start the next.
    ///
    /// At most `max_in_flight` slots may be handed over and not yet written (the crash
    /// bound): in a dry run the tick waits for room (spinning a little, then yielding the
    /// core, then sleeping: at a thousand times real time a batch is written in tens of
    /// microseconds, less than a sleep and a wake-up cost). With `may_drop` (on the robot,
    /// where a stalled disk must not stall the control loop) a batch that would have to
    /// wait is dropped instead, and counted.
    fn hand_over(&mut self, kind: SlotKind, end: Option<&RunEnd>, may_drop: bool) {
        if self.writer.is_none() {
            return;
        }
        let mut waiting = Waiting::new();
        let mut stopped = false;
        while self.fill.seq() - self.ring.consumed() >= self.max_in_flight {
            if may_drop {
                self.stats.dropped_batches += 1;
                self.stats.dropped_ticks += self.fill.ticks() as u64;
                self.fill.clear();
                // The dropped batch may have held a mode change: the next tick records
                // its mode again.
                self.mode.clear();
                return;
            }
            if waiting.pause() && self.writer_stopped() {
                stopped = true;
                break;
            }
        }
        if stopped || self.ring.state() != RUNNING {
            // The writer stopped (an error or a panic): collect why.
            self.join();
            return;
        }
        let end = end.map(|e| SlotEnd {
            outcome: &e.outcome,
            reason: &e.reason,
            expected: e.expected,
            wall_time_s: e.wall_time_s,
            dropped_batches: self.stats.dropped_batches,
        });
        self.fill = self.ring.publish(self.fill, kind, end.as_ref());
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
        self.hand_over(SlotKind::Close, Some(end), false);
        self.join();
    }

    /// True once the log has been closed.
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    /// Record one tick in the log's own form (what [`Recorder::record`] does): copy it into
    /// the slot being filled, and hand the slot over when the flush interval is up.
    pub fn record_tick(&mut self, tick: &TickRecord<'_>) {
        if self.closed || self.writer.is_none() {
            return;
        }
        let text = if self.mode != tick.mode {
            tick.mode.len()
        } else {
            0
        } + tick
            .events
            .iter()
            .map(|e| e.message.len() + e.cause.map_or(0, str::len))
            .sum::<usize>();
        if !self.ring.has_room(&self.fill, tick.events.len(), text) && self.fill.ticks() > 0 {
            // A full slot (a long flush interval, or a burst of events) closes its chunk
            // early; the chunks still depend on the ticks only.
            self.hand_over(SlotKind::Chunk, None, self.drop_when_busy);
            if self.writer.is_none() {
                return;
            }
        }
        let ring = &*self.ring;
        let fill = &mut self.fill;
        let mode = if self.mode != tick.mode {
            self.mode.clear();
            self.mode.push_str(tick.mode);
            ring.push_text(fill, tick.mode)
        } else {
            None
        };
        let first_event = fill.events();
        for event in tick.events {
            ring.push_event(fill, event.kind, event.message, event.cause.unwrap_or(""));
        }
        let groups = self
            .stats
            .ticks
            .is_multiple_of(u64::from(self.options.decimation));
        ring.push_tick(
            fill,
            TickCopy {
                record: TickRecord {
                    mode: "",
                    events: &[],
                    ..*tick
                },
                mode,
                events: (first_event, fill.events()),
                groups,
            },
        );
        self.stats.ticks += 1;
        self.stats.ticks_written += u64::from(groups);
        self.stats.last_t_s = tick.t_s;
        // Schedules run on integer nanoseconds so that 0.3 - 0.2 < 0.1 in floating point
        // does not push a flush one tick late.
        let t_ns = seconds_to_ns(tick.t_s);
        if t_ns >= self.next_flush_ns {
            self.next_flush_ns = t_ns + seconds_to_ns(self.options.flush_interval_s);
            self.stats.flushes += 1;
            self.hand_over(SlotKind::Chunk, None, self.drop_when_busy);
        }
    }
}

impl<W: Write + Send + 'static> Drop for McapRecorder<W> {
    /// A recorder dropped without [`McapRecorder::finish`] writes what it holds and MCAP's
    /// summary (no `draisine.end` record: the log reads as a run that did not end).
    fn drop(&mut self) {
        if !self.closed {
            self.hand_over(SlotKind::Abandon, None, false);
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

/// The writer's side (a recording thread or a writer process): the MCAP writer and the
/// state of the scene channels.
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
    /// Where the file is written until it is whole ([`crate::partial`]): renamed to its
    /// name once the log is closed or abandoned and whole.
    place: Option<Partial>,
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
            place: None,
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

    /// The writer's loop: write each published slot in order and hand it back, until the
    /// log is closed or abandoned; or, for a writer process (`parent` is the recorder's
    /// process), until that process is gone and every slot it published is written: then
    /// the summary section makes the file whole (it has no `draisine.end` record, so it
    /// reads as a run that did not end). The first error stops the writer; it is also
    /// left in the ring for the recorder.
    fn drain(mut self, ring: &Ring, parent: Option<libc::pid_t>) -> Ended<W> {
        let mut seq = 0u64;
        loop {
            let mut waiting = Waiting::new();
            let mut orphaned = false;
            while ring.published() <= seq {
                // SAFETY: getppid cannot fail.
                if waiting.pause() && parent.is_some_and(|p| unsafe { libc::getppid() } != p) {
                    // Whatever the recorder published before it went is in the ring.
                    orphaned = ring.published() <= seq;
                    if orphaned {
                        break;
                    }
                }
            }
            let result = if orphaned {
                self.writer.finish().map(|()| SlotKind::Abandon)
            } else {
                // SAFETY: `seq` is published and not yet consumed: the writer's.
                let slot = unsafe { ring.slot_ref(seq) };
                let kind = slot.kind();
                self.write_slot(&slot)
                    .and_then(|()| match kind {
                        // Held while more slots wait (a writer that is behind), handed to
                        // the OS once it has caught up or holds enough.
                        SlotKind::Chunk if ring.published() > seq + 1 => self.writer.close_chunk(),
                        SlotKind::Chunk => self.writer.flush(),
                        SlotKind::Close => {
                            let end = slot.end();
                            self.close(&end)
                        }
                        SlotKind::Abandon => self.writer.finish(),
                    })
                    .map(|()| kind)
            };
            // A whole file (closed, or abandoned with its summary section) takes its name.
            let (result, aside) = match result {
                Ok(kind @ (SlotKind::Close | SlotKind::Abandon)) => match self.commit() {
                    Ok(aside) => (Ok(kind), aside),
                    Err(e) => (Err(e), None),
                },
                other => (other.map_err(|e| self.kept(e)), None),
            };
            let ended = match result {
                Err(e) => {
                    ring.set_ended(self.messages, Some(&e.to_string()));
                    ring.consume(seq);
                    Err(e)
                }
                Ok(SlotKind::Chunk) => {
                    ring.consume(seq);
                    seq += 1;
                    continue;
                }
                Ok(SlotKind::Close) => {
                    ring.set_ended(self.messages, None);
                    ring.consume(seq);
                    Ok((self.messages, self.writer.into_inner()))
                }
                Ok(SlotKind::Abandon) => {
                    ring.set_ended(self.messages, None);
                    ring.consume(seq);
                    Err(LogError::Option("the log was not closed".into()))
                }
            };
            // The replaced log's blocks are freed once the run no longer waits.
            if let Some(aside) = aside {
                let _ = std::fs::remove_file(aside);
            }
            return ended;
        }
    }

    /// Give the whole file its name ([`Partial::commit`]); the replaced file's other
    /// name, to delete.
    fn commit(&mut self) -> Result<Option<std::path::PathBuf>, LogError> {
        let Some(place) = self.place.take() else {
            return Ok(None);
        };
        place.commit().map_err(|source| LogError::Io {
            path: place.target.display().to_string(),
            source,
        })
    }

    /// A write error, with where what was written is kept: the partial file is left for
    /// a review (`--repair`), and nothing is at the log's name.
    fn kept(&mut self, e: LogError) -> LogError {
        match self.place.take() {
            Some(place) => LogError::Kept {
                error: e.to_string(),
                partial: place.temp.display().to_string(),
            },
            None => e,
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

    fn write_slot(&mut self, slot: &SlotRef<'_>) -> Result<(), LogError> {
        for tick in slot.ticks() {
            self.write_tick(slot, tick)?;
        }
        Ok(())
    }

    fn write_tick(&mut self, batch: &SlotRef<'_>, tick: &TickCopy) -> Result<(), LogError> {
        let t = tick.record.t_s;
        if let Some(span) = tick.mode {
            self.mode.clear();
            self.mode.push_str(batch.text(span));
            signals::encode_mode(&mut self.buf, &self.mode);
            self.write_buf(self.mode_channel, t)?;
        }
        for event in batch
            .events()
            .get(tick.events.0 as usize..tick.events.1 as usize)
            .unwrap_or(&[])
        {
            let log = Log {
                timestamp: Some(scene::timestamp(t)),
                level: event_level(event.kind) as i32,
                message: batch.text(event.message).to_string(),
                name: event.kind.name().to_string(),
                // The cause's name, typed beside the text (`draisine_engine::record::Event`).
                file: batch.text(event.cause).to_string(),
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
    fn close(&mut self, end: &SlotEnd<'_>) -> Result<(), LogError> {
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
        meta.insert("outcome".to_string(), end.outcome.to_string());
        meta.insert("reason".to_string(), end.reason.to_string());
        meta.insert("expected".to_string(), end.expected.to_string());
        meta.insert("sim_time_s".to_string(), t.to_string());
        if end.wall_time_s.is_finite() {
            meta.insert("wall_time_s".to_string(), end.wall_time_s.to_string());
        }
        meta.insert("ticks".to_string(), self.ticks.to_string());
        meta.insert(
            "dropped_batches".to_string(),
            end.dropped_batches.to_string(),
        );
        self.writer.write_metadata(END_METADATA, &meta)?;
        self.writer.finish()?;
        Ok(())
    }
}
