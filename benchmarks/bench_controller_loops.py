"""Each controller's cost per period in a whole run, Python against compiled: the elbow
config (configs/elbow.yaml, the paper's Simulation 1) with each ``controller.type`` at its
default gains, 10 s at 1 kHz, on each backend (Python alone where the compiled one is not
built).

A period's cost is the loop's wall time (the simulator's own ``summary["wall_time_s"]``:
controller, sensors, log and RK4, not the build) over the periods run, and its CPU time
(``time.process_time`` around the loop, steadier on a shared machine); the median of
``--repeats`` runs. ``summary["backend"]`` says which controller step and loop ran.

    python benchmarks/bench_controller_loops.py [--duration 10] [--repeats 3] [--quick]
        [--controllers joint_pid adaptive ...] [--out DIR]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import REPO, machine, print_machine, write_results  # noqa: E402


def time_controller(kind: str, backend: str, duration: float, repeats: int) -> dict:
    from tdbs import build, load_config

    config = load_config(REPO / "configs" / "elbow.yaml", [
        ("simulation.duration", duration), ("controller", {"type": kind})])
    walls, cpus, summary = [], [], {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # the backends' notices: the row says
        experiment = build(config, backend=backend)
        for _ in range(repeats):
            t0 = time.process_time()
            result = experiment.simulate()
            cpus.append(time.process_time() - t0)
            summary = result.summary
            walls.append(summary["wall_time_s"])
    periods = len(result.arrays["u"])
    return {"controller": kind, "backend": backend, "ran": summary["backend"],
            "status": result.status, "periods": periods,
            "wall_us_per_period": 1e6 * statistics.median(walls) / periods,
            "cpu_us_per_period": 1e6 * statistics.median(cpus) / periods}


def main(argv=None) -> None:
    from tdbs.controller_config import CONTROLLER_TYPES

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--duration", type=float, default=10.0, help="simulated time a run [s]")
    p.add_argument("--repeats", type=int, default=3, help="runs a case (the median counts)")
    p.add_argument("--controllers", nargs="*", default=list(CONTROLLER_TYPES))
    p.add_argument("--quick", action="store_true", help="tiny sizes, for the smoke test")
    p.add_argument("--out", type=Path, help="results folder (default benchmarks/results)")
    args = p.parse_args(argv)
    if args.quick:
        args.duration, args.repeats = 0.05, 1
    from tdbs import kernel

    info = machine()
    print_machine(info)
    backends = ("python", "compiled") if kernel.available() else ("python",)
    if len(backends) == 1:
        print(f"  the compiled backend: {kernel.status()}; Python only")
    rows = []
    for kind in args.controllers:
        for backend in backends:
            row = time_controller(kind, backend, args.duration, args.repeats)
            rows.append(row)
            print(f"  {kind:<22} {backend:<8} (ran: controller {row['ran']['controller']}, "
                  f"loop {row['ran'].get('loop')}) {row['wall_us_per_period']:8.1f} µs "
                  f"wall, {row['cpu_us_per_period']:8.1f} µs CPU a period, {row['status']}")
    write_results("controller_loops", {"machine": info, "config": "configs/elbow.yaml",
                                       "duration_s": args.duration, "repeats": args.repeats,
                                       "cases": rows}, args.out)


if __name__ == "__main__":
    main()
