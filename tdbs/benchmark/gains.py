"""The fair gains of a benchmark (docs/benchmark.md, "Fair gains"): each entry tuned by
``tdbs tune`` under one budget on the nominal scenario, over held-out samples of its
uncertainty with ``tune.robust``, then frozen in ``gains.json``."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import ConfigError
from . import _studies
from .cases import _check_sampled, _matched, _scenario_cases
from .suite import Suite

__all__ = ["tune_gains", "GAINS"]

#: the file of the frozen gains in a benchmark folder
GAINS = "gains.json"


def _held_out(spec: dict, seed: int, count: int) -> list[tuple]:
    """``count`` samples of ``spec`` none of the benchmark's: sample j draws from
    ``rng([seed, MAX_RUNS + j])``, past every index a cell may run (at most MAX_RUNS)."""
    from .. import budget
    from ..config import MonteCarloConfig

    mc = MonteCarloConfig(parameters=spec)
    return [tuple(_studies.sample_values(mc, seed, budget.MAX_RUNS + j).items())
            for j in range(count)]


def tune_gains(suite: Suite, out: Path, trials: int, *, jobs=None, scheduler=None,
               force: bool = False, progress=None, log=None) -> dict:
    """Each entry's gains: tuned by ``tdbs tune`` on the nominal scenario under one budget
    (``trials``, the suite's objective and seed, no period at the voltage limit; with
    ``tune.robust`` each trial's worst over that many held-out samples too), or the matched
    ones with no budget. Written to ``gains.json``; a tuning already there with the
    same budget and the same entry is read back, not run again.

    Returns:
        ``{entry: {"matched": {...}, "tuned": {...} | None, "use": {...}, ...}}``.
    """
    from ..atomic import atomic_write_text
    from ..results import jsonable

    matched = _matched(suite)
    budget = {"trials": trials, "objective": suite.tune.objective, "seed": suite.tune.seed,
              "scenario": suite.nominal}
    if suite.tune.robust:
        budget["robust"] = suite.tune.robust
    path = out / GAINS
    earlier = {}
    if path.exists() and not force:
        try:
            earlier = json.loads(path.read_text(encoding="utf-8")).get("entries", {})
        except (OSError, ValueError):
            earlier = {}
    entries = {}
    robust: list = []
    if trials:
        cases, config_path = _scenario_cases(suite, suite.nominal, matched)
        if suite.tune.robust:
            spec = _check_sampled(suite, suite.nominal, config_path, cases[0].overrides)
            if not spec:
                raise ConfigError(f"the nominal scenario '{suite.nominal}' samples nothing: "
                                  "no sample to tune over", file=suite.source,
                                  key="tune.robust",
                                  hint="set tune.robust: 0, or tune on a scenario with an "
                                       "uncertainty (tune.scenario)")
            robust = _held_out(spec, suite.seed, suite.tune.robust)
    for k, entry in enumerate(suite.controllers):
        record = {"matched": matched[entry], "tuned": None, "use": matched[entry],
                  "budget": budget}
        old = earlier.get(entry)
        if trials and old and old.get("budget") == budget and old.get("matched") == matched[
                entry] and old.get("tuned") is not None:
            entries[entry] = old
            continue
        if trials:
            case = cases[k]
            if log:
                over = f", each over {len(robust)} samples too" if robust else ""
                log(f"tuning {entry} on {suite.nominal}: {trials} trials{over}")
            try:
                report = _studies.tune(case.config, out / "tune" / entry, trials=trials,
                                       seed=suite.tune.seed, fixed=case.overrides,
                                       objective=suite.tune.objective, robust=robust,
                                       jobs=jobs,
                                       scheduler=scheduler, force=force, progress=progress)
            except ConfigError as exc:     # a controller tdbs tune cannot tune: said so
                record["not_tuned"] = str(exc)
            else:
                best = report["best"]
                record.update(tuned=best, use={**matched[entry], **best},
                              trials=len(report["trials"]),
                              tuned_objective_m=report["best_row"]["objective"],
                              tuned_feasible=report["best_row"]["feasible"],
                              matched_objective_m=report["baseline"]["objective"],
                              matched_feasible=report["baseline"]["feasible"])
        entries[entry] = record
    atomic_write_text(path, json.dumps(jsonable({"entries": entries}), indent=2) + "\n")
    return entries
