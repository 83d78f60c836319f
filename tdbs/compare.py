"""Several controllers on one task: one table and overlaid plots (``tdbs compare``).

Each entry of ``--controllers`` is a controller type (``tdc_backstepping``,
``computed_torque``, ``jacobian_transpose_pd``, ``joint_pid``) or one of the paper's laws by
name (``law34``, ``law36``: ``tdc_backstepping`` with the inverse Jacobian and measured Ẋ,
or the transpose and Ĵ q̇). An entry takes the config's own controller section when it is of
the same type (so ``tdc_backstepping`` is the config's law with its gains), else that type's
defaults with the config's control period. Everything else (robot, uncertainty, payload,
path, simulation) is the config's, the same for every entry.

``--set NAME.key=value`` sets ``controller.key`` for the entry ``NAME`` only
(``--set law36.rho=25``, ``--set joint_pid.kp=1e5``); any other ``--set`` applies to all.
Each entry runs as one case of :func:`tdbs.sweep.run_cases` (parallel, resumable) in its
own folder; the table is ``compare.csv`` / ``compare.json``, the overlays ``errors.png``,
``paths.png`` and ``voltages.png``.
"""

from __future__ import annotations

from pathlib import Path

from .config import CONTROLLER_TYPES, load_config, parse_overrides
from .control.base import PAPER_LAWS
from .errors import ConfigError, IncompleteRun
from .results import Result
from .run_folder import run_files
from .sweep import Case, locks_study, run_cases, write_table

__all__ = ["PRESETS", "make_cases", "run_compare", "COLUMNS"]

#: names for the paper's two laws, as settings of ``tdc_backstepping``
PRESETS = {name: {"type": "tdc_backstepping", **law} for name, law in PAPER_LAWS.items()}

COLUMNS = ("controller", "type", "status", "max_error_m", "max_error_after_transient_m",
           "rms_error_m", "final_error_m", "max_abs_u_V", "saturation_fraction",
           "wall_time_s", "message")


def _section(name: str, config) -> dict:
    """The controller section of entry ``name`` for ``config``."""
    own = config.controller.model_dump()
    if name in PRESETS:
        preset = PRESETS[name]
        base = own if own["type"] == preset["type"] else {"type": preset["type"],
                                                          "period": own["period"]}
        return {**base, **preset}
    if name in CONTROLLER_TYPES:
        return own if own["type"] == name else {"type": name, "period": own["period"]}
    raise ConfigError(f"unknown controller '{name}'", key="--controllers",
                      hint="choose from " + ", ".join((*CONTROLLER_TYPES, *PRESETS)))


def make_cases(path, controllers, sets=()) -> list[Case]:
    """One case per entry of ``controllers`` on the config ``path`` (see the module doc)."""
    if len(set(controllers)) != len(controllers):
        raise ConfigError("a controller is named twice", key="--controllers")
    names = set(controllers)
    shared, own = [], {name: [] for name in controllers}
    for key, value in parse_overrides(sets):
        head, _, rest = key.partition(".")
        if head in names and rest:
            own[head].append((f"controller.{rest}", value))
        elif head in (*CONTROLLER_TYPES, *PRESETS) and rest:
            raise ConfigError(f"--set {key}: '{head}' is not among --controllers", key=key)
        else:
            shared.append((key, value))
    config = load_config(path, shared)
    return [Case(str(path), (("controller", _section(name, config)), *shared, *own[name]),
                 name) for name in controllers]


@locks_study
def run_compare(path, controllers, out, *, sets=(), jobs=None, force=False, progress=None,
                scheduler=None) -> list[dict]:
    """Run the entries, write ``compare.csv``, ``compare.json`` and the overlays into ``out``.

    Returns:
        One row per entry, in order: the run's summary figures (see :data:`COLUMNS`).
    """
    out = Path(out)
    cases = make_cases(path, controllers, sets)
    rows = run_cases(cases, out, jobs=jobs, force=force, progress=progress,
                     scheduler=scheduler)
    table = []
    for case, row in zip(cases, rows, strict=True):
        entry = {k: row.get(k) for k in COLUMNS}
        entry["controller"] = case.name
        entry["type"] = dict(case.overrides)["controller"]["type"]
        entry["message"] = row.get("message", "")
        table.append(entry)
    write_table(table, out, COLUMNS, "compare")
    _plot(cases, table, out, title=Path(path).stem)
    return table


def _plot(cases, table, out: Path, title: str) -> None:
    from .plots import figure, joint_labels, legend, save_png

    results = {}
    for case, row in zip(cases, table, strict=True):
        if row["status"] in (None, "error"):
            continue
        try:
            if run_files(out / case.name, check=False) is not None:
                results[case.name] = Result.load(out / case.name)
        except IncompleteRun:           # its row says what it is; no curve
            continue
    if not results:
        return
    fig, ax = figure((7, 4))
    floor = []
    for label, r in results.items():
        ax.plot(r.t, 1e3 * r.error_norm, lw=1, label=label)
        moving = r.error_norm[r.t >= min(0.05, r.t[-1])]
        floor.append(moving.min() if moving.size else r.error_norm.max())
    ax.set_yscale("log")
    if min(floor) > 0:  # the start on the path, e = 0 at t = 0, would stretch the log axis
        ax.set_ylim(bottom=1e3 * min(floor) / 3)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("‖X − X_d‖ [mm]")
    legend(ax, loc="best", fontsize=8)
    ax.grid(alpha=0.3, which="both")
    ax.set_title(f"{title}: tracking error")
    save_png(fig, out / "errors.png")
    first = next(iter(results.values()))
    fig, ax = figure((6, 5.5))
    if first.x.shape[1] == 2:
        ax.plot(first.x_des[:, 0], first.x_des[:, 1], "k--", lw=2.5, label="desired $X_d$")
        for label, r in results.items():
            ax.plot(r.x[:, 0], r.x[:, 1], lw=1, label=label)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal", adjustable="datalim")
    else:
        for label, r in results.items():
            ax.plot(r.t, 1e3 * r.error_norm, lw=1, label=label)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("‖X − X_d‖ [mm]")
    legend(ax, loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(f"{title}: task paths")
    save_png(fig, out / "paths.png")
    n = first.u.shape[1]
    fig, axes = figure((7, 2.2 * n + 0.6), nrows=n, ncols=1, sharex=True, squeeze=False)
    labels = joint_labels(first)
    for i, ax in enumerate(axes[:, 0]):
        for label, r in results.items():
            ax.plot(r.t, r.u[:, i], lw=0.8, label=label)
        ax.set_ylabel(f"{labels[i]} [V]")
        ax.grid(alpha=0.3)
    legend(axes[0, 0], loc="best", fontsize=7)
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].set_title(f"{title}: voltages")
    save_png(fig, out / "voltages.png")
