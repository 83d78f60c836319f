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
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
import warnings
from pathlib import Path

import numpy as np

from .config import MonteCarloConfig, RunConfig, load_config
from .errors import ConfigError, OutputExists
from .results import STOPPED_EARLY, atomic_write_text, jsonable
from .sweep import Case, locks_study, run_cases, scheduler_address

__all__ = ["sample_values", "make_samples", "run_montecarlo", "statistics",
           "METRICS"]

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


def make_samples(path, samples: int, seed: int, fixed=()) -> tuple[RunConfig, list[Case],
                                                                   list[dict]]:
    """The cases of a Monte Carlo: the config, one case per sample, and the sampled values.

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
    cases, values = [], []
    for i in range(samples):
        drawn = sample_values(spec, seed, i)
        cases.append(Case(str(path), tuple(fixed) + tuple(drawn.items()), f"sample_{i:05d}"))
        values.append(drawn)
    return config, cases, values


def _failed(row: dict, tolerance: float | None) -> bool:
    if row.get("status") != "ok":
        return True
    late = row.get("max_error_after_transient_m")
    return tolerance is not None and late is not None and late > tolerance


def _table_rows(values, rows, tolerance) -> list[dict]:
    table = []
    for i, (drawn, row) in enumerate(zip(values, rows, strict=True)):
        entry = {"sample": i, "status": row.get("status", "error"),
                 "failed": _failed(row, tolerance), **drawn}
        entry.update({m: row.get(m) for m in METRICS})
        entry["message"] = row.get("message", "")
        table.append(entry)
    return table


def statistics(table: list[dict], keys, tolerance: float | None = None) -> dict:
    """Failure rate, percentiles of the errors, and each parameter's rank correlation.

    Percentiles are over the samples whose run gave an error figure (every status but
    ``error``). The influence of a parameter is its Spearman rank correlation with the
    maximum error after the transient (with the maximum error when there is none), a sample
    that stopped early (diverged, singular) counting as the worst.
    """
    statuses = {}
    for r in table:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    table = [r for r in table if r["status"] != "interrupted"]   # not run: not a sample
    n = len(table)
    failed = sum(bool(r["failed"]) for r in table)
    out = {"samples": n, "failed": failed, "failure_rate": failed / n if n else None,
           "statuses": statuses, "tolerance_m": tolerance}
    for metric in ("max_error_m", "max_error_after_transient_m", "rms_error_m"):
        v = np.array([r[metric] for r in table if r.get(metric) is not None], dtype=float)
        out[metric] = ({"p50": float(np.percentile(v, 50)), "p95": float(np.percentile(v, 95)),
                        "max": float(v.max()), "mean": float(v.mean()), "count": int(v.size)}
                       if v.size else None)
    target = ("max_error_after_transient_m"
              if any(r.get("max_error_after_transient_m") is not None for r in table)
              else "max_error_m")
    out["influence_on"] = target
    out["spearman"] = _spearman(table, keys, target)
    ranked = [k for k, rho in sorted(out["spearman"].items(), key=lambda kv: -abs(kv[1]))
              if not math.isnan(rho)]
    out["most_influential"] = ranked[0] if ranked else None
    return out


def _spearman(table, keys, target) -> dict[str, float]:
    from scipy.stats import spearmanr

    # a sample that stopped early (diverged, singular) ranks as the worst
    rows = [r for r in table if r.get(target) is not None or r["status"] in STOPPED]
    y = np.array([np.inf if r.get(target) is None else r[target] for r in rows], dtype=float)
    result = {}
    for key in keys:
        x = np.array([r[key] for r in rows], dtype=float)
        if len(rows) < 3 or np.ptp(x) == 0 or len(set(y.tolist())) < 2:
            result[key] = float("nan")
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result[key] = float(spearmanr(x, y).statistic)
    return result


def write_table(table: list[dict], keys, out: Path) -> None:
    """``montecarlo.csv``: one row per sample; floats in full precision (``repr``)."""
    columns = ["sample", "status", "failed", *keys, *METRICS, "message"]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in table:
        writer.writerow({k: ("" if row.get(k) is None else repr(row[k])
                             if isinstance(row.get(k), float) else row.get(k)) for k in columns})
    atomic_write_text(out / "montecarlo.csv", buffer.getvalue())


def plot_montecarlo(table: list[dict], stats: dict, out: Path, title: str = "") -> None:
    """``max_error.png`` (histograms) and ``influence.png`` (error against a parameter)."""
    from .plots import figure, save_png

    fig, ax = figure((7, 4))
    for metric, label in (("max_error_m", "max error"),
                          ("max_error_after_transient_m", "max error after the transient")):
        v = np.array([r[metric] for r in table if r.get(metric) is not None], dtype=float)
        if v.size:
            ax.hist(1e3 * v, bins=min(40, max(5, v.size // 5)), alpha=0.6, label=label)
            p95 = stats[metric]["p95"] if stats.get(metric) else None
            if p95 is not None:
                ax.axvline(1e3 * p95, ls="--", lw=1, color=ax.patches[-1].get_facecolor(),
                           label=f"95th percentile {1e3 * p95:.3f} mm")
    ax.set_xlabel("‖X − X_d‖ [mm]")
    ax.set_ylabel("samples")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(f"{title}: {len(table)} samples, failure rate "
                 f"{100 * (stats['failure_rate'] or 0):.1f} %")
    save_png(fig, out / "max_error.png")

    key = stats.get("most_influential")
    if key is None:
        return
    target = stats["influence_on"]
    fig, ax = figure((7, 4))
    for failed, marker, label in ((False, "o", "ok"), (True, "x", "failed")):
        pts = [(r[key], r[target]) for r in table
               if r.get(target) is not None and bool(r["failed"]) == failed]
        if pts:
            x, y = np.array(pts).T
            ax.plot(x, 1e3 * y, marker, ms=4, ls="none", alpha=0.7, label=label)
    shown = [r[target] for r in table if r.get(target)]
    early = [r[key] for r in table if r.get(target) is None]
    if early and shown:  # stopped before the transient ended: drawn on the top edge
        ax.plot(early, [1.5e3 * max(shown)] * len(early), "^", ms=4, ls="none", color="C3",
                label="stopped before the transient ended")
    if shown and max(shown) > 20 * min(shown):
        ax.set_yscale("log")
    ax.set_xlabel(key)
    ax.set_ylabel(f"{target.replace('_m', '').replace('_', ' ')} [mm]")
    ax.legend(loc="best", fontsize=8)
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
        ``{"table": rows, "statistics": ..., "out": folder}``.
    """
    out = Path(out)
    config, cases, values = make_samples(path, samples, seed, fixed)
    spec = config.montecarlo
    keys = list(spec.parameters)
    meta_path = out / "montecarlo.json"
    if meta_path.exists() and not force:
        earlier = json.loads(meta_path.read_text())
        if earlier.get("seed") != seed or earlier.get("spec") != spec.model_dump():
            raise OutputExists(f"this folder holds a Monte Carlo with seed {earlier.get('seed')}"
                               " or another spec", file=out,
                               hint="pass --force to overwrite it, or --out another folder")
    if plots is None and not any(k == "output.plots" for k, _ in fixed):
        plots = False
    workers = "dask" if scheduler_address(scheduler) else (jobs or "all cores")
    wall = time.perf_counter()
    rows = run_cases(cases, out, jobs=jobs, force=force, progress=progress,
                     scheduler=scheduler, plots=plots if keep_runs else False,
                     keep_runs=keep_runs)
    wall = time.perf_counter() - wall
    table = _table_rows(values, rows, spec.tolerance)
    stats = statistics(table, keys, spec.tolerance)
    write_table(table, keys, out)
    meta = {"config": str(path), "seed": seed, "samples": samples,
            "overrides": [f"{k}={json.dumps(v)}" for k, v in fixed],
            "spec": spec.model_dump(), "statistics": stats,
            "timing": {"wall_s": wall, "workers": workers,
                       "loops_s": sum(r.get("wall_time_s") or 0.0 for r in rows
                                      if not r.get("resumed")),
                       "resumed": sum(bool(r.get("resumed")) for r in rows)}}
    atomic_write_text(meta_path, json.dumps(jsonable(meta), indent=2) + "\n")
    if stats["samples"]:                   # none, when interrupted before the first finished
        plot_montecarlo(table, stats, out, title=config.name or Path(path).stem)
    return {"table": table, "statistics": stats, "out": out}

