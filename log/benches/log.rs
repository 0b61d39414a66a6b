//! Cost of logging one tick at the full rate, and bytes per simulated minute.
//!
//! `cargo bench -p draisine-engine --bench log`. The synthetic run exercises every channel
//! (see `draisine_log::synthetic`); `no_log` is the synthetic run's own cost, to
//! subtract. Each compression's time is the work of both threads (the copies on the
//! recording side, the encoding, compression and writing on the recording thread) and
//! their 25 hand-overs per simulated second, so on a loaded machine it also measures the
//! scheduler. The cost that matters, the dry run's wall time with and without `--log`,
//! is measured end to end (`scripts/log-cost.py`, `docs/measurements.md`);
//! `valgrind --tool=callgrind --separate-threads=yes` gives repeatable instruction counts
//! per thread.

use std::hint::black_box;
use std::io::Cursor;

use criterion::{Criterion, criterion_group, criterion_main};
use draisine_engine::record::{Recorder, TickRecord};
use draisine_log::synthetic::{info, synthetic_run};
use draisine_log::{LogCompression, LogOptions, McapRecorder, RunEnd};

/// A recorder that only makes the compiler keep each tick (the synthetic run's own cost).
struct Keep;

impl Recorder for Keep {
    fn record(&mut self, tick: &TickRecord<'_>) {
        black_box(tick);
    }
}

fn recorder(options: LogOptions) -> McapRecorder<Cursor<Vec<u8>>> {
    McapRecorder::new(Cursor::new(Vec::with_capacity(1 << 20)), &info(), options).expect("recorder")
}

/// Record one simulated second and finish the log (finish waits for the recording thread,
/// so this is the work of both threads, and their hand-overs).
fn one_second(mut rec: McapRecorder<Cursor<Vec<u8>>>) -> usize {
    synthetic_run(&mut rec, 1.0, 1000.0);
    let (_, out) = rec.finish_into_inner(&RunEnd::default()).expect("finish");
    out.into_inner().len()
}

fn bench(c: &mut Criterion) {
    // Bytes per simulated minute, printed once per compression.
    for compression in LogCompression::ALL {
        let name = compression.name();
        let options = LogOptions {
            compression,
            ..LogOptions::default()
        };
        let mut rec =
            McapRecorder::new(Cursor::new(Vec::new()), &info(), options).expect("recorder");
        synthetic_run(&mut rec, 60.0, 1000.0);
        let (_, out) = rec.finish_into_inner(&RunEnd::default()).expect("finish");
        eprintln!(
            "log bytes per simulated minute at 1 kHz ({name}): {:.2} MB",
            out.into_inner().len() as f64 / 1e6
        );
    }
    let mut g = c.benchmark_group("log_1s_at_1kHz");
    g.sample_size(20);
    g.bench_function("no_log", |b| {
        b.iter(|| synthetic_run(&mut Keep, black_box(1.0), 1000.0))
    });
    // Starting a log (the thread, the header, schemas, attachments) is not timed.
    for compression in LogCompression::ALL {
        let options = LogOptions {
            compression,
            ..LogOptions::default()
        };
        g.bench_function(compression.name(), |b| {
            b.iter_batched(
                || recorder(options),
                one_second,
                criterion::BatchSize::SmallInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
