"""Plots of runs, after the paper's figures: path (Fig. 2), voltages (Fig. 3), error (Fig. 4),
and overlays of several runs' error norms (Figs. 5–7).

Each plot function returns its matplotlib Figure and writes it only when given a path (PNG,
SVG or PDF, by the path's suffix or ``format``). The figures are drawn on their own Agg
canvas, never through pyplot: no global figure registry, nothing to close, and the user's
matplotlib backend (a notebook's inline one) is never changed; a Figure displays inline in
Jupyter as it is. Runs of up to :data:`MAX_POINTS` samples are drawn sample by sample; longer
ones through an envelope (:func:`envelope`): per bucket of consecutive samples its first and
last sample and the samples at each curve's minimum and maximum, so that no peak is lost while
matplotlib holds a few tens of thousands of points instead of the whole run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["figure", "legend", "save", "save_png", "joint_labels", "preload", "envelope",
           "MAX_POINTS", "FORMATS", "plot_run", "plot_path", "plot_voltages", "plot_error",
           "plot_error_overlay", "plot_timing", "finished"]

#: runs with more samples than this are plotted through :func:`envelope`
MAX_POINTS = 20_000
#: samples a pass of :func:`envelope` copies (a column of a long run is never copied whole)
CHUNK = 1 << 16
#: file formats of the plots (``output.plot_format``, ``--plot-format``)
FORMATS = ("png", "svg", "pdf")


def figure(figsize, **subplots):
    """A new figure on an Agg canvas (not registered with pyplot) and its axes.

    ``subplots`` go to :meth:`matplotlib.figure.Figure.subplots` (``nrows``, ``sharex``...).

    Returns:
        ``(fig, ax)`` like ``pyplot.subplots``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = _figure_class()(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(**subplots)


def legend(ax, **options) -> None:
    """The legend of ``ax``'s labelled artists (``options`` to matplotlib's); an axes with
    none (a study whose every case failed has nothing to draw) says so in its middle instead
    (matplotlib would warn, and draw an empty box)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**options)
    else:
        ax.text(0.5, 0.5, "nothing to draw: no curve has data", transform=ax.transAxes,
                ha="center", va="center", fontsize=9, color="0.4")


_FIGURE = None


def _figure_class():
    """matplotlib's Figure, with a PNG for Jupyter: a figure made without pyplot has no
    display hook (matplotlib-inline registers one only when pyplot is imported), so it shows
    itself, as IPython's ``_repr_png_`` protocol asks."""
    global _FIGURE
    if _FIGURE is None:
        import io

        from matplotlib.figure import Figure

        class TdbsFigure(Figure):
            def _repr_png_(self):
                buffer = io.BytesIO()
                self.savefig(buffer, format="png", dpi=90)
                return buffer.getvalue()

        _FIGURE = TdbsFigure
    return _FIGURE


def save(fig, path, format: str | None = None) -> Path:
    """Write a figure atomically as PNG, SVG or PDF (``format``, else the path's suffix)."""
    from .atomic import atomic_write

    path = Path(path)
    kind = format or path.suffix.lstrip(".").lower() or "png"
    if kind not in FORMATS:
        raise ValueError(f"plots are written as {', '.join(FORMATS)}, not '{kind}'")
    atomic_write(path, lambda f: fig.savefig(f, format=kind, dpi=110))
    return path


def save_png(fig, path) -> Path:
    """:func:`save` as PNG."""
    return save(fig, path, "png")


def finished(fig, path, format=None):
    """The figure, written first when a path is given."""
    if path is not None:
        save(fig, path, format)
    return fig


def preload() -> None:
    """Import matplotlib and build what a process's first plot builds (the font list, the
    mathtext parser), by drawing a tiny figure in memory.

    A process that forks workers calls this first, so that they start with it instead of each
    paying for it on its first plot.
    """
    fig, ax = figure((1, 1))
    ax.plot([0.0, 1.0], [0.0, 1.0], label="$u_1$")
    ax.set_title("‖X − X_d‖")
    legend(ax, loc="best")
    fig.canvas.draw()


def envelope(n: int, *curves, limit: int = MAX_POINTS):
    """The samples to draw of ``curves`` (each of length ``n``) so that they look drawn whole.

    Returns:
        ``slice(None)`` (every sample) when ``n <= limit``; otherwise the sorted indices of,
        per bucket of consecutive samples, the first and last sample and the minimum and
        maximum of each curve (NaNs kept), at most about ``limit`` of them. A curve is read
        :data:`CHUNK` samples at a time: a column of a long run's (n, k) array is not copied.
    """
    if n <= limit:
        return slice(None)
    buckets = max(1, limit // (2 + 2 * len(curves)))
    size = -(-n // buckets)
    whole = n // size * size
    starts = np.arange(0, n, size)
    picks = [starts, np.minimum(starts + size - 1, n - 1)]
    full = whole // size
    per = max(1, CHUNK // size)             # buckets a pass: a chunk copied, never a column
    for curve in curves:
        curve = np.asarray(curve)
        lows, highs = np.empty(full, dtype=np.intp), np.empty(full, dtype=np.intp)
        for b in range(0, full, per):
            e = min(full, b + per)
            blocks = np.ascontiguousarray(curve[b * size:e * size]).reshape(-1, size)
            lows[b:e], highs[b:e] = blocks.argmin(axis=1), blocks.argmax(axis=1)
        picks += [starts[:full] + lows, starts[:full] + highs]
        if whole < n:
            rest = curve[whole:]
            picks.append(whole + np.array([rest.argmin(), rest.argmax()]))
    return np.unique(np.concatenate(picks))


def _line(ax, t, y, *args, **kwargs):
    """``ax.plot(t, y, ...)`` through :func:`envelope`."""
    keep = envelope(len(t), y)
    return ax.plot(t[keep], y[keep], *args, **kwargs)


def joint_labels(result) -> list[str]:
    """The joints' names from the run's summary, else u₁, u₂..."""
    names = (getattr(result, "summary", None) or {}).get("joints")
    n = result.u.shape[1]
    return list(names) if names and len(names) == n else [f"$u_{i + 1}$" for i in range(n)]


def plot_path(result, path=None, title="", format=None):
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
    legend(ax, loc="best")
    ax.grid(alpha=0.3)
    ax.set_title(f"{title}: task path" if title else "task path")
    return finished(fig, path, format)


def plot_voltages(result, path=None, u_max=None, title="", format=None):
    """Applied voltages [V], one line per joint, with the ±u_max lines (Fig. 3)."""
    fig, ax = figure((7, 4))
    for i, label in enumerate(joint_labels(result)):
        _line(ax, result.t, result.u[:, i], lw=1, label=label)
    if u_max is not None:
        for j, limit in enumerate(np.unique(np.asarray(u_max))):
            label = "±$u_{max}$" if j == 0 else None
            ax.axhline(limit, color="k", ls=":", lw=1, label=label)
            ax.axhline(-limit, color="k", ls=":", lw=1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("voltage [V]")
    legend(ax, loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(f"{title}: control inputs" if title else "control inputs")
    return finished(fig, path, format)


def plot_error(result, path=None, title="", format=None):
    """The tracking error (Fig. 4): ‖p − p_d‖ [mm] on a linear axis, where the start-up
    transient shows, and on a log axis below, where the residual error after it shows (tens
    of µm for the paper's case, invisible on the linear one); pose tasks add the orientation
    error ‖log₃(R R_dᵀ)‖ [mrad] on both."""
    t, e = result.t, 1e3 * result.error_norm
    angle = getattr(result, "arrays", {}).get("orientation_error")
    fig, (linear, log) = figure((7, 5.5), nrows=2, sharex=True)
    for ax in (linear, log):
        _line(ax, t, e, lw=1, label="position [mm]")
        if angle is not None:
            _line(ax, t, 1e3 * angle, lw=1, color="C1", label="orientation [mrad]")
        ax.grid(alpha=0.3, which="both")
    linear.set_ylabel("‖X − X_d‖ [mm]" if angle is None else "error [mm, mrad]")
    log.set_ylabel("log scale")
    moving = e[t >= min(0.05, t[-1])] if t.size else e
    positive = moving[moving > 0]
    if positive.size:  # e = 0 at the start on the path would stretch a log axis to 0
        log.set_yscale("log")
        log.set_ylim(bottom=positive.min() / 3)
    log.set_xlabel("time [s]")
    if angle is not None:
        legend(linear, loc="best", fontsize=8)
    linear.set_title(f"{title}: tracking error" if title else "tracking error")
    return finished(fig, path, format)


def plot_error_overlay(results: dict, path=None, title="", log=False, format=None):
    """Error norms [mm] of several runs on one axis (Figs. 5–7); ``results``: label → Result
    (or anything with ``t`` and ``error_norm``)."""
    fig, ax = figure((7, 4))
    for label, result in results.items():
        _line(ax, result.t, 1e3 * result.error_norm, lw=1, label=label)
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("‖X − X_d‖ [mm]")
    legend(ax, loc="best")
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    return finished(fig, path, format)


def plot_run(result, folder=None, u_max=None, title="", format="png") -> dict:
    """The three plots of one run, as ``{"path", "voltages", "error"}`` → Figure; written as
    path.FORMAT, voltages.FORMAT, error.FORMAT in ``folder`` when it is given."""
    if result.t.size == 0:
        return {}
    folder = None if folder is None else Path(folder)

    def where(name):
        return None if folder is None else folder / f"{name}.{format}"

    return {"path": plot_path(result, where("path"), title, format),
            "voltages": plot_voltages(result, where("voltages"), u_max, title, format),
            "error": plot_error(result, where("error"), title, format)}


def plot_timing(arrays: dict, path, *, period: float, title: str = "", format: str = "png"):
    """Histograms of the round-trip latency, the jitter and the loop's compute time [µs],
    with the period and the percentiles marked; written to ``path``."""
    from .realtime.timing import about_median

    fig, axes = figure((12, 3.6), ncols=3)
    for ax, (name, label) in zip(axes, (("rt_round_trip", "round-trip latency"),
                                        ("rt_jitter", "|jitter − median|"),
                                        ("rt_compute", "loop compute time")), strict=True):
        values = (about_median(arrays[name]) if name == "rt_jitter"
                  else np.asarray(arrays[name], dtype=float))
        values = values[np.isfinite(values)] * 1e6
        if values.size:
            ax.hist(values, bins=60, log=True, color="C0")
            for q, style in ((50, ":"), (99, "--"), (99.9, "-.")):
                ax.axvline(np.percentile(values, q), color="k", ls=style, lw=0.8,
                           label=f"p{q:g}")
        ax.axvline(period * 1e6, color="C3", lw=1.0, label="period λ")
        ax.set_xlabel(f"{label} [µs]")
        ax.set_ylabel("periods")
        legend(ax, fontsize=7)
    fig.suptitle(title or "real-time loop timing")
    fig.savefig(path, format=format)
    return path
