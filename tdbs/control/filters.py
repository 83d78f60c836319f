r"""A discrete Butterworth low-pass filter run one sample at a time, on vectors.

Used on the time-delay estimate (Eq. 8, ``TDCBackstepping(tde_filter_cutoff=...)``): with
encoders, q̈(t − λ) is a second difference of quantised positions and its noise (up to 2Δ/λ²
for a resolution Δ) reaches the command through D̂ q̈. The coefficients are scipy.signal.butter's
(bilinear transform, cut-off pre-warped); the filter runs in direct form II transposed,
state zero (the input at rest) at reset.
"""

from __future__ import annotations

import numpy as np

__all__ = ["LowPass", "butterworth", "check_filter", "FILTER_ORDERS"]

#: the orders of Butterworth low-pass the filter runs
FILTER_ORDERS = (1, 2)


def check_filter(cutoff: float, period: float, order: int) -> None:
    """A ValueError unless ``cutoff`` [Hz] is below the Nyquist frequency 1/(2·period) of the
    control period [s] and ``order`` is one of :data:`FILTER_ORDERS`: the one check of a
    filter's settings (``LowPass`` and ``TDCParameters`` call it)."""
    nyquist = 0.5 / period
    if not 0 < cutoff < nyquist:
        raise ValueError(f"the filter cut-off must be in (0, {nyquist:g}) Hz (below the "
                         f"Nyquist frequency of the control period), got {cutoff} Hz")
    if order not in FILTER_ORDERS:
        raise ValueError(f"the filter order must be 1 or 2, got {order}")


def butterworth(cutoff: float, period: float, order: int) -> tuple[np.ndarray, np.ndarray]:
    """(b, a), normalised to a[0] = 1, of the digital Butterworth low-pass of ``order`` with
    cut-off ``cutoff`` [Hz] sampled every ``period`` [s] (scipy.signal.butter)."""
    from scipy.signal import butter

    b, a = butter(order, cutoff, fs=1.0 / period)
    return b / a[0], a / a[0]


class LowPass:
    """Butterworth low-pass of ``order`` 1 or 2 with cut-off ``cutoff`` [Hz], sampled every
    ``period`` [s], on vectors of ``size``; ``coefficients``: its (b, a) when already computed
    by :func:`butterworth` (a resolved law carries them).

    Raises:
        ValueError: the cut-off is not below the Nyquist frequency 1/(2·period).
    """

    def __init__(self, cutoff: float, period: float, size: int, order: int = 1,
                 coefficients: tuple | None = None):
        check_filter(cutoff, period, order)
        self.cutoff, self.order, self.period = float(cutoff), order, float(period)
        self.b, self.a = (butterworth(cutoff, period, order) if coefficients is None
                          else (np.array(coefficients[0]), np.array(coefficients[1])))
        self.z = np.zeros((order, size))        # the delay line of direct form II transposed
        self._out = np.zeros(size)
        self._tmp = np.zeros(size)

    def reset(self) -> None:
        self.z[...] = 0.0

    def __call__(self, x) -> np.ndarray:
        """The filtered value for input ``x``; the returned array is reused at the next call."""
        b, a, z, y = self.b, self.a, self.z, self._out
        np.multiply(b[0], x, out=y)
        y += z[0]
        tmp = self._tmp
        for i in range(1, self.order + 1):     # zᵢ₋₁ = bᵢ x − aᵢ y + zᵢ
            np.multiply(b[i], x, out=tmp)
            tmp -= a[i] * y
            if i < self.order:
                tmp += z[i]
            z[i - 1] = tmp
        return y
