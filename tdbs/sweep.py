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

__all__ = ["Case", "make_cases", "run_cases", "run_sweep", "pending_cases", "count_pending",
           "progress_bar", "interrupted",
           "scheduler_address", "locks_study", "Workers", "TABLE_COLUMNS", "FINISHED"]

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
    from .errors import IncompleteRun
    from .run_folder import verify

    pending = bytearray(len(cases))
    journal = None if keep_runs or force else _journal_rows(out)
    for i, case in enumerate(cases):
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
    from .batch import Journal

    return Journal(out).rows()


def run_cases(cases, out, *, jobs: int | None = None, force: bool = False, progress=None,
              scheduler: str | None = None, plots: bool | None = None,
              keep_runs: bool = True, sink=None, workers: Workers | None = None
              ) -> list[dict] | None:
    """Run ``cases`` into ``out/<case name>/``, skipping those already done (resume).

    Args:
        jobs: local worker processes (default: all cores); ignored on a Dask cluster.
        force: re-run cases already done.
        progress: callable(case name) after each case, or None.
        scheduler: a Dask scheduler address; None: ``$TDBS_SCHEDULER``, else local processes.
        plots: per-case plots; None: as each case's config says.
        keep_runs: write each case's run folder; False: no folder per case, each finished
            case a line of ``out/cases.jsonl`` (:mod:`tdbs.batch`), which resuming reads.
        sink: ``sink(index, row)`` given each case's row as soon as it is known (those done
            before first, then as they finish, in any order), none of them kept: a study of
            many cases (``cases`` may then be a sequence that makes its cases on demand, and
            only a few batches are in flight at a time), and nothing is returned.
        workers: local worker processes kept between calls (:class:`Workers`: the
            generations of a tuning); None: processes started for this call.

    Returns:
        The rows (each case's summary, or its error), one dict per case, in case order;
        None with a ``sink``.
    """
    from .run_folder import lock

    out = _study_folder(out)
    with lock(out, "study"):
        return _run_cases(cases, out, jobs, force, progress, scheduler, plots, keep_runs,
                          sink, workers)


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


def _run_cases(cases, out: Path, jobs, force, progress, scheduler, plots, keep_runs: bool,
               sink=None, workers=None) -> list[dict] | None:
    from .batch import Journal

    collected = None
    if sink is None:
        collected = [None] * len(cases)
        sink = collected.__setitem__
    pending = _resume(cases, out, force, keep_runs, sink)
    count = pending.count(1)
    address = scheduler_address(scheduler)
    if count:
        _announce(cases[pending.index(1)], count, None if address else jobs, keep_runs)
    journal = None
    if not keep_runs:
        journal = Journal(out)
        if force:
            journal.path.unlink(missing_ok=True)
    finished = _finisher(sink, pending, progress, journal)
    todo = ((i, cases[i]) for i in range(len(cases)) if pending[i])
    try:
        if count and address:
            _run_on_dask(todo, count, out, address, plots, finished, keep_runs)
        elif count:
            _run_local(todo, count, out, jobs, plots, finished, keep_runs, workers)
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


#: batches a worker has in flight (running or queued): enough that none waits for the next
IN_FLIGHT = 4


class Workers:
    """Local worker processes kept for several calls of :func:`run_cases` (the generations of
    a tuning), so that their imports and build caches (:mod:`tdbs.batch`) serve every call
    instead of being made again by new processes each time. A context manager; the
    processes are started by the first call that needs them and stopped on exit."""

    def __init__(self):
        self._pool: ProcessPoolExecutor | None = None
        self._size = 0

    def pool(self, jobs: int) -> ProcessPoolExecutor:
        """The processes, ``jobs`` of them (started again if another count is asked)."""
        if self._pool is None or self._size != jobs:
            self.close()
            self._pool = ProcessPoolExecutor(max_workers=jobs, initializer=_worker_init)
            self._size = jobs
        return self._pool

    def stop(self) -> None:
        """Kill the processes now (an interrupted call)."""
        if self._pool is not None:
            _stop_workers(self._pool)
            self._pool = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def __enter__(self) -> Workers:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        self.stop() if kind is not None else self.close()


def _run_local(todo, count: int, out: Path, jobs, plots, finished, keep_runs: bool,
               workers: Workers | None = None) -> None:
    """The ``count`` cases of ``todo`` (``(index, case)`` pairs) on local processes (those of
    ``workers`` if given)."""
    from concurrent.futures import FIRST_COMPLETED, wait

    from .batch import batch_size, run_batch

    jobs = max(1, min(jobs or os.cpu_count() or 1, count))
    folder = str(out) if keep_runs else None
    if jobs == 1:
        for index, case in todo:
            row = run_batch([case], folder, plots)[0]
            finished(index, case, row)
            if row.get("status") == "interrupted":   # Ctrl-C inside the case
                raise KeyboardInterrupt
        return
    if plots is not False and multiprocessing.get_start_method() == "fork":
        # matplotlib's import and first figure, once here instead of in each worker (forked
        # workers inherit them), and this process needs them for the overlay anyway
        from .plots import preload

        preload()
    chunks = _chunks(todo, batch_size(count, jobs))
    own = workers is None
    workers = Workers() if own else workers
    pool = workers.pool(jobs)
    try:
        running: dict = {}
        while True:
            for chunk in itertools.islice(chunks, IN_FLIGHT * jobs - len(running)):
                future = pool.submit(run_batch, [case for _, case in chunk], folder, plots)
                running[future] = chunk
            if not running:
                break
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                for (index, case), row in zip(running.pop(future), future.result(),
                                              strict=False):
                    finished(index, case, row)
    except BaseException:
        workers.stop()
        raise
    if own:
        workers.close()


def _chunks(todo, size: int):
    """``todo`` in lists of ``size`` (the last one shorter), made as they are asked for."""
    todo = iter(todo)
    while chunk := list(itertools.islice(todo, size)):
        yield chunk


def _run_on_dask(todo, count: int, out: Path, address: str, plots, finished,
                 keep_runs: bool) -> None:
    from .batch import batch_size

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
    futures: dict = {}
    try:
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        chunks = _chunks(todo, batch_size(count, workers))

        def submit(n: int) -> list:
            new = []
            for chunk in itertools.islice(chunks, n):
                # the workers may run in other folders: the inputs go with absolute paths
                remote = [Case(str(Path(c.config).resolve()), c.overrides, c.name)
                          for _, c in chunk]
                future = client.submit(_run_batch_remote, remote, plots, keep_runs,
                                       pure=False, retries=1)
                futures[future] = chunk
                new.append(future)
            return new

        running = dask_completed(submit(IN_FLIGHT * workers), loop=client.loop)
        for future in running:
            chunk = futures.pop(future)
            try:
                done = future.result()
            except Exception as exc:  # a worker died twice: one row a case, the others go on
                done = [({"case": c.name, "status": "error", "message": "Dask worker failed: "
                          f"{type(exc).__name__}: {exc}"}, {}) for _, c in chunk]
            for (index, case), (row, files) in zip(chunk, done, strict=False):
                if files:
                    _save_files(out / case.name, files)
                finished(index, case, row)
            for new in submit(1):
                running.add(new)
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
