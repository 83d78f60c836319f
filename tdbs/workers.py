"""Where a study's cases run: local worker processes or a Dask cluster, a few batches of
cases in flight at a time (:mod:`tdbs.batch` runs a batch inside a worker).

:func:`run_local` and :func:`run_on_dask` take the cases to run as ``(index, case)`` pairs,
made as they are asked for, and hand each finished case's row to ``finished(index, case,
row)`` (:func:`tdbs.sweep.run_cases` journals it and gives it to the study), so the process
that runs a study holds the batches in flight, not the study's cases or rows. Local worker
processes can be kept for several calls (:class:`Workers`: the generations of a tuning).
"""

from __future__ import annotations

import itertools
import json
import multiprocessing
import os
import signal
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

from .errors import ConfigError

__all__ = ["Workers", "run_local", "run_on_dask", "IN_FLIGHT"]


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


def run_local(todo, count: int, out: Path, jobs, plots, finished, keep_runs: bool,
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


def run_on_dask(todo, count: int, out: Path, address: str, plots, finished,
                keep_runs: bool) -> None:
    """The ``count`` cases of ``todo`` (``(index, case)`` pairs) on the Dask cluster at
    ``address``, their files (with ``keep_runs``) brought back into ``out``."""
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
                remote = [replace(c, config=str(Path(c.config).resolve())) for _, c in chunk]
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
