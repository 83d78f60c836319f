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
which uₖ₋₁ was applied; K u(t − λ) is K̂ times the voltage applied over that period: the one
``step`` is told (``u_applied``, what the amplifier really gave), else the law's own command
after Constraint 2.1. With measured (noisy, quantised) velocities the time-delay estimate can
pass a Butterworth low-pass filter (``tde_filter_cutoff``, :mod:`~tdbs.control.filters`), not
in the paper: on the whole estimate ĥ (``estimate``, the default: both terms of Eq. 8 filtered
alike) or on q̈(t − λ) alone (``acceleration``). docs/sensors.md measures both.

This module is the reference implementation. The parameters are one immutable
:class:`TDCParameters`; the law runs in :meth:`TDCBackstepping._python_step`, or, when the
optional compiled backend is built and supports the controller, in it
(:mod:`tdbs.kernel`, tested equal to this code to 1e-12); docs/architecture.md describes the
design. The step is written for a 1 kHz loop (docs/performance.md): the model terms come from
one forward-kinematics pass (:meth:`~tdbs.model.Robot.jacobian_and_drift`) and intermediate
vectors live in buffers made once. The published values ``u``, ``Z`` and ``h_hat`` are fresh
arrays each period, so a caller may keep them.

One module over 500 lines: the parameters, the law and the attachment of its backend share
the memory the compiled backend mirrors (``state``/``restore``), and read best together.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, fields, replace
from types import MappingProxyType

import numpy as np

from ..errors import KernelError
from ..model.robot import Robot
from .base import VELOCITY_SOURCES, Controller
from .filters import LowPass
from .jacobian import InverseJacobian, JacobianStrategy, TransposeJacobian, make_strategy

__all__ = ["TDCBackstepping", "TDCParameters", "TimeDelayEstimator", "BackendNotice",
           "BACKENDS"]

try:  # the ufunc behind numpy.clip, without numpy.clip's Python-level argument handling
    from numpy._core.umath import clip as _clip
except ImportError:  # numpy < 2
    from numpy.core.umath import clip as _clip

TDE_FILTER_INPUTS = ("estimate", "acceleration")
INERTIA_MODELS = ("estimated", "diagonal")
#: ``auto``: the compiled backend where it is built and supports the controller, else Python
BACKENDS = ("auto", "python", "compiled")


class BackendNotice(UserWarning):
    """The compiled backend is built but lacks a feature this controller uses: it runs in
    Python (same results, slower). One line, never an error."""


def _floats(value, name):
    if value is None:
        return None
    try:
        return tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a list of numbers, got {value!r}") from None


@dataclass(frozen=True)
class TDCParameters:
    """Every setting of the controller, validated once, immutable (docs/configuration.md).

    Attributes:
        mu: μ, backstepping gain [1/s].
        sigma: σ, boundary layer of the switching term [m/s] (units of Z).
        rho: ρ, switching gain, the bound on ‖η‖ of Eq. (28) [m/s²].
        period: λ, the control period and time delay [s].
        jacobian: strategy name (``inverse``, ``transpose``, ``pinv``, ``dls``: the
            :data:`~tdbs.control.jacobian.STRATEGIES` registry).
        jacobian_options: the strategy's options (``rcond``, ``damping``, ...).
        velocity: ``measured`` (Ẋ from the sensor, law 34) or ``estimated`` (Ĵ q̇, law 36).
        inertia: ``estimated`` (D̂(q) each step) or ``diagonal`` (a constant diagonal D̂).
        inertia_diagonal: the constant diagonal [kg·m²]; None: diag D̂(q₀) at reset.
        voltage_limit: the law clips u to ±û_max (Constraint 2.1).
        posture_gain: k_p [1/s²] of a null-space posture term for redundant arms (n > m),
            ``(I − Ĵ# Ĵ)(k_p (q_rest − q) − k_d q̇)`` added to the joint acceleration command;
            0 turns it off. Not part of the paper, which treats n = m.
        posture_damping: k_d [1/s]; None: 2√k_p (critical damping of the self-motion).
        q_rest: the rest posture [rad]; None: the middle of the joint limits.
        tde_filter_cutoff: cut-off [Hz] of a low-pass filter on the time-delay estimate;
            None: no filter, as in the paper.
        tde_filter_order: 1 or 2 (Butterworth).
        tde_filter_input: ``estimate`` (filter ĥ of Eq. 8) or ``acceleration`` (filter only
            q̈(t − λ) in it).
    """

    mu: float = 10.0
    sigma: float = 0.1
    rho: float = 5.0
    period: float = 1e-3
    jacobian: str = "inverse"
    jacobian_options: MappingProxyType = field(default_factory=dict)
    velocity: str = "measured"
    inertia: str = "estimated"
    inertia_diagonal: tuple[float, ...] | None = None
    voltage_limit: bool = True
    posture_gain: float = 0.0
    posture_damping: float | None = None
    q_rest: tuple[float, ...] | None = None
    tde_filter_cutoff: float | None = None
    tde_filter_order: int = 1
    tde_filter_input: str = "estimate"

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)

        for name in ("mu", "sigma", "rho", "period", "posture_gain"):
            try:
                put(name, float(getattr(self, name)))
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be a number, got {getattr(self, name)!r}") from None
        for name in ("mu", "sigma", "period"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be > 0 and finite, got {value}")
        for name in ("rho", "posture_gain"):
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be >= 0 and finite, got {value}")
        if self.posture_damping is not None:
            put("posture_damping", float(self.posture_damping))
            if not self.posture_damping >= 0:
                raise ValueError(f"posture_damping must be >= 0, got {self.posture_damping}")
        for name, allowed in (("velocity", VELOCITY_SOURCES), ("inertia", INERTIA_MODELS),
                              ("tde_filter_input", TDE_FILTER_INPUTS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")
        put("jacobian_options", MappingProxyType(dict(self.jacobian_options or {})))
        put("inertia_diagonal", _floats(self.inertia_diagonal, "inertia_diagonal"))
        if self.inertia_diagonal is not None and not all(v > 0 for v in self.inertia_diagonal):
            raise ValueError(f"inertia_diagonal must be > 0 [kg·m²], got {self.inertia_diagonal}")
        put("q_rest", _floats(self.q_rest, "q_rest"))
        put("voltage_limit", bool(self.voltage_limit))
        if self.tde_filter_order not in (1, 2):
            raise ValueError(f"the filter order must be 1 or 2, got {self.tde_filter_order}")
        if self.tde_filter_cutoff is not None:
            put("tde_filter_cutoff", float(self.tde_filter_cutoff))
            nyquist = 0.5 / self.period
            if not 0 < self.tde_filter_cutoff < nyquist:
                raise ValueError(f"the filter cut-off must be in (0, {nyquist:g}) Hz (below the "
                                 f"Nyquist frequency of the control period), got "
                                 f"{self.tde_filter_cutoff} Hz")

    def __reduce__(self):              # the read-only options mapping does not pickle
        return (_parameters_from, (self.as_dict(),))

    def replace(self, **changes) -> TDCParameters:
        """A copy with some values changed (validated again)."""
        return replace(self, **changes)

    def as_dict(self) -> dict:
        """The parameters as plain values (the options as a dict)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["jacobian_options"] = dict(self.jacobian_options)
        return out


PARAMETER_NAMES = tuple(f.name for f in fields(TDCParameters))


def _parameters_from(values: dict) -> TDCParameters:
    return TDCParameters(**values)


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


class _Memory:
    """What the Python law carries from one period to the next, besides the estimator's: the
    last u [V], Z [m/s], ĥ [N·m] and the time of the last step [s] (None before the first)."""

    __slots__ = ("u", "Z", "h", "t_prev")

    def __init__(self, n: int, m: int):
        self.u, self.Z, self.h, self.t_prev = np.zeros(n), np.zeros(m), np.zeros(n), None


class TDCBackstepping(Controller):
    """The paper's controller for any n-DOF arm, driven by the estimated model only.

    Args:
        model: the estimated model (D̂, Ĵ, dĴ/dt·q̇, K̂, û_max). Never the true plant.
        params: a :class:`TDCParameters`; or give its fields as keywords (``mu=10, ...``).
        jacobian: a strategy name, or a :class:`~tdbs.control.jacobian.JacobianStrategy`
            instance (then ``params.jacobian`` is its name).
        backend: ``auto`` (default: the compiled backend when it is built and supports this
            controller, else Python), ``python`` or ``compiled`` (raise if it cannot run).
            Chosen once, here; :attr:`backend` says which runs, :attr:`backend_note` why.

    Parameters are fixed once built: ``controller.rho = 20`` raises
    :class:`~tdbs.errors.ParameterLocked`; ``controller.with_params(rho=20)`` gives a new
    controller with ρ = 20.
    """

    parameters = (*PARAMETER_NAMES, "params", "strategy", "K", "u_max")

    def __init__(self, model: Robot, params: TDCParameters | None = None, *,
                 backend: str = "auto", **settings):
        strategy = settings.get("jacobian")
        if isinstance(strategy, JacobianStrategy):
            settings["jacobian"] = strategy.name
            settings["jacobian_options"] = strategy.options
        if params is None:
            params = TDCParameters(**settings)
        elif settings:
            params = params.replace(**settings)
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        object.__setattr__(self, "_sealed", True)       # parameters: set below, then fixed
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "model", model)
        self.n, self.m = model.n, model.m
        p = params
        if not isinstance(strategy, JacobianStrategy):
            strategy = make_strategy(p.jacobian, **p.jacobian_options)
        strategy.check_shape(self.m, self.n)
        object.__setattr__(self, "strategy", strategy)
        for name, value in (("inertia_diagonal", p.inertia_diagonal), ("q_rest", p.q_rest)):
            if value is not None and len(value) != self.n:
                raise ValueError(f"{name} needs {self.n} values, got {len(value)}")
        K = model.K.copy()
        K.flags.writeable = False
        u_max = model.u_max.copy() if p.voltage_limit else np.full(self.n, np.inf)
        u_max.flags.writeable = False
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "u_max", u_max)
        self._init_python_law()
        self.backend, self.backend_note = "python", ""
        self._requested_backend = backend
        self._kernel = None
        self._attach_backend(backend)

    # --- parameters, read-only --------------------------------------------------------------
    def __getattr__(self, name):
        # gains and options read from the one parameter object (only called for names that
        # are not instance attributes)
        params = self.__dict__.get("params")
        if params is not None and name in PARAMETER_NAMES:
            return getattr(params, name)
        raise AttributeError(f"'{type(self).__name__}' object has no attribute '{name}'")

    @property
    def q_rest_resolved(self) -> np.ndarray:
        """The rest posture the posture term pulls to [rad] (``q_rest``, or the middle of the
        joint limits clipped to ±π)."""
        return self._q_rest.copy()

    @property
    def posture_damping_resolved(self) -> float:
        """k_d [1/s] of the posture term (``posture_damping``, or 2√k_p)."""
        return self._kd_value

    def with_params(self, **changes) -> TDCBackstepping:
        """A new controller with some parameters changed (same model and backend request);
        call :meth:`reset` on it."""
        unknown = set(changes) - set(PARAMETER_NAMES)
        if unknown:
            raise TypeError(f"TDCBackstepping has no parameter {sorted(unknown)}; its "
                            f"parameters are {', '.join(PARAMETER_NAMES)}")
        if "jacobian" in changes and "jacobian_options" not in changes:
            changes["jacobian_options"] = {}
        return TDCBackstepping(self.model, self.params.replace(**changes),
                               backend=self._requested_backend)

    @classmethod
    def law34(cls, model, **kw):
        """Law (34): inverse Jacobian, measured task velocity."""
        options = kw.pop("jacobian_options", None) or {}
        return cls(model, jacobian=InverseJacobian(**options), velocity="measured", **kw)

    @classmethod
    def law36(cls, model, **kw):
        """Law (36): transpose Jacobian, task velocity Ĵ q̇."""
        kw.pop("jacobian_options", None)
        return cls(model, jacobian=TransposeJacobian(), velocity="estimated", **kw)

    # --- the last values, for logging -------------------------------------------------------
    @property
    def u(self) -> np.ndarray:
        """The last command u [V]."""
        return self._kernel.u if self._kernel is not None else self._memory.u

    @property
    def Z(self) -> np.ndarray:
        """The last sliding variable Z = ė + μ e [m/s], Eq. (22)/(35)."""
        return self._kernel.Z if self._kernel is not None else self._memory.Z

    @property
    def h_hat(self) -> np.ndarray:
        """The last time-delay estimate ĥ [N·m], Eq. (8)."""
        return self._kernel.h_hat if self._kernel is not None else self._memory.h

    # --- the backend ------------------------------------------------------------------------
    def _attach_backend(self, requested: str) -> None:
        """Choose the backend once: the compiled one where asked for (or ``auto``) and able."""
        if requested == "python":
            self.backend_note = "asked for"
            return
        from .. import kernel

        reason = kernel.unsupported_controller(self)
        if reason is None:
            self._kernel = kernel.tdc(self)
            self._step = self._kernel.step      # the bound C++ method: no Python frame
            self.backend, self.backend_note = "compiled", ""
            return
        if requested == "compiled":
            raise KernelError(f"the compiled backend cannot run this controller: {reason}",
                              hint="build it with 'tdbs kernel build', or use backend "
                                   "'python' or 'auto'")
        self.backend_note = reason
        if kernel.available():
            warnings.warn(BackendNotice(f"the compiled backend {reason}: this controller runs "
                                        "in Python (same results, slower)"), stacklevel=3)

    def __getstate__(self):            # the compiled backend does not pickle: state() does
        state = {k: v for k, v in self.__dict__.items() if k not in ("_kernel", "_step")}
        state["_kernel_state"] = self.state() if self._kernel is not None else None
        return state

    def __setstate__(self, state):
        kernel_state = state.pop("_kernel_state")
        self.__dict__.update(state)
        self.__dict__["_kernel"] = None
        if kernel_state is not None:     # choose again in this process, then carry the memory
            self.backend = "python"
            self._attach_backend(self._requested_backend)
            self.restore(kernel_state)

    # --- the memory of a run -----------------------------------------------------------------
    def state(self) -> dict:
        """The memory after the last step (JSON-ready: lists and floats), the same keys and
        values on every backend: u, Z, h_hat, t_prev, dq_prev, tau_prev, ddq_prev,
        inertia_diagonal (None unless ``inertia: diagonal``), filter_z (None without filter)."""
        if self._kernel is not None:
            raw = self._kernel.state()
        else:
            e, mem = self._estimator, self._memory
            raw = {"u": mem.u, "Z": mem.Z, "h_hat": mem.h, "t_prev": mem.t_prev,
                   "dq_prev": e.dq_prev, "tau_prev": e.tau_prev,
                   "ddq_prev": e.ddq_prev,
                   "inertia_diagonal": self._diag if self._diagonal else None,
                   "filter_z": None if self._filter is None else self._filter.z}
        return {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in raw.items()}

    state_attributes = ("u", "Z", "h_hat", "t_prev", "dq_prev", "tau_prev", "ddq_prev",
                        "inertia_diagonal", "filter_z")

    def restore(self, state: dict) -> None:
        """Set the memory saved by :meth:`state` (on a controller with the same parameters)."""
        missing = set(self.state_attributes) - set(state)
        if missing:
            raise ValueError(f"the saved controller state lacks {sorted(missing)}")
        s = _as_kernel_state(state)
        if s["u"].shape != (self.n,) or s["Z"].shape != (self.m,):
            raise ValueError(f"the saved controller state is for another arm (u of "
                             f"{s['u'].size} joints, Z of {s['Z'].size} task axes)")
        if (s["filter_z"] is None) != (self._filter is None):
            raise ValueError("the saved controller state was made with other filter settings")
        if self._diagonal and s["inertia_diagonal"] is None:
            raise ValueError("the saved controller state has no inertia diagonal")
        if self._kernel is not None:
            self._kernel.restore(s)
            return
        mem = self._memory
        mem.u, mem.Z, mem.h, mem.t_prev = s["u"], s["Z"], s["h_hat"], s["t_prev"]
        e = self._estimator
        e.dq_prev[...], e.tau_prev[...], e.ddq_prev[...] = s["dq_prev"], s["tau_prev"], \
            s["ddq_prev"]
        if self._diagonal:
            self._set_diagonal(s["inertia_diagonal"])
        if self._filter is not None:
            self._filter.z[...] = s["filter_z"]

    # --- the law, in Python: the reference ----------------------------------------------------
    def _init_python_law(self) -> None:
        p, n, m, model = self.params, self.n, self.m, self.model
        lo, hi = model.lower_limits, model.upper_limits
        self._q_rest = (0.5 * (np.clip(lo, -np.pi, np.pi) + np.clip(hi, -np.pi, np.pi))
                        if p.q_rest is None else np.array(p.q_rest))
        self._kd_value = (2.0 * math.sqrt(p.posture_gain) if p.posture_damping is None
                          else p.posture_damping)
        self._posture = n > m and (p.posture_gain > 0 or self._kd_value > 0)
        self._filter = (None if p.tde_filter_cutoff is None else
                        LowPass(p.tde_filter_cutoff, p.period, n, p.tde_filter_order))
        self._filter_ddq = self._filter is not None and p.tde_filter_input == "acceleration"
        self._filter_h = self._filter is not None and p.tde_filter_input == "estimate"
        self._measured = p.velocity == "measured"
        self._diagonal = p.inertia == "diagonal"
        self._position = model.task.kind == "position"
        self._limited = bool(np.any(np.isfinite(self.u_max)))
        self._u_min = -self.u_max
        self._estimator = TimeDelayEstimator(n)
        self._set_diagonal(p.inertia_diagonal)
        self._memory = _Memory(n, m)
        # constants and buffers of the step (gains as vectors: an array operand costs less
        # than a Python float and gives the same products)
        self._gains, self._period = (p.mu, p.sigma, p.rho), p.period   # of the frozen params
        self._mu_1 = np.array([p.mu, 1.0])
        self._coef = np.array([0.0, 0.0, -1.0])
        self._S = np.zeros((3, m))   # rows e, ė, J̇q̇ of the estimated model
        self._e, self._de, self._drift = self._S
        self._ede = self._S[:2]
        self._period_n = np.full(n, p.period)
        self._kp = np.full(n, p.posture_gain)
        self._kd = np.full(n, self._kd_value)
        self._p = np.zeros(n)
        self._scratch_n = np.zeros(n)

    def _set_diagonal(self, diag) -> None:
        self._diag = None if diag is None else np.array(diag, dtype=float)
        self._D_diag = None if diag is None else np.diag(self._diag)

    def _reset(self, t, q, dq, u):
        if self._kernel is not None:
            self._kernel.reset(q, dq, u)
            return
        self._memory.u, self._memory.t_prev = u.copy(), None
        self._estimator.reset(dq, self.K * u)
        if self._filter is not None:
            self._filter.reset()
        if self._diagonal and self.params.inertia_diagonal is None:
            self._set_diagonal(np.diag(self.model.inertia(q)))

    def _python_step(self, t, q, dq, x, x_des, dx_des, ddx_des, dx, u_applied):
        """Laws (34)/(36) with the time-delay estimate (8) and (9), one period."""
        model, estimator, memory = self.model, self._estimator, self._memory
        if u_applied is not None:                                       # K̂ u(t − λ) applied
            np.multiply(self.K, u_applied, out=estimator.tau_prev)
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
            ddq_cmd = self.strategy.with_posture(J, nu, posture, t)
        else:
            ddq_cmd = self.strategy(J, nu, t)                           # 𝒥(Ĵ) ν
        t_prev = memory.t_prev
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
        u = tau / self.K
        if self._limited:                                               # Constraint 2.1
            _clip(u, self._u_min, self.u_max, out=u)
        estimator.update(dq, self.K, u)                                 # for Eq. (8) next period
        memory.u, memory.Z, memory.h, memory.t_prev = u, Z, h_hat, t
        return u

    _step = _python_step        # the law itself, without a frame in between


def _as_kernel_state(state: dict) -> dict:
    """A saved state with arrays for lists (the form both backends restore from)."""
    out = {}
    for key, value in state.items():
        out[key] = (np.array(value, dtype=float) if isinstance(value, (list, np.ndarray))
                    else value)
    return out
