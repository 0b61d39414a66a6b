//! Sweep throughput (runs per second) on 1 and 2 worker threads: 128 runs of the standstill
//! (10 s simulated each, or until it falls) with Table 2.1's parameter ranges, the default
//! `--vary table`. The speed-up is the ratio of the two throughputs (issue 5 asks ≥ 1.8 on
//! 2 cores); on a shared machine, read it with the load average beside it.
//!
//! `cargo bench -p draisine --bench sweep`

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use draisine::dry_run::DryRun;
use draisine_engine::log::sweep::{self, Shard, Variation};
use draisine_engine::robot;
use draisine_engine::runner::RunConfig;

/// Enough runs that the two workers end together: with 16, the runs' lengths (a run that
/// falls ends early) left one worker idle at the end, and the speed-up read 1.61.
const RUNS: u64 = 128;

fn bench(c: &mut Criterion) {
    let missions = Path::new(env!("CARGO_MANIFEST_DIR")).join("missions");
    let dry = match DryRun::load(&missions.join("standstill.ron"), RunConfig::default()) {
        Ok(d) => d,
        Err(e) => panic!("the standstill loads: {e}"),
    };
    let robot = match robot::load_file(&missions.join("robots/passol.ron")) {
        Ok(r) => r,
        Err(e) => panic!("the thesis robot loads: {e}"),
    };
    let variation = Variation::from_robot(&robot);
    let specs = sweep::plan(&variation, 1, RUNS, Shard::ALL);
    let mut group = c.benchmark_group("sweep standstill");
    group.sample_size(10);
    group.throughput(Throughput::Elements(RUNS));
    for jobs in [1usize, 2] {
        group.bench_function(format!("{RUNS} runs, {jobs} jobs"), |b| {
            b.iter(|| {
                let records = sweep::execute(&dry, black_box(&specs), jobs, &|| {});
                black_box(records)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
