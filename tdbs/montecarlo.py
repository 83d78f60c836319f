"""Monte Carlo over the uncertainty: sampled configs, closed loops, a table, statistics, plots.

The config's ``montecarlo:`` section names the sampled keys (any numeric config key: the
estimate factors ``uncertainty.*``, ``payload.mass``, ``uncertainty.tool``,
``plant.disturbance``, a gain, ...) and a distribution for each (``docs/montecarlo.md``).
Sample ``i`` of seed ``s`` draws its values from its own generator,
``numpy.random.default_rng([s, i])``, so a sample's values depend on the seed and its index
only: the same seed gives the same table value for value, on one core, many, or a Dask
cluster, and a larger ``--samples`` extends a finished Monte Carlo without changing the
samples it has.

Each sample is one case of the sweep machinery (:func:`tdbs.sweep.run_cases`), run in batches
by workers that build the robot once (:mod:`tdbs.batch`); a finished sample is one line of
``cases.jsonl``, which a resumed Monte Carlo reads. ``keep_runs`` (``--keep-runs``) also writes
each sample's run folder ``sample_00000/`` (``result.npz``, ``summary.json``).
The table ``montecarlo.csv`` has one row per sample; ``montecarlo.json`` the statistics
(failure rate, percentiles, rank correlations); ``max_error.png`` the distribution of the
maximum error and ``influence.png`` the error against the most influential parameter.

The parent process holds no sample's case or row: the cases are made as they are sent
(:class:`SampleCases`), each row's figures go into the columns of :class:`Columns` as it
arrives (about 0.2 kB a sample: the sampled values, the figures, the status), and the
statistics, the table (written row by row) and the plots are made from those columns, so
the memory of a study hardly grows with its samples.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .atomic import atomic_write, atomic_write_text
from .config import MonteCarloConfig, RunConfig, load_config
from .errors import ConfigError, OutputExists
from .results import STOPPED_EARLY, jsonable
from .study_files import MONTECARLO_CSV, TABLES, sample_name
from .sweep import Case, locks_study, run_cases, scheduler_address

__all__ = ["sample_values", "make_samples", "run_montecarlo", "statistics", "Columns",
           "Table", "SampleCases", "SampleValues", "METRICS"]

#: statuses of runs that stopped before the end, ranked worst in the rank correlations
STOPPED = STOPPED_EARLY

#: figures of each sample's run, in the table after the sampled values
METRICS = ("max_error_m", "max_error_after_transient_m", "rms_error_m", "final_error_m",
           "saturation_fraction")


def sample_values(spec: MonteCarloConfig, seed: int, index: int) -> dict[str, float]:
    """The sampled values of sample ``index`` of ``seed``, one per parameter of ``spec``.

    ``uniform``: low + (high − low) U. ``normal``: the normal of ``mean``, ``std`` truncated
    to [low, high], by the inverse of its distribution function at a uniform U.
    """
    from scipy.special import ndtr, ndtri

    rng = np.random.default_rng([seed, index])
    uniforms = rng.random(len(spec.parameters))
    values = {}
    for (key, p), u in zip(spec.parameters.items(), uniforms, strict=True):
        if p.distribution == "uniform":
            value = p.low + (p.high - p.low) * u
        else:
            a, b = ndtr((p.low - p.mean) / p.std), ndtr((p.high - p.mean) / p.std)
            value = p.mean + p.std * ndtri(a + (b - a) * u)
        values[key] = float(min(max(value, p.low), p.high))
    return values


def _spec(config: RunConfig) -> MonteCarloConfig:
    if config.montecarlo is None:
        raise ConfigError("the config has no 'montecarlo' section: nothing to sample",
                          file=config.source, key="montecarlo",
                          hint="add montecarlo.parameters (docs/montecarlo.md), e.g. "
                          "configs/elbow_montecarlo.yaml")
    return config.montecarlo


def _check_keys(path, config: RunConfig, fixed) -> None:
    """Every sampled key names a number of the config, and both its bounds are valid."""
    dumped = config.model_dump()
    params = config.montecarlo.parameters
    for key in params:
        where = f"montecarlo.parameters.{key}"
        node = dumped
        for part in key.split("."):
            if not isinstance(node, dict) or part not in node:
                raise ConfigError("not a key of the run configuration", file=path, key=where,
                                  hint="give the full key path, e.g. uncertainty.kinematics")
            node = node[part]
        numeric = node is None or (isinstance(node, (int, float)) and not isinstance(node, bool))
        if key.split(".")[0] == "montecarlo" or not numeric:
            raise ConfigError("is not a number of the run configuration", file=path,
                              key=where, hint="sample numeric keys only")
    for side in ("low", "high"):
        try:  # all bounds of one side at once; one by one only to name a bad one
            load_config(path, [*fixed, *((k, getattr(p, side)) for k, p in params.items())])
            continue
        except ConfigError:
            pass
        for key, p in params.items():
            bound = getattr(p, side)
            try:
                load_config(path, [*fixed, (key, bound)])
            except ConfigError as exc:
                raise ConfigError(f"the bound {bound} is not a valid value: {exc.message}",
                                  file=path, key=f"montecarlo.parameters.{key}",
                                  hint="move low/high into the valid range") from None


class _OnDemand(Sequence):
    """A read-only sequence whose items are made when read (``_make(i)``); a slice is a
    list; equal to any sequence of equal items."""

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        return self._make(range(len(self))[index])

    def __eq__(self, other):
        return (isinstance(other, Sequence) and len(self) == len(other)
                and all(a == b for a, b in zip(self, other, strict=True)))

    __hash__ = None


class _Drawn(_OnDemand):
    """The samples of a Monte Carlo, one row of ``drawn`` (N × parameters, the sampled values)
    each, made on demand: a study of many samples holds 8 B a sampled value, not an object
    per sample."""

    def __init__(self, path, fixed, keys, drawn: np.ndarray):
        self.path, self.fixed, self.keys, self.drawn = str(path), tuple(fixed), tuple(keys), drawn

    def __len__(self) -> int:
        return len(self.drawn)

    def _values(self, i: int) -> tuple:
        return tuple(zip(self.keys, self.drawn[i].tolist(), strict=True))


class SampleCases(_Drawn):
    """The cases of a Monte Carlo (:class:`tdbs.sweep.Case`), ``sample_00000`` on."""

    def _make(self, i: int):
        return Case(self.path, self.fixed + self._values(i), sample_name(i))


class SampleValues(_Drawn):
    """The sampled values of each sample, ``{key: value}``."""

    def _make(self, i: int) -> dict[str, float]:
        return dict(self._values(i))


def make_samples(path, samples: int, seed: int, fixed=()) -> tuple[RunConfig, SampleCases,
                                                                   SampleValues]:
    """The cases of a Monte Carlo: the config, one case per sample, and the sampled values
    (both sequences made on demand from one array of the values).

    Args:
        path: the run configuration, with a ``montecarlo`` section.
        samples: number of samples N (≥ 1).
        seed: the random seed (≥ 0).
        fixed: ``(key.path, value)`` overrides applied to every sample (``--set``).
    """
    from . import budget

    if isinstance(samples, (int, float)) and not isinstance(samples, bool) and samples < 1:
        raise ConfigError(f"needs at least one sample, got {samples}", key="--samples")
    samples = budget.bound_count(samples, key="--samples", limit=budget.MAX_RUNS,
                                 unit="samples", why="each is a run and a folder on disk; "
                                 f"{budget.MAX_RUNS:,} give a failure rate to ±0.3 % (95 %)")
    budget.announce(f"planning {samples:,} Monte Carlo samples", samples * budget.PLAN_S,
                    samples * budget.PLAN_B)
    if seed < 0:
        raise ConfigError(f"the seed must be >= 0, got {seed}", key="--seed")
    fixed = list(fixed)
    config = load_config(path, fixed)
    spec = _spec(config)
    _check_keys(path, config, fixed)
    keys = list(spec.parameters)
    drawn = np.empty((samples, len(keys)))
    for i in range(samples):
        drawn[i] = list(sample_values(spec, seed, i).values())
    return (config, SampleCases(path, fixed, keys, drawn),
            SampleValues(path, fixed, keys, drawn))


def _failed(row: dict, tolerance: float | None) -> bool:
    if row.get("status") != "ok":
        return True
    late = row.get("max_error_after_transient_m")
    return tolerance is not None and late is not None and late > tolerance


class Columns:
    """A Monte Carlo's table as columns, filled row by row as the samples finish (``add``):
    the sampled values, the figures of :data:`METRICS` (with which are present), the status,
    whether the sample failed, its loop's time; the messages of the rows that have one.
    About 0.2 kB a sample for 14 sampled parameters; the statistics, the table and the plots
    read it."""

    def __init__(self, keys, drawn: np.ndarray, tolerance: float | None = None):
        n = len(drawn)
        self.keys, self.drawn, self.tolerance = list(keys), drawn, tolerance
        self.status = ["interrupted"] * n      # one shared str a row: 8 B
        self.failed = np.ones(n, dtype=bool)
        self.metrics = np.zeros((n, len(METRICS)))
        self.present = np.zeros((n, len(METRICS)), dtype=bool)
        self.wall = np.zeros(n)
        self.resumed = np.zeros(n, dtype=bool)
        self.messages: dict[int, object] = {}

    @classmethod
    def of(cls, table, keys, tolerance=None) -> Columns:
        """The columns of a table given as a list of rows (each with ``failed`` and its
        sampled values under ``keys``)."""
        columns = cls(keys, np.array([[r[k] for k in keys] for r in table],
                                     dtype=float).reshape(len(table), len(keys)), tolerance)
        for i, r in enumerate(table):
            columns.add(i, r, failed=bool(r["failed"]))
        return columns

    def __len__(self) -> int:
        return len(self.status)

    def add(self, i: int, row: dict, failed: bool | None = None) -> None:
        """Sample ``i``'s row (its run's summary figures, or its error)."""
        status = row.get("status", "error")
        self.status[i] = status
        self.failed[i] = _failed(row, self.tolerance) if failed is None else failed
        for j, metric in enumerate(METRICS):
            value = row.get(metric)
            self.present[i, j] = value is not None
            self.metrics[i, j] = 0.0 if value is None else value
        self.wall[i] = row.get("wall_time_s") or 0.0
        self.resumed[i] = bool(row.get("resumed"))
        message = row.get("message", "")
        if message != "":
            self.messages[i] = message
        else:
            self.messages.pop(i, None)

    def metric(self, name: str, rows=None) -> np.ndarray:
        """The values of ``name`` present, in sample order (of ``rows``, a mask, if given)."""
        j = METRICS.index(name)
        mask = self.present[:, j] if rows is None else rows & self.present[:, j]
        return self.metrics[mask, j]

    def row(self, i: int) -> dict:
        """Row ``i`` of the table: sample, status, failed, the sampled values, the figures,
        the message."""
        entry = {"sample": i, "status": self.status[i], "failed": bool(self.failed[i]),
                 **dict(zip(self.keys, self.drawn[i].tolist(), strict=True))}
        entry.update((m, float(self.metrics[i, j]) if self.present[i, j] else None)
                     for j, m in enumerate(METRICS))
        entry["message"] = self.messages.get(i, "")
        return entry


class Table(_OnDemand):
    """The rows of a Monte Carlo's table (:meth:`Columns.row`), made as they are read."""

    def __init__(self, columns: Columns):
        self.columns = columns

    def __len__(self) -> int:
        return len(self.columns)

    def _make(self, i: int) -> dict:
        return self.columns.row(i)


def statistics(table, keys, tolerance: float | None = None) -> dict:
    """Failure rate, percentiles of the errors, and each parameter's rank correlation.

    ``table``: a list of rows, or the :class:`Columns` of one. Percentiles are over the
    samples whose run gave an error figure (every status but ``error``). The influence of a
    parameter is its Spearman rank correlation with the maximum error after the transient
    (with the maximum error when there is none), a sample that stopped early (diverged,
    singular) counting as the worst.
    """
    c = table if isinstance(table, Columns) else Columns.of(table, keys, tolerance)
    statuses = {}
    for status in c.status:
        statuses[status] = statuses.get(status, 0) + 1
    run = np.array([s != "interrupted" for s in c.status], dtype=bool)  # not run: no sample
    n = int(run.sum())
    failed = int(c.failed[run].sum())
    out = {"samples": n, "failed": failed, "failure_rate": failed / n if n else None,
           "statuses": statuses, "tolerance_m": tolerance}
    for metric in ("max_error_m", "max_error_after_transient_m", "rms_error_m"):
        v = c.metric(metric, run)
        out[metric] = ({"p50": float(np.percentile(v, 50)), "p95": float(np.percentile(v, 95)),
                        "max": float(v.max()), "mean": float(v.mean()), "count": int(v.size)}
                       if v.size else None)
    target = ("max_error_after_transient_m" if c.metric("max_error_after_transient_m", run).size
              else "max_error_m")
    out["influence_on"] = target
    out["spearman"] = _spearman(c, run, list(keys), target)
    ranked = [k for k, rho in sorted(out["spearman"].items(), key=lambda kv: -abs(kv[1]))
              if not math.isnan(rho)]
    out["most_influential"] = ranked[0] if ranked else None
    return out


def _spearman(c: Columns, run: np.ndarray, keys, target) -> dict[str, float]:
    from scipy.stats import spearmanr

    # a sample that stopped early (diverged, singular) ranks as the worst
    j = METRICS.index(target)
    stopped = np.array([s in STOPPED for s in c.status], dtype=bool)
    rows = run & (c.present[:, j] | stopped)
    y = np.where(c.present[:, j], c.metrics[:, j], np.inf)[rows]
    result = {}
    for key in keys:
        x = c.drawn[rows, c.keys.index(key)]
        if rows.sum() < 3 or np.ptp(x) == 0 or len(set(y.tolist())) < 2:
            result[key] = float("nan")
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result[key] = float(spearmanr(x, y).statistic)
    return result


def write_table(table, keys, out: Path) -> None:
    """``montecarlo.csv``: one row per sample (rows read one at a time: a :class:`Table` is
    never held whole); floats in full precision (``repr``)."""
    columns = ["sample", "status", "failed", *keys, *METRICS, "message"]

    def write(f) -> None:
        text = io.TextIOWrapper(f, encoding="utf-8", newline="")
        writer = csv.DictWriter(text, fieldnames=columns, lineterminator="\n")
        writer.writeheader()
        for row in table:
            writer.writerow({k: ("" if row.get(k) is None else repr(row[k])
                                 if isinstance(row.get(k), float) else row.get(k))
                             for k in columns})
        text.flush()
        text.detach()                         # the atomic write syncs and closes the file

    atomic_write(out / MONTECARLO_CSV, write)


def plot_montecarlo(table, stats: dict, out: Path, title: str = "", keys=None) -> None:
    """``max_error.png`` (histograms) and ``influence.png`` (error against a parameter).
    ``table``: a list of rows (with ``keys``, the sampled keys, given) or its
    :class:`Columns`."""
    from .plots import figure, legend, save_png

    c = table if isinstance(table, Columns) else Columns.of(
        table, keys if keys is not None else [k for k in stats.get("spearman", {})])
    fig, ax = figure((7, 4))
    for metric, label in (("max_error_m", "max error"),
                          ("max_error_after_transient_m", "max error after the transient")):
        v = c.metric(metric)
        if v.size:
            ax.hist(1e3 * v, bins=min(40, max(5, v.size // 5)), alpha=0.6, label=label)
            p95 = stats[metric]["p95"] if stats.get(metric) else None
            if p95 is not None:
                ax.axvline(1e3 * p95, ls="--", lw=1, color=ax.patches[-1].get_facecolor(),
                           label=f"95th percentile {1e3 * p95:.3f} mm")
    ax.set_xlabel("‖X − X_d‖ [mm]")
    ax.set_ylabel("samples")
    legend(ax, loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(f"{title}: {len(c)} samples, failure rate "
                 f"{100 * (stats['failure_rate'] or 0):.1f} %")
    save_png(fig, out / "max_error.png")

    key = stats.get("most_influential")
    if key is None:
        return
    target = stats["influence_on"]
    j, k = METRICS.index(target), c.keys.index(key)
    present = c.present[:, j]
    fig, ax = figure((7, 4))
    for failed, marker, label in ((False, "o", "ok"), (True, "x", "failed")):
        rows = present & (c.failed == failed)
        if rows.any():
            x, y = c.drawn[rows, k], c.metrics[rows, j]
            ax.plot(x, 1e3 * y, marker, ms=4, ls="none", alpha=0.7, label=label)
    shown = c.metrics[present & (c.metrics[:, j] != 0), j].tolist()
    early = c.drawn[~present, k].tolist()
    if early and shown:  # stopped before the transient ended: drawn on the top edge
        ax.plot(early, [1.5e3 * max(shown)] * len(early), "^", ms=4, ls="none", color="C3",
                label="stopped before the transient ended")
    if shown and max(shown) > 20 * min(shown):
        ax.set_yscale("log")
    ax.set_xlabel(key)
    ax.set_ylabel(f"{target.replace('_m', '').replace('_', ' ')} [mm]")
    legend(ax, loc="best", fontsize=8)
    ax.grid(alpha=0.3, which="both")
    ax.set_title(f"{title}: against the most influential parameter "
                 f"(Spearman {stats['spearman'][key]:+.2f})")
    save_png(fig, out / "influence.png")


@locks_study
def run_montecarlo(path, out, *, samples: int, seed: int, fixed=(), jobs=None, force=False,
                   scheduler=None, progress=None, plots: bool | None = None,
                   keep_runs: bool = False) -> dict:
    """Run a Monte Carlo and write its table, statistics and plots into ``out``.

    Args:
        path: the run configuration with its ``montecarlo`` section.
        samples, seed: N and the seed.
        fixed: ``(key.path, value)`` overrides for every sample.
        jobs, force, scheduler: as :func:`tdbs.sweep.run_cases`.
        progress: callable(sample name) after each sample.
        plots: per-sample plots; None: off unless ``output.plots`` is set in ``fixed``.
        keep_runs: write each sample's run folder (``sample_00000/``); by default none: the
            samples' rows go to ``cases.jsonl`` (what a resumed Monte Carlo reads).

    Returns:
        ``{"table": rows, "statistics": ..., "out": folder}``; the rows a :class:`Table`,
        made from the columns as they are read.
    """
    out = Path(out)
    config, cases, values = make_samples(path, samples, seed, fixed)
    spec = config.montecarlo
    keys = list(spec.parameters)
    meta_path = out / TABLES["montecarlo"]
    if meta_path.exists() and not force:
        earlier = json.loads(meta_path.read_text())
        if earlier.get("seed") != seed or earlier.get("spec") != spec.model_dump():
            raise OutputExists(f"this folder holds a Monte Carlo with seed {earlier.get('seed')}"
                               " or another spec", file=out,
                               hint="pass --force to overwrite it, or --out another folder")
    if plots is None and not any(k == "output.plots" for k, _ in fixed):
        plots = False
    workers = "dask" if scheduler_address(scheduler) else (jobs or "all cores")
    columns = Columns(keys, values.drawn, spec.tolerance)
    wall = time.perf_counter()
    run_cases(cases, out, jobs=jobs, force=force, progress=progress, scheduler=scheduler,
              plots=plots if keep_runs else False, keep_runs=keep_runs, sink=columns.add)
    wall = time.perf_counter() - wall
    stats = statistics(columns, keys, spec.tolerance)
    table = Table(columns)
    write_table(table, keys, out)
    meta = {"config": str(path), "seed": seed, "samples": samples,
            "overrides": [f"{k}={json.dumps(v)}" for k, v in fixed],
            "spec": spec.model_dump(), "statistics": stats,
            "timing": {"wall_s": wall, "workers": workers,
                       "loops_s": sum(columns.wall[~columns.resumed].tolist()),
                       "resumed": int(columns.resumed.sum())}}
    atomic_write_text(meta_path, json.dumps(jsonable(meta), indent=2) + "\n")
    if stats["samples"]:                   # none, when interrupted before the first finished
        plot_montecarlo(columns, stats, out, title=config.name or Path(path).stem)
    return {"table": table, "statistics": stats, "out": out}

