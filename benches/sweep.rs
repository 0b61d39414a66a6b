//! Sweep throughput (runs per second) on 1 and 2 worker threads: 128 runs of the standstill
//! (10 s simulated each, or until it falls) with Table 2.1's parameter ranges, the default
//! `--vary table`. The speed-up is the ratio of the two throughputs (issue 5 asks ≥ 1.8 on
//! 2 cores).
//!
//! `cargo bench -p draisine --bench sweep`. First, rounds that time a 1-job and a 2-job
//! sweep back to back (`SWEEP_ROUNDS`, 7 by default; the order flips every round) print each
//! round's speed-up and their median: on a shared VM whose speed drifts by up to 2× from
//! minute to minute, criterion's two groups, timed a minute apart, can give a ratio of
//! that drift rather than of the jobs (1.70 and then 2.36, minutes apart). Then criterion
//! times each.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

/// CPU time of the process (every worker thread).
#[cfg(target_os = "linux")]
#[allow(dead_code)]
#[path = "../sim/benches/common/cpu.rs"]
mod cpu;

/// CPU time of the whole process, s (0 where there is no such clock).
fn cpu_s() -> f64 {
    #[cfg(target_os = "linux")]
    {
        cpu::process_now().as_secs_f64()
    }
    #[cfg(not(target_os = "linux"))]
    {
        0.0
    }
}

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use draisine::dry_run::DryRun;
use draisine::inputs::{Inputs, Overrides};
use draisine::sweep::{self, Shard, Variation};
use draisine_engine::runner::RunConfig;
use draisine_sim::robot;

/// Enough runs that the two workers end together: with 16, the runs' lengths (a run that
/// falls ends early) left one worker idle at the end, and the speed-up read 1.61.
const RUNS: u64 = 128;

fn bench(c: &mut Criterion) {
    let missions = Path::new(env!("CARGO_MANIFEST_DIR")).join("missions");
    let dry = match Inputs::load(&missions.join("standstill.ron"), &Overrides::default()) {
        Ok(inputs) => DryRun::new(&inputs, RunConfig::default()),
        Err(e) => panic!("the standstill loads: {e}"),
    };
    let robot = match robot::load_file(&missions.join("robots/passol.ron")) {
        Ok(r) => r,
        Err(e) => panic!("the thesis robot loads: {e}"),
    };
    let variation = Variation::from_robot(&robot);
    let specs = sweep::plan(&variation, 1, RUNS, Shard::ALL);
    paired_rounds(&dry, &specs);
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

/// Rounds of a 1-job and a 2-job sweep back to back: each round's throughputs and
/// speed-up, then the median speed-up and the ratio of the fastest of each.
fn paired_rounds(dry: &DryRun, specs: &[sweep::RunSpec]) {
    let rounds: usize = std::env::var("SWEEP_ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(7);
    if rounds == 0 {
        return;
    }
    // Wall time, and CPU time over wall time (how many cores were busy on average).
    let time = |jobs: usize| {
        let cpu = cpu_s();
        let start = Instant::now();
        let _ = black_box(sweep::execute(dry, black_box(specs), jobs, &|| {}));
        let wall = start.elapsed().as_secs_f64();
        (wall, (cpu_s() - cpu) / wall)
    };
    // One sweep of each to warm the caches and the allocator.
    time(1);
    time(2);
    let mut ups = Vec::with_capacity(rounds);
    let (mut best1, mut best2) = (f64::INFINITY, f64::INFINITY);
    let mut busy = Vec::with_capacity(rounds);
    for round in 0..rounds {
        let ((one, _), (two, cores)) = if round % 2 == 0 {
            let one = time(1);
            (one, time(2))
        } else {
            let two = time(2);
            (time(1), two)
        };
        busy.push(cores);
        best1 = best1.min(one);
        best2 = best2.min(two);
        ups.push(one / two);
        println!(
            "sweep round {round}: 1 job {:.1} runs/s, 2 jobs {:.1} runs/s ({cores:.2} cores \
             busy), speed-up {:.2}",
            RUNS as f64 / one,
            RUNS as f64 / two,
            one / two
        );
    }
    ups.sort_by(f64::total_cmp);
    busy.sort_by(f64::total_cmp);
    let median = ups[ups.len() / 2];
    println!(
        "sweep speed-up on 2 jobs: median of {rounds} rounds {median:.2} (range {:.2}–{:.2}); \
         fastest 1 job {:.1} runs/s, fastest 2 jobs {:.1} runs/s: {:.2}; 2 jobs kept a \
         median {:.2} cores busy",
        ups[0],
        ups[ups.len() - 1],
        RUNS as f64 / best1,
        RUNS as f64 / best2,
        best1 / best2,
        busy[busy.len() / 2]
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
