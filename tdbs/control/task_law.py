r"""What the task-space competitors of the paper's law share: the errors, the map of a task
acceleration to joint accelerations, the null-space posture and the voltage limit.

Each of :mod:`~tdbs.control.tdc`, :mod:`~tdbs.control.tde_asmc`, :mod:`~tdbs.control.adrc`,
:mod:`~tdbs.control.stsmc` and :mod:`~tdbs.control.adaptive` computes, on the estimated model
only,

.. math::
    e = X - X_d, \qquad \dot e = V - \dot X_d \qquad (V = \dot X \text{ measured, or } \hat J\dot q)

    \ddot q_{cmd} = \mathcal J(\hat J)\,(a - \dot{\hat J}\dot q) + (I - \hat J^{\#}\hat J)\,
    \big(k_p^{post}(q_{rest} - q) - k_d^{post}\dot q\big)

for its own task acceleration a [m/s²] (the posture term only with ``posture_gain`` > 0, for a
redundant arm; 𝒥 a :mod:`~tdbs.control.jacobian` strategy), and turns a joint torque into the
armature voltage u = τ / K̂ [V] of the drive model (Eqs. 46-47), clipped to ±û_max
(Constraint 2.1) unless the limit is lifted. The class below holds that plumbing once; each
controller file holds its law. The paper's textbook baselines are task laws too, so that
they have the same backends and checkpoints: :mod:`~tdbs.control.computed_torque` (all of
the above), :mod:`~tdbs.control.transpose_pd` (no strategy: Ĵᵀ by definition) and
:mod:`~tdbs.control.joint_pid` (neither strategy nor task velocity: a joint PID on the
inverse kinematics); :attr:`TaskSpaceLaw.shared` says which common settings a law takes.

**Backends.** Each law's Python step is the reference. Its settings are resolved once into a
frozen :class:`ResolvedTaskLaw` (the shared keys and the law's own numbers, derived ones
included), and the backend is chosen once from the one registry
:data:`~tdbs.control.backends.LAW_BACKENDS`, by the rule of :func:`tdbs._backends.choose`
that :class:`~tdbs.control.TDCBackstepping` follows: ``backend="auto"`` takes the compiled
backend where it is built and lists the law in ``tdbs.kernel.FEATURES["controllers"]``,
else the Python step with one notice. The Python backend of a task law is its class's own
``_step`` (:class:`OwnStep`); the compiled one (:class:`tdbs.kernel.backends.CompiledLaw`)
is tested equal to it (tests/kernel/test_task_laws.py). ``u``, ``h_hat``, :meth:`state` and
:meth:`restore` read and set the running backend's memory, so checkpoints move between them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from .._backends import RebuiltOnCopy, choose
from ..model.robot import Robot
from .backends import LAW_BACKENDS
from .base import (
    Controller,
    positive_period,
    velocity_source,
    voltage_limits,
)
from .jacobian import STRATEGIES, JacobianStrategy, make_strategy
from .law import ResolvedCommand
from .law import frozen_array as _frozen

__all__ = ["TaskSpaceLaw", "ResolvedTaskLaw", "OwnStep", "positive", "non_negative"]

try:  # the ufunc behind numpy.clip, without numpy.clip's Python-level argument handling
    from numpy._core.umath import clip as _clip
except ImportError:  # numpy < 2
    from numpy.core.umath import clip as _clip


def positive(name: str, value) -> float:
    """``value`` as a float > 0 and finite, or a ValueError naming ``name``."""
    value = float(value)
    if not (value > 0 and math.isfinite(value)):
        raise ValueError(f"{name} must be > 0 and finite, got {value}")
    return value


def non_negative(name: str, value) -> float:
    """``value`` as a float >= 0 and finite, or a ValueError naming ``name``."""
    value = float(value)
    if not (value >= 0 and math.isfinite(value)):
        raise ValueError(f"{name} must be >= 0 and finite, got {value}")
    return value


@dataclass(frozen=True, eq=False)
class ResolvedTaskLaw(ResolvedCommand):
    """One task-space law with nothing left to default, what every backend of it takes: the
    shared values of :class:`~tdbs.control.law.ResolvedCommand` (``posture``: k_p^post > 0;
    ``limited``: ``voltage_limit``) and

    Attributes:
        kind: its ``controller.type`` (``tdc``, ``tde_asmc``, ``adrc``, ``stsmc``,
            ``adaptive``, ``computed_torque``, ``jacobian_transpose_pd``, ``joint_pid``).
        values: the law's own numbers by name (gains and what is derived from them once, as
            read-only float arrays; units in each law's module).
        needs: what this law's settings need beyond numbers, one phrase each (a Python
            callable, e.g. the joint PID's joint-space reference); a backend runs it only if
            it has each (``tdbs.kernel.FEATURES["law needs"]``).
    """

    kind: str
    values: MappingProxyType
    needs: tuple[str, ...] = ()


class OwnStep:
    """The Python backend of a task-space law: its class's own ``_step`` and ``_reset`` (the
    reference), its memory the controller's attributes (:meth:`Controller.state`)."""

    __slots__ = ("step", "reset", "_controller")

    def __init__(self, controller: TaskSpaceLaw):
        cls = type(controller)
        self._controller = controller
        self.step = cls._step.__get__(controller)       # a bound method: no frame between
        self.reset = cls._reset.__get__(controller)

    def state(self) -> dict:
        return Controller.state(self._controller)

    def restore(self, state: dict) -> None:
        Controller.restore(self._controller, state)

    @property
    def u(self):
        return self._controller.__dict__.get("u")

    @property
    def h_hat(self):
        return self._controller.__dict__.get("h_hat")


class _Published:
    """``u`` or ``h_hat`` of a task-space law: the running backend's last value (the Python
    step sets its own)."""

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        backend = obj.__dict__.get("_backend")
        return (obj.__dict__.get(self.name) if backend is None
                else getattr(backend, self.name))

    def __set__(self, obj, value):
        obj.__dict__[self.name] = value


class TaskSpaceLaw(RebuiltOnCopy, Controller):
    """Base of the task-space laws at the voltage level (see the module docstring).

    Subclasses set :attr:`gains` (their own parameters, validated by :meth:`_set_gains`),
    :attr:`shared` (the common arguments below they take: all but the baselines that have no
    Jacobian strategy or task velocity) and implement ``_reset``/``_step``. Common arguments:

    Args:
        model: the estimated model. Never the true plant.
        velocity: ``measured`` (Ẋ from the sensor) or ``estimated`` (Ĵ q̇).
        jacobian: strategy name (``pinv``, ``inverse``, ``dls``, ...) or instance.
        jacobian_options: passed to the strategy.
        posture_gain: k_p^post [1/s²] of the null-space posture term; 0: off.
        posture_damping: k_d^post [1/s]; None: 2√k_p^post.
        q_rest: the rest posture [rad]; None: the middle of the joint limits.
        voltage_limit: clip u to ±û_max (Constraint 2.1).
        period: the control period λ [s].
        backend: ``auto`` (the compiled backend where it is built and runs this law, else
            Python), ``python``, ``compiled`` or another registered name (raise if it cannot
            run); chosen once, by :meth:`_attach_backend` at the end of the constructor.
    """

    #: the law's own parameters (its gains), in the constructor's keyword names
    gains: tuple[str, ...] = ()
    #: its ``controller.type`` (the key of its config section)
    kind: str = ""
    #: the common settings (module docstring) this law takes as parameters; ``strategy`` is
    #: given to the constructor as ``jacobian``
    shared: tuple[str, ...] = ("period", "velocity", "strategy", "voltage_limit",
                               "posture_gain", "posture_damping", "q_rest")
    u = _Published()
    h_hat = _Published()

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        cls.parameters = (*cls.gains, *cls.shared, "K", "u_max")

    def _setup(self, model: Robot, *, velocity, jacobian, jacobian_options, posture_gain,
               posture_damping, q_rest, voltage_limit, period) -> None:
        self.model = model
        self.n, self.m = model.n, model.m
        self.period = positive_period(period)
        self.velocity = velocity_source(velocity)
        self.strategy = (jacobian if isinstance(jacobian, JacobianStrategy)
                         else make_strategy(jacobian, **(jacobian_options or {})))
        self.strategy.check_shape(self.m, self.n)
        self.posture_gain = non_negative("posture_gain", posture_gain)
        self.posture_damping = (None if posture_damping is None
                                else non_negative("posture_damping", posture_damping))
        if q_rest is not None:
            q_rest = tuple(float(v) for v in q_rest)
            if len(q_rest) != self.n:
                raise ValueError(f"q_rest needs {self.n} values [rad], got {len(q_rest)}")
        self.q_rest = q_rest
        self._q_rest = (model.rest_posture.copy() if q_rest is None else np.array(q_rest))
        self._kd_post = (2.0 * math.sqrt(self.posture_gain) if posture_damping is None
                         else self.posture_damping)
        self.voltage_limit = bool(voltage_limit)
        self.K = model.K.copy()
        self.u_max = voltage_limits(model, voltage_limit)
        self._u_min = -self.u_max
        self.u = np.zeros(self.n)
        self._position = model.task.kind == "position"
        self._e, self._de = np.zeros(self.m), np.zeros(self.m)

    def _set_gains(self, values: dict, rules: dict) -> None:
        """Each gain of ``values`` checked by its rule (:func:`positive`, :func:`non_negative`)
        and set as an attribute."""
        for name in self.gains:
            setattr(self, name, rules[name](name, values[name]))

    def _init_parameters(self):
        return (*self.gains, *(name for name in self.shared if name != "strategy"))

    def with_params(self, **changes):
        """As :meth:`Controller.with_params`; the strategy is given as ``jacobian`` (a
        :class:`JacobianStrategy` or a name), as to the constructor; the same backend
        request."""
        strategy = {}
        if "strategy" in self.shared:
            if "strategy" in changes:
                changes["jacobian"] = changes.pop("strategy")
            strategy = {"jacobian": changes.pop("jacobian", self.strategy)}
        self._check_changes(changes)
        settings = {name: getattr(self, name) for name in self._init_parameters()}
        return type(self)(self.model, **{**settings, **changes, **strategy,
                                         "backend": self._requested_backend})

    # --- the backend ------------------------------------------------------------------------
    def _values(self) -> dict:
        """The law's own numbers for :class:`ResolvedTaskLaw` (name → a number or an array;
        an empty array for an unset option)."""
        return {}

    def _needs(self) -> tuple[str, ...]:
        """What the law's settings need beyond numbers (:attr:`ResolvedTaskLaw.needs`)."""
        return ()

    def resolved(self) -> ResolvedTaskLaw:
        """The law resolved once (:class:`ResolvedTaskLaw`), after its gains are set."""
        values = {k: _frozen(np.ravel(v)) for k, v in self._values().items()}
        return ResolvedTaskLaw(
            controller=type(self).__name__, kind=self.kind, model=self.model, n=self.n,
            m=self.m, task_kind=self.model.task.kind, period=self.period,
            strategy=self.strategy,
            strategy_builtin=type(self.strategy) is STRATEGIES.get(self.strategy.name),
            measured=self.velocity == "measured", K=_frozen(self.K),
            u_max=_frozen(self.u_max), limited=self.voltage_limit,
            posture=self.posture_gain > 0.0, kp=self.posture_gain, kd=float(self._kd_post),
            q_rest=_frozen(self._q_rest), values=MappingProxyType(values),
            needs=self._needs())

    @property
    def law_backend(self):
        """The backend object that runs the law (:class:`OwnStep` for Python)."""
        return self._backend

    def _attach_backend(self, requested: str, stacklevel: int = 4) -> None:
        """Resolve the law and choose its backend once (:func:`tdbs._backends.choose`); the
        step, the reset and the memory are then the backend's."""
        self._requested_backend = requested
        self.law = self.resolved()
        cls, note = choose(LAW_BACKENDS, requested, self.law, "controller", stacklevel)
        # the registry's Python backend runs TDC-backstepping's law; a task law's Python
        # backend is its own step
        backend = OwnStep(self) if cls is LAW_BACKENDS["python"] else cls(self.law)
        self._backend = backend
        self.backend = next(name for name, c in LAW_BACKENDS.items() if c is cls)
        self.backend_note = note
        self._step, self._reset = backend.step, backend.reset

    #: what the backend sets: a copy carries the settings and :meth:`state` and builds its
    #: backend anew (RebuiltOnCopy)
    _REBUILT = ("_backend", "_step", "_reset", "_fast_check", "backend", "backend_note", "law")

    def _memory_state(self) -> dict:
        return self.state()

    def _restore_memory(self, state: dict) -> None:
        self.restore(state)

    def state(self) -> dict:
        """The running backend's memory after the last step (JSON-ready), the keys of
        :attr:`state_attributes` on every backend."""
        raw = self._backend.state()
        return {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in raw.items()}

    def restore(self, state: dict) -> None:
        """Set the memory saved by :meth:`state` (on any backend)."""
        missing = set(self.state_attributes) - set(state)
        if missing:
            raise ValueError(f"the saved controller state lacks {sorted(missing)}")
        self._backend.restore({k: np.array(v, dtype=float) if isinstance(v, list) else v
                               for k, v in state.items()})

    # --- the pieces of a step -----------------------------------------------------------------
    def _errors(self, q, dq, x, x_des, dx_des, dx):
        """(Ĵ, dĴ/dt·q̇, e, ė) [m/rad, m/s², m, m/s]; e and ė are buffers of this object."""
        J, drift = self.model.jacobian_and_drift(q, dq)
        e, de = self._e, self._de
        if self._position:
            np.subtract(x, x_des, out=e)
        else:
            self.model.task_error(x, x_des, e)
        if self.velocity == "measured":
            np.subtract(dx, dx_des, out=de)
        else:
            J.dot(dq, de)
            de -= dx_des
        return J, drift, e, de

    def _joint_acceleration(self, J, a, q, dq, t) -> np.ndarray:
        """q̈_cmd = 𝒥(Ĵ) a (+ the null-space posture term) [rad/s²]; ``a`` is the task
        acceleration with the drift already taken out."""
        if self.posture_gain > 0.0:
            posture = self.posture_gain * (self._q_rest - q) - self._kd_post * dq
            return self.strategy.with_posture(J, a, posture, t)
        return self.strategy(J, a, t)

    def _voltage(self, tau) -> np.ndarray:
        """u = τ / K̂ [V] (Eq. 47), within ±û_max when the limit is on (a fresh array)."""
        u = tau / self.K
        if self.voltage_limit:
            _clip(u, self._u_min, self.u_max, out=u)
        return u

