"""The controller protocol: the same ``reset``/``step`` calls in simulation and on a robot.

:class:`Controller` checks every argument of :meth:`~Controller.reset` and
:meth:`~Controller.step` once (lengths, numbers, finite values) and then runs the subclass's
``_reset``/``_step`` (the law, in Python or in a compiled backend), so a wrong call gets the same
:class:`~tdbs.errors.ControllerInputError` whichever backend runs. Parameters listed in
:attr:`Controller.parameters` are fixed when the controller is built: setting one raises
:class:`~tdbs.errors.ParameterLocked`, which says how to get a controller with other values.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from ..errors import ControllerInputError, ParameterLocked

__all__ = ["Controller", "LinearTaskLoop", "task_velocity", "voltage_limits", "VELOCITY_SOURCES",
           "DEFAULT_PERIOD", "positive_period", "velocity_source", "PAPER_LAWS"]

#: where a task-space law takes its task velocity from
VELOCITY_SOURCES = ("measured", "estimated")
#: the paper's two laws as settings of TDCBackstepping: law (34), the inverse Jacobian with
#: the measured task velocity Ẋ; law (36), the transpose with Ĵ q̇
PAPER_LAWS = {"law34": {"jacobian": "inverse", "velocity": "measured"},
              "law36": {"jacobian": "transpose", "velocity": "estimated"}}
#: the control period λ [s] of every controller unless it is given (the paper's 1 ms); the
#: simulator and the sensors run at the controller's own period
DEFAULT_PERIOD = 1e-3

_F64 = np.dtype(float)
_ndarray = np.ndarray


def _vector(name: str, value, size: int, unit: str) -> np.ndarray:
    """``value`` as a float vector of ``size`` values, or a ControllerInputError naming it."""
    if type(value) is _ndarray and value.dtype is _F64 and value.shape == (size,):
        return value
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ControllerInputError(f"{name} must be {size} numbers [{unit}], got "
                                   f"{type(value).__name__} {value!r:.60}") from None
    if array.shape != (size,):
        got = f"{array.size} values" if array.ndim == 1 else f"an array of shape {array.shape}"
        raise ControllerInputError(f"{name} needs {size} values [{unit}], got {got}")
    return array


def _finite(names_values) -> None:
    """Raise naming the first argument with a NaN or an infinity."""
    for name, value in names_values:
        if value is not None and not np.all(np.isfinite(value)):
            raise ControllerInputError(f"{name} is not finite: {value.tolist()}",
                                       hint="a sensor fault or a diverged state; stop the "
                                       "arm rather than command it")


@dataclass(frozen=True)
class LinearTaskLoop:
    """The task-space error dynamics a law imposes near its path, where it is linear:
    ë + k_d ė + k_p e = 0 through the time-delay estimate (what :mod:`tdbs.margins` linearises
    the sampled loop of the arm and its drives with, for ``tdbs check``'s actuator margins).

    Attributes:
        position_gain: k_p [1/s²].
        velocity_gain: k_d [1/s].
        period: the control period λ [s].
        posture_gain: k_p of the null-space posture term [1/s²] (0: none).
        posture_damping: its k_d [1/s].
        tde_filter: the low-pass on the time-delay estimate, (input, b, a): ``estimate`` (on ĥ)
            or ``acceleration`` (on q̈(t − λ)) and its coefficients (tdbs/control/filters.py);
            None: none.
    """

    position_gain: float
    velocity_gain: float
    period: float
    posture_gain: float = 0.0
    posture_damping: float = 0.0
    tde_filter: tuple | None = None


class Controller(ABC):
    """A task-space tracking controller that outputs joint voltages.

    A real-time loop calls :meth:`reset` once with the measured initial state, then
    :meth:`step` every control period with the latest measurements and the reference.
    Subclasses implement ``_reset`` and ``_step`` with the same arguments, already checked.
    """

    #: number of joints (length of ``u``), task dimension (of Ẋ), length of X
    n: int
    m: int
    #: the control period λ [s]: the simulator runs the loop at this period
    period: float
    #: which implementation runs the law: ``python`` or ``compiled``
    backend = "python"
    #: names fixed when the controller is built (setting one raises ParameterLocked)
    parameters: tuple[str, ...] = ()

    @property
    def needs_dx(self) -> bool:
        """Whether :meth:`step` needs the measured task velocity ``dx`` (velocity
        ``measured``)."""
        return getattr(self, "velocity", "estimated") == "measured"

    def __setattr__(self, name, value):
        if name in type(self).parameters and (name in self.__dict__
                                              or self.__dict__.get("_sealed", False)):
            raise ParameterLocked(
                f"{type(self).__name__}.{name} is fixed when the controller is built",
                hint=f"build a controller with the new value: controller.with_params({name}="
                     f"...), or {type(self).__name__}(model, {name}=..., ...)")
        object.__setattr__(self, name, value)

    def with_params(self, **changes) -> Controller:
        """A new controller on the same model with some parameters changed (a fresh one:
        call :meth:`reset` on it)."""
        self._check_changes(changes)
        settings = {name: getattr(self, name) for name in self._init_parameters()}
        settings.update(changes)
        return type(self)(self.model, **settings)

    def _check_changes(self, changes) -> None:
        unknown = set(changes) - set(type(self).parameters)
        if unknown:
            raise TypeError(f"{type(self).__name__} has no parameter {sorted(unknown)}; its "
                            f"parameters are {', '.join(type(self).parameters)}")

    def _init_parameters(self) -> tuple[str, ...]:
        """The parameters :meth:`with_params` passes to the constructor."""
        return tuple(p for p in type(self).parameters if p not in ("K", "u_max"))

    @property
    def task_size(self) -> int:
        """Length of X: m for position tasks, 7 (p, quaternion) for pose tasks."""
        return self.model.task.size

    def _make_fast_check(self) -> tuple:
        """(shapes of q, q̇, X, X_d, Ẋ_d, Ẍ_d; buffers for them with and without dx and
        u_applied; needs dx), once."""
        n, m, size = self.n, self.m, self.task_size
        shapes = ((n,), (n,), (size,), (size,), (m,), (m,))
        base = 2 * n + 2 * size + 2 * m
        # keyed by (dx given, u_applied given): their lengths differ (m and n)
        buffers = {(False, False): np.empty(base), (True, False): np.empty(base + m),
                   (False, True): np.empty(base + n), (True, True): np.empty(base + m + n)}
        fast = (shapes, buffers, self.needs_dx)
        object.__setattr__(self, "_fast_check", fast)
        return fast

    # --- the protocol, checked once before any backend ----------------------------------------
    def reset(self, t: float, q, dq, u=None) -> None:
        """Start from time ``t`` [s], joint state ``q`` [rad], ``dq`` [rad/s] and, optionally,
        the voltages ``u`` [V] applied just before (zero if not given)."""
        n = self.n
        t = self._time(t)
        q, dq = _vector("q", q, n, "rad"), _vector("dq", dq, n, "rad/s")
        u = np.zeros(n) if u is None else _vector("u", u, n, "V")
        _finite((("q", q), ("dq", dq), ("u", u)))
        self._reset(t, q, dq, u)

    def step(self, t: float, q, dq, x, x_des, dx_des, ddx_des, dx=None,
             u_applied=None) -> np.ndarray:
        """One control period.

        Args:
            t: time [s].
            q, dq: measured joint positions [rad] and velocities [rad/s], shape (n,).
            x: measured task position [m], shape (task_size,) (a vision sensor, in the paper).
            x_des, dx_des, ddx_des: reference X_d [m], Ẋ_d [m/s], Ẍ_d [m/s²].
            dx: measured task velocity [m/s], when the law uses it (law 34).
            u_applied: the voltages [V] the amplifier actually applied over the last period,
                when known (a drive that clips or rounds differently from the law's
                Constraint 2.1); None: the law's own last command, clipped.

        Returns:
            Joint voltages u [V], shape (n,), within ±u_max unless the limit is lifted.

        Raises:
            ControllerInputError: an argument of the wrong length, not numeric, or not finite.
        """
        # the common case in a few cheap tests: float64 vectors of the right lengths, all finite
        # (checked in one product: a sum of squares is finite only if every term is);
        # anything else takes the slow path below, which converts lists and names the fault
        fast = self.__dict__.get("_fast_check") or self._make_fast_check()
        shapes, buffers, needs_dx = fast
        nd, f64 = _ndarray, _F64
        if (type(q) is nd and type(dq) is nd and type(x) is nd and type(x_des) is nd
                and type(dx_des) is nd and type(ddx_des) is nd and q.dtype is f64
                and dq.dtype is f64 and x.dtype is f64 and x_des.dtype is f64
                and dx_des.dtype is f64 and ddx_des.dtype is f64
                and (q.shape, dq.shape, x.shape, x_des.shape, dx_des.shape, ddx_des.shape)
                == shapes
                and (type(dx) is nd and dx.dtype is f64 and dx.shape == shapes[4]
                     if dx is not None else not needs_dx)
                and (u_applied is None or (type(u_applied) is nd and u_applied.dtype is f64
                                           and u_applied.shape == shapes[0]))
                and type(t) is float):
            arrays = (q, dq, x, x_des, dx_des, ddx_des)
            if dx is not None:
                arrays += (dx,)
            if u_applied is not None:
                arrays += (u_applied,)
            buffer = buffers[dx is not None, u_applied is not None]
            np.concatenate(arrays, out=buffer)
            if math.isfinite(t + buffer.dot(buffer)):
                return self._step(t, q, dq, x, x_des, dx_des, ddx_des, dx, u_applied)
        n, m, size = self.n, self.m, self.task_size
        t = self._time(t)
        q, dq = _vector("q", q, n, "rad"), _vector("dq", dq, n, "rad/s")
        x, x_des = _vector("x", x, size, "m"), _vector("x_des", x_des, size, "m")
        dx_des, ddx_des = _vector("dx_des", dx_des, m, "m/s"), _vector("ddx_des", ddx_des, m,
                                                                       "m/s²")
        if dx is not None:
            dx = _vector("dx", dx, m, "m/s")
        elif self.needs_dx:
            raise ControllerInputError(
                f"{type(self).__name__} with velocity 'measured' needs the measured task "
                "velocity dx", hint="pass dx=..., or use velocity 'estimated' (Ĵ q̇)")
        if u_applied is not None:
            u_applied = _vector("u_applied", u_applied, n, "V")
        _finite((("q", q), ("dq", dq), ("x", x), ("x_des", x_des), ("dx_des", dx_des),
                 ("ddx_des", ddx_des), ("dx", dx), ("u_applied", u_applied)))
        return self._step(t, q, dq, x, x_des, dx_des, ddx_des, dx, u_applied)

    @property
    def law_step(self):
        """The law without :meth:`step`'s checks: a callable of the same arguments. A loop
        calls :meth:`step` the first period and this one after, once it knows it passes
        the same kinds of arrays every period (the same shapes, float64, finite: a plant's
        own state, or an adapter's checked samples); :class:`tdbs.control.period.Period`
        does it for every loop."""
        return self._step

    @staticmethod
    def _time(t) -> float:
        try:
            t = float(t)
        except (TypeError, ValueError):
            raise ControllerInputError(f"t must be a number of seconds, got {t!r:.60}") from None
        if not math.isfinite(t):
            raise ControllerInputError(f"t is not finite: {t}")
        return t

    @abstractmethod
    def _reset(self, t: float, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> None:
        """:meth:`reset` with checked arguments."""

    @abstractmethod
    def _step(self, t, q, dq, x, x_des, dx_des, ddx_des, dx, u_applied) -> np.ndarray:
        """:meth:`step` with checked arguments (``dx``, ``u_applied`` may be None)."""

    # --- memory, for continuing a run -----------------------------------------------------------
    #: the attributes (dotted for nested objects) that carry a run from one period to the
    #: next: what :meth:`state` saves and :meth:`restore` sets to continue a run
    state_attributes: tuple[str, ...] = ("u",)

    def state(self) -> dict:
        """The controller's memory after the last :meth:`step`, as JSON-ready values (arrays
        as lists, exact floats): with :meth:`restore`, a run continued later gives the same
        commands as one run."""
        out = {}
        for name in self.state_attributes:
            value = _get(self, name)
            out[name] = value.tolist() if isinstance(value, np.ndarray) else value
        return out

    def restore(self, state: dict) -> None:
        """Set the memory saved by :meth:`state` (on a controller built with the same
        settings and :meth:`reset`)."""
        missing = set(self.state_attributes) - set(state)
        if missing:
            raise ValueError(f"the saved controller state lacks {sorted(missing)}")
        for name in self.state_attributes:
            owner, _, attr = name.rpartition(".")
            obj = _get(self, owner) if owner else self
            value, current = state[name], getattr(obj, attr)
            if value is not None and (isinstance(current, np.ndarray)
                                      or isinstance(value, list)):
                value = np.array(value, dtype=float)
                if isinstance(current, np.ndarray) and current.shape == value.shape:
                    current[...] = value          # buffers other objects may hold views of
                    continue
            setattr(obj, attr, value)


def _get(obj, dotted: str):
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def positive_period(period) -> float:
    """``period`` [s] as a float, or a ValueError when it is not > 0 and finite."""
    period = float(period)
    if not (period > 0 and math.isfinite(period)):
        raise ValueError(f"period must be > 0 and finite [s], got {period}")
    return period


def velocity_source(velocity: str) -> str:
    """``velocity``, or a ValueError when it is not one of :data:`VELOCITY_SOURCES`."""
    if velocity not in VELOCITY_SOURCES:
        raise ValueError("velocity must be " + " or ".join(map(repr, VELOCITY_SOURCES))
                         + f", got {velocity!r}")
    return velocity


def task_velocity(source: str, J: np.ndarray, dq: np.ndarray, dx: np.ndarray | None):
    """The task velocity a law uses [m/s]: the measured Ẋ (``measured``, law 34) or Ĵ q̇
    (``estimated``, law 36)."""
    return dx if source == "measured" else J @ dq    # dx is there: Controller.step checked


def voltage_limits(model, enabled: bool) -> np.ndarray:
    """The ±u_max a law clips to [V] (Constraint 2.1), or ±∞ when the limit is lifted."""
    return model.u_max.copy() if enabled else np.full(model.n, np.inf)
