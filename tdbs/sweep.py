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
import multiprocessing
import os
import re
import signal
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import parse_overrides, split_values
from .errors import ConfigError
from .progress import progress_bar  # noqa: F401  (its former home: kept importable from here)
from .results import FINISHED, atomic_write_text

__all__ = ["Case", "make_cases", "run_cases", "run_sweep", "pending_cases", "progress_bar",
           "interrupted",
           "scheduler_address", "locks_study", "TABLE_COLUMNS", "FINISHED"]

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



def _run_batch_remote(cases, plots: bool | None, keep_runs: bool
                      ) -> list[tuple[dict, dict[str, bytes]]]:
    """Run a batch of cases on a Dask worker (into scratch folders when the study keeps its
    runs); return each case's row and its files.

    The files travel back to the client, so the output folder need not be shared with the
    workers (the config and robot folders must be: same paths on every worker).
    """
    import tempfile

    from .batch import run_batch

    if not keep_runs:
        return [(row, {}) for row in run_batch(cases, None, plots)]
    out = []
    with tempfile.TemporaryDirectory(prefix="tdbs-case-") as scratch:
        for case, row in zip(cases, run_batch(cases, scratch, plots), strict=False):
            folder = Path(scratch) / case.name
            files = ({p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
                     if folder.is_dir() else {})
            out.append((row, files))
    return out


def _save_files(folder: Path, files: dict[str, bytes]) -> None:
    """Write a case's files as one run (:class:`tdbs.run_folder.RunWriter`, under the case
    folder's lock), with the run id of the manifest the worker wrote."""
    from .run_folder import MANIFEST, RunWriter, lock

    try:
        run_id = json.loads(files.get(MANIFEST, b"{}")).get("run_id")
    except ValueError:
        run_id = None
    with lock(folder):
        writer = RunWriter(folder, run_id).open()
        try:
            for name, data in files.items():
                if name != MANIFEST:
                    writer.stage(name, lambda f, data=data: f.write(data))
            writer.commit()
        finally:
            writer.discard()


def scheduler_address(scheduler: str | None = None) -> str | None:
    """The Dask scheduler to use: ``scheduler``, else ``$TDBS_SCHEDULER``, else None (local)."""
    address = scheduler if scheduler is not None else os.environ.get("TDBS_SCHEDULER", "")
    return address.strip() or None


def pending_cases(cases, out: Path, force: bool = False, keep_runs: bool = True
                  ) -> tuple[list[Case], dict[str, dict]]:
    """Split ``cases`` into those to run and the rows of those already done in ``out`` (in
    their run folders, or in the study's journal when it keeps no runs). A run folder that
    does not hold one whole run (a case killed while it saved) is run again."""
    from .errors import IncompleteRun
    from .run_folder import verify

    rows: dict[str, dict] = {}
    todo = []
    journal = None if keep_runs or force else _journal_rows(out)
    for case in cases:
        summary = out / case.name / "summary.json"
        done = None
        where = summary.parent
        if journal is not None:
            done = journal.get(case.name)
            where = out / "cases.jsonl"
        elif summary.exists() and not force:
            try:
                verify(summary.parent)
                done = json.loads(summary.read_text())
            except IncompleteRun:        # a case killed while it saved: run it again
                todo.append(case)
                continue
            except (OSError, ValueError):
                done = {}
        if done is not None:
            if done.get("overrides") != _override_strings(case):
                rows[case.name] = {"case": case.name, "status": "error", "message": (
                    f"{where} holds a run of case {case.name} with other overrides "
                    f"({done.get('overrides')}); pass --force or use another --out")}
                continue
            if done.get("status") in FINISHED:
                rows[case.name] = {"case": case.name, **done, "resumed": True}
                continue
        todo.append(case)
    return todo, rows


def _journal_rows(out: Path) -> dict[str, dict]:
    from .batch import Journal

    return Journal(out).rows()


def run_cases(cases, out, *, jobs: int | None = None, force: bool = False, progress=None,
              scheduler: str | None = None, plots: bool | None = None,
              keep_runs: bool = True) -> list[dict]:
    """Run ``cases`` into ``out/<case name>/``, skipping those already done (resume).

    Args:
        jobs: local worker processes (default: all cores); ignored on a Dask cluster.
        force: re-run cases already done.
        progress: callable(case name) after each case, or None.
        scheduler: a Dask scheduler address; None: ``$TDBS_SCHEDULER``, else local processes.
        plots: per-case plots; None: as each case's config says.
        keep_runs: write each case's run folder; False: no folder per case, each finished
            case a line of ``out/cases.jsonl`` (:mod:`tdbs.batch`), which resuming reads.

    Returns:
        The rows (each case's summary, or its error), one dict per case, in case order.
    """
    from .run_folder import lock

    out = _study_folder(out)
    with lock(out, "study"):
        return _run_cases(cases, out, jobs, force, progress, scheduler, plots, keep_runs)


def locks_study(func):
    """A decorator: ``func`` runs holding the lock of its study folder, its argument ``out``
    (:mod:`tdbs.run_folder`), so that its cases, tables and plots have one writer."""
    signature = inspect.signature(func)

    @functools.wraps(func)
    def locked(*args, **kwargs):
        from .run_folder import lock

        with lock(_study_folder(signature.bind(*args, **kwargs).arguments["out"]), "study"):
            return func(*args, **kwargs)

    return locked


def _study_folder(out) -> Path:
    """``out``, made: a file there is an OutputError (exit 14, not a FileExistsError)."""
    from .errors import OutputError

    out = Path(out)
    if out.exists() and not out.is_dir():   # not an earlier run (6): a path to write (14)
        raise OutputError("is a file, not a folder for the study", file=out,
                          hint="give --out a folder (new, or of this study to resume it)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot make the study folder: {exc.strerror or exc}",
                          file=out) from None
    return out


def _run_cases(cases, out: Path, jobs, force, progress, scheduler, plots, keep_runs: bool
               ) -> list[dict]:
    from .batch import Journal

    todo, rows = pending_cases(cases, out, force, keep_runs)
    address = scheduler_address(scheduler)
    if todo:
        _announce(todo, None if address else jobs, keep_runs)
    journal = None
    if not keep_runs:
        journal = Journal(out)
        if force:
            journal.path.unlink(missing_ok=True)
    finished = _finisher(rows, progress, journal)
    try:
        if todo and address:
            _run_on_dask(todo, out, address, plots, finished, keep_runs)
        elif todo:
            _run_local(todo, out, jobs, plots, finished, keep_runs)
    except KeyboardInterrupt:
        # SIGINT or SIGTERM (the CLI turns both into this): the workers are already stopped;
        # the cases that finished keep their rows, the others say so, and the caller writes
        # the table of what finished
        for case in todo:
            rows.setdefault(case.name, {"case": case.name, "status": "interrupted",
                                        "message": "not run: the sweep was interrupted"})
    finally:
        if journal is not None:
            journal.close()
    return [rows[c.name] for c in cases]


def _finisher(rows: dict, progress, journal):
    """What is done with each finished case's row: kept, told to ``progress``, journaled."""
    def finished(case: Case, row: dict) -> None:
        rows[case.name] = row
        if journal is not None and row.get("status") in FINISHED:
            journal.append({**row, "overrides": _override_strings(case)})
        if progress:
            progress(case.name)

    return finished


def _announce(todo, jobs, keep_runs: bool) -> None:
    """Say how long and how much the cases to run will take, when that is large (the cost of
    a run of the first case's config; :mod:`tdbs.budget`); without ``keep_runs`` they keep
    a line each, not a folder."""
    from .budget import announce_runs
    from .config import load_config
    from .errors import TdbsError

    try:
        config = load_config(todo[0].config, todo[0].overrides)
    except TdbsError:
        return                      # the case reports its error in the table
    announce_runs(f"{len(todo):,} cases to run", len(todo), config, jobs, folders=keep_runs)


def interrupted(table) -> int:
    """How many rows of a table were not run because the sweep was interrupted."""
    return sum(row.get("status") == "interrupted" for row in table)


def _worker_init() -> None:
    """In each local worker: Ctrl-C is the parent's to handle (it stops the workers), and a
    worker dies with its parent even if the parent is killed (Linux: PR_SET_PDEATHSIG)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PDEATHSIG
        except (OSError, AttributeError):
            pass


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Kill the pool's workers now (a case half done is run again on resume) and reap them."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        if process.is_alive():
            process.kill()
    for process in processes:
        process.join(timeout=1.0)
    pool.shutdown(wait=False, cancel_futures=True)


def _run_local(todo, out: Path, jobs, plots, finished, keep_runs: bool) -> None:
    from .batch import batches, run_batch

    jobs = max(1, min(jobs or os.cpu_count() or 1, len(todo)))
    folder = str(out) if keep_runs else None
    if jobs == 1:
        for case in todo:
            row = run_batch([case], folder, plots)[0]
            finished(case, row)
            if row.get("status") == "interrupted":   # Ctrl-C inside the case
                raise KeyboardInterrupt
        return
    if plots is not False and multiprocessing.get_start_method() == "fork":
        # matplotlib's import and first figure, once here instead of in each worker (forked
        # workers inherit them), and this process needs them for the overlay anyway
        from .plots import preload

        preload()
    pool = ProcessPoolExecutor(max_workers=jobs, initializer=_worker_init)
    try:
        futures = {pool.submit(run_batch, batch, folder, plots): batch
                   for batch in batches(todo, jobs)}
        for future in as_completed(futures):
            for case, row in zip(futures[future], future.result(), strict=False):
                finished(case, row)
    except BaseException:
        _stop_workers(pool)
        raise
    pool.shutdown(wait=True)


def _run_on_dask(todo, out: Path, address: str, plots, finished, keep_runs: bool) -> None:
    from .batch import batches

    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise ConfigError("running on a Dask scheduler needs the 'distributed' package",
                          key="--scheduler", hint='pip install "tdbs[dask]", or drop '
                          "--scheduler and unset TDBS_SCHEDULER to use local processes"
                          ) from None
    try:
        client = Client(address, set_as_default=False)  # timeout: distributed.comm.timeouts
    except OSError as exc:
        raise ConfigError(f"cannot reach the Dask scheduler at {address}: {exc}",
                          key="--scheduler", hint="check the address (tcp://host:8786) and "
                          "that the scheduler runs, or unset TDBS_SCHEDULER") from None
    futures = {}
    try:
        # the workers may run in other folders: the inputs go with absolute paths
        remote = [Case(str(Path(c.config).resolve()), c.overrides, c.name) for c in todo]
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        futures = {client.submit(_run_batch_remote, batch, plots, keep_runs, pure=False,
                                 retries=1): batch for batch in batches(remote, workers)}
        for future in dask_completed(list(futures), loop=client.loop):
            batch = futures[future]
            try:
                done = future.result()
            except Exception as exc:  # a worker died twice: one row a case, the others go on
                done = [({"case": c.name, "status": "error", "message": "Dask worker failed: "
                          f"{type(exc).__name__}: {exc}"}, {}) for c in batch]
            for case, (row, files) in zip(batch, done, strict=False):
                if files:
                    _save_files(out / case.name, files)
                finished(case, row)
    except BaseException:
        client.cancel(list(futures))
        raise
    finally:
        client.close()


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
    """``<name>.csv`` and ``<name>.json`` of the rows' ``columns`` (lists as JSON in the CSV)."""
    slim = [{k: row.get(k) for k in columns} for row in table]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in slim:
        writer.writerow({k: (json.dumps(v) if isinstance(v, list) else v)
                         for k, v in row.items()})
    atomic_write_text(out / f"{name}.csv", buffer.getvalue())
    atomic_write_text(out / f"{name}.json", json.dumps(slim, indent=2) + "\n")


@dataclass(frozen=True)
class _Curve:
    t: np.ndarray
    error_norm: np.ndarray


def _overlay(cases, table, out: Path) -> None:
    from .plots import plot_error_overlay

    curves = {}
    for case, row in zip(cases, table, strict=True):
        path = out / case.name / "result.npz"
        if row.get("status") not in (None, "error") and path.exists():
            with np.load(path) as data:  # only the two arrays drawn, not the whole Result
                curves[case.name] = _Curve(data["t"], data["error_norm"])
    if curves:
        plot_error_overlay(curves, out / "errors.png", title="tracking error")
