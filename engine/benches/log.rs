//! Cost of logging one tick at the full rate, and bytes per simulated minute.
//!
//! `cargo bench -p draisine-engine --bench log`. The synthetic run exercises every channel
//! (see `draisine_engine::log::synthetic`); the dry run's own cost per tick is measured by
//! the engine's and sim's benches, so the overhead ratio is this number over that one.

use std::hint::black_box;
use std::io::Cursor;

use criterion::{Criterion, criterion_group, criterion_main};
use draisine_engine::log::synthetic::{info, synthetic_run};
use draisine_engine::log::{LogCompression, LogOptions, McapRecorder, NullRecorder, RunEnd};

fn one_second(options: LogOptions) -> usize {
    let mut rec = McapRecorder::new(Cursor::new(Vec::with_capacity(1 << 20)), &info(), options)
        .expect("recorder");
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
        b.iter(|| synthetic_run(&mut NullRecorder, black_box(1.0), 1000.0))
    });
    // Each iteration records one simulated second and finishes the log, so it measures both
    // threads: the copies on the recording side and the encoding, compression and writing
    // on the recording thread (finish waits for it).
    for compression in LogCompression::ALL {
        let options = LogOptions {
            compression,
            ..LogOptions::default()
        };
        g.bench_function(compression.name(), |b| {
            b.iter(|| one_second(black_box(options)))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
