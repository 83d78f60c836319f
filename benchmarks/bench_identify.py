"""Identification speed: ``tdbs identify`` of 20 s at 1 kHz of the Panda (target: ≤ 30 s on 2
cores, issue 21), and its figures against the truth.

The log is a simulated excitation run (``tdbs excite``'s design, the encoders of
``configs/elbow_sensors.yaml``) from the Panda's nominal folder with every inertia 30 % off
and no friction (the helpers of tests/identify_helpers.py); it is made first and not timed.
What is timed is :func:`tdbs.identify.identify` on it: reading, filtering, the regressor, the
fit and its physically consistent step, the held-out prediction (wall and CPU time of the
process). The machine, its core count and its load average are printed with it.

    python benchmarks/bench_identify.py [--robot panda] [--duration 20] [--repeats 1]
                                        [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import REPO, machine, print_machine, write_results  # noqa: E402

sys.path.insert(0, str(REPO / "tests"))
from identify_helpers import excitation_run, kinv_d_error, nominal_folder  # noqa: E402

TARGET_S = 30.0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", default="panda")
    p.add_argument("--duration", type=float, default=20.0, help="the log's length [s]")
    p.add_argument("--repeats", type=int, default=1)
    p.add_argument("--quick", action="store_true", help="the elbow, 6 s (the smoke test)")
    p.add_argument("--out", type=Path)
    args = p.parse_args(argv)
    robot, duration = ("elbow", 6.0) if args.quick else (args.robot, args.duration)
    import numpy as np

    import tdbs
    from tdbs.identify import identify

    info = machine()
    print_machine(info)
    with tempfile.TemporaryDirectory(prefix="bench-identify-") as folder:
        folder = Path(folder)
        nominal = nominal_folder(robot, folder / "nominal")
        t0 = time.perf_counter()
        run = excitation_run(robot, folder, duration, candidates=4)
        made_s = time.perf_counter() - t0
        walls, cpus = [], []
        for _ in range(args.repeats):
            wall, cpu = time.perf_counter(), time.process_time()
            result = identify([run], nominal)
            walls.append(time.perf_counter() - wall)
            cpus.append(time.process_time() - cpu)
        true = tdbs.load_robot(robot)
        figures = {
            "nrmse_voltage_max": float(result.nrmse_voltage.max()),
            "nrmse_acceleration_max": float(result.nrmse_acceleration.max()),
            "kinv_d_error": kinv_d_error(true, result.robot),
            "viscous_error_max": float(np.max(np.abs(result.robot.drives.damping
                                                     / true.drives.damping - 1))),
            "static_error_max": float(np.max(np.abs(result.robot.drives.Fs / true.drives.Fs
                                                    - 1))),
        }
    wall, cpu = statistics.median(walls), statistics.median(cpus)
    print(f"{robot}: {duration:g} s at 1 kHz ({result.fit.rows} samples after thinning, "
          f"{result.fit.layout.size} parameters); the log made in {made_s:.1f} s (not timed)")
    print(f"identify: {wall:.2f} s wall, {cpu:.2f} s CPU (median of {args.repeats}); target "
          f"≤ {TARGET_S:g} s on 2 cores" + ("" if args.quick else
                                           f": {'met' if wall <= TARGET_S else 'missed'}"))
    print("figures: held-out NRMSE u ≤ {nrmse_voltage_max:.2%}, q̈ ≤ "
          "{nrmse_acceleration_max:.2%}; K̂⁻¹D̂ {kinv_d_error:.2%}; B_v within "
          "{viscous_error_max:.2%}, F_s within {static_error_max:.2%}".format(**figures))
    write_results("identify", {"machine": info, "robot": robot, "duration_s": duration,
                               "wall_s": wall, "wall_s_all": walls, "cpu_s": cpu,
                               "cpu_s_all": cpus, "log_made_s": made_s, "target_s": TARGET_S,
                               "figures": figures}, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
