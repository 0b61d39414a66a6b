#!/usr/bin/env python3
"""What logging costs a dry run, end to end (figures in docs/measurements.md).

Runs `draisine sim MISSION --quiet` without a log and with `--log` (one run per
compression asked for), alternating, ROUNDS times, and reads the wall time of
each run itself (without loading and checks; with opening and closing its log) from its
summary, and the whole command's, from its start to its exit (what a user timing
`draisine sim` sees). Each log is written as a new file (the one before is deleted first,
outside the timing), so that deleting a replaced log is not counted. The run's wall time
is read from `--summary-json` (`wall_time_s`, full precision: the printed one has
milliseconds only, a sixth of a standstill run). Prints, per mission and for each of the
two times, the fastest run without the log and, per compression, the fastest logged run's
cost over it and the median over the rounds of each round's logged/unlogged ratio.

    cargo build --release
    python3 scripts/log-cost.py --rounds 15 standstill path-tour disaster-area

`--against OTHER` times a second build (of another commit, say) in the same rounds, each
round running both, so that a change is measured apart from the machine's drift:

    git worktree add /tmp/before HEAD~1 && cargo build --release --manifest-path /tmp/before/Cargo.toml
    python3 scripts/log-cost.py --rounds 30 --against /tmp/before/target/release/draisine standstill

`--cpu` reads instead the CPU time (user and system) of the whole command, its children
included, even those that outlive it (this script is their subreaper and waits for them):
on a machine shared with other work, far steadier than wall time. It prints, per build
and writer, the median and the fastest of the logged command's CPU time, and the median
over the rounds of each round's ratio to the first. The comparison that kept the writer
process (a build with a writer thread using the `mcap` crate's `Writer`, made for the
comparison and not kept, against this build's writer process, shared ring and own chunk
framing; `--writer process,thread` timed too the own writer thread of builds that had
`--log-writer`, 5879c34 and before):

    python3 scripts/log-cost.py --cpu --rounds 8 \
        --against OTHER_BUILD/target/release/draisine standstill path-tour disaster-area

Python 3 standard library only.
"""

import argparse
import ctypes
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

def wall_of(args, summary):
    """The run's wall time, s, from its JSON summary, and the whole command's (from its
    start to its exit, as a user timing `draisine sim` sees it: loading and checking the
    mission and robot, building the automaton and the controllers, the run, the summary)."""
    start = time.perf_counter()
    out = subprocess.run(args + ["--summary-json", summary], capture_output=True, text=True)
    command = time.perf_counter() - start
    if out.returncode != 0:
        sys.exit(f"{' '.join(args)} failed:\n{out.stdout}{out.stderr}")
    with open(summary) as f:
        return float(json.load(f)["wall_time_s"]), command


def children_cpu():
    """User and system CPU time, s, of every child waited for so far."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def become_subreaper():
    """Orphans of the commands run (a writer process that outlives its run) become this
    process's children, so that their CPU time is counted once waited for."""
    PR_SET_CHILD_SUBREAPER = 36
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) != 0:
        sys.exit("prctl(PR_SET_CHILD_SUBREAPER) failed: --cpu needs Linux")


def cpu_of(args):
    """CPU time, s, of the command `args` and of every process it started."""
    before = children_cpu()
    out = subprocess.run(args, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"{' '.join(args)} failed:\n{out.stdout}{out.stderr}")
    while True:
        try:
            os.wait()
        except ChildProcessError:
            break
    return children_cpu() - before


def cpu_rounds(a, bins, root, tmp):
    """--cpu: the logged command's CPU time per build and writer (this build's writers;
    the other build's default), alternating each round."""
    become_subreaper()
    writers = a.writer.split(",")
    kinds = [(bins[0], w) for w in writers] + [(b, "") for b in bins[1:]]
    for name in a.missions:
        mission = os.path.join(root, "missions", f"{name}.ron")
        log = os.path.join(tmp, f"{name}.mcap")
        cpu = {k: [] for k in kinds}
        for _ in range(a.rounds):
            for b, w in kinds:
                if os.path.exists(log):
                    os.unlink(log)
                args = [b, "sim", mission, "--quiet", "--log", log]
                cpu[(b, w)].append(cpu_of(args + (["--log-writer", w] if w else [])))
        first = cpu[kinds[0]]
        for k in kinds:
            t = cpu[k]
            ratio = statistics.median([x / y for x, y in zip(t, first)])
            print(f"{name} [{k[0]} {k[1] or 'default writer'}]: logged command CPU median "
                  f"{statistics.median(t):.4f} s, fastest {min(t):.4f} s; median ratio to "
                  f"the first {100.0 * (ratio - 1.0):+.1f} % ({len(t)} rounds)", flush=True)


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("missions", nargs="+", help="example missions, by name (missions/NAME.ron)")
    p.add_argument("--rounds", type=int, default=15)
    p.add_argument("--bin", default=os.path.join(root, "target", "release", "draisine"))
    p.add_argument("--compression", default="lz4,none", help="comma-separated: lz4, zstd, none")
    p.add_argument("--writer", default="",
                   help="comma-separated --log-writer values, for builds that have it")
    p.add_argument("--against", help="another draisine binary, timed in the same rounds")
    p.add_argument("--cpu", action="store_true",
                   help="CPU time of the whole logged command instead (see above)")
    a = p.parse_args()
    kinds = [(c, w) for c in a.compression.split(",") for w in a.writer.split(",")]
    bins = [a.bin] + ([a.against] if a.against else [])
    for b in bins:
        if not os.access(b, os.X_OK):
            sys.exit(f"{b}: no such binary (cargo build --release first)")
    with tempfile.TemporaryDirectory(prefix="draisine-log-cost-") as tmp:
        if a.cpu:
            cpu_rounds(a, bins, root, tmp)
            return
        for name in a.missions:
            mission = os.path.join(root, "missions", f"{name}.ron")
            summary = os.path.join(tmp, "summary.json")
            log_of = lambda k: os.path.join(tmp, f"{name}-{k[0]}-{k[1]}.mcap")
            bare = {b: [] for b in bins}
            logged = {(b, k): [] for b in bins for k in kinds}
            for _ in range(a.rounds):
                for b in bins:
                    base = [b, "sim", mission, "--quiet"]
                    time.sleep(0.05)
                    bare[b].append(wall_of(base, summary))
                    for k in kinds:
                        log = log_of(k)
                        if os.path.exists(log):
                            os.unlink(log)
                        time.sleep(0.05)
                        args = base + ["--log", log, "--log-compression", k[0]]
                        args += ["--log-writer", k[1]] if k[1] else []
                        logged[(b, k)].append(wall_of(args, summary))
            for b in bins:
                who = "" if len(bins) == 1 else f" [{b}]"
                for i, what in enumerate(["run", "command"]):
                    alone = [w[i] for w in bare[b]]
                    line = f"{name}{who} {what}: without log {min(alone):.4f} s (fastest)"
                    for k in kinds:
                        runs = [w[i] for w in logged[(b, k)]]
                        ratios = [w / r for w, r in zip(runs, alone)]
                        fastest = 100.0 * (min(runs) / min(alone) - 1.0)
                        median = 100.0 * (statistics.median(ratios) - 1.0)
                        line += f" | {' '.join(filter(None, k))}: fastest {fastest:+.0f} %, median {median:+.0f} %"
                        if what == "run":
                            line += f", {os.path.getsize(log_of(k)) / 1e6:.1f} MB"
                    print(line, flush=True)


if __name__ == "__main__":
    main()
