"""Sweeps: many runs of one or more configs over override values, in parallel, resumable.

Each case runs in its own folder under the sweep folder. A case whose folder already holds a
finished run is skipped (resume; an interrupted one, or one cut short while it saved, is run
again); the sweep folder and each case folder are locked while written (tdbs.run_folder). A
failing case is recorded in the table with its message and the others go on. Cases run on
local processes (all cores by default) or, given a scheduler address (``scheduler=`` or
``$TDBS_SCHEDULER``), on a Dask distributed cluster: the same function runs each case, so
the results are the same. The table is written as ``sweep.csv`` and ``sweep.json``, and the
error norms of the cases are overlaid in ``errors.png``.
"""

from __future__ import annotations

import csv
import functools
import inspect
import io
import itertools
import json
import math
import re
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .atomic import atomic_write_text
from .config import parse_overrides, split_values
from .errors import IncompleteRun
from .progress import progress_bar  # noqa: F401  (its former home: kept importable from here)
from .results import FINISHED
from .run_folder import run_files
from .study_files import JOURNAL, TABLES
from .workers import Runner, open_runner, scheduler_address

__all__ = ["Case", "make_cases", "run_cases", "run_sweep", "pending_cases", "count_pending",
           "progress_bar", "interrupted", "scheduler_address", "open_runner", "Runner",
           "locks_study", "TABLE_COLUMNS", "FINISHED"]

TABLE_COLUMNS = ("case", "status", "max_error_m", "max_error_after_transient_m", "rms_error_m",
                 "max_abs_u_V", "saturation_fraction", "wall_time_s", "real_time_factor",
                 "message")


@dataclass(frozen=True)
class Case:
    """One run of a sweep: a config file, its overrides, and its folder name."""

    config: str
    overrides: tuple[tuple[str, object], ...]
    name: str


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.,=+-]+", "_", text).strip("_") or "case"


def _label(value) -> str:
    """A value as it reads in a case name: strings bare, the rest as JSON."""
    return value if isinstance(value, str) else json.dumps(value)


def make_cases(configs, sweep_sets=(), fixed_sets=()) -> list[Case]:
    """The cartesian product of configs and swept values.

    Args:
        configs: config file paths.
        sweep_sets: ``key=v1,v2,...`` strings; each key is one axis of the product.
        fixed_sets: ``key=value`` strings applied to every case.
    """
    from .budget import MAX_RUNS, bound_count

    fixed = parse_overrides(fixed_sets)
    axes = []
    for item in sweep_sets:
        key, _, values = item.partition("=")
        axes.append([f"{key}={v}" for v in split_values(values)])
    bound_count(len(configs) * math.prod(len(a) for a in axes), key="--sweep", unit="cases",
                limit=MAX_RUNS, why="each is a run and a folder on disk")
    cases = []
    for config in configs:
        stem = Path(config).stem
        for combo in itertools.product(*axes) if axes else [()]:
            overrides = tuple(fixed) + tuple(parse_overrides(combo))
            label = ",".join(f"{k.split('.')[-1]}={_label(v)}" for k, v in
                             parse_overrides(combo))
            name = _slug(stem if not label else (f"{stem},{label}" if len(configs) > 1
                                                 else label))
            cases.append(Case(str(config), overrides, name))
    names = [c.name for c in cases]
    if len(set(names)) != len(names):
        cases = [Case(c.config, c.overrides, f"{i:03d}_{c.name}") for i, c in enumerate(cases)]
    return cases


def _override_strings(case: Case) -> list[str]:
    return [f"{k}={json.dumps(v)}" for k, v in case.overrides]



def pending_cases(cases, out: Path, force: bool = False, keep_runs: bool = True
                  ) -> tuple[list[Case], dict[str, dict]]:
    """Split ``cases`` into those to run and the rows of those already done in ``out`` (in
    their run folders, or in the study's journal when it keeps no runs). A run folder that
    does not hold one whole run (a case killed while it saved) is run again."""
    rows: dict[str, dict] = {}
    pending = _resume(cases, out, force, keep_runs,
                      lambda i, row: rows.__setitem__(row["case"], row))
    return [case for case, todo in zip(cases, pending, strict=True) if todo], rows


def count_pending(cases, out: Path, force: bool = False, keep_runs: bool = True) -> int:
    """How many of ``cases`` are still to run in ``out`` (see :func:`pending_cases`), holding
    none of the rows of those done."""
    return _resume(cases, out, force, keep_runs, lambda i, row: None).count(1)


def _resume(cases, out: Path, force: bool, keep_runs: bool, sink) -> bytearray:
    """Which of ``cases`` are to run (1) or done (0), in one pass; the row of each case done
    (or whose folder holds another case's run: an error row) goes to ``sink(index, row)``."""
    pending = bytearray(len(cases))
    journal = None if keep_runs or force else _journal_rows(out)
    for i, case in enumerate(cases):
        where = run_files(out / case.name, check=False) or out / case.name
        summary = where / "summary.json"
        done = None
        if journal is not None:
            done = journal.get(case.name)
            where = out / JOURNAL
        elif summary.exists() and not force:
            try:
                run_files(where)
                done = json.loads(summary.read_text())
            except IncompleteRun:        # a case killed while it saved: run it again
                pending[i] = 1
                continue
            except (OSError, ValueError):
                done = {}
        if done is not None:
            if done.get("overrides") != _override_strings(case):
                sink(i, {"case": case.name, "status": "error", "message": (
                    f"{where} holds a run of case {case.name} with other overrides "
                    f"({done.get('overrides')}); pass --force or use another --out")})
                continue
            if done.get("status") in FINISHED:
                sink(i, {"case": case.name, **done, "resumed": True})
                continue
        pending[i] = 1
    return pending


def _journal_rows(out: Path) -> dict[str, dict]:
    from .journal import Journal

    return Journal(out).rows()


def run_cases(cases, out, *, jobs: int | None = None, force: bool = False, progress=None,
              scheduler: str | None = None, plots: bool | None = None,
              keep_runs: bool = True, sink=None, runner: Runner | None = None
              ) -> list[dict] | None:
    """Run ``cases`` into ``out/<case name>/``, skipping those already done (resume).

    Args:
        jobs: local worker processes (default: all cores); ignored on a Dask cluster, or
            with a ``runner``.
        force: re-run cases already done.
        progress: callable(case name) after each case, or None.
        scheduler: a Dask scheduler address; None: ``$TDBS_SCHEDULER``, else local processes
            (:func:`tdbs.workers.open_runner`); ignored with a ``runner``.
        plots: per-case plots; None: as each case's config says.
        keep_runs: write each case's run folder; False: no folder per case, each finished
            case a line of the study's journal (:class:`tdbs.journal.Journal`), which
            resuming reads.
        sink: ``sink(index, row)`` given each case's row as soon as it is known (those done
            before first, then as they finish, in any order), none of them kept: a study of
            many cases (``cases`` may then be a sequence that makes its cases on demand, and
            only a few batches are in flight at a time), and nothing is returned.
        runner: where the cases run, kept between calls (:class:`tdbs.workers.Runner`:
            the generations of a tuning); None: one opened for this call and closed after.

    Returns:
        The rows (each case's summary, or its error), one dict per case, in case order;
        None with a ``sink``.
    """
    from .run_folder import lock, not_an_input

    out = _study_folder(not_an_input(out, _study_reads(cases), "the study"))
    with lock(out, "study"):
        # a runner given is the caller's to close; one opened here is closed here
        with nullcontext(runner) if runner is not None else open_runner(scheduler,
                                                                          jobs) as runner:
            return _run_cases(cases, out, runner, force, progress, plots, keep_runs, sink)


def _study_reads(cases) -> list[str]:
    """The files a study reads, for :func:`tdbs.run_folder.not_an_input`: its first case's
    config and that config's robot files (a study's cases share them, or differ only by a
    shipped config)."""
    from ._shipped import config_path
    from .config import load_config
    from .errors import TdbsError
    from .run_folder import model_files

    try:
        first = cases[0]
        config = load_config(config_path(first.config))
    except (IndexError, TypeError, OSError, TdbsError):
        return []            # no case, or one that cannot be read: its run says why
    return list(model_files(config.robot_path, config.source or None))


def locks_study(func):
    """A decorator: ``func`` runs holding the lock of its study folder, its argument ``out``
    (:mod:`tdbs.run_folder`), so that its cases, tables and plots have one writer. A folder
    it made for a study refused before writing anything (a bound, a config error) is removed
    again, empty: a refused command leaves nothing behind."""
    signature = inspect.signature(func)

    @functools.wraps(func)
    def locked(*args, **kwargs):
        from .atomic import remove_if_empty
        from .run_folder import lock

        out = Path(signature.bind(*args, **kwargs).arguments["out"])
        made = not out.exists()
        try:
            with lock(_study_folder(out), "study"):
                return func(*args, **kwargs)
        except BaseException:
            if made:
                remove_if_empty(out)         # only if empty: what was written stays
            raise

    return locked


def _study_folder(out) -> Path:
    """``out``, made: a file there is an OutputError (exit 14, not a FileExistsError)."""
    from .errors import OutputError
    from .run_folder import not_a_file

    out = not_a_file(out, "the study")      # not an earlier run (6): a path to write (14)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot make the study folder: {exc.strerror or exc}",
                          file=out) from None
    return out


def _run_cases(cases, out: Path, runner: Runner, force, progress, plots, keep_runs: bool,
               sink=None) -> list[dict] | None:
    from .journal import Journal

    collected = None
    if sink is None:
        collected = [None] * len(cases)
        sink = collected.__setitem__
    pending = _resume(cases, out, force, keep_runs, sink)
    count = pending.count(1)
    if count:
        _announce(cases[pending.index(1)], count, runner.jobs, keep_runs)
    journal = None
    if not keep_runs:
        journal = Journal(out)
        if force:
            journal.remove()
    finished = _finisher(sink, pending, progress, journal)
    todo = ((i, cases[i]) for i in range(len(cases)) if pending[i])
    try:
        if count:
            runner.run(todo, count, out, plots=plots, keep_runs=keep_runs, finished=finished)
    except KeyboardInterrupt:
        # SIGINT or SIGTERM (the CLI turns both into this): the workers are already stopped;
        # the cases that finished keep their rows, the others say so, and the caller writes
        # the table of what finished
        for i in range(len(cases)):
            if pending[i]:
                sink(i, {"case": cases[i].name, "status": "interrupted",
                         "message": "not run: the sweep was interrupted"})
    finally:
        if journal is not None:
            journal.close()
    return collected


def _finisher(sink, pending: bytearray, progress, journal):
    """What is done with each finished case's row: given to ``sink``, marked done in
    ``pending``, told to ``progress``, journaled."""
    def finished(index: int, case: Case, row: dict) -> None:
        pending[index] = 0
        if journal is not None and row.get("status") in FINISHED:
            journal.append({**row, "overrides": _override_strings(case)})
        sink(index, row)
        if progress:
            progress(case.name)

    return finished


def _announce(first: Case, count: int, jobs, keep_runs: bool) -> None:
    """Say how long and how much the ``count`` cases to run will take, when that is large
    (the cost of a run of the ``first`` one's config; :mod:`tdbs.budget`); without
    ``keep_runs`` they keep a line each, not a folder."""
    from .budget import announce_runs
    from .config import load_config
    from .errors import TdbsError

    try:
        config = load_config(first.config, first.overrides)
    except TdbsError:
        return                      # the case reports its error in the table
    announce_runs(f"{count:,} cases to run", count, config, jobs, folders=keep_runs)


def interrupted(table) -> int:
    """How many rows of a table were not run because the sweep was interrupted."""
    return sum(row.get("status") == "interrupted" for row in table)


@locks_study
def run_sweep(cases, out, *, jobs: int | None = None, force: bool = False, progress=None,
              scheduler: str | None = None):
    """Run ``cases`` into ``out`` (see :func:`run_cases`), then write the table and overlay.

    Returns:
        The table rows, one dict per case, in case order.
    """
    out = Path(out)
    table = run_cases(cases, out, jobs=jobs, force=force, progress=progress,
                      scheduler=scheduler)
    write_table(table, out)
    _overlay(cases, table, out)
    return table


def write_table(table, out: Path, columns=TABLE_COLUMNS, name: str = "sweep") -> None:
    """``<name>.csv`` and ``<name>.json`` of the rows' ``columns`` (lists as JSON in the CSV;
    ``name``: the study's kind, whose table file :data:`tdbs.study_files.TABLES` names)."""
    slim = [{k: row.get(k) for k in columns} for row in table]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in slim:
        writer.writerow({k: (json.dumps(v) if isinstance(v, list) else v)
                         for k, v in row.items()})
    table = TABLES.get(name, f"{name}.json")
    atomic_write_text(out / Path(table).with_suffix(".csv"), buffer.getvalue())
    atomic_write_text(out / table, json.dumps(slim, indent=2) + "\n")


@dataclass(frozen=True)
class _Curve:
    t: np.ndarray
    error_norm: np.ndarray


def _overlay(cases, table, out: Path) -> None:
    from .plots import plot_error_overlay

    curves = {}
    for case, row in zip(cases, table, strict=True):
        if row.get("status") in (None, "error"):
            continue
        try:
            where = run_files(out / case.name)
        except IncompleteRun:           # its row says what it is; no curve
            continue
        if where is not None:
            with np.load(where / "result.npz") as data:  # the two arrays drawn, not a Result
                curves[case.name] = _Curve(data["t"], data["error_norm"])
    if curves:
        plot_error_overlay(curves, out / "errors.png", title="tracking error")
