"""Where a study's cases run: a :class:`Runner`, chosen once by :func:`open_runner` (local
worker processes, :class:`LocalRunner`, or a Dask cluster, :class:`DaskRunner`), with a few
batches of cases in flight at a time (:mod:`tdbs.batch` runs a batch inside a worker).

Every runner has the one method :meth:`Runner.run`: it takes the cases to run as ``(index,
case)`` pairs, made as they are asked for, and hands each finished case's row to
``finished(index, case, row)`` (:func:`tdbs.sweep.run_cases` journals it and gives it to the
study), so the process that runs a study holds the batches in flight, not the study's cases or
rows. A runner is a context manager that keeps its processes (or its connection to the
cluster, and the inputs it sent there) for several calls: the generations of a tuning.

On Dask the workers need not share the client's disk: each case's inputs (its config, robot
folder, meshes: :mod:`tdbs.bundle`) go to the workers by content, once, and the run folders a
study keeps come back to the client's folder. tdbs's notices given in a worker (the compiled
loop falling back to Python, a duration of no whole number of periods) come back with the
rows and are said once, in this process (:meth:`Runner.say`), wherever the cases ran.
"""

from __future__ import annotations

import itertools
import json
import multiprocessing
import os
import signal
import sys
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

from .errors import ConfigError, TdbsError

__all__ = ["Runner", "LocalRunner", "DaskRunner", "open_runner", "scheduler_address",
           "IN_FLIGHT"]


def scheduler_address(scheduler: str | None = None) -> str | None:
    """The Dask scheduler to use: ``scheduler``, else ``$TDBS_SCHEDULER``, else None (local)."""
    address = scheduler if scheduler is not None else os.environ.get("TDBS_SCHEDULER", "")
    return address.strip() or None


def open_runner(scheduler: str | None = None, jobs: int | None = None) -> Runner:
    """The runner of a study: on the Dask scheduler ``scheduler`` (or ``$TDBS_SCHEDULER``,
    :func:`scheduler_address`), else ``jobs`` local processes (default: all cores)."""
    address = scheduler_address(scheduler)
    return DaskRunner(address) if address else LocalRunner(jobs)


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


class Runner:
    """Where a study's cases run (see the module's docstring). A context manager: what it
    holds (processes, a connection) is let go on exit, at once if the block raised."""

    #: local worker processes asked for (None: all cores; on Dask: the cluster's)
    jobs: int | None = None
    #: the notices already said, by (class, text)
    _said: set | None = None

    def say(self, notices) -> None:
        """Give this process the notices its workers collected, each once per runner (the
        command line prints them as ``tdbs: note: ...``)."""
        said = self.__dict__.setdefault("_said", set())
        for notice in notices:
            key = (type(notice).__name__, str(notice))
            if key not in said:
                said.add(key)
                warnings.warn(notice, stacklevel=2)

    def run(self, todo, count: int, out: Path, *, plots, keep_runs: bool, finished) -> None:
        """Run the ``count`` cases of ``todo`` (``(index, case)`` pairs), each into
        ``out/<case name>/`` when ``keep_runs`` (else into no folder), with per-case
        ``plots`` (None: as each config says); give each row to ``finished(index, case,
        row)`` as it comes. Ctrl-C inside: the workers are stopped and it is raised."""
        raise NotImplementedError

    def stop(self) -> None:
        """Let go of everything now (an interrupted study)."""

    def close(self) -> None:
        """Let go of everything once the cases are done."""

    def __enter__(self) -> Runner:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        self.stop() if kind is not None else self.close()


class LocalRunner(Runner):
    """Local worker processes, ``jobs`` of them (default: all cores; never more than the
    cases of a call), kept over calls so that their imports and build caches
    (:mod:`tdbs.batch`) serve every call; one case at a time in this process when a call
    has one job."""

    def __init__(self, jobs: int | None = None):
        self.jobs = jobs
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
        if self._pool is not None:
            _stop_workers(self._pool)
            self._pool = None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def run(self, todo, count: int, out: Path, *, plots, keep_runs: bool, finished) -> None:
        from concurrent.futures import FIRST_COMPLETED, wait

        from .batch import batch_size, run_batch, run_batch_noting

        jobs = max(1, min(self.jobs or os.cpu_count() or 1, count))
        folder = str(out) if keep_runs else None
        if jobs == 1:
            for index, case in todo:
                row = run_batch([case], folder, plots)[0]
                finished(index, case, row)
                if row.get("status") == "interrupted":   # Ctrl-C inside the case
                    raise KeyboardInterrupt
            return
        if plots is not False and multiprocessing.get_start_method() == "fork":
            # matplotlib's import and first figure, once here instead of in each worker
            # (forked workers inherit them), and this process needs them for the overlay
            from .plots import preload

            preload()
        chunks = _chunks(todo, batch_size(count, jobs))
        pool = self.pool(jobs)
        try:
            running: dict = {}
            while True:
                for chunk in itertools.islice(chunks, IN_FLIGHT * jobs - len(running)):
                    future = pool.submit(run_batch_noting, [case for _, case in chunk],
                                         folder, plots)
                    running[future] = chunk
                if not running:
                    break
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in done:
                    rows, notices = future.result()
                    self.say(notices)
                    for (index, case), row in zip(running.pop(future), rows, strict=False):
                        finished(index, case, row)
        except BaseException:
            self.stop()
            raise


def _chunks(todo, size: int):
    """``todo`` in lists of ``size`` (the last one shorter), made as they are asked for."""
    todo = iter(todo)
    while chunk := list(itertools.islice(todo, size)):
        yield chunk


class DaskRunner(Runner):
    """The workers of the Dask scheduler at ``address``, connected to on the first call and
    kept until closed. Each case's inputs go to the workers by content (:mod:`tdbs.bundle`):
    a bundle is made once per config (and overrides of its robot or estimate), scattered
    once to every worker (Dask keeps it there while this runner holds it) and unpacked once
    into each worker machine's cache; the run folders a study keeps come back into ``out``
    (its folder need not be shared with the workers)."""

    def __init__(self, address: str):
        self.address = address
        self._client = None
        self._bundles: dict = {}         # bundle.case_key → (config path, digest, future)
        self._futures: dict = {}         # batches in flight → their chunk

    def client(self):
        """The connection to the scheduler (made on first use)."""
        if self._client is not None:
            return self._client
        try:
            from distributed import Client
        except ImportError:
            raise ConfigError("running on a Dask scheduler needs the 'distributed' package",
                              key="--scheduler", hint='pip install "tdbs[dask]", or drop '
                              "--scheduler and unset TDBS_SCHEDULER to use local processes"
                              ) from None
        try:
            self._client = Client(self.address, set_as_default=False)  # its timeout:
        except OSError as exc:                              # distributed.comm.timeouts
            raise ConfigError(f"cannot reach the Dask scheduler at {self.address}: {exc}",
                              key="--scheduler", hint="check the address (tcp://host:8786) "
                              "and that the scheduler runs, or unset TDBS_SCHEDULER") from None
        return self._client

    def _ship(self, case) -> tuple:
        """``(the case as its worker is given it, the digest of its bundle or None, the
        scattered bundle or None)``; each bundle made and sent once."""
        from . import bundle

        key = bundle.case_key(case)
        if key not in self._bundles:
            config, packed = bundle.for_case(case)
            future = (None if packed is None else
                      self.client().scatter(packed, broadcast=True, hash=True))
            self._bundles[key] = (config, None if packed is None else packed.digest, future)
        config, digest, future = self._bundles[key]
        return replace(case, config=config), digest, future

    def run(self, todo, count: int, out: Path, *, plots, keep_runs: bool, finished) -> None:
        from distributed import as_completed

        from .batch import batch_size

        client = self.client()
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        chunks = _chunks(todo, batch_size(count, workers))
        futures = self._futures

        def submit(n: int) -> list:
            """``n`` more batches in flight (fewer at the end); a case whose inputs cannot
            be read here is its error row at once, not a batch."""
            new = []
            while len(new) < n and (chunk := next(chunks, None)) is not None:
                sent, cases, bundles = [], [], {}
                for index, case in chunk:
                    try:
                        remote, digest, bundle = self._ship(case)
                    except TdbsError as exc:   # its inputs cannot be read here: its row
                        finished(index, case, {"case": case.name, "status": "error",
                                               "message": str(exc)})
                        continue
                    sent.append((index, case))
                    cases.append((remote, digest))
                    if digest is not None:
                        bundles[digest] = bundle
                if sent:
                    future = client.submit(_run_batch_remote, cases, bundles, plots,
                                           keep_runs, pure=False, retries=1)
                    futures[future] = sent
                    new.append(future)
            return new

        try:
            running = as_completed(submit(IN_FLIGHT * workers), loop=client.loop)
            for future in running:
                chunk = futures.pop(future)
                try:
                    done, notices = future.result()
                except Exception as exc:  # a worker died twice: a row a case, the rest go on
                    done = [({"case": c.name, "status": "error", "message": "Dask worker "
                              f"failed: {type(exc).__name__}: {exc}"}, {}) for _, c in chunk]
                    notices = []
                self.say(notices)
                for (index, case), (row, files) in zip(chunk, done, strict=False):
                    if files:
                        _save_files(out / case.name, files)
                    finished(index, case, row)
                for new in submit(1):
                    running.add(new)
        except BaseException:
            self.stop()
            raise

    def stop(self) -> None:
        if self._client is not None and self._futures:
            self._client.cancel(list(self._futures))
        self._futures.clear()
        self.close()

    def close(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None
        self._bundles.clear()


def _run_batch_remote(cases, bundles: dict, plots: bool | None, keep_runs: bool
                      ) -> tuple[list[tuple[dict, dict[str, bytes]]], list[Warning]]:
    """Run a batch of ``(case, bundle digest)`` pairs on a Dask worker, each from its bundle
    (``bundles``: digest → :class:`tdbs.bundle.Bundle`, unpacked into this machine's cache
    if not there yet), into scratch folders when the study keeps its runs; return each
    case's row and its run's files, naming the client's paths, and the notices the batch
    gave."""
    import contextlib
    import tempfile

    from .batch import run_batch_noting

    out, said = [], []
    with contextlib.ExitStack() as stack:
        scratch = (stack.enter_context(tempfile.TemporaryDirectory(prefix="tdbs-case-"))
                   if keep_runs else None)
        for case, digest in cases:
            packed = bundles.get(digest)
            root = None if packed is None else packed.unpack()
            with contextlib.nullcontext() if packed is None else packed.serving(root):
                local = case if packed is None else replace(case,
                                                            config=str(packed.local(
                                                                case.config, root)))
                rows, notices = run_batch_noting([local], scratch, plots)
                row = rows[0]
                said += [n for n in notices if str(n) not in map(str, said)]
            files = {}
            folder = None if scratch is None else Path(scratch) / case.name
            if folder is not None and folder.is_dir():
                files = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
            if packed is not None:
                row = packed.to_client(row, root)
                files = {name: (packed.text_to_client(data, root)
                                if name.endswith((".json", ".yaml")) else data)
                         for name, data in files.items()}
            out.append((row, files))
            if row.get("status") == "interrupted":
                break
    return out, said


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
