"""The timing report of a real-time run: percentiles of latency and jitter, missed deadlines,
overruns (the ``realtime`` section of summary.json); its histograms are
:func:`tdbs.plots.plot_timing`.

Per handled period k (sample k at the loop's monotonic time a_k, its release r_k = t_0 + k λ
where t_0 is when the handshake's command (answering the first sample) was written: the
plant's clock starts when it arrives; the command written at w_k):

- ``jitter`` a_k − r_k [s]: how late the sample arrived against the period grid (the
  report's jitter percentiles are of |a_k − r_k − median|: the constant offset of the grid,
  set by the first sample, left out);
- ``compute`` w_k − a_k [s]: the loop's own time, reading to writing;
- ``round_trip`` [s]: the plant's time from sending sample k to receiving its command
  (reported back in sample k + 1);
- ``missed``: the plant did not apply command k over period k (it came after the plant's
  window, or sample k + 1 did not come); a period whose sample never arrived is missed too;
- ``overrun``: the command was written after the loop's own deadline, ``deadline`` λ after
  the release on the run's grid (r_k shifted by the median of a_k − r_k).

The handshake's period (the first sample, at which the arm holds until its command comes)
has no release on the grid: its jitter and compute are NaN, its cost is ``start_up_s``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["percentiles", "timing_report", "about_median", "TIMING_ARRAYS"]

#: the per-period arrays of a real-time run (result.npz), beside those of ``tdbs run``
TIMING_ARRAYS = ("rt_seq", "rt_jitter", "rt_compute", "rt_round_trip", "rt_missed",
                 "rt_overrun")


def percentiles(values) -> dict:
    """p50, p99, p99.9 and the maximum of ``values`` (NaNs left out) [s]; None each when
    there are none."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return {"p50_s": None, "p99_s": None, "p99_9_s": None, "max_s": None}
    p50, p99, p999 = np.percentile(values, [50, 99, 99.9])
    return {"p50_s": float(p50), "p99_s": float(p99), "p99_9_s": float(p999),
            "max_s": float(values.max())}


def timing_report(arrays: dict, *, period: float, lost: int, wall: float, counters: dict,
                  deadline: float, limits: dict | None = None,
                  start_up: float | None = None) -> dict:
    """The ``realtime`` section of summary.json.

    Args:
        arrays: the run's arrays (those of :data:`TIMING_ARRAYS` among them).
        period: the control period λ [s].
        lost: samples the plant numbered that never arrived (each a missed period).
        wall: the loop's wall-clock time from the first sample's arrival to the last one's
            [s]. ``drift_s`` is the last sample's offset from the grid less the median
            offset: 10 s of periods take 10 s to within it.
        counters: datagrams the adapter dropped, by reason.
        deadline: the loop's deadline as a fraction of the period.
        limits: the loop's :class:`~tdbs.realtime.limits.Limits` (its JSON view): strict or
            tolerant, why, and the timeout.
        start_up: the loop's time from the handshake's sample to its command [s] (the
            warm-up and first step, on the arm's hold: no period of the run).
    """
    handled = int(arrays["rt_seq"].size)
    missed = int(np.sum(arrays["rt_missed"])) + int(lost)
    periods = handled + int(lost)
    span = float(arrays["rt_seq"][-1] - arrays["rt_seq"][0]) * period if handled else 0.0
    return {
        "periods": periods,
        "handled": handled,
        "missed": missed,
        "lost_samples": int(lost),
        "on_time_fraction": (periods - missed) / periods if periods else None,
        "overruns": int(np.sum(arrays["rt_overrun"])),
        "period_s": period,
        "deadline_s": deadline * period,
        "latency": percentiles(arrays["rt_round_trip"]),
        "jitter": percentiles(about_median(arrays["rt_jitter"])),
        "compute": percentiles(arrays["rt_compute"]),
        "wall_s": wall,
        "periods_span_s": span,
        "drift_s": _drift(arrays["rt_jitter"]),
        "dropped_datagrams": dict(counters),
        "limits": limits,
        "start_up_s": None if start_up is None or not np.isfinite(start_up) else start_up,
    }


def _drift(offsets) -> float:
    """How far the last sample is off the grid the run kept [s]: its offset a_k − r_k less
    the median offset (the first sample's own lateness, which sets t_0, left out)."""
    offsets = np.asarray(offsets, dtype=float)
    finite = offsets[np.isfinite(offsets)]
    return float(finite[-1] - np.median(finite)) if finite.size else 0.0


def about_median(values) -> np.ndarray:
    """|v − median(v)| of ``values`` (the median of the finite ones; NaNs stay NaN)."""
    values = np.asarray(values, dtype=float)
    finite = values[np.isfinite(values)]
    return np.abs(values - np.median(finite)) if finite.size else values
