"""Monte Carlo throughput: 1 process versus 2, locally and on a Dask LocalCluster, and the
parallel efficiency T₁ / (2 T₂) of each engine.

The samples are those of ``configs/elbow_montecarlo.yaml`` (10 s each at 1 kHz, per-sample
plots off, the table and its two plots at the end). A Dask cluster is started before the
clock runs, as a user's cluster already runs when ``--scheduler`` names it.

    python benchmarks/bench_montecarlo.py [--samples 32] [--duration 10] [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import REPO, machine, print_machine, write_results  # noqa: E402

CONFIG = REPO / "configs" / "elbow_montecarlo.yaml"


def _time(samples, duration, **kw) -> tuple[float, str]:
    from tdbs.montecarlo import run_montecarlo

    out = Path(tempfile.mkdtemp(prefix="tdbs-bench-mc-"))
    try:
        t0 = time.perf_counter()
        report = run_montecarlo(CONFIG, out, samples=samples, seed=0,
                                fixed=[("simulation.duration", duration)], force=True, **kw)
        wall = time.perf_counter() - t0
        if kw.get("jobs") == 1:   # one process: the wall time per sample against its loop's
            import json

            timing = json.loads((out / "montecarlo.json").read_text())["timing"]
            _OVERHEAD["wall_per_loop"] = timing["wall_s"] / timing["loops_s"]
            _OVERHEAD["loop_s_per_sample"] = timing["loops_s"] / samples
        return wall, (out / "montecarlo.csv").read_text() if report else ""
    finally:
        shutil.rmtree(out, ignore_errors=True)


#: one process's wall time per sample over its closed loop's (1.0: no overhead at all)
_OVERHEAD: dict = {}


def _dask(samples, duration, workers) -> tuple[float, str]:
    from distributed import LocalCluster

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      host="127.0.0.1", dashboard_address=None) as cluster:
        return _time(samples, duration, scheduler=cluster.scheduler_address)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=32)
    p.add_argument("--duration", type=float, default=10.0, help="simulated time per sample")
    p.add_argument("--quick", action="store_true", help="tiny sizes, for the smoke test")
    p.add_argument("--out", type=Path, help="results folder (default benchmarks/results)")
    p.add_argument("--name", default="montecarlo", help="results file stem")
    args = p.parse_args(argv)
    samples, duration = (4, 0.2) if args.quick else (args.samples, args.duration)
    os.environ.pop("TDBS_SCHEDULER", None)
    info = machine()
    print_machine(info)
    print(f"Monte Carlo of {samples} samples x {duration:g} s of configs/elbow_montecarlo.yaml, "
          "1 process vs 2, local and on a Dask LocalCluster\n")
    figures = {"benchmark": "montecarlo parallel efficiency", "machine": info,
               "samples": samples, "duration_s": duration, "wall_s": {}}
    tables = {}
    runs = (("local, 1 process", lambda: _time(samples, duration, jobs=1)),
            ("local, 2 processes", lambda: _time(samples, duration, jobs=2)),
            ("dask, 1 worker", lambda: _dask(samples, duration, 1)),
            ("dask, 2 workers", lambda: _dask(samples, duration, 2)))
    for label, run in runs:
        wall, tables[label] = run()
        figures["wall_s"][label] = wall
        print(f"  {label:<20} {wall:8.2f} s")
    for engine in ("local", "dask"):
        one, two = [v for k, v in figures["wall_s"].items() if k.startswith(engine)]
        figures[f"{engine}_parallel_efficiency"] = one / (2 * two)
        print(f"  {engine}: speed-up {one / two:.2f}, parallel efficiency "
              f"{100 * one / (2 * two):.0f} %")
    figures.update(_OVERHEAD)
    if _OVERHEAD:
        print(f"  one process: {_OVERHEAD['loop_s_per_sample']:.3f} s of closed loop a sample, "
              f"wall time {_OVERHEAD['wall_per_loop']:.3f} x that")
    figures["same_table"] = len(set(tables.values())) == 1
    print(f"  the four tables are {'identical' if figures['same_table'] else 'NOT identical'}")
    write_results(args.name, figures, args.out)
    return 0 if figures["same_table"] else 1


if __name__ == "__main__":
    sys.exit(main())
