"""Sweep throughput: ``tdbs sweep`` of 8 cases on 1 process versus 2, and the parallel
efficiency T₁ / (2 T₂).

The cases are ``configs/elbow.yaml`` over 8 values of ρ (10 s each at 1 kHz, with their plots
and the sweep table), timed from outside as a user runs them. An ideal 2-core machine gives
100 %; start-up, the pool and the final table and overlay are the serial part. Each is run
``--repeats`` times, alternating, and the fastest counts (other processes on the machine
only ever slow a run down).

The elbow's URDF check is remembered from an earlier load (as after a user's first run on an
unchanged URDF; tdbs.model.loading.check_urdf); ``--cold`` runs every sweep without that
cache (``TDBS_NO_CACHE=1``), as the first run on a new or changed URDF.

    python benchmarks/bench_sweep.py [--cases 8] [--cold] [--quick] [--out DIR]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import REPO, machine, print_machine, write_results  # noqa: E402
from bench_simulation import tdbs_command  # noqa: E402


def time_sweep(cases: int, jobs: int, extra=(), env=None) -> float:
    out = Path(tempfile.mkdtemp(prefix="tdbs-bench-sweep-"))
    values = ",".join(f"{2.0 + i:g}" for i in range(cases))
    try:
        t0 = time.perf_counter()
        subprocess.run([*tdbs_command(), "sweep", str(REPO / "configs" / "elbow.yaml"),
                        "--set", f"controller.rho={values}", *extra, "--out", str(out / "s"),
                        "--jobs", str(jobs), "--force"], check=True, capture_output=True,
                       cwd=out, env=env)
        return time.perf_counter() - t0
    finally:
        shutil.rmtree(out, ignore_errors=True)


SPIN = ("import time\nt = time.perf_counter()\nx = 0\nfor i in range(N): x += i\n"
        "print(time.perf_counter() - t)")


def machine_speedup(jobs: int, loops: int = 10_000_000) -> float:
    """What the machine gives right now: the speed-up of ``jobs`` pure-Python spin loops run
    at once over one alone (``jobs`` on an idle machine; less when other processes run)."""
    code = SPIN.replace("N", str(loops))

    def spin(count):
        procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                                  text=True) for _ in range(count)]
        return max(float(p.communicate()[0]) for p in procs)

    return jobs * spin(1) / spin(jobs)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", type=int, default=8)
    p.add_argument("--jobs", type=int, default=2, help="processes of the parallel run")
    p.add_argument("--repeats", type=int, default=5,
                   help="alternating runs of each; the fastest of each counts")
    p.add_argument("--cold", action="store_true",
                   help="without the cache of URDF checks (as the first run on a new URDF)")
    p.add_argument("--quick", action="store_true", help="tiny sizes, for the smoke test")
    p.add_argument("--out", type=Path, help="results folder (default benchmarks/results)")
    p.add_argument("--name", default="sweep", help="results file stem")
    args = p.parse_args(argv)
    cases = 2 if args.quick else args.cases
    extra = ("--set", "simulation.duration=0.2") if args.quick else ()

    info = machine()
    print_machine(info)
    print(f"tdbs sweep of {cases} cases of configs/elbow.yaml, 1 process vs {args.jobs}; "
          f"against ideal scaling (efficiency T1 / ({args.jobs} T{args.jobs}))\n")
    repeats = 1 if args.quick else args.repeats
    available = machine_speedup(args.jobs, 1_000_000 if args.quick else 10_000_000)
    print(f"  the machine now: {args.jobs} spin loops at once run {available:.2f}× one alone "
          f"(ideal {args.jobs})")
    env = dict(os.environ)
    if args.cold:
        env["TDBS_NO_CACHE"] = "1"
    else:  # the check remembered, as after an earlier run on this URDF
        env.pop("TDBS_NO_CACHE", None)
        subprocess.run([sys.executable, "-c", "from tdbs.model import load_robot; "
                        f"load_robot({str(REPO / 'robots' / 'elbow')!r})"], check=True, env=env)
    print(f"  URDF check: {'run in every case (--cold)' if args.cold else 'remembered'}")
    runs = {1: [], args.jobs: []}
    for _ in range(repeats):  # alternating, so that a burst of other load hits both alike
        for jobs in runs:
            runs[jobs].append(time_sweep(cases, jobs, extra, env))
    load_after = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    t1, tj = min(runs[1]), min(runs[args.jobs])
    print(f"  --jobs 1: {t1:.2f} s (runs: {', '.join(f'{t:.2f}' for t in runs[1])})")
    print(f"  --jobs {args.jobs}: {tj:.2f} s (runs: "
          f"{', '.join(f'{t:.2f}' for t in runs[args.jobs])})")
    efficiency = t1 / (args.jobs * tj)
    print(f"  speed-up {t1 / tj:.2f}, parallel efficiency {100 * efficiency:.0f} %"
          + (f" (load average at the end {load_after:.2f})" if load_after is not None else ""))
    write_results(args.name, {"benchmark": "sweep parallel efficiency", "machine": info,
                              "cases": cases, "jobs": args.jobs, "wall_s_1": t1,
                              f"wall_s_{args.jobs}": tj, "runs_s": {str(k): v for k, v in
                                                                   runs.items()},
                              "speedup": t1 / tj, "machine_speedup": available,
                              "urdf_check_cached": not args.cold,
                              "load_average_1min_after": load_after,
                              "parallel_efficiency": efficiency}, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
