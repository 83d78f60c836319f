"""How each sensor loss degrades tracking, and what the low-pass filter on q̈ buys back.

Runs laws (34) and (36) on the paper's Simulation 1 (configs/elbow.yaml and
configs/elbow_transpose.yaml: links estimated at 0.9, 10 s at 1 kHz) with one sensor setting
at a time (the ``sensors`` and ``controller.tde_filter`` config keys) and prints the
table of docs/sensors.md. Every run is seeded (sensors.seed = 0).

    python docs/examples/sensor_study.py [--duration 10] [--jobs 2] [--seeds 1]
"""

from __future__ import annotations

import argparse
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

CONFIGS = Path(__file__).resolve().parents[2] / "configs"

ENCODER = [("sensors.encoder", {"counts_per_rev": 4096}),
           ("sensors.joint_velocity", "difference")]


def _filter(cutoff, order=1, input="estimate"):
    return [("controller.tde_filter", {"cutoff": cutoff, "order": order, "input": input})]


#: label → config overrides
CASES = {
    "exact sensors (the paper)": [],
    "encoder 4096 counts/rev on the motor, exact q̇": ENCODER[:1],
    "encoder, q̇ by differences": ENCODER,
    "… + filter on ĥ, 1st order 200 Hz": ENCODER + _filter(200),
    "… + filter on ĥ, 1st order 100 Hz": ENCODER + _filter(100),
    "… + filter on ĥ, 1st order 50 Hz": ENCODER + _filter(50),
    "… + filter on ĥ, 1st order 20 Hz": ENCODER + _filter(20),
    "… + filter on ĥ, 2nd order 100 Hz": ENCODER + _filter(100, 2),
    "… + filter on q̈ only, 1st order 100 Hz": ENCODER + _filter(100, 1, "acceleration"),
    "… + filter on q̈ only, 1st order 50 Hz": ENCODER + _filter(50, 1, "acceleration"),
    "… + filter on q̈ only, 1st order 20 Hz": ENCODER + _filter(20, 1, "acceleration"),
    "… + filter on q̈ only, 2nd order 100 Hz": ENCODER + _filter(100, 2, "acceleration"),
    "vision noise 0.1 mm, sensor Ẋ noise 10 mm/s": [
        ("sensors.vision", {"noise": 1e-4, "velocity_noise": 0.01})],
    "vision noise 0.1 mm, Ẋ by frame differences": [
        ("sensors.vision", {"noise": 1e-4, "velocity": "difference"})],
    "vision at 100 Hz": [("sensors.vision", {"rate": 100})],
    "vision latency 10 ms": [("sensors.vision", {"latency": 0.01})],
    "vision at 100 Hz, latency 10 ms": [("sensors.vision", {"rate": 100, "latency": 0.01})],
    "all: encoder, q̇ by differences, vision 0.1 mm at 250 Hz, 4 ms, Ẋ by differences": (
        ENCODER + [("sensors.vision", {"noise": 1e-4, "rate": 250, "latency": 0.004,
                                       "velocity": "difference"})]),
}
CASES["all + filter on ĥ, 1st order 100 Hz"] = CASES[list(CASES)[-1]] + _filter(100)

LAWS = {"law (34)": CONFIGS / "elbow.yaml", "law (36)": CONFIGS / "elbow_transpose.yaml"}


def run_case(job):
    from tdbs import build, load_config

    config, overrides, duration, seed = job
    overrides = [*overrides, ("simulation.duration", duration), ("sensors.seed", seed)]
    s = build(load_config(config, overrides)).simulate().summary
    return {k: s.get(k) for k in ("status", "max_error_m", "max_error_after_transient_m",
                                  "rms_error_m", "max_abs_u_V", "saturation_fraction")}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=10.0, help="simulated time [s]")
    p.add_argument("--jobs", type=int, default=os.cpu_count())
    p.add_argument("--seeds", type=int, default=1, help="noise seeds per case (0, 1, ...); "
                   "the table gives the worst of them")
    args = p.parse_args(argv)
    jobs = [(config, overrides, args.duration, seed)
            for config in LAWS.values() for overrides in CASES.values()
            for seed in range(args.seeds)]
    with ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(run_case, jobs))
    print(f"{args.duration:g} s per run; errors in mm, the worst of {args.seeds} seed(s)\n")
    print("| sensors | law | status | max error | after 1 s | rms | max abs u [V] | "
          "saturated |")
    print("| --- | --- | --- | ---: | ---: | ---: | --- | ---: |")
    it = iter(results)
    for law in LAWS:
        for label in CASES:
            rows = [next(it) for _ in range(args.seeds)]

            def worst(key, rows=rows):
                return max(r[key] or 0.0 for r in rows)
            status = ", ".join(sorted({r["status"] for r in rows}))
            u = np.max([r["max_abs_u_V"] for r in rows], axis=0)
            print(f"| {label} | {law} | {status} | {worst('max_error_m') * 1e3:.3f} | "
                  f"{worst('max_error_after_transient_m') * 1e3:.3f} | "
                  f"{worst('rms_error_m') * 1e3:.3f} | "
                  f"{', '.join(f'{v:.0f}' for v in u)} | "
                  f"{100 * worst('saturation_fraction'):.1f} % |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
