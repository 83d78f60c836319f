"""The true plant integrated in time: classical RK4 with the voltages held over each period,
and the amplifier in front of it.

The RK4 runs in the backend chosen once, when the plant is built, from
:data:`~tdbs.sim.rk4.RK4_BACKENDS` (:mod:`tdbs.sim.rk4`: the Python reference, or the
optional compiled one, :mod:`tdbs.kernel`, equal to it to 1e-12).
"""

from __future__ import annotations

import numpy as np

from .._backends import RebuiltOnCopy, choose
from ..model.robot import Robot
from .rk4 import RK4_BACKENDS, resolve_plant

try:  # the ufunc behind numpy.clip, without numpy.clip's Python-level argument handling
    from numpy._core.umath import clip as _clip
except ImportError:  # numpy < 2
    from numpy.core.umath import clip as _clip

__all__ = ["Plant", "Amplifier"]


class Amplifier:
    """The voltage amplifier every plant has: its limits ``u_max`` [V] (inf: none) and what it
    really applies for a command (:meth:`apply`, clipping to ±u_max)."""

    #: extra arrays simulate() logs each period, name → width (the Plant protocol): none
    log_widths: dict[str, int] = {}

    @property
    def u_max(self) -> np.ndarray:
        """The amplifier's limits [V] (inf: none)."""
        return self._u_max

    @u_max.setter
    def u_max(self, value):
        self._u_max = np.asarray(value, dtype=float)
        self._u_min = -self._u_max

    def apply(self, u) -> np.ndarray:
        """The voltages the amplifier really gives for the command ``u`` [V] (a new array)."""
        return _clip(u, self._u_min, self._u_max)


class Plant(RebuiltOnCopy, Amplifier):
    """State (q, q̇) of the true robot and a fixed-step RK4 integrator.

    Args:
        robot: the true plant.
        dt: integration step [s].
        saturation: the amplifier clips the voltages it applies to ±u_max of the true drives
            (:meth:`apply`); False: an ideal amplifier, for studies.
        backend: ``auto`` (the compiled RK4 when built and able to hold the robot), ``python``
            or ``compiled`` (raise if it cannot). :attr:`backend` says which runs.

    ``q`` and ``dq`` read as fresh copies of the state and can be assigned; :attr:`state` is
    the live state vector (q̇, q), updated in place by :meth:`step`. A copy (pickle,
    :func:`copy.deepcopy`) builds its own backend and carries the state.
    """

    def __init__(self, robot: Robot, dt: float, saturation: bool = True, backend: str = "auto"):
        self.robot = robot
        self.dt = float(dt)
        self.saturation = bool(saturation)
        self.u_max = robot.u_max if saturation else np.full(robot.n, np.inf)
        self.t = 0.0
        self._n = robot.n
        self._requested_backend = backend
        self._attach_backend(backend)

    def _attach_backend(self, requested: str) -> None:
        resolved = resolve_plant(self.robot)
        cls, note = choose(RK4_BACKENDS, requested, resolved, "plant", 4)
        self._rk4 = cls(resolved)
        self._state = self._rk4.state
        self._advance = self._rk4.step
        self.backend = next(name for name, c in RK4_BACKENDS.items() if c is cls)
        self.backend_note = note

    _REBUILT = ("_rk4", "_state", "_advance", "backend", "backend_note")

    @property
    def rk4_backend(self):
        """The backend object that runs the RK4 (:mod:`tdbs.sim.rk4`)."""
        return self._rk4

    def _memory_state(self):
        return self._state.copy()

    def _restore_memory(self, state) -> None:
        self._state[...] = state

    def _advance_time(self, steps: int) -> float:
        t = self.t
        for _ in range(steps):      # as the Python loop adds it, step by step
            t = t + self.dt
        return t

    @property
    def q(self) -> np.ndarray:
        """Joint positions [rad] (a copy)."""
        return self._state[self._n:].copy()

    @q.setter
    def q(self, value):
        self._state[self._n:] = value

    @property
    def dq(self) -> np.ndarray:
        """Joint velocities [rad/s] (a copy)."""
        return self._state[:self._n].copy()

    @dq.setter
    def dq(self, value):
        self._state[:self._n] = value

    @property
    def state(self) -> np.ndarray:
        """The live state (q̇, q) [rad/s, rad], shape (2n,): a view that :meth:`step` updates
        in place (copy it to keep it)."""
        return self._state

    def reset(self, t, q, dq):
        self.t = float(t)
        self._state[self._n:] = np.asarray(q, dtype=float)
        self._state[:self._n] = np.asarray(dq, dtype=float)

    def step(self, u, steps: int = 1) -> None:
        """Advance ``steps`` RK4 steps of ``dt`` with the applied voltage ``u`` [V] held
        constant."""
        self._advance(u, self.t, self.dt, steps)
        self.t = self._advance_time(steps)
