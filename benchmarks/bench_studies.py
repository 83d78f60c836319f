"""Studies at the speed of the loop: what a Monte Carlo sample and a tuning trial cost beyond
their closed loop, and the memory of a Monte Carlo against its number of samples.

Each study runs as a user runs it, ``tdbs montecarlo configs/elbow_montecarlo.yaml --samples
N --jobs J`` and ``tdbs tune elbow --trials T --jobs J``, in a fresh process that reports its
own peak RSS (the parent: the cases, the table, the statistics and the plots) and its
workers' largest (``getrusage``). Each closed loop times itself inside its worker
(``wall_time_s`` of its row: the loop, from its first period to its last), so

    wall × workers / Σ loops

is the study's wall time per case over its loop's: 1.0 if the workers did nothing but
closed loops the whole time. "running the cases" is the wall time the study itself records
(``montecarlo.json``, ``tune.json``: from the first case sent to the last row back), the
command's is the whole process (interpreter, imports, sampling, table, plots). A tuning
runs in generations of 15 trials (differential evolution, 5 × the 3 gains) that end
together: with 2 workers one slot of the 16 is empty at each generation's end, so the
"schedule floor" gives what the same trials would take with no cost beyond their loops
(each sent, in order, to the worker free first), and the ratio to that floor is the cost per
trial proper.

    python benchmarks/bench_studies.py [--samples 1000 10000] [--trials 90] [--jobs 2]
                                       [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import REPO, machine, print_machine, write_results  # noqa: E402

#: runs the tdbs command line in this process, then reports its peak RSS and its workers'
RUNNER = """
import json, resource, sys
from tdbs.cli import main
code = main(sys.argv[1:])
usage = {"parent_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
         "workers_kib": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss}
print("@memory " + json.dumps(usage), file=sys.stderr)
sys.exit(code)
"""


def run_command(args: list[str], cwd: Path) -> dict:
    """``tdbs ARGS`` in a fresh interpreter: its wall time [s], exit code and peak RSS."""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", RUNNER, *args], cwd=cwd, capture_output=True,
                          text=True)
    wall = time.perf_counter() - t0
    memory = {}
    for line in proc.stderr.splitlines():
        if line.startswith("@memory "):
            memory = json.loads(line.removeprefix("@memory "))
    if proc.returncode != 0:
        print(proc.stdout[-2000:], proc.stderr[-2000:], file=sys.stderr)
    return {"command_s": wall, "exit": proc.returncode,
            "parent_peak_mib": memory.get("parent_kib", 0) / 1024,
            "workers_peak_mib": memory.get("workers_kib", 0) / 1024}


def montecarlo(samples: int, jobs: int, duration: float | None, scratch: Path) -> dict:
    out = scratch / f"mc{samples}"
    extra = [] if duration is None else ["--set", f"simulation.duration={duration}"]
    figures = run_command(["montecarlo", str(REPO / "configs" / "elbow_montecarlo.yaml"),
                           "--samples", str(samples), "--jobs", str(jobs), "--seed", "0",
                           "--out", str(out), "--force", *extra], scratch)
    meta = json.loads((out / "montecarlo.json").read_text())
    timing = meta["timing"]
    figures.update(samples=samples, jobs=jobs, running_s=timing["wall_s"],
                   loops_s=timing["loops_s"],
                   wall_per_loop=timing["wall_s"] * jobs / timing["loops_s"],
                   command_per_loop=figures["command_s"] * jobs / timing["loops_s"],
                   statuses=meta["statistics"]["statuses"])
    shutil.rmtree(out, ignore_errors=True)
    return figures


def schedule_floor(loops: list[float], generations: list[int], jobs: int) -> float:
    """The wall time of the trials if they cost nothing beyond their loops: each generation's
    trials sent in order to the worker free first, the next generation after the last."""
    total = 0.0
    for start, stop in zip(generations, generations[1:], strict=False):
        free = [0.0] * jobs
        for loop in loops[start:stop]:
            free[free.index(min(free))] += loop
        total += max(free)
    return total


def tune(trials: int, jobs: int, duration: float | None, scratch: Path) -> dict:
    out = scratch / "tune"
    extra = [] if duration is None else ["--set", f"simulation.duration={duration}"]
    figures = run_command(["tune", "elbow", "--trials", str(trials), "--jobs", str(jobs),
                           "--out", str(out), *extra], scratch)   # a new folder: no --force
    report = json.loads((out / "tune.json").read_text())
    timing = report.get("timing")       # None: a tdbs before tune.json said what it cost
    rows = {}
    for line in (out / "cases.jsonl").read_text().splitlines():
        row = json.loads(line)
        rows[row["case"]] = row
    loops = [rows.get(f"trial_{i:05d}", {}).get("wall_time_s") or 0.0
             for i in range(len(report["trials"]))]
    size = 15                                  # tdbs.tune: POPSIZE × the 3 gains
    bounds = [0, *range(1 + size, len(loops) + 1, size)]   # trial 0 runs with the first
    if timing is None:                  # trial 0 ran alone before the first generation
        bounds = [0, *range(1, len(loops) + 1, size)]
    floor = schedule_floor(loops, bounds, jobs)
    running = figures["command_s"] if timing is None else timing["trials_s"]
    total = sum(loops)
    figures.update(trials=len(report["trials"]), jobs=jobs,
                   running_s=None if timing is None else running, loops_s=total,
                   schedule_floor_s=floor, wall_per_loop=running * jobs / total,
                   command_per_loop=figures["command_s"] * jobs / total,
                   floor_per_loop=floor * jobs / total, wall_per_floor=running / floor)
    shutil.rmtree(out, ignore_errors=True)
    return figures


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, nargs="+", default=[1000, 10000])
    p.add_argument("--trials", type=int, default=90)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--no-tune", action="store_true", help="the Monte Carlo only")
    p.add_argument("--tune-only", action="store_true", help="the tuning only")
    p.add_argument("--name", default="studies", help="results file stem")
    p.add_argument("--quick", action="store_true", help="tiny sizes, for the smoke test")
    p.add_argument("--out", type=Path, help="results folder (default benchmarks/results)")
    args = p.parse_args(argv)
    samples, trials, duration = ((8, 24), 30, 0.3) if args.quick else (
        args.samples, args.trials, None)
    os.environ.pop("TDBS_SCHEDULER", None)
    info = machine()
    print_machine(info)
    print(f"compiled backend: {'built' if info['kernel'] else 'not built (the Python loop)'}"
          f"; {args.jobs} local worker processes\n")
    results = {"benchmark": "studies: cost per case beyond its loop, memory", "machine": info,
               "duration_s": duration or 10.0, "montecarlo": [], "tune": None}
    scratch = Path(tempfile.mkdtemp(prefix="tdbs-bench-studies-"))
    try:
        print(f"tdbs montecarlo configs/elbow_montecarlo.yaml --jobs {args.jobs} "
              f"({duration or 10.0:g} s samples)")
        print(f"  {'samples':>8} {'command':>9} {'running':>9} {'loops':>9} "
              f"{'wall x workers / loops':>23} {'parent peak':>12} {'workers peak':>13}")
        for n in () if args.tune_only else samples:
            r = montecarlo(n, args.jobs, duration, scratch)
            results["montecarlo"].append(r)
            print(f"  {n:>8} {r['command_s']:>8.1f}s {r['running_s']:>8.1f}s "
                  f"{r['loops_s']:>8.1f}s {r['wall_per_loop']:>23.3f} "
                  f"{r['parent_peak_mib']:>9.1f} MiB {r['workers_peak_mib']:>10.1f} MiB"
                  + ("" if r["exit"] == 0 else f"  exit {r['exit']}"))
        mc = results["montecarlo"]
        if len(mc) >= 2:
            first, last = mc[0], mc[-1]
            growth = ((last["parent_peak_mib"] - first["parent_peak_mib"]) * 2**20
                      / (last["samples"] - first["samples"]))
            results["parent_growth_bytes_per_sample"] = growth
            print(f"  the parent's peak grows by {growth:.0f} B a sample from "
                  f"{first['samples']} to {last['samples']} samples")
        if not args.no_tune:
            r = tune(trials, args.jobs, duration, scratch)
            results["tune"] = r
            running = ("not recorded (the command's time counts)" if r["running_s"] is None
                       else f"{r['running_s']:.1f} s running them")
            print(f"\ntdbs tune elbow --trials {trials} --jobs {args.jobs}: {r['trials']} "
                  f"trials in {r['command_s']:.1f} s (command), {running}, loops "
                  f"{r['loops_s']:.1f} s")
            print(f"  wall x workers / loops {r['wall_per_loop']:.3f} (the command's "
                  f"{r['command_per_loop']:.3f}); the schedule floor (generations ending "
                  f"together) {r['floor_per_loop']:.3f}; wall / floor {r['wall_per_floor']:.3f}")
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    write_results(args.name, results, args.out)
    failed = any(r["exit"] not in (0, 12) for r in results["montecarlo"]) or (
        results["tune"] is not None and results["tune"]["exit"] != 0)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
