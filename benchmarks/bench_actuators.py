"""The cost per period of issue 31's actuator models: Simulation 1 (configs/elbow.yaml, law 34)
with each drive beyond Eq. (46), all in Python (``backend="python"``) and as ``auto`` runs it
(the controller, the plant and, where it carries the model, the whole loop compiled).

Each run is ``--duration`` s of simulated time at 1 kHz; the wall time is the simulator's own
``summary["wall_time_s"]``, the CPU time the process's over ``simulate()`` (steadier on a
shared machine); the median of ``--repeats``. A stiff gear costs RK4 sub-steps (the spring's
ω h ≤ 0.2 per sub-step, tdbs/sim/actuated.py), printed beside it.

    python benchmarks/bench_actuators.py [--repeats 3] [--duration 1] [--out DIR] [--quick]
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import REPO, machine, per_period, print_machine, write_results  # noqa: E402

GEAR = "plant.actuators.all."
#: (drive, the actuator keys of every joint [SI]): docs/models.md gives each key
CASES = [
    ("the paper's drive", {}),
    ("L/R = 1 ms", {"inductance": 1e-3}),
    ("current limit 200 A", {"current_limit": 200.0}),
    ("PWM 12 bits", {"pwm_bits": 12}),
    ("delay 1 period", {"delay": 1}),
    ("k = 1e5 N·m/rad", {"stiffness": 1e5, "spring_damping": 10.0}),
    ("k = 1e5, L/R = 1 ms", {"stiffness": 1e5, "spring_damping": 10.0, "inductance": 1e-3}),
    ("k = 1e7 N·m/rad", {"stiffness": 1e7, "spring_damping": 100.0}),
    ("k = 3e7, backlash 2e-5 rad", {"stiffness": 3e7, "spring_damping": 100.0,
                                    "backlash": 2e-5}),
]


def time_case(keys: dict, backend: str, duration: float, repeats: int) -> dict:
    from tdbs import build, load_config
    from tdbs.config import parse_overrides
    from tdbs.errors import BackendNotice

    sets = [f"{GEAR}{k}={v}" for k, v in keys.items()] + [f"simulation.duration={duration}"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BackendNotice)
        experiment = build(load_config(REPO / "configs" / "elbow.yaml", parse_overrides(sets)),
                           backend=backend)
        walls, cpus = [], []
        for _ in range(repeats):
            cpu = time.process_time()
            result = experiment.simulate()
            cpus.append(time.process_time() - cpu)
            walls.append(result.summary["wall_time_s"])
    summary = result.summary
    steps = summary["steps"]
    rk4 = experiment.plant
    substeps = None
    if "rotor_q" in result.arrays:                    # the sub-steps at the start
        from tdbs.sim.plant import Plant

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BackendNotice)
            plant = Plant(rk4, experiment.config.simulation.step, backend="python")
        plant.reset(0.0, result.arrays["q"][0], result.arrays["dq"][0])
        substeps = plant.rk4_backend.substeps(experiment.config.simulation.step)
    return {"backend": dict(summary["backend"]), "status": summary["status"], "steps": steps,
            "substeps": substeps, "max_error_m": summary["max_error_m"],
            **per_period(walls, cpus, steps)}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--duration", type=float, default=1.0)
    p.add_argument("--out", type=Path, help="where to write the results JSON")
    p.add_argument("--quick", action="store_true", help="20 ms runs, once (the smoke test)")
    args = p.parse_args(argv)
    if args.quick:
        args.duration, args.repeats = 0.02, 1
    info = machine()
    print_machine(info)
    rows = []
    for name, keys in CASES:
        for backend in ("python", "auto"):
            row = {"drive": name, "keys": keys, "asked": backend,
                   **time_case(keys, backend, args.duration, args.repeats)}
            rows.append(row)
            b = row["backend"]
            sub = "" if row["substeps"] is None else f", {row['substeps']} sub-steps"
            print(f"  {name:<28} {backend:<6} (controller {b['controller']}, plant "
                  f"{b['plant']}, loop {b['loop']}): {row['us_per_period_wall']:8.1f} µs a "
                  f"period (wall), {row['us_per_period_cpu']:8.1f} (CPU){sub}, "
                  f"{row['max_error_m'] * 1e3:.3f} mm, {row['status']}")
    write_results("actuators", {"machine": info, "duration_s": args.duration,
                                "repeats": args.repeats, "cases": rows}, args.out)


if __name__ == "__main__":
    main()
