"""PNG plots of runs, after the paper's figures: path (Fig. 2), voltages (Fig. 3), error (Fig. 4),
and overlays of several runs' error norms (Figs. 5–7).

The figures are drawn on matplotlib's Agg canvas without pyplot (no global figure registry,
nothing to close). Runs of up to :data:`MAX_POINTS` samples are drawn sample by sample; longer
ones are drawn through an envelope (:func:`envelope`): per bucket of consecutive samples its
first and last sample and the samples at each curve's minimum and maximum, so that no peak is
lost and the plot looks as it would with every sample, while matplotlib holds a few tens of
thousands of points instead of the whole run.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

__all__ = ["pyplot", "figure", "save_png", "preload", "envelope", "MAX_POINTS", "plot_run",
           "plot_path", "plot_voltages", "plot_error", "plot_error_overlay"]

#: runs with more samples than this are plotted through :func:`envelope`
MAX_POINTS = 20_000


def pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend (imported on first use)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure(figsize, **subplots):
    """A new figure on an Agg canvas (not registered with pyplot) and its axes.

    ``subplots`` go to :meth:`matplotlib.figure.Figure.subplots` (``nrows``, ``sharex``...).

    Returns:
        ``(fig, ax)`` like ``pyplot.subplots``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(**subplots)


def save_png(fig, path):
    """Write a figure as a PNG atomically and close it (figures of pyplot or of :func:`figure`)."""
    from .results import atomic_write

    atomic_write(Path(path), lambda f: fig.savefig(f, format="png", dpi=110))
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None:  # a pyplot figure leaves pyplot's registry; ours was never in it
        plt.close(fig)


def preload() -> None:
    """Import matplotlib and build what a process's first plot builds (the font list, the
    mathtext parser), by drawing a tiny figure in memory.

    A process that forks workers calls this first, so that they start with it instead of each
    paying for it on its first plot.
    """
    fig, ax = figure((1, 1))
    ax.plot([0.0, 1.0], [0.0, 1.0], label="$u_1$")
    ax.set_title("‖X − X_d‖")
    ax.legend(loc="best")
    fig.canvas.draw()


def envelope(n: int, *curves, limit: int = MAX_POINTS):
    """The samples to draw of ``curves`` (each of length ``n``) so that they look drawn whole.

    Returns:
        ``slice(None)`` (every sample) when ``n <= limit``; otherwise the sorted indices of,
        per bucket of consecutive samples, the first and last sample and the minimum and
        maximum of each curve (NaNs kept), at most about ``limit`` of them.
    """
    if n <= limit:
        return slice(None)
    buckets = max(1, limit // (2 + 2 * len(curves)))
    size = -(-n // buckets)
    whole = n // size * size
    starts = np.arange(0, n, size)
    picks = [starts, np.minimum(starts + size - 1, n - 1)]
    for curve in curves:
        curve = np.asarray(curve)
        blocks = curve[:whole].reshape(-1, size)
        picks += [starts[:len(blocks)] + blocks.argmin(axis=1),
                  starts[:len(blocks)] + blocks.argmax(axis=1)]
        if whole < n:
            rest = curve[whole:]
            picks.append(whole + np.array([rest.argmin(), rest.argmax()]))
    return np.unique(np.concatenate(picks))


def _line(ax, t, y, *args, **kwargs):
    """``ax.plot(t, y, ...)`` through :func:`envelope`."""
    keep = envelope(len(t), y)
    return ax.plot(t[keep], y[keep], *args, **kwargs)


def plot_path(result, path, title=""):
    """Desired and actual task path (Fig. 2); x–y for planar tasks, components otherwise."""
    x, xd, t = result.x, result.x_des, result.t
    if x.shape[1] == 2:
        fig, ax = figure((5.5, 5))
        desired = envelope(len(t), xd[:, 0], xd[:, 1])
        actual = envelope(len(t), x[:, 0], x[:, 1])
        ax.plot(xd[desired, 0], xd[desired, 1], "k--", lw=2.5, label="desired $X_d$")
        ax.plot(x[actual, 0], x[actual, 1], "C3", lw=1, label="actual $X$")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal", adjustable="datalim")
    else:
        fig, ax = figure((7, 4))
        for i in range(min(x.shape[1], 3)):  # pose tasks: the position part (x, y, z)
            _line(ax, t, xd[:, i], "--", color=f"C{i}", label=f"desired {'xyz'[i]}")
            _line(ax, t, x[:, i], color=f"C{i}", lw=1, label=f"actual {'xyz'[i]}")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("task-frame position [m]")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    ax.set_title(f"{title}: task path" if title else "task path")
    save_png(fig, path)


def plot_voltages(result, path, u_max=None, title=""):
    """Applied voltages with the ±u_max lines (Fig. 3)."""
    fig, ax = figure((7, 4))
    for i in range(result.u.shape[1]):
        _line(ax, result.t, result.u[:, i], lw=1, label=f"$u_{i + 1}$")
    if u_max is not None:
        for j, limit in enumerate(np.unique(np.asarray(u_max))):
            label = "±$u_{max}$" if j == 0 else None
            ax.axhline(limit, color="k", ls=":", lw=1, label=label)
            ax.axhline(-limit, color="k", ls=":", lw=1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("voltage [V]")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    ax.set_title(f"{title}: control inputs" if title else "control inputs")
    save_png(fig, path)


def plot_error(result, path, title=""):
    """Norm of the task-space tracking error in mm (Fig. 4)."""
    fig, ax = figure((7, 4))
    _line(ax, result.t, 1e3 * result.error_norm, lw=1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("‖X − X_d‖ [mm]")
    ax.grid(alpha=0.3)
    ax.set_title(f"{title}: tracking error" if title else "tracking error")
    save_png(fig, path)


def plot_error_overlay(results: dict, path, title="", log=False):
    """Error norms [mm] of several runs on one axis (Figs. 5–7); ``results``: label → Result
    (or anything with ``t`` and ``error_norm``)."""
    fig, ax = figure((7, 4))
    for label, result in results.items():
        _line(ax, result.t, 1e3 * result.error_norm, lw=1, label=label)
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("‖X − X_d‖ [mm]")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    save_png(fig, path)


def plot_run(result, folder, u_max=None, title=""):
    """The three plots of one run, as path.png, voltages.png, error.png in ``folder``."""
    folder = Path(folder)
    if result.t.size == 0:
        return
    plot_path(result, folder / "path.png", title)
    plot_voltages(result, folder / "voltages.png", u_max, title)
    plot_error(result, folder / "error.png", title)
