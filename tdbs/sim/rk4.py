r"""The plant's RK4 behind one interface, the Python reference and a registry of backends.

:func:`resolve_plant` works out once what a backend needs to know of the true robot
(:class:`ResolvedPlant`); a backend (the Python one here, :class:`PythonRK4`, or the compiled
one of :mod:`tdbs.kernel.backends`) is built on it, owns the live state vector y = (q̇, q)
(``state``) and advances it in place by ``step(u, t, h, steps)``. :data:`RK4_BACKENDS` holds
them by name (a plain dict filled by guarded imports); :class:`~tdbs.sim.Plant` chooses one
once (:func:`tdbs._backends.choose`).

The Python RK4: each stage evaluates :math:`\ddot q = \mathrm{ABA}(q, \dot q, K u - h_p(\dot q, t))`
with the drives' passive torque :math:`h_p = B\dot q + F_d\dot q + F_s(\dot q) + T_d(t)`
(:meth:`~tdbs.model.Drives.passive_torque`), the same right-hand side as
:meth:`~tdbs.model.Robot.forward_dynamics`, arranged for a 1 kHz loop (docs/performance.md):

- the state y = (q̇, q) and the four stages live in one preallocated array; row i holds
  ``[q̈ᵢ | q̇ᵢ | qᵢ | wᵢ | sᵢ | u | 1]``, so that the stage derivative (q̈ᵢ, q̇ᵢ), the stage state
  (q̇ᵢ, qᵢ) and the features of the passive torque are contiguous slices of it;
- the torque K u − h_p is one matrix-vector product with the constant matrix
  ``C = [−diag(B + F_d) | 0 | −diag(F_s) | −diag(T_amplitude) | diag(K) | −T_constant]``
  applied to ``[q̇ᵢ | qᵢ | wᵢ | sᵢ | u | 1]``, where wᵢ is the static-friction shape
  (tanh(q̇ᵢ/v_s), sgn q̇ᵢ or 1) and sᵢ = sin(ω tᵢ + φ) of the disturbance (Eq. 45), evaluated
  for the stage times of a step at once (the zero block multiplies qᵢ, which is finite while
  the run is);
- the final combination y + h/6 (k₁ + 2k₂ + 2k₃ + k₄) is one product with the weights.

The results equal the plain RK4 of tests/sim/test_plant.py to rounding (the sums run in another
order); the compiled RK4 equals this one to 1e-12 (tests/cross/test_backends.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .._backends import add_guarded

__all__ = ["ResolvedPlant", "resolve_plant", "python_rk4", "PythonRK4", "RK4_BACKENDS"]


@dataclass(frozen=True, eq=False)
class ResolvedPlant:
    """What an RK4 backend needs of the true robot, resolved once.

    Attributes:
        robot: the true robot (its Pinocchio model and drives).
        n: joints.
        static_friction: the shape of F_s (``tanh``, ``sign``, ``constant``), or None when
            F_s = 0 (no static friction to shape).
        disturbed: the disturbance T_d(t) of Eq. (45) has a non-zero amplitude.
        states: the actuator states the plant carries beyond (q̇, q) (issue 31):
            ``current`` (an inductance or a current limit), ``rotor`` (a compliant gear);
            () for the paper's drives. Python integrates them in :mod:`tdbs.sim.actuated`,
            the compiled backend as it does (``src/plant.cpp``, ``src/compliant_plant.cpp``).
        pickup: a body's inertia changes during the run (a payload picked up,
            :mod:`tdbs.sim.payload`): the backend must take ``set_body_inertia``.
    """

    robot: object
    n: int
    static_friction: str | None
    disturbed: bool
    states: tuple[str, ...] = ()
    pickup: bool = False


def resolve_plant(robot, pickup: bool = False) -> ResolvedPlant:
    d = robot.drives
    states = (("current",) if d.electrical else ()) + (
        ("rotor",) if np.any(d.compliant) else ())
    return ResolvedPlant(robot=robot, n=robot.n,
                         static_friction=d.static_friction if np.any(d.Fs) else None,
                         disturbed=bool(np.any(d.Td_amplitude)), states=states,
                         pickup=pickup)


def python_rk4(plant: ResolvedPlant):
    """The Python integrator of ``plant``: :class:`PythonRK4` for the paper's drives, or
    :class:`~tdbs.sim.actuated.ActuatedRK4` when it carries currents or rotors."""
    if plant.states:
        from .actuated import ActuatedRK4

        return ActuatedRK4(plant)
    return PythonRK4(plant)


class PythonRK4:
    """The reference RK4 (the module docstring says how it is arranged)."""

    name = "python"
    automatic = False

    @classmethod
    def available(cls) -> bool:
        return True

    @classmethod
    def unsupported(cls, plant) -> str | None:
        return None

    def __init__(self, plant: ResolvedPlant):
        self.plant = plant
        robot, n = plant.robot, plant.n
        self._n, self._model, self._data = n, robot.model, robot.data
        d = robot.drives
        # row layout [ddq | dq | q | w | s | u | 1] (see the module docstring)
        self._rows = np.zeros((4, 6 * n + 1))
        self._rows[:, -1] = 1.0
        C = np.zeros((n, 5 * n + 1))
        eye = np.eye(n)
        C[:, 0:n] = -eye * d.damping
        C[:, 2 * n:3 * n] = -eye * d.Fs
        C[:, 3 * n:4 * n] = -eye * d.Td_amplitude
        C[:, 4 * n:5 * n] = eye * d.K
        C[:, -1] = -d.Td_constant
        self._C = C
        self._all_s = self._rows[:, 4 * n:5 * n]
        self._all_u = self._rows[:, 5 * n:6 * n]
        self._all_derivatives = self._rows[:, 0:2 * n]   # (q̈ᵢ, q̇ᵢ) = d/dt (q̇ᵢ, qᵢ)
        #: the live state (q̇, q) [rad/s, rad]: a view of the first row, advanced in place
        self.state = self._rows[0][n:3 * n]
        self._friction = plant.static_friction
        if self._friction == "constant":
            self._rows[:, 3 * n:4 * n] = 1.0
        self._vs = np.full(n, d.static_friction_velocity)
        self._disturbed = plant.disturbed
        self._omega, self._phase = d.Td_omega.copy(), d.Td_phase.copy()
        self._arguments = np.zeros(4 * n)
        self._sines = self._arguments.reshape(4, n)
        self._tau = np.zeros(n)
        self._increment = np.zeros(2 * n)
        self._time = np.array([0.0, 1.0])
        self._h = None

    def memory(self) -> np.ndarray:
        """Everything the next step depends on: the state (q̇, q), a copy (every RK4 backend
        has memory() and restore(); :class:`~tdbs.sim.actuated.ActuatedRK4`'s holds more)."""
        return self.state.copy()

    def restore(self, memory) -> None:
        self.state[...] = memory

    def set_body_inertia(self, joint: int, inertia: pin.Inertia) -> None:
        """Body ``joint``'s inertia from the next stage on (a payload picked up)."""
        self._model.inertias[joint] = inertia

    def __reduce__(self):             # views of one buffer: rebuilt, never copied
        return (_rebuilt, (type(self), self.plant, self.state.copy()))

    def _set_step(self, h: float) -> None:
        n, rows = self._n, list(self._rows)
        self._h = h
        c = [np.full(2 * n, 0.5 * h), np.full(2 * n, 0.5 * h), np.full(2 * n, h)]
        # per stage: (qᵢ, q̇ᵢ, wᵢ, features, q̈ᵢ, (q̈ᵢ, q̇ᵢ), cᵢ, next stage state)
        self._stages = tuple(
            (r[2 * n:3 * n], r[n:2 * n], r[3 * n:4 * n], r[n:], r[0:n], r[0:2 * n],
             c[i] if i < 3 else None, rows[i + 1][n:3 * n] if i < 3 else None)
            for i, r in enumerate(rows))
        self._weights = (h / 6.0) * np.array([1.0, 2.0, 2.0, 1.0])
        # ω (t + δᵢ) + φ = (t, 1) · (ω, ω δᵢ + φ) for the stage offsets δ = (0, h/2, h/2, h)
        offsets = np.array([[0.0], [0.5 * h], [0.5 * h], [h]])
        self._time_basis = np.array([np.tile(self._omega, 4),
                                     (self._omega * offsets + self._phase).ravel()])

    def step(self, u, t: float, h: float, steps: int) -> None:
        """Advance ``steps`` RK4 steps of ``h`` [s] from time ``t`` [s] with the voltage ``u``
        [V] held."""
        if h != self._h:
            self._set_step(h)
        model, data, aba = self._model, self._data, pin.aba
        C, tau, y, vs = self._C, self._tau, self.state, self._vs
        tanh, sign = self._friction == "tanh", self._friction == "sign"
        multiply = np.multiply
        self._all_u[...] = u
        for _ in range(steps):
            if self._disturbed:                   # sᵢ = sin(ω tᵢ + φ) of the four stages
                self._time[0] = t
                np.sin(self._time.dot(self._time_basis, self._arguments), self._arguments)
                self._all_s[...] = self._sines
            for q, dq, w, features, ddq, derivative, c, following in self._stages:
                if tanh:
                    np.tanh(np.divide(dq, vs, w), w)
                elif sign:
                    np.sign(dq, w)
                C.dot(features, tau)                                     # K u − h_p
                ddq[...] = aba(model, data, q, dq, tau)
                if c is not None:
                    multiply(derivative, c, following)
                    following += y
            self._weights.dot(self._all_derivatives, self._increment)
            y += self._increment
            t = t + h


def _rebuilt(cls, plant, state):
    backend = cls(plant)
    backend.state[...] = state
    return backend


#: name → RK4 backend class, in the order ``auto`` tries the automatic ones (then ``python``)
RK4_BACKENDS: dict[str, type] = {"python": PythonRK4}

add_guarded(RK4_BACKENDS, "compiled", "tdbs.kernel.backends", "CompiledRK4")
