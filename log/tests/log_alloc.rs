//! A counting global allocator shows that recording a tick in an MCAP log allocates
//! nothing on the control loop's thread once the log is warmed up (its two batches have
//! been made): the tick only copies its record into a batch and, every flush interval,
//! swaps batches with the recording thread. The recording thread's own allocations are
//! not counted (the counter is armed per thread).

use std::io::Cursor;
use std::sync::atomic::Ordering;

use draisine_engine::record::{Recorder, TickRecord};
use draisine_log::synthetic::{info, synthetic_run};
use draisine_log::{LogOptions, LogReader, McapRecorder, RunEnd};

#[path = "../../engine/tests/common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::{ALLOCATIONS, ARMED};

/// Passes each tick on to the recorder, counting allocations once `warm_up` ticks have
/// been recorded.
struct Armed<'a, W: std::io::Write + Send + 'static = Cursor<Vec<u8>>> {
    recorder: &'a mut McapRecorder<W>,
    warm_up: u64,
    ticks: u64,
    armed_ticks: u64,
}

impl<W: std::io::Write + Send + 'static> Recorder for Armed<'_, W> {
    fn record(&mut self, tick: &TickRecord<'_>) {
        let armed = self.ticks >= self.warm_up;
        ARMED.with(|a| a.set(armed));
        self.recorder.record(tick);
        ARMED.with(|a| a.set(false));
        self.ticks += 1;
        self.armed_ticks += u64::from(armed);
    }
}

#[test]
fn recording_a_tick_does_not_allocate_once_warmed_up() {
    let mut recorder = McapRecorder::new(
        Cursor::new(Vec::with_capacity(8 << 20)),
        &info(),
        LogOptions::default(),
    )
    .expect("recorder starts");
    // Warm-up: 0.1 s at 1 kHz, past the first two hand-overs (every 0.04 s), which make
    // the second batch.
    let mut armed = Armed {
        recorder: &mut recorder,
        warm_up: 100,
        ticks: 0,
        armed_ticks: 0,
    };
    // The synthetic run: 5 s, three modes, two events, a clamped command (125 hand-overs).
    let ticks = synthetic_run(&mut armed, 5.0, 1000.0);
    let armed_ticks = armed.armed_ticks;
    assert_eq!(armed_ticks, ticks - 100);
    assert_eq!(
        ALLOCATIONS.load(Ordering::Relaxed),
        0,
        "allocations in {armed_ticks} recorded ticks"
    );
    // And the log holds every tick (the counter did not count a recorder that gave up).
    let (stats, out) = recorder
        .finish_into_inner(&RunEnd::default())
        .expect("finishes");
    assert_eq!(stats.ticks, ticks);
    let log = LogReader::from_bytes(&out.into_inner()).expect("reads");
    assert_eq!(
        log.signals("/estimate").map(|s| s.len() as u64),
        Some(ticks)
    );
}

/// A writer that takes 2 ms for every write (a slow disk): the tick that hands over a
/// batch finds the one before not yet written, spins, yields, and then sleeps in the
/// channel's blocking receive.
struct SlowDisk(Vec<u8>);

impl std::io::Write for SlowDisk {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        std::thread::sleep(std::time::Duration::from_millis(2));
        self.0.extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn a_tick_that_must_sleep_for_the_disk_does_not_allocate() {
    // The blocking receive makes its thread-local context and its waker entry on first
    // use; the recorder does that once when it starts, so the first tick that sleeps (the
    // second hand-over, at tick 80: the first batch's write takes 2 ms, the spins and
    // yields a few hundred microseconds) allocates nothing. Armed from tick 50: after the
    // first hand-over (tick 40), which makes the second of the two batches.
    let mut recorder = McapRecorder::new(SlowDisk(Vec::new()), &info(), LogOptions::default())
        .expect("recorder starts");
    let mut armed = Armed {
        recorder: &mut recorder,
        warm_up: 50,
        ticks: 0,
        armed_ticks: 0,
    };
    let ticks = synthetic_run(&mut armed, 0.3, 1000.0);
    assert_eq!(armed.armed_ticks, ticks - 50);
    assert_eq!(
        ALLOCATIONS.load(Ordering::Relaxed),
        0,
        "allocations in {} recorded ticks",
        armed.armed_ticks
    );
    let (stats, _) = recorder
        .finish_into_inner(&RunEnd::default())
        .expect("finishes");
    assert_eq!(stats.ticks, ticks);
}
