"""``tdbs sweep CONFIG... --set KEY=V1,V2``: run configs over lists of values, in parallel
(docs/configuration.md)."""

from __future__ import annotations

from . import Command
from .options import add_sets, add_study
from .study import config_name, interrupt_on_sigterm, out_folder, study_exit


def arguments(p) -> None:
    p.add_argument("configs", nargs="+", help="one or more run configurations")
    add_sets(p, "a swept key with comma-separated values (repeat for a product); a single "
             "value is applied to every case", metavar="KEY=V1,V2,...")
    add_study(p, "sweep folder (default runs/sweep-<first config>/)")


def run(args) -> int:
    from ..progress import progress_bar
    from ..sweep import make_cases, run_sweep

    interrupt_on_sigterm()
    swept = [s for s in args.sets if "," in s.partition("=")[2]]
    fixed = [s for s in args.sets if s not in swept]
    cases = make_cases(args.configs, swept, fixed)
    out = out_folder(args.out, "sweep", config_name(args.configs[0]))
    print(f"{len(cases)} cases into {out}/")
    update, close = progress_bar(len(cases), "sweep")
    try:
        table = run_sweep(cases, out, jobs=args.jobs, force=args.force, progress=update,
                          scheduler=args.scheduler)
    finally:
        close()
    failed = 0
    for row in table:
        err = row.get("max_error_m")
        tag = " (resumed)" if row.get("resumed") else ""
        if row.get("status") == "error":
            failed += 1
            print(f"  {row['case']}: error: {row.get('message')}")
        else:
            print(f"  {row['case']}: {row['status']}, max error {err * 1e3:.3f} mm{tag}"
                  if err is not None else f"  {row['case']}: {row['status']}{tag}")
    print(f"  table: {out / 'sweep.csv'}")
    return study_exit(table, out, failed)


COMMAND = Command("sweep", help="run configs over lists of values, in parallel",
                  example="tdbs sweep elbow --set controller.mu=5,10,20 --jobs 2",
                  docs="docs/configuration.md", arguments=arguments, run=run)
