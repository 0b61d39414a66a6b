//! A counting global allocator shows that recording a tick in an MCAP log allocates
//! nothing on the control loop's thread once the log is warmed up (its two batches have
//! been made): the tick only copies its record into a batch and, every flush interval,
//! swaps batches with the recording thread. The recording thread's own allocations are
//! not counted (the counter is armed per thread).

use std::io::Cursor;
use std::sync::atomic::Ordering;

use draisine_engine::log::synthetic::{info, synthetic_run};
use draisine_engine::log::{LogOptions, LogReader, McapRecorder, Recorder, RunEnd, TickRecord};

#[path = "common/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::{ALLOCATIONS, ARMED};

/// Passes each tick on to the recorder, counting allocations once `warm_up` ticks have
/// been recorded.
struct Armed<'a> {
    recorder: &'a mut McapRecorder<Cursor<Vec<u8>>>,
    warm_up: u64,
    ticks: u64,
    armed_ticks: u64,
}

impl Recorder for Armed<'_> {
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
