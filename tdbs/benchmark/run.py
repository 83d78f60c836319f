"""Running a benchmark suite: controllers × scenarios × samples of the uncertainty, each a case
of the studies' machinery, then the leaderboard (``tdbs benchmark SUITE --out DIR``).

Into ``DIR``:

- ``gains.json``: each entry's gains, the matched ones of the suite (or the entry's own) and,
  with a tuning budget, those ``tdbs tune`` chose on the nominal scenario (``tune/<entry>/``
  holds each tuning); frozen for the whole benchmark and read back on resume;
- ``cases.jsonl``: one line a finished sample (the journal a resumed benchmark reads);
  ``<scenario>.<entry>.<sample>`` names each case;
- ``worst/<scenario>.<entry>.<sample>/``: the run folder of each cell's worst sample, run
  again with its run kept (what a click on the page's cell opens);
- ``leaderboard.json`` and ``leaderboard.csv``: each cell's figures with their intervals,
  each scenario's ranking and paired verdicts (:mod:`tdbs.benchmark.stats`); the same
  samples give the same files byte for byte (no time or path in them);
- ``envelopes.json``: per cell, the 5th, 50th and 95th percentiles and the maximum of the
  samples' error profiles (``error_profile_m`` of each run's summary) over time;
- ``benchmark.json``: the suite, the sample count, the timing (the folder's marker).
"""

from __future__ import annotations

import csv
import io
import json
import time
from pathlib import Path

import numpy as np

from ..errors import ConfigError, OutputExists
from . import _studies
from .cases import make_cases
from .gains import GAINS, tune_gains
from .stats import cell_figures, paired_tests, ranks
from .suite import Suite, load_suite, suite_label

__all__ = ["run_benchmark", "make_cases", "tune_gains", "is_benchmark", "BENCHMARK",
           "LEADERBOARD", "ENVELOPES", "GAINS", "WORST", "CSV_COLUMNS"]

#: the files of a benchmark folder (``BENCHMARK`` marks one)
BENCHMARK, LEADERBOARD, ENVELOPES = "benchmark.json", "leaderboard", "envelopes.json"
#: the folder of the worst samples' runs
WORST = "worst"

CSV_COLUMNS = ("scenario", "controller", "rank", "samples", "failure_rate",
               "max_error_after_transient_median_m", "ci_low_m", "ci_high_m", "p5_m", "p95_m",
               "rms_error_median_m", "peak_u_median_V", "time_at_limit_median_s",
               "chattering_median", "electrical_energy_median_J", "worst_sample")

#: what a case's row keeps for the statistics and the envelopes (the rest is dropped)
_KEPT = ("status", "message", "tolerance_m", "max_error_after_transient_m", "rms_error_m",
         "max_abs_u_V", "saturation_fraction", "duration_s", "chattering",
         "electrical_energy_J", "error_profile_m")


# --- the benchmark ----------------------------------------------------------------------------
def _slim(row: dict) -> dict:
    return {k: row.get(k) for k in _KEPT}


def _but_robust(spec: dict) -> dict:
    """A spec without its ``tune.robust`` (to say when that alone differs)."""
    tune = {k: v for k, v in spec.get("tune", {}).items() if k != "robust"}
    return {**spec, "tune": tune}


def _spec(suite: Suite) -> dict:
    """What makes two benchmarks of one folder the same (the sample count may grow)."""
    dumped = suite.model_dump(exclude={"samples", "source", "base_dir", "name",
                                       "description"})
    if not dumped["tune"]["robust"]:     # as a folder of a tdbs before tune.robust has it
        del dumped["tune"]["robust"]
    return json.loads(json.dumps(dumped, default=str))


def _check_folder(out: Path, meta_path: Path, suite: Suite, trials: int, force: bool) -> None:
    """Refuse a folder holding a benchmark of other runs (another suite, other gains), each
    said with how to resume it."""
    if meta_path.exists() and not force:
        try:
            earlier = json.loads(meta_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            earlier = {}
        spec, before = _spec(suite), earlier.get("spec") or {}
        robust = before.get("tune", {}).get("robust", 0)
        if before != spec and _but_robust(before) == _but_robust(spec):
            raise OutputExists(f"this folder holds a benchmark with tune.robust {robust}, "
                               f"not {suite.tune.robust}", file=out,
                               hint="pass the same --tune-robust to resume it, --force to "
                                    "run it afresh, or --out another folder")
        if before != spec:
            raise OutputExists("this folder holds a benchmark of another suite (or the "
                               "suite was changed)", file=out,
                               hint="pass --force to run it afresh, or --out another folder")
        if earlier.get("tune_trials", trials) != trials:   # other gains: other runs
            raise OutputExists(f"this folder holds a benchmark with --tune-trials "
                               f"{earlier['tune_trials']}, not {trials}", file=out,
                               hint="pass the same --tune-trials to resume it, --force to "
                                    "run it afresh, or --out another folder")


@_studies.locks_study
def run_benchmark(suite, out, *, samples: int | None = None, tune_trials: int | None = None,
                  tune_robust: int | None = None, jobs: int | None = None,
                  scheduler: str | None = None, force: bool = False,
                  progress=None, log=None, keep_worst: bool = True) -> dict:
    """Run the suite into ``out`` (see the module doc) and return the leaderboard.

    Args:
        suite: a :class:`Suite`, a suite file or a shipped suite's name.
        samples: samples per cell (None: the suite's ``samples``).
        tune_trials: the tuning budget per entry (None: the suite's ``tune.trials``; 0: none).
        tune_robust: each trial over N held-out samples too (None: the suite's
            ``tune.robust``).
        jobs, scheduler, force, progress: as :func:`tdbs.sweep.run_cases`.
        log: callable(str) told of each stage, or None.
        keep_worst: run each cell's worst sample again with its run folder kept.

    Returns:
        The leaderboard (``leaderboard.json``'s content) and ``interrupted``: the runs not
        made when it was stopped (Ctrl-C, SIGTERM); then no leaderboard is written.
    """
    out = Path(out)
    suite = suite if isinstance(suite, Suite) else load_suite(suite)
    if tune_robust is not None:
        suite = suite.model_copy(update={"tune": suite.tune.model_copy(
            update={"robust": int(tune_robust)})})
    samples = suite.samples if samples is None else int(samples)
    trials = suite.tune.trials if tune_trials is None else int(tune_trials)
    if samples < 1:
        raise ConfigError(f"needs at least one sample, got {samples}", key="--samples")
    from .. import budget

    samples = budget.bound_count(samples, key="--samples", limit=budget.MAX_RUNS,
                                 unit="samples", why="a cell's samples; tune.robust draws "
                                 "its own past them")
    meta_path = out / BENCHMARK
    _check_folder(out, meta_path, suite, trials, force)
    wall = time.perf_counter()
    gains = tune_gains(suite, out, trials, jobs=jobs, scheduler=scheduler, force=force,
                       log=log)
    plan = make_cases(suite, samples, {e: g["use"] for e, g in gains.items()})
    cases, index = [], []
    for scenario, entries in plan["cases"].items():
        for entry, by_sample in entries.items():
            for i, case in enumerate(by_sample):
                cases.append(case)
                index.append((scenario, entry, i))
    rows: dict = {}

    def sink(k: int, row: dict) -> None:
        rows[index[k]] = _slim(row)

    if log:
        todo = _studies.count_pending(cases, out, force, keep_runs=False)
        log(f"{len(cases)} runs ({len(plan['cases'])} scenarios × {len(suite.controllers)} "
            f"controllers × up to {samples} samples), {len(cases) - todo} already done")
    _studies.run_cases(cases, out, jobs=jobs, force=force, progress=progress,
                       scheduler=scheduler, plots=False, keep_runs=False, sink=sink)
    loops = time.perf_counter() - wall
    interrupted = [k for k, r in rows.items() if r.get("status") == "interrupted"]
    board, envelopes = _leaderboard(suite, plan, rows, gains)
    worst_cases = []
    for scenario, entries in plan["cases"].items():
        for entry, by_sample in entries.items():
            cell = board["scenarios"][scenario]["cells"].get(entry)
            if cell is None:                     # not run: no worst sample to run again
                continue
            i = cell["worst_sample"]
            worst = by_sample[i]
            cell["worst_run"] = f"{WORST}/{worst.name}"
            worst_cases.append(worst)
    if not interrupted:    # a leaderboard is only ever of every sample (the rest: resumed)
        _write(out, board, envelopes)
    if keep_worst and not interrupted:
        if log:
            log(f"running the {len(worst_cases)} cells' worst samples again, kept in {WORST}/")
        _studies.run_cases(worst_cases, out / WORST, jobs=jobs, force=False,
                           scheduler=scheduler, plots=False, keep_runs=True)
    from ..atomic import atomic_write_text
    from ..results import jsonable

    meta = {"suite": suite_label(suite), "name": suite.name, "samples": samples,
            "tune_trials": trials, "spec": _spec(suite), "runs": len(cases),
            "interrupted": len(interrupted),
            "timing": {"wall_s": time.perf_counter() - wall, "runs_s": loops,
                       "workers": "dask" if _studies.scheduler_address(scheduler)
                       else (jobs or "all cores")}}
    atomic_write_text(meta_path, json.dumps(jsonable(meta), indent=2) + "\n")
    board["interrupted"] = len(interrupted)
    return board


def _leaderboard(suite: Suite, plan: dict, rows: dict, gains: dict) -> tuple[dict, dict]:
    """The leaderboard (cells, verdicts, ranks) and the envelopes, from the cases' rows."""
    board = {"suite": suite.name, "description": suite.description, "level": suite.level,
             "correction": "holm", "test": "wilcoxon signed-rank, two-sided",
             "figure": "max_error_after_transient_m", "tolerance_m": suite.tolerance,
             "gains": gains, "waiting": plan["waiting"], "scenarios": {}}
    envelopes = {}
    for scenario, entries in plan["cases"].items():
        cells, values, not_run = {}, {}, {}
        for entry, by_sample in entries.items():
            cell_rows = [rows.get((scenario, entry, i), {"status": "interrupted"})
                         for i in range(len(by_sample))]
            reason = _cannot_run(cell_rows)
            if reason is not None:
                not_run[entry] = reason
                continue
            cell = cell_figures(cell_rows, suite.tolerance, seed=suite.seed)
            values[entry] = cell.pop("values")
            statuses: dict[str, int] = {}
            for r in cell_rows:
                statuses[r.get("status") or "error"] = statuses.get(r.get("status") or
                                                                    "error", 0) + 1
            cell["statuses"] = dict(sorted(statuses.items()))
            messages = sorted({r["message"] for r in cell_rows if r.get("message")})
            cell["messages"] = messages[:3]
            cells[entry] = cell
            envelopes.setdefault(scenario, {})[entry] = _envelope(cell_rows)
        verdicts = paired_tests(values, suite.level) if len(values) > 1 else []
        rank = ranks(list(values), verdicts)
        for entry, cell in cells.items():
            cell["rank"] = rank[entry]
        order = sorted(cells, key=lambda e: (rank[e], cells[e]["error"]["median"] is None,
                                             cells[e]["error"]["median"] or 0.0))
        board["scenarios"][scenario] = {
            "description": suite.scenarios[scenario].description,
            "config": suite.scenarios[scenario].config,
            "samples": len(next(iter(entries.values()))),
            "ranking": order, "cells": {e: cells[e] for e in order}, "not_run": not_run,
            "verdicts": [{"a": v.a, "b": v.b, "p": v.p, "p_holm": v.p_holm,
                          "winner": v.winner, "text": v.text()} for v in verdicts]}
    return board, envelopes


def _cannot_run(rows: list[dict]) -> str | None:
    """Why a controller cannot run a scenario at all: every sample refused before its run
    (status ``error``, no figure: the controller's build, the scenario's config), said by
    their messages; None when some sample ran (a run that failed is a figure)."""
    if not rows or any(r.get("status") != "error" or r.get("duration_s") is not None
                       for r in rows):
        return None
    return "; ".join(sorted({r.get("message") or "an error" for r in rows}))


def _envelope(rows: list[dict]) -> dict | None:
    """The percentiles over the samples of their error profiles, bucket by bucket [m]."""
    profiles = [r.get("error_profile_m") for r in rows if r.get("error_profile_m")]
    if not profiles:
        return None
    width = max(len(p) for p in profiles)
    table = np.full((len(profiles), width), np.nan)
    for row, p in zip(table, profiles, strict=True):
        row[:len(p)] = [np.nan if v is None else v for v in p]
    duration = max((r.get("duration_s") or 0.0) for r in rows)
    keep = np.isfinite(table).any(axis=0)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        p5, p50, p95 = np.nanpercentile(table[:, keep], [5, 50, 95], axis=0)
        top = np.nanmax(table[:, keep], axis=0)
    t = (np.arange(width) + 0.5) * duration / width
    return {"t_s": t[keep].tolist(), "p5_m": p5.tolist(), "p50_m": p50.tolist(),
            "p95_m": p95.tolist(), "max_m": top.tolist(), "count": len(profiles)}


def _write(out: Path, board: dict, envelopes: dict) -> None:
    from ..atomic import atomic_write_text
    from ..results import jsonable

    atomic_write_text(out / f"{LEADERBOARD}.json",
                      json.dumps(jsonable(board), indent=2) + "\n")
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=CSV_COLUMNS, lineterminator="\n")
    writer.writeheader()
    for scenario, s in board["scenarios"].items():
        for entry, c in s["cells"].items():
            e = c["error"]
            writer.writerow({
                "scenario": scenario, "controller": entry, "rank": c["rank"],
                "samples": c["samples"], "failure_rate": c["failure_rate"],
                "max_error_after_transient_median_m": e["median"], "ci_low_m": e["ci_low"],
                "ci_high_m": e["ci_high"], "p5_m": e["p5"], "p95_m": e["p95"],
                "rms_error_median_m": c["rms_error_m"], "peak_u_median_V": c["peak_u_V"],
                "time_at_limit_median_s": c["time_at_limit_s"],
                "chattering_median": c["chattering"],
                "electrical_energy_median_J": c["electrical_energy_J"],
                "worst_sample": c["worst_sample"]})
        for entry, reason in s.get("not_run", {}).items():     # a row said, with no figures
            writer.writerow({"scenario": scenario, "controller": entry,
                             "rank": f"not run: {reason}", "samples": 0})
    atomic_write_text(out / f"{LEADERBOARD}.csv", buffer.getvalue())
    atomic_write_text(out / ENVELOPES, json.dumps(jsonable(envelopes)) + "\n")


def is_benchmark(folder) -> bool:
    """Whether ``folder`` holds a benchmark (its ``benchmark.json``)."""
    return (Path(folder) / BENCHMARK).is_file()


