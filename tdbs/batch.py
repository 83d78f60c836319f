"""The worker side of every study (sweep, Monte Carlo, compare, tune): cases in batches.

A case of a study differs from the next by a few overrides (an estimate factor, a gain); what
stays the same is built once per worker process and reused (:class:`~tdbs.experiment.
BuildCache`: the config file's text parsed once, the robot loaded once, the path's
reachability checked once). Cases travel to the workers in batches, so a worker process, its
imports and its cache serve many cases.

A study that keeps its runs writes each case's run folder, as ``tdbs run`` does. One that does
not (``keep_runs=False``: the default of Monte Carlo and tuning, ``--keep-runs`` to keep them)
writes no folder per case: each finished case is one line of the study's journal
(:class:`tdbs.journal.Journal`), which is what a resumed study reads. Either way a case's
row is the same figures of the same run.

tdbs's notices (:class:`~tdbs.errors.BackendNotice`, :class:`~tdbs.errors.RunNotice`, a run
folder's notice) given in a worker process are not printed there, where nobody reads them (a
Dask worker's log): :func:`run_batch_noting` sends them back with the rows, and the runner
says each once in the study's own process, as ``tdbs run`` would.
"""

from __future__ import annotations

import threading
import warnings
from pathlib import Path

from .errors import TdbsError
from .experiment import BuildCache

__all__ = ["run_case", "run_batch", "run_batch_noting", "row_of", "batches", "batch_size"]

#: this process's cache: a worker builds what its cases share once
CACHE = BuildCache()

#: summary keys a row leaves out: the same for every case of a study, or large
_SHARED = ("config", "config_dir", "provenance", "joints", "joint_units", "task",
           "robot_path", "robot_arm", "q0_rad", "label", "backend")


def row_of(name: str, summary: dict) -> dict:
    """The row of case ``name``: its run's summary less what every case shares."""
    return {"case": name, **{k: v for k, v in summary.items() if k not in _SHARED}}


def run_case(case, folder: str | None, plots: bool | None = None) -> dict:
    """Run one case (into ``folder``, or into no folder when None); never raises: a failure
    is a row with status ``error`` and its message."""
    from .config import load_config
    from .experiment import run_experiment

    row = {"case": case.name}
    try:
        config = load_config(case.config, case.overrides)
        result = run_experiment(config, folder, force=True, overrides=case.overrides,
                                plots=plots, cache=CACHE)
        # a run kept in its folder gives its whole summary; one not kept, its figures
        row = ({"case": case.name, **result.summary} if folder is not None
               else row_of(case.name, result.summary))
    except TdbsError as exc:
        row.update(status="error", message=str(exc))
    except Exception as exc:  # a bug in one case must not lose the others
        row.update(status="error", message=f"internal error: {type(exc).__name__}: {exc}")
    return row


def run_batch(cases, out: str | None, plots: bool | None = None) -> list[dict]:
    """Run ``cases`` one after the other in this process, each into ``out/<case name>/``
    (no folder when ``out`` is None); their rows, in order."""
    rows = []
    for case in cases:
        rows.append(run_case(case, None if out is None else str(Path(out) / case.name), plots))
        if rows[-1].get("status") == "interrupted":      # Ctrl-C inside the case: stop here
            break
    return rows


def run_batch_noting(cases, out: str | None, plots: bool | None = None
                     ) -> tuple[list[dict], list[Warning]]:
    """:func:`run_batch` in a worker process: its rows and the notices its cases gave (each
    once), which are not printed here."""
    _collect_notices()
    _sink.notices = []
    try:
        return run_batch(cases, out, plots), _sink.notices
    finally:
        _sink.notices = None


#: the notices a batch of this thread collects (None: none being collected)
_sink = threading.local()
_shown = None           # the process's warnings.showwarning before :func:`_keep_notice`


def _notice_classes() -> tuple[type, ...]:
    from .errors import BackendNotice, RunNotice
    from .run_folder import RunFolderNotice

    return BackendNotice, RunNotice, RunFolderNotice


def _collect_notices() -> None:
    """Route this process's warnings through :func:`_keep_notice` (once; a hook on
    ``showwarning`` rather than ``catch_warnings``, which is not thread-safe, and a Dask
    worker may run batches in threads)."""
    global _shown
    if warnings.showwarning is not _keep_notice:
        _shown = warnings.showwarning
        warnings.showwarning = _keep_notice


def _keep_notice(message, category, filename, lineno, file=None, line=None):
    """A tdbs notice given while this thread collects: kept (once) for the client; anything
    else is shown as before."""
    notices = getattr(_sink, "notices", None)
    if notices is None or not issubclass(category, _notice_classes()):
        return _shown(message, category, filename, lineno, file, line)
    notice = message if isinstance(message, Warning) else category(str(message))
    if all((type(n), str(n)) != (type(notice), str(notice)) for n in notices):
        notices.append(notice)


def batches(cases: list, workers: int) -> list[list]:
    """``cases`` cut into batches, in order: at most 4 cases each (a worker process and its
    cache serve all the batches it is given; a small batch keeps the progress fine and loses
    little to Ctrl-C), and several per worker so that the last ones balance the load."""
    size = batch_size(len(cases), workers)
    return [cases[i:i + size] for i in range(0, len(cases), size)]


def batch_size(count: int, workers: int) -> int:
    """The size of the batches of :func:`batches` for ``count`` cases on ``workers``."""
    return max(1, min(4, count // max(1, 4 * workers)))
