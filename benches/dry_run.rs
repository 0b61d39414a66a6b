//! A whole closed-loop dry run (plant, estimator, controllers, engine) against real time
//! (issue 4: ≥ 1000× real time at 1 kHz without logging; the figure with logging on is
//! reported too, issue 5: logging ≤ 30 % of the dry run's time).
//!
//! `cargo bench -p draisine --bench dry_run`. Each iteration runs a whole example mission
//! as `draisine sim --seed 1` does, through [`DryRun`] (SimPlant with the full model (2.26),
//! sensors and scenario, the state estimator, the behaviours' registry, the runtime at the
//! robot file's 1 kHz); the set-up (loading, checks, compiling, gain design) is outside
//! the timing. The real-time factor is the mission's simulated time over the measured time,
//! printed once per mission: criterion's time per iteration gives the same figure. The
//! rounds also time the whole dry run, loading and set-up included ([`whole_dry_run`]),
//! without and with the log: what a user timing `draisine sim` waits for.

use std::collections::BTreeMap;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Instant;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use draisine::dry_run::DryRun;
use draisine::inputs::{Inputs, Overrides};
use draisine_engine::record::{NullRecorder, Recorder};
use draisine_engine::runner::{self, RunConfig, Summary};
use draisine_engine::runtime::Runtime;
use draisine_log::synthetic::info;
use draisine_log::{LogOptions, McapRecorder, RunEnd};
use draisine_sim::SimPlant;

/// The thread's CPU time (the machine is shared: wall time counts waiting for a core).
#[cfg(target_os = "linux")]
#[allow(dead_code)]
#[path = "../sim/benches/common/cpu.rs"]
mod cpu;

/// CPU time of the whole process, s: every thread, so a recording thread counts; and its
/// waited-for children, so a writer process counts once its log is finished (0 where
/// there is no such clock).
fn cpu_s() -> f64 {
    #[cfg(target_os = "linux")]
    {
        cpu::process_now().as_secs_f64() + children_cpu_s()
    }
    #[cfg(not(target_os = "linux"))]
    {
        0.0
    }
}

/// CPU time (user and system) of the children waited for, s.
#[cfg(target_os = "linux")]
fn children_cpu_s() -> f64 {
    // SAFETY: `usage` is a valid, writable rusage.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut usage) } != 0 {
        return 0.0;
    }
    let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
    t(usage.ru_utime) + t(usage.ru_stime)
}

fn setup(mission: &str) -> DryRun {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("missions")
        .join(mission);
    let inputs = Inputs::load(&path, &Overrides::default()).unwrap_or_else(|e| panic!("{e}"));
    DryRun::new(&inputs, RunConfig { max_time_s: 600.0 })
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

/// A log file for the benchmark's runs, deleted first (outside the timing: deleting a
/// replaced log is no part of recording this one).
fn log_path(name: &str) -> PathBuf {
    let path =
        std::env::temp_dir().join(format!("draisine-bench-{}-{name}.mcap", std::process::id()));
    let _ = std::fs::remove_file(&path);
    path
}

/// A log written as `draisine sim --log` writes it.
fn recorder(path: &Path) -> McapRecorder {
    McapRecorder::create(path, &info(), LogOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// A run logged to `path`, as `draisine sim --log` makes it: the log created, the run, the
/// log finished.
fn run_logged(runtime: &mut Runtime, plant: &mut SimPlant, path: &Path) -> Summary {
    let mut rec = recorder(path);
    let summary = run(runtime, plant, &mut rec);
    rec.finish(&RunEnd::default())
        .unwrap_or_else(|e| panic!("{e}"));
    summary
}

/// One logged run, timed from creating the log to finishing it: wall and CPU time, s,
/// and the log's size, bytes.
fn logged_run(s: &DryRun) -> (f64, f64, u64) {
    let (mut rt, mut plant) = build(s);
    let path = log_path("logged");
    let (t0, c0) = (Instant::now(), cpu_s());
    run_logged(&mut rt, &mut plant, &path);
    let wall = t0.elapsed().as_secs_f64();
    // A writer process is reaped by a helper thread soon after the log is finished; its
    // CPU time counts (RUSAGE_CHILDREN) only then. The pause uses no CPU.
    std::thread::sleep(std::time::Duration::from_millis(50));
    let cpu = cpu_s() - c0;
    let bytes = std::fs::metadata(&path).map_or(0, |m| m.len());
    let _ = std::fs::remove_file(&path);
    (wall, cpu, bytes)
}

/// A whole dry run as `draisine sim --seed 1 [--log]` makes it, timed from loading the
/// mission to the end of the run (and of its log, written by a writer process): loading,
/// checks, compiling, gain design, building the runtime and the plant, the run. Only the
/// process's own start and exit, parsing the command line and printing the summary are
/// left out. Wall time, s.
fn whole_dry_run(mission: &str, log: Option<&Path>) -> f64 {
    let t0 = Instant::now();
    let s = setup(mission);
    let (mut rt, mut plant) = build(&s);
    match log {
        None => {
            black_box(run(&mut rt, &mut plant, &mut NullRecorder));
        }
        Some(path) => {
            black_box(run_logged(&mut rt, &mut plant, path));
        }
    }
    t0.elapsed().as_secs_f64()
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("dry_run");
    group.sample_size(10);
    for mission in ["standstill.ron", "path-tour.ron", "disaster-area.ron"] {
        let s = setup(mission);
        // Rounds of runs outside criterion, for the printed figures: a run without the
        // log and one logged by its writer process, alternating, so that both meet the
        // same state of this shared machine (its speed drifts by a fifth between
        // minutes). A logged run is timed from creating its log file to finishing it.
        // Printed: the fastest of each kind, in wall time and in CPU time (the writer's
        // counts too), and the median over the rounds of the logged run's wall time over
        // the bare one's. `DRY_RUN_PAIRS` sets how many rounds (5 by default).
        let rounds: usize = std::env::var("DRY_RUN_PAIRS")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(5)
            .max(1);
        let (mut bare, mut bare_cpu) = (f64::MAX, f64::MAX);
        let mut logged = (f64::MAX, f64::MAX);
        let mut ratios = Vec::with_capacity(rounds);
        let mut summary = None;
        let mut bytes = 0;
        // The whole dry run's wall time, without the log and with it (writer process).
        let (mut whole, mut whole_ratios) = ([f64::MAX; 2], Vec::with_capacity(rounds));
        for _ in 0..rounds {
            let bare_whole = whole_dry_run(mission, None);
            let path = log_path("whole");
            let logged_whole = whole_dry_run(mission, Some(&path));
            let _ = std::fs::remove_file(&path);
            // Its writer process is reaped meanwhile, so that its CPU time is not counted
            // in the next run's (as in `logged_run`).
            std::thread::sleep(std::time::Duration::from_millis(50));
            whole = [whole[0].min(bare_whole), whole[1].min(logged_whole)];
            whole_ratios.push(logged_whole / bare_whole);
            let (mut rt, mut plant) = build(&s);
            let (t0, c0) = (Instant::now(), cpu_s());
            summary = Some(run(&mut rt, &mut plant, &mut NullRecorder));
            let wall_bare = t0.elapsed().as_secs_f64();
            bare = bare.min(wall_bare);
            bare_cpu = bare_cpu.min(cpu_s() - c0);
            let (wall, cpu, b) = logged_run(&s);
            logged.0 = logged.0.min(wall);
            logged.1 = logged.1.min(cpu);
            ratios.push(wall / wall_bare);
            bytes = b;
        }
        let summary = summary.unwrap_or_else(|| unreachable!());
        let t = summary.sim_time_s;
        eprintln!(
            "{mission}: {t:.1} s simulated ({}). Without log: {bare:.3} s wall = {:.0}x real \
             time, {bare_cpu:.3} s CPU = {:.0}x; log {:.1} MB, {:.1} MB per simulated minute",
            summary.outcome.name(),
            t / bare,
            t / bare_cpu,
            bytes as f64 / 1e6,
            bytes as f64 / 1e6 / (t / 60.0),
        );
        let (wall, cpu) = logged;
        ratios.sort_by(f64::total_cmp);
        let median = ratios[ratios.len() / 2];
        eprintln!(
            "  with log: {wall:.3} s wall = {:.0}x, {cpu:.3} s CPU (all \
             threads and the writer process) = {:.0}x; logging costs +{:.0} % CPU, +{:.0} % \
             wall (fastest of {rounds}), +{:.0} % wall (median of {rounds} rounds)",
            t / wall,
            t / cpu,
            100.0 * (cpu - bare_cpu) / bare_cpu,
            100.0 * (wall - bare) / bare,
            100.0 * (median - 1.0),
        );
        whole_ratios.sort_by(f64::total_cmp);
        eprintln!(
            "  whole dry run (loading, checks, building, the run; the log by a writer \
             process): {:.3} s without log, {:.3} s with it; logging costs +{:.0} % wall \
             (fastest of {rounds}), +{:.0} % wall (median of {rounds} rounds)",
            whole[0],
            whole[1],
            100.0 * (whole[1] - whole[0]) / whole[0],
            100.0 * (whole_ratios[whole_ratios.len() / 2] - 1.0),
        );
        group.bench_function(format!("{mission} without log"), |b| {
            b.iter_batched(
                || build(&s),
                |(mut rt, mut plant)| black_box(run(&mut rt, &mut plant, &mut NullRecorder)),
                BatchSize::LargeInput,
            )
        });
        let path = log_path("criterion");
        group.bench_function(format!("{mission} with log"), |b| {
            b.iter_batched(
                || {
                    // The file of the iteration before, deleted outside the timing.
                    let _ = std::fs::remove_file(&path);
                    build(&s)
                },
                |(mut rt, mut plant)| black_box(run_logged(&mut rt, &mut plant, &path)),
                BatchSize::LargeInput,
            )
        });
        let _ = std::fs::remove_file(&path);
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
