"""The cost per period of the runs the compiled loop gained in issue 32 (the sensors, a pose
task, a payload picked up), on the Python loop (the controller step and the RK4 plant
compiled, the loop's capability taken out of ``tdbs.kernel.FEATURES``) and on the compiled
loop: suites/beyond.yaml's ``sensors``, ``pose`` and ``payload_pickup`` scenarios with law 34.

Each run is 10 s of simulated time at 1 kHz; the wall time is the simulator's own
``summary["wall_time_s"]``, the CPU time the process's over ``simulate()`` (steadier on a
shared machine); the median of ``--repeats``.

    python benchmarks/bench_compiled_loop.py [--repeats 3] [--duration 10] [--out DIR]
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, per_period, print_machine, write_results  # noqa: E402

PICKUP = [("payload.mass", 2.0), ("payload.pickup_time", 5.0)]     # [kg], [s]
#: (scenario, config, overrides, the FEATURES entries taken out, the loop that then runs):
#: each scenario on the Python loop (the step and plant compiled), on the compiled loop, and
#: the pick-up as it ran before issue 32 (the Python RK4 too)
CASES = [
    ("sensors", "elbow_sensors", [], ("loop sensors",), "python"),
    ("sensors", "elbow_sensors", [], (), "compiled"),
    ("pose (UR5)", "ur5", [], ("loop task kinds",), "python"),
    ("pose (UR5)", "ur5", [], (), "compiled"),
    ("payload_pickup", "elbow", PICKUP, ("loop plant changes", "plant changes"), "python"),
    ("payload_pickup", "elbow", PICKUP, ("loop plant changes",), "python"),
    ("payload_pickup", "elbow", PICKUP, (), "compiled"),
]


def time_case(config: str, overrides, without, loop: str, duration: float,
              repeats: int) -> dict:
    from tdbs import build, kernel, load_config
    from tdbs.errors import BackendNotice

    features = dict(kernel.FEATURES)
    for capability in without:
        kernel.FEATURES[capability] = ()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BackendNotice)
            experiment = build(load_config(config, [*overrides,
                                                    ("simulation.duration", duration)]),
                               backend="auto")
            walls, cpus = [], []
            for _ in range(repeats):
                cpu = time.process_time()
                summary = experiment.simulate().summary
                cpus.append(time.process_time() - cpu)
                walls.append(summary["wall_time_s"])
    finally:
        kernel.FEATURES.clear()
        kernel.FEATURES.update(features)
    assert summary["backend"]["loop"] == loop, summary["backend"]
    steps = summary["steps"]
    return {"loop": loop, "plant": summary["backend"]["plant"], "without": list(without),
            "status": summary["status"], "steps": steps,
            **per_period(walls, cpus, steps)}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--duration", type=float, default=10.0)
    p.add_argument("--out", type=Path, help="where to write the results JSON")
    args = p.parse_args(argv)
    from tdbs import kernel

    if not kernel.available():
        raise SystemExit("the compiled backend is not built: 'tdbs kernel build'")
    info = machine()
    print_machine(info)
    rows = []
    for name, config, overrides, without, loop in CASES:
        row = {"scenario": name, **time_case(config, overrides, without, loop, args.duration,
                                             args.repeats)}
        rows.append(row)
        print(f"  {name:<16} loop {loop:<9} plant {row['plant']:<9} "
              f"{row['us_per_period_wall']:7.1f} µs a period (wall), "
              f"{row['us_per_period_cpu']:7.1f} (CPU), {row['status']}")
    write_results("compiled_loop", {"machine": info, "duration_s": args.duration,
                                    "repeats": args.repeats, "cases": rows}, args.out)


if __name__ == "__main__":
    main()
