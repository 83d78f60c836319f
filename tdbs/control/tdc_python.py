r"""The TDC-backstepping law in Python: the reference backend (laws 34 and 36 of the paper).

:class:`PythonLaw` runs one :class:`~tdbs.control.law.ResolvedLaw` (the equations are in
:mod:`tdbs.control.tdc_backstepping`'s docstring): the time-delay estimate (8) by
:class:`TimeDelayEstimator`, the sliding variable (22)/(35), the switching term (33), ν of
(34)/(36) and the command (9), with Constraint 2.1. Every other backend is tested equal to it
to 1e-12 (tests/cross/test_backends.py).

The step is written for a 1 kHz loop (docs/performance.md): the model terms come from one
forward-kinematics pass (:meth:`~tdbs.model.Robot.jacobian_and_drift`) and intermediate
vectors live in buffers made once (some are views of one array: they are made here, never
copied, so a copied controller rebuilds its backend rather than copy one). The published
values ``u``, ``Z`` and ``h_hat`` are fresh arrays each period, so a caller may keep them.
"""

from __future__ import annotations

import math

import numpy as np

from .filters import LowPass
from .law import LawBackend, ResolvedLaw

__all__ = ["PythonLaw", "TimeDelayEstimator"]

try:  # the ufunc behind numpy.clip, without numpy.clip's Python-level argument handling
    from numpy._core.umath import clip as _clip
except ImportError:  # numpy < 2
    from numpy.core.umath import clip as _clip


class TimeDelayEstimator:
    r"""The time-delay estimate of Eq. (8), ĥ(t) = K u(t − λ) − D̂ q̈(t − λ), and the memory it
    needs from one period to the next: q̇ and the applied torque K̂ u of the last period."""

    __slots__ = ("tau_prev", "dq_prev", "ddq_prev")

    def __init__(self, n: int):
        self.tau_prev = np.zeros(n)     # K̂ u(t − λ) [N·m]
        self.dq_prev = np.zeros(n)      # q̇(t − λ) [rad/s]
        self.ddq_prev = np.zeros(n)     # q̈(t − λ) [rad/s²], the last estimate's

    def reset(self, dq, tau_prev) -> None:
        self.dq_prev[...] = dq
        self.tau_prev[...] = tau_prev
        self.ddq_prev[...] = 0.0

    def acceleration(self, dq, dt) -> np.ndarray:
        """q̈(t − λ) = (q̇(t) − q̇(t − λ)) / λ [rad/s²] (``dt``: λ, a float or a vector)."""
        ddq = np.subtract(dq, self.dq_prev, out=self.ddq_prev)
        ddq /= dt
        return ddq

    def estimate(self, D, ddq) -> np.ndarray:
        """ĥ(t) = K̂ u(t − λ) − D̂ q̈(t − λ) [N·m], Eq. (8), a fresh array."""
        h = D.dot(ddq)
        return np.subtract(self.tau_prev, h, out=h)

    def update(self, dq, K, u) -> None:
        """Remember this period's q̇ [rad/s] and the torque K̂ u [N·m] of the voltage ``u`` [V]
        applied over it (``K``: K̂ [N·m/V]) for the next period."""
        self.dq_prev[...] = dq
        np.multiply(K, u, out=self.tau_prev)


class PythonLaw(LawBackend):
    """The reference backend: any law :func:`~tdbs.control.law.resolve_law` gives."""

    name = "python"

    def __init__(self, law: ResolvedLaw):
        super().__init__(law)
        n, m = law.n, law.m
        self._model, self._strategy, self._K = law.model, law.strategy, law.K
        self._filter = (None if law.filter_input is None else
                        LowPass(law.filter_cutoff, law.period, n, law.filter_order,
                                (law.filter_b, law.filter_a)))
        self._filter_ddq = law.filter_input == "acceleration"
        self._filter_h = law.filter_input == "estimate"
        self._measured, self._diagonal = law.measured, law.diagonal
        self._position, self._posture = law.task_kind == "position", law.posture
        self._limited, self._u_max, self._u_min = law.limited, law.u_max, -law.u_max
        self._estimator = TimeDelayEstimator(n)
        self._set_diagonal(law.inertia_diagonal)
        # the last u [V], Z [m/s], ĥ [N·m] and the time of the last step [s] (None before)
        self.u, self.Z, self.h_hat, self._t_prev = np.zeros(n), np.zeros(m), np.zeros(n), None
        # constants and buffers of the step (gains as vectors: an array operand costs less
        # than a Python float and gives the same products)
        self._gains, self._period = (law.mu, law.sigma, law.rho), law.period
        self._mu_1 = np.array([law.mu, 1.0])
        self._coef = np.array([0.0, 0.0, -1.0])
        self._S = np.zeros((3, m))   # rows e, ė, J̇q̇ of the estimated model
        self._e, self._de, self._drift = self._S
        self._ede = self._S[:2]
        self._period_n = np.full(n, law.period)
        self._q_rest = law.q_rest
        self._kp = np.full(n, law.kp)
        self._kd = np.full(n, law.kd)
        self._p = np.zeros(n)
        self._scratch_n = np.zeros(n)

    def __reduce__(self):            # views of one buffer: rebuilt, never copied
        return (_rebuilt, (type(self), self.law, self.state()))

    def _set_diagonal(self, diag) -> None:
        self._diag = None if diag is None else np.array(diag, dtype=float)
        self._D_diag = None if diag is None else np.diag(self._diag)

    def reset(self, t, q, dq, u) -> None:
        self.u, self._t_prev = u.copy(), None
        self._estimator.reset(dq, self._K * u)
        if self._filter is not None:
            self._filter.reset()
        if self._diagonal and self.law.inertia_diagonal is None:
            self._set_diagonal(np.diag(self._model.inertia(q)))

    def state(self) -> dict:
        e = self._estimator
        return {"u": self.u, "Z": self.Z, "h_hat": self.h_hat, "t_prev": self._t_prev,
                "dq_prev": e.dq_prev.copy(), "tau_prev": e.tau_prev.copy(),
                "ddq_prev": e.ddq_prev.copy(),
                "inertia_diagonal": self._diag.copy() if self._diagonal else None,
                "filter_z": None if self._filter is None else self._filter.z.copy()}

    def restore(self, s: dict) -> None:
        self.u, self.Z, self.h_hat, self._t_prev = s["u"], s["Z"], s["h_hat"], s["t_prev"]
        e = self._estimator
        e.dq_prev[...], e.tau_prev[...], e.ddq_prev[...] = s["dq_prev"], s["tau_prev"], \
            s["ddq_prev"]
        if self._diagonal:
            self._set_diagonal(s["inertia_diagonal"])
        if self._filter is not None:
            self._filter.z[...] = s["filter_z"]

    def step(self, t, q, dq, x, x_des, dx_des, ddx_des, dx, u_applied):
        """Laws (34)/(36) with the time-delay estimate (8) and (9), one period."""
        model, estimator = self._model, self._estimator
        if u_applied is not None:                                       # K̂ u(t − λ) applied
            np.multiply(self._K, u_applied, out=estimator.tau_prev)
        D = self._D_diag if self._diagonal else model.inertia(q)        # D̂(q)
        e, de, drift = self._e, self._de, self._drift
        J, _ = model.jacobian_and_drift(q, dq, drift)                   # Ĵ, dĴ/dt·q̇
        if self._measured:                                              # ė of (34) or (36)
            np.subtract(dx, dx_des, out=de)
        else:
            J.dot(dq, de)
            de -= dx_des
        if self._position:
            np.subtract(x, x_des, out=e)
        else:
            model.task_error(x, x_des, e)
        mu, sigma, rho = self._gains
        Z = self._mu_1.dot(self._ede)                                   # μ e + ė, (22)/(35)
        c = -rho / max(math.sqrt(Z.dot(Z)), sigma)                      # γ = c Z, (33)
        coef = self._coef
        coef[0] = c * mu
        coef[1] = c - mu
        nu = coef.dot(self._S)        # γ − μ ė − J̇q̇ = cμ e + (c − μ) ė − J̇q̇, typo fixed
        nu += ddx_des                                                   # ν of (34)/(36)
        if self._posture:
            posture = np.subtract(self._q_rest, q, out=self._p)
            posture *= self._kp
            posture -= np.multiply(self._kd, dq, out=self._scratch_n)
            ddq_cmd = self._strategy.with_posture(J, nu, posture, t)
        else:
            ddq_cmd = self._strategy(J, nu, t)                          # 𝒥(Ĵ) ν
        t_prev = self._t_prev
        if t_prev is None or t <= t_prev or t - t_prev == self._period:
            dt = self._period_n             # the period as a vector: the same quotients
        else:
            dt = t - t_prev
        ddq = estimator.acceleration(dq, dt)                            # q̈(t − λ)
        if self._filter_ddq:
            ddq = self._filter(ddq)
        h_hat = estimator.estimate(D, ddq)                              # ĥ, (8)
        if self._filter_h:
            h_hat = self._filter(h_hat).copy()
        tau = D.dot(ddq_cmd)
        tau += h_hat                                                    # K̂ u, (9)
        u = tau / self._K
        if self._limited:                                               # Constraint 2.1
            _clip(u, self._u_min, self._u_max, out=u)
        estimator.update(dq, self._K, u)                                # for Eq. (8) next period
        self.u, self.Z, self.h_hat, self._t_prev = u, Z, h_hat, t
        return u


def _rebuilt(cls, law, state):
    backend = cls(law)
    backend.restore(state)
    return backend
