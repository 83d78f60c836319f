"""README's test command, run K times in a row with a process burning each core.

The suite must pass on a busy machine (issue 29): this runs ``python -m pytest`` (README's
command, every core through pytest-xdist) in a checkout, ``--runs`` times in a row, while one
process per core spins at 100 % of it for the whole run, and reports each run's exit code,
counts, wall time and load. It stops at the first run that fails and prints its last lines.

    python benchmarks/bench_loaded_tests.py --runs 10            # the claim of README
    python benchmarks/bench_loaded_tests.py --checkout CLONE     # a clean clone's tests

Run it in the environment README's install makes (``pip install ".[test]"``). ``--quick``
runs one test file once, for the smoke test. Wall times say how busy the machine was; they
are not a limit (README's 3-minute budget is for the idle machine).
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import REPO, machine, print_machine, write_results  # noqa: E402


def _burn() -> None:
    signal.signal(signal.SIGTERM, lambda *_: os._exit(0))
    while True:
        pass


def _counts(text: str) -> dict:
    """pytest's closing line, e.g. '1309 passed, 139 skipped in 431.2s', as numbers."""
    counts = {key: int(n) for n, key in re.findall(
        r"(\d+) (passed|failed|skipped|errors?|xfailed|xpassed|deselected)", text)}
    return counts


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--runs", type=int, default=10, help="runs in a row (default 10)")
    parser.add_argument("--burners", type=int, default=os.cpu_count() or 2,
                        help="processes spinning beside the tests (default: one per core)")
    parser.add_argument("--checkout", type=Path, default=REPO,
                        help="the checkout whose tests run (default: this one)")
    parser.add_argument("--tests", nargs="*", default=[],
                        help="pytest arguments after 'python -m pytest' (default: none, "
                             "README's command as it is)")
    parser.add_argument("--quick", action="store_true", help="one test file, once")
    parser.add_argument("--out", type=Path, default=None, help="folder of the results JSON")
    args = parser.parse_args(argv)
    if args.quick:
        args.runs, args.tests = 1, args.tests or ["-q", "tests/test_plots.py"]

    info = machine()
    print_machine(info)
    command = [sys.executable, "-m", "pytest", *args.tests]
    print(f"command: {' '.join(['python', '-m', 'pytest', *args.tests])} in {args.checkout}, "
          f"{args.runs} run(s) in a row, {args.burners} process(es) burning a core each")
    runs = []
    for k in range(1, args.runs + 1):
        burners = [multiprocessing.Process(target=_burn, daemon=True)
                   for _ in range(args.burners)]
        for b in burners:
            b.start()
        try:
            start = time.perf_counter()
            proc = subprocess.run(command, cwd=args.checkout, capture_output=True, text=True)
            wall = time.perf_counter() - start
            load = os.getloadavg()[0]
        finally:
            for b in burners:
                b.terminate()
                b.join()
        last = proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else ""
        run = {"run": k, "exit_code": proc.returncode, "wall_s": round(wall, 1),
               "load_average_1min_at_end": round(load, 2), **_counts(last), "summary": last}
        runs.append(run)
        print(f"run {k}: exit {proc.returncode}, {last.strip('= ')} (wall {wall:.0f} s, "
              f"load {load:.1f})", flush=True)
        if proc.returncode != 0:
            lines = (proc.stdout + proc.stderr).strip().splitlines()
            # the failures' own section (pytest's '= FAILURES =') first, else the last lines
            first = next((i for i, line in enumerate(lines) if " FAILURES " in line), None)
            shown = lines[first:first + 120] if first is not None else lines[-40:]
            failed = [line for line in lines if line.startswith(("FAILED", "ERROR"))]
            print(f"run {k} failed:\n" + "\n".join(shown + failed))
            break
    passed = sum(r["exit_code"] == 0 for r in runs)
    print(f"{passed} of {args.runs} run(s) passed in a row with {args.burners} burner(s)")
    write_results("loaded_tests", {"machine": info, "command": command[1:],
                                   "burners": args.burners, "runs": runs,
                                   "passed_in_a_row": passed}, args.out)
    return 0 if passed == args.runs else 1


if __name__ == "__main__":
    sys.exit(main())
