r"""Time-delay control with a backstepping sliding surface: laws (34) and (36) of the paper.

In the paper's notation, with λ the control period,

.. math::
    \hat h(t) = K u(t-λ) - \hat D(q)\,\ddot q(t-λ)                              \quad (8)

    e = X - X_d,\quad \dot e = V - \dot X_d,\quad Z = \dot e + μ e           \quad (22, 35)

    γ = -ρ Z / \max(\lVert Z\rVert, σ)                                         \quad (33)

    ν = γ - μ \dot e + \ddot X_d - \dot{\hat J}\dot q                          \quad (34, 36)

    K u(t) = \hat D(q)\, \mathcal{J}(\hat J)\, ν + \hat h(t)                      \quad (9)

where V is the measured task velocity Ẋ (law 34) or Ĵ q̇ (law 36), and 𝒥 is Ĵ⁻¹ (34), Ĵᵀ (36),
or another :mod:`~tdbs.control.jacobian` strategy.

Correction of a typo in the paper: (34) and (36) print ``− Ĵ(q) q̇`` at the end of ν. By the
derivation, ν = w − J̇̂ q̇ (text above Eq. 14, from Eq. 13), so the term is the drift
``− dĴ/dt · q̇``; tdbs implements that.

Discrete time: q̈(t − λ) is (q̇ₖ − q̇ₖ₋₁)/λ, the mean acceleration over the last period, during
which uₖ₋₁ was applied; K u(t − λ) is K̂ times the voltage actually applied (after the
saturation of Constraint 2.1), so the estimate stays consistent when the amplifier limits.
With measured (noisy, quantised) velocities the time-delay estimate can pass a Butterworth
low-pass filter (``tde_filter_cutoff``, :mod:`~tdbs.control.filters`), not in the paper: on the
whole estimate ĥ (``estimate``, the default: both terms of Eq. 8 filtered alike) or on q̈(t − λ)
alone (``acceleration``). docs/sensors.md measures both; filtering q̈ alone leaves
D̂ (q̈ − q̈_filtered), the fast part of the acceleration, in ĥ, and costs far more.

The step is written for a 1 kHz loop (docs/performance.md): the model terms come from one
forward-kinematics pass (:meth:`~tdbs.model.Robot.jacobian_and_drift`), intermediate vectors
live in buffers made once, and ``‖Z‖`` and the clip are single calls. The published values
``u``, ``Z`` and ``h_hat`` are fresh arrays each period, so a caller may keep them.
tests/test_performance_equivalence.py checks the commands against a plain formulation.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from ..model.robot import Robot
from .base import Controller
from .filters import LowPass
from .jacobian import InverseJacobian, JacobianStrategy, TransposeJacobian, make_strategy

__all__ = ["TDCBackstepping", "TimeDelayEstimator"]

try:  # the ufunc behind numpy.clip, without numpy.clip's Python-level argument handling
    from numpy._core.umath import clip as _clip
except ImportError:  # numpy < 2
    from numpy.core.umath import clip as _clip

VELOCITY_SOURCES = ("measured", "estimated")
TDE_FILTER_INPUTS = ("estimate", "acceleration")
INERTIA_MODELS = ("estimated", "diagonal")


class TimeDelayEstimator:
    r"""The time-delay estimate of Eq. (8): ĥ(t) = K u(t − λ) − D̂ q̈(t − λ).

    Call :meth:`estimate` with the current joint velocity and D̂; it uses the velocity and the
    applied torque K̂ u remembered from the previous period.
    """

    def __init__(self, n: int):
        self.tau_prev = np.zeros(n)
        self.dq_prev = np.zeros(n)
        self.ddq_prev = np.zeros(n)

    def reset(self, dq, tau_prev=None):
        # in place: the compiled kernel's buffers may be these arrays
        self.dq_prev[...] = dq
        self.tau_prev[...] = 0.0 if tau_prev is None else tau_prev
        self.ddq_prev[...] = 0.0

    def estimate(self, dq, D, dt: float) -> np.ndarray:
        """ĥ(t) [N·m] from q̇(t) [rad/s], D̂ [kg·m²] and the elapsed period ``dt`` [s]."""
        ddq = self.ddq_prev
        np.subtract(dq, self.dq_prev, out=ddq)
        ddq /= dt
        h = D.dot(ddq)
        return np.subtract(self.tau_prev, h, out=h)

    def update(self, dq, tau_applied) -> None:
        """Remember this period's velocity and applied torque K̂ u [N·m] for the next one."""
        self.dq_prev[...] = dq
        self.tau_prev[...] = tau_applied


class TDCBackstepping(Controller):
    """The paper's controller for any n-DOF arm, driven by the estimated model only.

    Args:
        model: the estimated model (D̂, Ĵ, dĴ/dt·q̇, K̂, u_max). Never the true plant.
        mu: μ, backstepping gain [1/s].
        sigma: σ, boundary layer of the switching term [m/s] (units of Z).
        rho: ρ, switching gain, the bound on ‖η‖ of Eq. (28) [m/s²].
        period: λ, the control period [s].
        jacobian: strategy name (``inverse``, ``transpose``, ``pinv``, ``dls``) or instance.
        velocity: ``measured`` (Ẋ from the sensor, law 34) or ``estimated`` (Ĵ q̇, law 36).
        inertia: ``estimated`` (D̂(q) each step) or ``diagonal`` (a constant diagonal D̂).
        inertia_diagonal: the constant diagonal [kg·m²]; default diag D̂(q₀) at reset.
        voltage_limit: clip u to ±u_max (Constraint 2.1).
        jacobian_options: passed to the strategy (``rcond``, ``damping``, ...).
        posture_gain: k_p [1/s²] of a null-space posture term for redundant arms (n > m),
            ``(I − Ĵ# Ĵ)(k_p (q_rest − q) − k_d q̇)`` added to the joint acceleration command;
            0 (default) turns it off. Not part of the paper, which treats n = m.
        posture_damping: k_d [1/s]; default 2√k_p (critical damping of the self-motion).
        q_rest: the rest posture [rad]; default the middle of the joint limits.
        tde_filter_cutoff: cut-off [Hz] of a low-pass filter on the time-delay estimate;
            None (default): no filter, as in the paper.
        tde_filter_order: 1 or 2 (Butterworth).
        tde_filter_input: ``estimate`` (filter ĥ of Eq. 8) or ``acceleration`` (filter only
            q̈(t − λ) in it).
        kernel: run :meth:`step` in the compiled kernel (:mod:`tdbs.kernel`): None (default)
            when it is built and can hold the model, False never, True or raise.
    """

    state_attributes = ("u", "Z", "h_hat", "_t_prev", "_diag", "estimator.dq_prev",
                        "estimator.tau_prev", "estimator.ddq_prev")

    def __init__(self, model: Robot, *, mu=10.0, sigma=0.1, rho=5.0, period=1e-3,
                 jacobian: str | JacobianStrategy = "inverse", velocity="measured",
                 inertia="estimated", inertia_diagonal=None, voltage_limit=True,
                 jacobian_options=None, posture_gain=0.0, posture_damping=None, q_rest=None,
                 tde_filter_cutoff=None, tde_filter_order=1, tde_filter_input="estimate",
                 kernel=None):
        for name, value in (("mu", mu), ("sigma", sigma), ("period", period)):
            if not value > 0:
                raise ValueError(f"{name} must be > 0, got {value}")
        if not rho >= 0:
            raise ValueError(f"rho must be >= 0, got {rho}")
        if velocity not in VELOCITY_SOURCES:
            raise ValueError(f"velocity must be one of {VELOCITY_SOURCES}, got {velocity!r}")
        if inertia not in INERTIA_MODELS:
            raise ValueError(f"inertia must be one of {INERTIA_MODELS}, got {inertia!r}")
        self.model = model
        self.n, self.m = model.n, model.m
        self.mu, self.sigma, self.rho, self.period = float(mu), float(sigma), float(rho), period
        self.strategy = (jacobian if isinstance(jacobian, JacobianStrategy)
                         else make_strategy(jacobian, **(jacobian_options or {})))
        self.strategy.check_shape(self.m, self.n)
        self.velocity = velocity
        self.inertia = inertia
        self._diag = None if inertia_diagonal is None else np.asarray(inertia_diagonal, float)
        if self._diag is not None and self._diag.shape != (self.n,):
            raise ValueError(f"inertia_diagonal needs {self.n} values")
        self.voltage_limit = bool(voltage_limit)
        self.K = model.K.copy()
        self.u_max = model.u_max.copy() if voltage_limit else np.full(self.n, np.inf)
        if posture_gain < 0 or (posture_damping is not None and posture_damping < 0):
            raise ValueError("posture gains must be >= 0")
        self.posture_gain = float(posture_gain)
        self.posture_damping = (2.0 * np.sqrt(self.posture_gain) if posture_damping is None
                                else float(posture_damping))
        lo, hi = model.lower_limits, model.upper_limits
        self.q_rest = (0.5 * (np.clip(lo, -np.pi, np.pi) + np.clip(hi, -np.pi, np.pi))
                       if q_rest is None else np.asarray(q_rest, dtype=float))
        if self.q_rest.shape != (self.n,):
            raise ValueError(f"q_rest needs {self.n} values")
        self._posture = self.n > self.m and (self.posture_gain > 0 or self.posture_damping > 0)
        self.estimator = TimeDelayEstimator(self.n)
        if tde_filter_input not in TDE_FILTER_INPUTS:
            raise ValueError(f"tde_filter_input must be one of {TDE_FILTER_INPUTS}, got "
                             f"{tde_filter_input!r}")
        #: the low-pass filter of the time-delay estimate (None: off, as in the paper)
        self.tde_filter = (None if tde_filter_cutoff is None else
                           LowPass(tde_filter_cutoff, self.period, self.n, tde_filter_order))
        self.tde_filter_input = tde_filter_input
        if self.tde_filter is not None:
            self.state_attributes = (*type(self).state_attributes, "tde_filter.z")
        self._filter_ddq = self.tde_filter is not None and tde_filter_input == "acceleration"
        self._filter_h = self.tde_filter is not None and tde_filter_input == "estimate"
        self._kernel = None
        self._t_last = None
        self._u = np.zeros(self.n)
        self._Z = np.zeros(self.m)
        self._h = np.zeros(self.n)
        # constants and buffers of the step (gains as vectors: an array operand costs less
        # than a Python float and gives the same products)
        self._D_diag = None if self._diag is None else np.diag(self._diag)
        self._measured = velocity == "measured"
        self._diagonal = inertia == "diagonal"
        self._position = model.task.kind == "position"
        self._mu_1 = np.array([self.mu, 1.0])
        self._coef = np.array([0.0, 0.0, -1.0])
        self._S = np.zeros((3, self.m))   # rows e, ė, J̇q̇ of the estimated model
        self._e, self._de, self._drift = self._S
        self._ede = self._S[:2]
        self._period_n = np.full(self.n, float(self.period))
        self._kp = np.full(self.n, self.posture_gain)
        self._kd = np.full(self.n, self.posture_damping)
        self._p = np.zeros(self.n)
        self._scratch_n = np.zeros(self.n)
        self._kernel_wanted = kernel
        self._attach_kernel()

    # --- the compiled kernel ----------------------------------------------------------------
    def _attach_kernel(self) -> None:
        """Run :meth:`step` in tdbs._kernel when wanted and possible (same commands to 1e-12,
        tests/test_kernel.py); its buffers then hold the estimator's memory."""
        from .. import kernel

        # a subclass that overrides step keeps the Python step it builds on
        overridden = type(self).step is not TDCBackstepping.step
        k = None if self._kernel_wanted is False or overridden else kernel.tdc(self)
        if k is None:
            if self._kernel_wanted:
                raise ValueError("the compiled kernel is not available for this controller "
                                 "(not built, TDBS_KERNEL=0, or a joint type it lacks)")
            return
        k.u, k.Z, k.h_hat = self._u, self._Z, self._h
        k.t_prev = math.nan if self._t_last is None else self._t_last
        k.set_diagonal(self._diag if self.inertia == "diagonal" else None)
        for name in ("dq_prev", "tau_prev", "ddq_prev"):
            view = getattr(k, name)
            view[...] = getattr(self.estimator, name)
            setattr(self.estimator, name, view)
        if self.tde_filter is not None:
            z = k.filter_z
            z[...] = self.tde_filter.z
            self.tde_filter.z = z
        self._kernel = k
        self.step = k.step            # the bound C++ method: no Python frame per period

    def __getstate__(self):           # the kernel does not pickle: rebuilt on unpickling
        state = self.__dict__.copy()
        if state.pop("_kernel", None) is not None:
            state.pop("step", None)
            state["_u"], state["_Z"], state["_h"] = self.u, self.Z, self.h_hat
            state["_t_last"] = self._t_prev
            state["estimator"] = TimeDelayEstimator(self.n)
            for name in ("dq_prev", "tau_prev", "ddq_prev"):
                setattr(state["estimator"], name, getattr(self.estimator, name).copy())
            if self.tde_filter is not None:
                state["tde_filter"] = copy.copy(self.tde_filter)
                state["tde_filter"].z = self.tde_filter.z.copy()
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._attach_kernel()

    @property
    def u(self) -> np.ndarray:
        """The last command u [V]."""
        return self._kernel.u if self._kernel is not None else self._u

    @u.setter
    def u(self, value):
        self._u = np.array(value, dtype=float)
        if self._kernel is not None:
            self._kernel.u = self._u

    @property
    def Z(self) -> np.ndarray:
        """The last sliding variable Z = ė + μ e [m/s], Eq. (22)/(35)."""
        return self._kernel.Z if self._kernel is not None else self._Z

    @Z.setter
    def Z(self, value):
        self._Z = np.array(value, dtype=float)
        if self._kernel is not None:
            self._kernel.Z = self._Z

    @property
    def h_hat(self) -> np.ndarray:
        """The last time-delay estimate ĥ [N·m], Eq. (8)."""
        return self._kernel.h_hat if self._kernel is not None else self._h

    @h_hat.setter
    def h_hat(self, value):
        self._h = np.array(value, dtype=float)
        if self._kernel is not None:
            self._kernel.h_hat = self._h

    @property
    def _t_prev(self):
        """Time of the last step [s], None before the first."""
        if self._kernel is None:
            return self._t_last
        t = self._kernel.t_prev
        return None if math.isnan(t) else t

    @_t_prev.setter
    def _t_prev(self, value):
        self._t_last = None if value is None else float(value)
        if self._kernel is not None:
            self._kernel.t_prev = math.nan if value is None else float(value)

    @property
    def u_max(self) -> np.ndarray:
        """The voltage limits u_max [V] the command is clipped to (inf: no limit)."""
        return self._u_max

    @u_max.setter
    def u_max(self, value):
        self._u_max = np.array(value, dtype=float)
        self._u_min = -self._u_max
        self._limited = bool(np.any(np.isfinite(self._u_max)))
        if getattr(self, "_kernel", None) is not None:
            self._kernel.set_limits(self._u_max)

    @classmethod
    def law34(cls, model, **kw):
        """Law (34): inverse Jacobian, measured task velocity."""
        return cls(model, jacobian=InverseJacobian(**kw.pop("jacobian_options", {}) or {}),
                   velocity="measured", **kw)

    @classmethod
    def law36(cls, model, **kw):
        """Law (36): transpose Jacobian, task velocity Ĵ q̇."""
        kw.pop("jacobian_options", None)
        return cls(model, jacobian=TransposeJacobian(), velocity="estimated", **kw)

    def reset(self, t, q, dq, u=None):
        u = np.zeros(self.n) if u is None else np.asarray(u, dtype=float)
        self.u = u.copy()
        self.estimator.reset(dq, self.K * u)
        if self.tde_filter is not None:
            self.tde_filter.reset()
        self._t_prev = None
        self._t0 = t
        if self.inertia == "diagonal":
            if self._diag is None:
                self._diag = np.diag(self.model.inertia(q)).copy()
            self._D_diag = np.diag(self._diag)
            if self._kernel is not None:
                self._kernel.set_diagonal(self._diag)

    def restore(self, state):
        super().restore(state)
        if self._diag is not None:
            self._D_diag = np.diag(self._diag)
            if self._kernel is not None:
                self._kernel.set_diagonal(self._diag)

    def _inertia(self, q):
        if self.inertia == "diagonal":
            return self._D_diag
        return self.model.inertia(q)

    def step(self, t, q, dq, x, x_des, dx_des, ddx_des, dx=None):
        model = self.model
        D = self._D_diag if self._diagonal else model.inertia(q)
        e, de, drift = self._e, self._de, self._drift
        J, _ = model.jacobian_and_drift(q, dq, drift)
        if self._measured:
            if dx is None:
                raise ValueError("law (34) needs the measured task velocity dx")
            np.subtract(dx, dx_des, out=de)
        else:
            J.dot(dq, de)
            de -= dx_des
        if self._position:
            np.subtract(x, x_des, out=e)
        else:
            model.task_error(x, x_des, e)
        Z = self._mu_1.dot(self._ede)                                   # μ e + ė, (22)/(35)
        c = -self.rho / max(math.sqrt(Z.dot(Z)), self.sigma)            # γ = c Z, (33)
        coef = self._coef
        coef[0] = c * self.mu
        coef[1] = c - self.mu
        nu = coef.dot(self._S)        # γ − μ ė − J̇q̇ = cμ e + (c − μ) ė − J̇q̇, typo fixed
        nu += ddx_des                                                   # ν of (34)/(36)
        if self._posture:
            posture = np.subtract(self.q_rest, q, out=self._p)
            posture *= self._kp
            posture -= np.multiply(self._kd, dq, out=self._scratch_n)
            ddq_cmd = self.strategy.with_posture(J, nu, posture, t)
        else:
            ddq_cmd = self.strategy(J, nu, t)
        estimator = self.estimator
        t_prev = self._t_last
        if t_prev is None or t <= t_prev or t - t_prev == self.period:
            dt = self._period_n             # the period as a vector: the same quotients
        else:
            dt = t - t_prev
        ddq = np.subtract(dq, estimator.dq_prev, out=estimator.ddq_prev)
        ddq /= dt                                                       # q̈(t − λ)
        if self._filter_ddq:
            ddq = self.tde_filter(ddq)
        h_hat = D.dot(ddq)
        np.subtract(estimator.tau_prev, h_hat, out=h_hat)               # ĥ, (8)
        if self._filter_h:
            h_hat = self.tde_filter(h_hat).copy()
        tau = D.dot(ddq_cmd)
        tau += h_hat                                                    # (9)
        u = tau / self.K
        if self._limited:                                               # Constraint 2.1
            _clip(u, self._u_min, self._u_max, out=u)
        estimator.dq_prev[...] = dq                                     # for Eq. (8) next period:
        np.multiply(self.K, u, out=estimator.tau_prev)                  # K̂ u of the applied u
        self._t_last = t
        self._u, self._Z, self._h = u, Z, h_hat
        return u
