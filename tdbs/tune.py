"""Choosing the gains of a config's controller (``tdbs tune``): μ, σ, ρ of the
TDC-backstepping law, or the gains another controller's config section names in its
``tuned`` (:mod:`tdbs.controller_config`: e.g. ``tdc`` k_p, k_d; ``adrc`` ω_c, ω_o), each over
its search range.

The objective (default): the run's largest tracking error after the start-up transient
(``max_error_after_transient_m``), with the full-run maximum reported. The constraints: the run
ends ``ok`` (or ``off_track``, judged by the objective itself) with no period at the voltage
limit, and the time-delay estimate converges (``tdbs check``; it does not depend on the
gains, so it is checked once). With ``robust=N`` a trial's error is the worst over the nominal
config and N of its Monte Carlo samples.

The search is scipy's differential evolution (``scipy.optimize.differential_evolution``,
already a dependency) over log10 of each gain, seeded: the same seed gives the same trials and
the same gains. Each generation's trials are run as the cases of a sweep
(:func:`tdbs.sweep.run_cases`): in parallel on local processes or on Dask, in batches by
workers that build the robot once (:mod:`tdbs.batch`), each finished trial a line of
``cases.jsonl`` (with ``keep_runs``, ``--keep-runs``, also its run folder ``trial_NNNNN/``), so
a stopped tuning resumes where it stopped (the same seed asks for the same trials, and those
done are read back). A trial that breaks a constraint scores
1 m + its error + its fraction of periods at the limit, worse than any that keeps them.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ConfigError
from .results import RAN_TO_END
from .sweep import locks_study, scheduler_address

__all__ = ["tune", "GAINS", "DEFAULT_RANGES", "tuned_gains"]

GAINS = ("mu", "sigma", "rho")
#: search ranges [low, high] of μ [1/s], σ [m/s] and ρ [m/s²] (log-uniform): the paper's law
DEFAULT_RANGES = {"mu": (1.0, 50.0), "sigma": (0.005, 1.0), "rho": (0.5, 200.0)}
#: differential evolution's population per generation: POPSIZE × the number of gains
POPSIZE = 5
_RESULTS = ("status", "max_error_m", "max_error_after_transient_m", "max_abs_u_V",
            "saturation_fraction", "feasible", "objective")


def tuned_gains(config) -> dict[str, tuple[float, float]]:
    """The gains ``tdbs tune`` searches for ``config``'s controller and their ranges (its
    section's ``tuned``), or a ConfigError naming ``controller.type``."""
    from .controller_config import CONTROLLER_CONFIGS

    kind = config.controller.type
    tuned = dict(CONTROLLER_CONFIGS[kind].tuned)
    if not tuned:
        names = ", ".join(k for k, v in CONTROLLER_CONFIGS.items() if v.tuned)
        raise ConfigError(f"tdbs tune has no gains to search for controller.type {kind}",
                          file=config.source, key="controller.type",
                          hint=f"it tunes {names}")
    return tuned


@dataclass
class _Trials:
    """The trials asked so far, in order (what makes their folder names reproducible)."""

    config: str
    fixed: tuple
    samples: list            # Monte Carlo overrides of the robust samples ([] : nominal only)
    out: Path
    jobs: int | None
    scheduler: str | None
    force: bool
    progress: object
    rows: list
    objective: str = "late"
    keep_runs: bool = False
    #: where every generation's trials run (:class:`tdbs.workers.Runner`)
    runner: object = None
    #: wall time in the generations [s], the closed loops' time in them [s], runs resumed
    timing: dict = field(default_factory=lambda: {"trials_s": 0.0, "loops_s": 0.0,
                                                  "runs": 0, "resumed": 0})
    #: the gains searched, in order
    gains: tuple = GAINS

    def evaluate(self, points) -> list[float]:
        from .study_files import trial_name
        from .sweep import Case, run_cases

        cases, owners = [], []
        for x in points:
            index = len(self.rows) + len(owners)
            gains = {g: float(round(10 ** v, 12)) for g, v in zip(self.gains, x, strict=True)}
            sets = tuple(self.fixed) + tuple((f"controller.{g}", v) for g, v in gains.items())
            for j, extra in enumerate([()] + self.samples):
                name = trial_name(index) + (f"_s{j:03d}" if j else "")
                cases.append(Case(self.config, sets + tuple(extra), name))
            owners.append((index, gains))
        # --force: the first generation starts the journal afresh; the later ones add to it
        # (each would delete the earlier ones' lines: a resume ran them all again)
        force = self.force and (self.keep_runs or not self.rows)
        start = time.perf_counter()
        table = run_cases(cases, self.out, jobs=self.jobs, force=force,
                          progress=self.progress, scheduler=self.scheduler, plots=False,
                          keep_runs=self.keep_runs, runner=self.runner)
        self.timing["trials_s"] += time.perf_counter() - start
        for row in table:
            self.timing["runs"] += 1
            if row.get("resumed"):
                self.timing["resumed"] += 1
            else:
                self.timing["loops_s"] += row.get("wall_time_s") or 0.0
        if any(row.get("status") == "interrupted" for row in table):
            raise KeyboardInterrupt  # stopped: the trials so far are written, then resumed
        per = 1 + len(self.samples)
        values = []
        for k, (index, gains) in enumerate(owners):
            row = _score(index, gains, table[k * per:(k + 1) * per], self.objective)
            self.rows.append(row)
            values.append(row["objective"])
        return values


#: what a trial minimises: the error after the transient (default), or over the whole run
OBJECTIVES = {"late": "max_error_after_transient_m", "max": "max_error_m"}


def _score(index: int, gains: dict, runs: list[dict], objective: str = "late") -> dict:
    """A trial's row: its gains, its worst run over the samples, and its objective."""
    key = OBJECTIVES[objective]

    def late(r):
        value = r.get(key)
        return math.inf if value is None else value

    worst = max(runs, key=late)
    feasible = all(r.get("status") in RAN_TO_END
                   and (r.get("saturation_fraction") or 0.0) == 0.0 for r in runs)
    error = late(worst)
    if feasible and math.isfinite(error):
        objective = error
    else:
        saturation = max((r.get("saturation_fraction") or 0.0) for r in runs)
        objective = 1.0 + min(error, 1.0) + saturation
        feasible = False
    peak = [max([abs(v) for v in (r.get("max_abs_u_V") or []) if v is not None] or [math.nan])
            for r in runs]
    return {"trial": index, **gains, "status": worst.get("status"),
            "max_error_m": max((r.get("max_error_m") or math.inf) for r in runs),
            "max_error_after_transient_m": max(
                (r.get("max_error_after_transient_m") or math.inf) for r in runs),
            "max_abs_u_V": max(peak),
            "saturation_fraction": max((r.get("saturation_fraction") or 0.0) for r in runs),
            "feasible": feasible, "objective": objective}


@locks_study
def tune(path, out, *, trials: int = 60, seed: int = 0, fixed=(), ranges=None,
         robust=0, objective: str = "late", jobs: int | None = None,
         scheduler: str | None = None, force: bool = False, progress=None,
         keep_runs: bool = False) -> dict:
    """Tune the controller's gains of the config ``path`` (see the module's docstring) into
    ``out``.
    ``path`` may be the config already loaded with ``fixed`` (a :class:`RunConfig`).

    Args:
        trials: the budget of closed-loop trials (rounded to whole generations of
            3 × POPSIZE; at least two generations).
        seed: the search's seed (the same seed, the same trials and gains).
        fixed: ``(key.path, value)`` overrides of every trial (``--set``).
        ranges: ``{gain: (low, high)}`` in place of :data:`DEFAULT_RANGES` (low > 0).
        robust: score each trial over N Monte Carlo samples too (the config's section), or
            over the given samples: a list of ``((key.path, value), ...)`` overrides each
            (:func:`tdbs.benchmark.tune_gains` draws them apart from its own samples).
        objective: ``late`` (the error after the transient) or ``max`` (over the whole run).
        keep_runs: also write each trial's run folder (by default only ``cases.jsonl``).

    Returns:
        ``{"best": {mu, sigma, rho}, "best_row": ..., "trials": rows, "baseline": row}``; in
        ``out``: ``trials.csv``, ``tune.json``, ``tuned.yaml`` (a config fragment) and
        ``pareto.png``, ``cases.jsonl`` and, with ``keep_runs``, the trials' run folders.
    """
    from scipy.optimize import differential_evolution

    from .batch import CACHE
    from .check import check
    from .config import RunConfig, load_config
    from .experiment import build
    from .workers import open_runner

    if objective not in OBJECTIVES:
        raise ConfigError(f"the objective is 'late' or 'max', not '{objective}'",
                          key="--objective")
    out = Path(out)
    config = path if isinstance(path, RunConfig) else load_config(path, list(fixed))
    path = config.source
    searched = tuned_gains(config)
    gains = tuple(searched)
    _check_objective(config, objective)
    from . import budget

    given = None if isinstance(robust, int) else [tuple(s) for s in robust]
    robust = len(given) if given is not None else max(robust, 0)
    per_trial = 1 + robust
    trials = budget.bound_count(trials, key="--trials", unit="trials",
                                limit=budget.MAX_RUNS // per_trial, why=(
                                    f"each trial is {per_trial} run{'s' if robust else ''} "
                                    f"(1 + --robust) and a folder on disk; "
                                    f"{budget.MAX_RUNS:,} runs in all"))
    bounds = _bounds(ranges, searched)
    # built into this process's cache: the local workers, forked from it, and the baseline
    # trial run here find the robot, the start and the path's checks done
    experiment = build(config, cache=CACHE)
    u_max = float(np.max(experiment.plant.u_max))
    tde = check(experiment, samples=100).findings[0]
    if tde.status == "fail":
        raise ConfigError(f"no gains can help: {tde.text} at t = {tde.time:.3f} s (tdbs check)",
                          file=config.source, key="uncertainty",
                          hint="the estimated inertia or torque constant is too far off")
    samples = given or []
    if robust and given is None:
        from .montecarlo import make_samples

        _, cases, _ = make_samples(path, robust, seed, list(fixed))
        samples = [tuple(c.overrides[len(fixed):]) for c in cases]
    search = _Trials(str(config.source), tuple(fixed), samples, out, jobs, scheduler, force,
                     progress, [], objective, keep_runs,
                     open_runner(scheduler, jobs), gains=gains)
    generation = POPSIZE * len(gains)
    generations = max(2, int(trials) // generation)
    budget.announce_runs(f"tdbs tune of {generations * generation + 1:,} trials",
                         (generations * generation + 1) * per_trial, config,
                         None if scheduler else jobs, folders=keep_runs)
    wall = time.perf_counter()
    try:
        # the config's gains as they are (a gain of 0, a PID's k_i = 0, stays 0)
        baseline = [math.log10(v) if v > 0 else -math.inf
                    for v in (getattr(config.controller, g) for g in gains)]

        def generation(_func, points) -> list[float]:
            points = list(points)
            if not search.rows:      # trial 0, the config's gains, runs with the first one
                return search.evaluate([baseline, *points])[1:]
            return search.evaluate(points)

        with search.runner:
            differential_evolution(lambda x: 0.0, bounds, seed=seed, popsize=POPSIZE,
                                   maxiter=generations - 1, polish=False, updating="deferred",
                                   workers=generation, init="latinhypercube", tol=0.0)
    except KeyboardInterrupt:
        if len(search.rows) > 1:  # what finished is kept; the same command resumes
            _write(_report(search, seed, generations, config, robust, wall), out, config,
                   u_max)
        raise
    report = _report(search, seed, generations, config, robust, wall)
    _write(report, out, config, u_max)
    return report


def _check_objective(config, objective: str) -> None:
    """The ``late`` objective needs a run longer than its transient."""
    sim, period = config.simulation, config.controller.period
    if objective == "late" and round(sim.duration / period) * period < sim.transient_s:
        raise ConfigError(
            f"tdbs tune minimises the error after the transient, and simulation.duration = "
            f"{sim.duration:g} s ends before simulation.transient = "
            f"{sim.transient_s:g} s", file=config.source, key="simulation.duration",
            hint="make the run longer than the transient, lower simulation.transient, or "
                 "pass --objective max (the error over the whole run)")


def _report(search: _Trials, seed, generations, config, robust, wall: float) -> dict:
    """What ``tune.json`` holds; ``timing``: the search's wall time [s] since ``wall`` (a
    ``perf_counter``), the part spent running the trials' generations and the closed
    loops' own time in them (what a trial costs beyond its loop)."""
    rows = search.rows
    best = min(rows[1:], key=lambda r: r["objective"])
    workers = "dask" if scheduler_address(search.scheduler) else (search.jobs or "all cores")
    return {"best": {g: best[g] for g in search.gains}, "best_row": best, "trials": rows,
            "baseline": rows[0], "seed": seed, "generations": generations,
            "config": str(config.source), "robust_samples": robust,
            "timing": {"wall_s": time.perf_counter() - wall, "workers": workers,
                       **search.timing}}


def _bounds(ranges, defaults=DEFAULT_RANGES) -> list[tuple[float, float]]:
    ranges = {**defaults, **(ranges or {})}
    unknown = set(ranges) - set(defaults)
    if unknown:
        raise ConfigError(f"gains to tune are {', '.join(defaults)}, not {sorted(unknown)}")
    out = []
    for g in defaults:
        lo, hi = (float(v) for v in ranges[g])
        if not (0 < lo < hi and math.isfinite(hi)):
            raise ConfigError(f"the range of {g} needs 0 < low < high, got {lo}, {hi}",
                              key=f"--{g}")
        out.append((math.log10(lo), math.log10(hi)))
    return out


def _write(report: dict, out: Path, config, u_max: float) -> None:
    from .atomic import atomic_write_text
    from .results import jsonable
    from .study_files import TABLES

    buffer = io.StringIO()
    columns = ("trial", *report["best"], *_RESULTS)
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in report["trials"]:
        writer.writerow({k: row.get(k) for k in columns})
    atomic_write_text(out / "trials.csv", buffer.getvalue())
    atomic_write_text(out / TABLES["tune"], json.dumps(jsonable(report), indent=2) + "\n")
    best, row = report["best"], report["best_row"]
    atomic_write_text(out / "tuned.yaml", (
        f"# tdbs tune {config.source}: trial {row['trial']} of {len(report['trials'])}, seed "
        f"{report['seed']}\n# max error after the transient {_mm(row)}, peak |u| "
        f"{row['max_abs_u_V']:.1f} V, feasible: {row['feasible']}\n"
        f"# use: tdbs run CONFIG " + " ".join(f"--set controller.{g}={best[g]:.6g}"
                                               for g in best) + "\n"
        "controller:\n" + "".join(f"  {g}: {best[g]:.6g}\n" for g in best)))
    plot_pareto(report, out / "pareto.png", u_max=u_max)


def plot_pareto(report: dict, path=None, u_max=None):
    """Error after the transient [mm] against the peak voltage [V] of every trial."""
    from .plots import figure, finished, legend

    fig, ax = figure((7, 4.5))
    rows = report["trials"]
    # runs no longer than the transient (tune --objective max) have no error after it
    key = next((k for k in ("max_error_after_transient_m", "max_error_m")
                if any(math.isfinite(r.get(k, math.inf)) for r in rows)), None)
    for feasible, marker, label in ((True, "o", "feasible"), (False, "x", "infeasible")):
        pts = [(r["max_abs_u_V"], 1e3 * r[key]) for r in rows[1:]
               if key and r["feasible"] == feasible and math.isfinite(r[key])]
        if pts:
            x, y = np.array(pts).T
            ax.plot(x, y, marker, ls="none", ms=4, alpha=0.7, label=label)
    for row, style in ((report["baseline"], dict(marker="s", ms=8, mfc="none", color="k",
                                                 label="config's gains")),
                       (report["best_row"], dict(marker="*", ms=12, color="C3",
                                                 label="best"))):
        if key and math.isfinite(row[key]):
            ax.plot(row["max_abs_u_V"], 1e3 * row[key], ls="none", **style)
    if u_max is not None:
        ax.axvline(u_max, color="k", ls=":", lw=1, label="u_max")
    if key:
        ax.set_yscale("log")
    ax.set_xlabel("peak |u| [V]")
    ax.set_ylabel("max error after the transient [mm]" if key != "max_error_m"
                  else "max error [mm]")
    ax.grid(alpha=0.3, which="both")
    legend(ax, loc="best", fontsize=8)
    ax.set_title("tdbs tune: trials")
    return finished(fig, path)


def _mm(row) -> str:
    value = row["max_error_after_transient_m"]
    return f"{1e3 * value:.4g} mm" if math.isfinite(value) else "none (diverged)"
