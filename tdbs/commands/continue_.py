"""``tdbs continue RUN_DIR``: continue a run folder from its last sample
(docs/configuration.md)."""

from __future__ import annotations

from pathlib import Path

from ..errors import status_exit
from . import Command
from .options import add_force, seconds
from .run import StopFlag, print_summary


def arguments(p) -> None:
    p.add_argument("run_dir", help="a run folder written by 'tdbs run' (status ok or "
                                   "interrupted)")
    p.add_argument("--until", type=seconds, metavar="T",
                   help="simulated time to end at [s] (default: the configured duration)")
    p.add_argument("--out", help="write the whole run there instead of back into RUN_DIR")
    add_force(p, "overwrite an earlier run in --out")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--allow-model-change", action="store_true",
                   help="continue although the robot's files changed since the run")


def run(args) -> int:
    from ..continuation import continue_run
    from ..progress import progress_bar

    stop = StopFlag()
    stop.install()
    update, close = progress_bar(None, Path(args.run_dir).name, unit="step")
    built = []     # the run's config, loaded once (by continue_run)
    try:
        result = continue_run(args.run_dir, until=args.until, out=args.out, force=args.force,
                              progress=update, stop=stop,
                              plots=False if args.no_plots else None, on_built=built.append,
                              allow_model_change=args.allow_model_change)
    finally:
        close()
    print_summary(built[0].config, result.summary)
    print(f"  in {len(result.summary.pieces)} pieces; written to "
          f"{args.out or args.run_dir}/")
    return status_exit(result.summary.status)


COMMAND = Command("continue", help="continue a run folder from its last sample",
                  example="tdbs continue runs/elbow --until 20", docs="docs/configuration.md",
                  arguments=arguments, run=run)
