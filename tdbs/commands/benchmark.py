"""``tdbs benchmark SUITE --out DIR``: every controller on every scenario over the uncertainty,
with intervals and paired tests (docs/benchmark.md)."""

from __future__ import annotations

from . import Command
from .options import add_study, count, count0
from .study import interrupt_on_sigterm, out_folder


def arguments(p) -> None:
    p.add_argument("suite", help="a benchmark suite (YAML), or a shipped one: paper, beyond")
    p.add_argument("--samples", type=count, help="samples of the uncertainty per cell "
                   "(default: the suite's)")
    p.add_argument("--tune-trials", type=count0, metavar="N", help="tune every controller's "
                   "gains with tdbs tune, N trials each, on the nominal scenario (default: "
                   "the suite's tune.trials; 0: the suite's gains as they are)")
    p.add_argument("--tune-robust", type=count0, metavar="N", help="score each tuning trial "
                   "over N samples of the nominal scenario's uncertainty too, drawn apart from "
                   "the benchmark's (default: the suite's tune.robust; 0: the nominal only)")
    add_study(p, "output folder (default runs/benchmark-<suite name>/)", done="runs")
    p.add_argument("--no-worst", dest="worst", action="store_false",
                   help="do not run each cell's worst sample again into worst/")


def _mm(value) -> str:
    """A figure in mm; None: the quantile falls on a run that stopped early."""
    return "stopped" if value is None else f"{1e3 * value:.3f}"


def run(args) -> int:
    """Exit 12 if a run could not be made, 130 if interrupted."""
    interrupt_on_sigterm()
    import sys

    from ..benchmark import load_suite, make_cases, run_benchmark
    from ..errors import EXIT_FAILED_CASES, EXIT_INTERRUPTED, EXIT_OK
    from ..progress import progress_bar

    suite = load_suite(args.suite)
    out = out_folder(args.out, "benchmark", suite.name)
    print(f"benchmark {suite.name}: {len(suite.controllers)} controllers × "
          f"{len(suite.scenarios)} scenarios into {out}/")
    plan = make_cases(suite, args.samples or suite.samples)["cases"]
    runs = sum(len(cases) for entries in plan.values() for cases in entries.values())
    update, close = progress_bar(runs, "benchmark", unit="run")
    try:
        board = run_benchmark(suite, out, samples=args.samples, tune_trials=args.tune_trials,
                              tune_robust=args.tune_robust,
                              jobs=args.jobs, scheduler=args.scheduler, force=args.force,
                              progress=update, keep_worst=args.worst,
                              log=lambda text: print(f"  {text}", flush=True))
    finally:
        close()
    if board.get("interrupted"):
        print(f"tdbs: interrupted: {board['interrupted']} runs not made, no leaderboard "
              "written; run the same command to finish them", file=sys.stderr)
        return EXIT_INTERRUPTED
    errors = 0
    for name, s in board["scenarios"].items():
        print(f"\n  {name} ({s['samples']} samples): max error after the transient, median "
              "[95 % interval] mm")
        for entry in s["ranking"]:
            c = s["cells"][entry]
            e = c["error"]
            errors += c["statuses"].get("error", 0)
            print(f"    {c['rank']}. {entry:<24}{_mm(e['median']):>9} [{_mm(e['ci_low'])}, "
                  f"{_mm(e['ci_high'])}]  failures {100 * (c['failure_rate'] or 0):.0f} %")
        for entry, why in s.get("not_run", {}).items():
            print(f"    –. {entry:<24}not run: {why}")
        beats = [v for v in s["verdicts"] if v["winner"]]
        ties = [f"{v['a']}–{v['b']}" for v in s["verdicts"] if not v["winner"]]
        for v in beats:
            print(f"       {v['text']}")
        if ties:
            print(f"       ties at {board['level']:g} (Holm): " + ", ".join(ties))
    for name, why in board["waiting"].items():
        print(f"\n  {name}: not run, {why}")
    print(f"\n  leaderboard: {out / 'leaderboard.csv'}, {out / 'leaderboard.json'}; "
          f"page: tdbs report {out}")
    return EXIT_FAILED_CASES if errors else EXIT_OK


COMMAND = Command("benchmark", help="every controller on every scenario over the uncertainty, "
                  "with intervals and paired tests",
                  example="tdbs benchmark paper --samples 20 --jobs 2",
                  docs="docs/benchmark.md", arguments=arguments, run=run)
