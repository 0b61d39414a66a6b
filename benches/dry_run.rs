//! A whole closed-loop dry run (plant, estimator, controllers, engine) against real time
//! (issue 4: ≥ 1000× real time at 1 kHz without logging; the figure with logging on is
//! reported too, issue 5: logging ≤ 30 % of the dry run's time).
//!
//! `cargo bench -p draisine --bench dry_run`. Each iteration runs a whole example mission
//! as `draisine sim --seed 1` does, through [`DryRun`] (SimPlant with the full model (2.26),
//! sensors and scenario, the state estimator, the behaviours' registry, the runtime at the
//! robot file's 1 kHz); the set-up (loading, checks, compiling, gain design) is outside
//! the timing. The real-time factor is the mission's simulated time over the measured time,
//! printed once per mission: criterion's time per iteration gives the same figure.

use std::collections::BTreeMap;
use std::hint::black_box;
use std::io::Cursor;
use std::path::Path;
use std::time::Instant;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use draisine::dry_run::DryRun;
use draisine_engine::log::synthetic::info;
use draisine_engine::log::{LogOptions, McapRecorder, NullRecorder, Recorder, RunEnd};
use draisine_engine::runner::{self, RunConfig, Summary};
use draisine_engine::runtime::Runtime;
use draisine_sim::SimPlant;

/// The thread's CPU time (the machine is shared: wall time counts waiting for a core).
#[cfg(target_os = "linux")]
#[allow(dead_code)]
#[path = "../sim/benches/common/cpu.rs"]
mod cpu;

/// CPU time of the whole process, s: every thread, so the log's recording thread counts
/// (0 where there is no such clock).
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

fn setup(mission: &str) -> DryRun {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("missions")
        .join(mission);
    DryRun::load(&path, RunConfig { max_time_s: 600.0 }).unwrap_or_else(|e| panic!("{e}"))
}

/// The runtime and plant of one run, as `draisine sim --seed 1` builds them.
fn build(s: &DryRun) -> (Runtime, SimPlant) {
    let runtime = s.runtime().unwrap_or_else(|e| panic!("{e}"));
    let plant = s
        .plant(1, &BTreeMap::new())
        .unwrap_or_else(|e| panic!("{e}"));
    (runtime, plant)
}

fn run(runtime: &mut Runtime, plant: &mut SimPlant, recorder: &mut dyn Recorder) -> Summary {
    let truth = |p: &SimPlant| Some(p.truth());
    runner::run(
        runtime,
        plant,
        &truth,
        recorder,
        &RunConfig { max_time_s: 600.0 },
    )
}

fn recorder() -> McapRecorder<Cursor<Vec<u8>>> {
    McapRecorder::new(
        Cursor::new(Vec::with_capacity(128 << 20)),
        &info(),
        LogOptions::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("dry_run");
    group.sample_size(10);
    for mission in ["standstill.ron", "path-tour.ron", "disaster-area.ron"] {
        let s = setup(mission);
        // Pairs of runs outside criterion, for the printed figures: a run without the log
        // and one with it, alternating, so that both kinds meet the same state of this
        // shared machine (its speed drifts by a fifth between minutes). Printed: the
        // fastest of each kind, in wall time and in the process's CPU time (the recorder
        // encodes and writes on a thread of its own, whose work counts too), and the
        // median over the pairs of the logged run's wall time over the bare one's.
        // `DRY_RUN_PAIRS` sets how many pairs (5 by default).
        let pairs: usize = std::env::var("DRY_RUN_PAIRS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(5)
            .max(1);
        let (mut bare, mut bare_cpu, mut logged, mut logged_cpu) =
            (f64::MAX, f64::MAX, f64::MAX, f64::MAX);
        let mut ratios = Vec::with_capacity(pairs);
        let mut summary = None;
        let mut bytes = 0;
        for _ in 0..pairs {
            let (mut rt, mut plant) = build(&s);
            let (t0, c0) = (Instant::now(), cpu_s());
            summary = Some(run(&mut rt, &mut plant, &mut NullRecorder));
            let wall_bare = t0.elapsed().as_secs_f64();
            bare = bare.min(wall_bare);
            bare_cpu = bare_cpu.min(cpu_s() - c0);
            let (mut rt, mut plant) = build(&s);
            let mut rec = recorder();
            let (t0, c0) = (Instant::now(), cpu_s());
            run(&mut rt, &mut plant, &mut rec);
            let (_, out) = rec
                .finish_into_inner(&RunEnd::default())
                .unwrap_or_else(|e| panic!("{e}"));
            let wall_logged = t0.elapsed().as_secs_f64();
            logged = logged.min(wall_logged);
            logged_cpu = logged_cpu.min(cpu_s() - c0);
            ratios.push(wall_logged / wall_bare);
            bytes = out.into_inner().len();
        }
        ratios.sort_by(f64::total_cmp);
        let median = ratios[ratios.len() / 2];
        let summary = summary.unwrap_or_else(|| unreachable!());
        let t = summary.sim_time_s;
        eprintln!(
            "{mission}: {t:.1} s simulated ({}). Without log: {bare:.3} s wall = {:.0}x real \
             time, {bare_cpu:.3} s CPU = {:.0}x. With log: {logged:.3} s wall = {:.0}x, \
             {logged_cpu:.3} s CPU (all threads) = {:.0}x; logging costs +{:.0} % CPU, \
             +{:.0} % wall (fastest of {pairs}), +{:.0} % wall (median of {pairs} pairs); \
             {:.1} MB, {:.1} MB per simulated minute",
            summary.outcome.name(),
            t / bare,
            t / bare_cpu,
            t / logged,
            t / logged_cpu,
            100.0 * (logged_cpu - bare_cpu) / bare_cpu,
            100.0 * (logged - bare) / bare,
            100.0 * (median - 1.0),
            bytes as f64 / 1e6,
            bytes as f64 / 1e6 / (t / 60.0),
        );
        group.bench_function(format!("{mission} without log"), |b| {
            b.iter_batched(
                || build(&s),
                |(mut rt, mut plant)| black_box(run(&mut rt, &mut plant, &mut NullRecorder)),
                BatchSize::LargeInput,
            )
        });
        group.bench_function(format!("{mission} with log"), |b| {
            b.iter_batched(
                || (build(&s), recorder()),
                |((mut rt, mut plant), mut rec)| {
                    black_box(run(&mut rt, &mut plant, &mut rec));
                    // The log (in memory) is returned, so that criterion frees it after
                    // the timing: freeing 80 MB is no part of recording it (a log file's
                    // pages stay in the page cache).
                    rec.finish_into_inner(&RunEnd::default())
                },
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
