"""Bounds on the work one request may ask for, and a notice before a large one starts.

Every count a user gives (replay frames, check samples, Monte Carlo samples, tuning trials,
sweep cases) is checked here by the library function that does the work, so the Python API and
the command line refuse the same requests with the same message. A count over its bound is an
error that says the bound and why; a count under it whose estimated cost is large (more than
:data:`NOTICE_S` seconds or :data:`NOTICE_BYTES` bytes) is announced in one line on stderr
before the work starts: how long and how much memory (and disk) it will take.

The per-item costs were measured on the elbow and the Panda (one core of a shared 2-core
machine), a run's steps with the backend it will use (the compiled one when it is built, else
the Python code); they give the order of magnitude, not a promise.
"""

from __future__ import annotations

import math
import sys

from .errors import ConfigError, TdbsError

__all__ = ["MAX_RUNS", "MAX_CHECK_SAMPLES", "MAX_FRAMES", "MAX_PAGE_FRAMES", "NOTICE_S",
           "NOTICE_BYTES", "bound_count", "run_cost", "announce", "announce_runs"]

#: the most closed-loop runs one sweep, Monte Carlo or tuning asks for (each is a run folder
#: on disk; 1e5 samples give a failure rate to ±0.3 % at 95 % confidence)
MAX_RUNS = 100_000
#: the most points of a path ``tdbs check`` evaluates (about 1.5 ms and 1 kB each: 2.5 min)
MAX_CHECK_SAMPLES = 100_000
#: the most frames a replay animates (about 0.7 ms, 12 kB of memory and 3 kB of page each)
MAX_FRAMES = 50_000
#: the most frames a page animates (``tdbs replay --html``, ``tdbs report``): the page holds
#: n float32 joint positions a frame and the browser computes the poses (about 50 B of page
#: and, per visual, 28 B of the browser's memory a frame; 500 000 frames: 4.6 h at 30 fps)
MAX_PAGE_FRAMES = 500_000
#: a request estimated to take longer than this [s], or more memory or disk than
#: NOTICE_BYTES [B], is announced before it starts
NOTICE_S = 30.0
NOTICE_BYTES = 500e6

#: measured costs: check, per path point [s], [B]
CHECK_POINT_S, CHECK_POINT_B = 1.5e-3, 1e3
#: replay, per frame [s], memory [B], page [B]
FRAME_S, FRAME_B, FRAME_PAGE_B = 0.7e-3, 12e3, 3e3
#: a page's replay, per frame [s], memory [B], page [B] (a 7-joint arm's; measured on the
#: elbow: 108 001 frames in 0.4 s)
PAGE_FRAME_S, PAGE_FRAME_B, PAGE_FRAME_PAGE_B = 4e-6, 200.0, 40.0
#: a run: start-up (load, build) [s], per integration step [s] and per sample on disk [B]
RUN_START_S, STEP_S, SAMPLE_DISK_B = 0.3, 1e-4, 300.0
#: a run's integration step on the compiled backend [s] (Simulation 1: 10 000 steps in 0.06 s)
COMPILED_STEP_S = 6e-6
#: a run's line in a study's table on disk (cases.jsonl) [B]
ROW_DISK_B = 2e3
#: a run's log in memory, per sample [B] (a 7-joint pose task's: tdbs.config.MAX_SAMPLES)
SAMPLE_MEMORY_B = 400.0
#: Monte Carlo planning, per sample [s], [B]
PLAN_S, PLAN_B = 1e-3, 2e3
_last = [""]      # the last notice: one request announced once though planned twice


def bound_count(count, *, key: str, limit: int, unit: str, why: str,
                error: type[TdbsError] = ConfigError, file=None, hint: str | None = None) -> int:
    """``count`` as an int, or ``error`` naming ``key`` if it is not a whole number in
    [1, ``limit``] (``why``: the reason for the bound, in the message)."""
    try:
        number = float(count)
    except (TypeError, ValueError):
        raise error(f"{key} is a whole number of {unit}, got {count!r}", key=key,
                    file=file) from None
    if not math.isfinite(number) or number != int(number) or number < 1:
        raise error(f"{key} is a whole number of {unit} >= 1, got {count!r}", key=key,
                    file=file)
    if number > limit:
        shown = f"{number:,.0f}" if number < 1e5 else f"{number:.3g}"
        raise error(f"{key} asks for {shown} {unit}, more than the {limit:,} one request "
                    f"may ({why})", key=key, file=file,
                    hint=hint or f"ask for at most {limit:,}")
    return int(number)


def run_cost(config, compiled: bool | None = None) -> tuple[float, float]:
    """(seconds, samples) of one closed-loop run of a :class:`~tdbs.config.RunConfig`, on the
    compiled backend (``compiled``; None: when it is built and not turned off) or in Python."""
    if compiled is None:
        from . import kernel

        compiled = kernel.available()
    samples = config.simulation.duration / config.controller.period
    step = COMPILED_STEP_S if compiled else STEP_S
    return RUN_START_S + samples * config.substeps * step, samples


def announce(what: str, seconds: float, memory: float = 0.0, disk: float = 0.0,
             stream=None) -> bool:
    """Say on ``stream`` (stderr) in one line how long and how much memory and disk ``what``
    will take, if it is large (see the module's docstring); True if it said so."""
    if seconds < NOTICE_S and max(memory, disk) < NOTICE_BYTES:
        return False
    parts = [f"about {_duration(seconds)}"]
    if memory:
        parts.append(f"{_size(memory)} of memory")
    if disk:
        parts.append(f"{_size(disk)} on disk")
    line = f"tdbs: {what}: {', '.join(parts)} (estimated before it starts)"
    if line != _last[0]:
        _last[0] = line
        print(line, file=stream or sys.stderr, flush=True)
    return True


def announce_runs(what: str, runs: int, config, jobs=None, *, folders: bool = True) -> bool:
    """:func:`announce` ``runs`` closed-loop runs of ``config`` on ``jobs`` processes
    (None: all cores), each written to a run folder (``folders``) or to a line of a table."""
    import os

    seconds, samples = run_cost(config)
    workers = max(1, min(runs, jobs or os.cpu_count() or 1))
    return announce(f"{what} ({runs:,} runs on {workers} process"
                    f"{'es' if workers > 1 else ''})", runs * seconds / workers,
                    workers * samples * SAMPLE_MEMORY_B,
                    runs * (samples * SAMPLE_DISK_B if folders else ROW_DISK_B))


def _duration(seconds: float) -> str:
    for unit, size in (("h", 3600.0), ("min", 60.0)):
        if seconds >= size:
            return f"{seconds / size:.2g} {unit}"
    return f"{seconds:.2g} s"


def _size(size: float) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if size >= scale:
            return f"{size / scale:.3g} {unit}"
    return f"{size:.0f} B"
