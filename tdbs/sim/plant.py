r"""The true plant integrated in time: classical RK4 with the voltages held over each period.

Each RK4 stage evaluates :math:`\ddot q = \mathrm{ABA}(q, \dot q, K u - h_p(\dot q, t))`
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

The results equal the plain RK4 of tests/test_plant.py to rounding (the sums run in another
order). With the optional compiled backend (:mod:`tdbs.kernel`), the same RK4 runs in C++
(tests/test_backends.py: equal to 1e-12); the backend is chosen once, when the plant is built.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..model.robot import Robot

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


class Plant(Amplifier):
    """State (q, q̇) of the true robot and a fixed-step RK4 integrator.

    Args:
        robot: the true plant.
        dt: integration step [s].
        saturation: the amplifier clips the voltages it applies to ±u_max of the true drives
            (:meth:`apply`); False: an ideal amplifier, for studies.
        backend: ``auto`` (the compiled RK4 when built and able to hold the robot), ``python``
            or ``compiled`` (raise if it cannot). :attr:`backend` says which runs.

    ``q`` and ``dq`` read as fresh copies of the state and can be assigned; :attr:`state` is
    the live state vector (q̇, q), updated in place by :meth:`step`.
    """

    def __init__(self, robot: Robot, dt: float, saturation: bool = True, backend: str = "auto"):
        self.robot = robot
        self.dt = float(dt)
        self.saturation = bool(saturation)
        self.u_max = robot.u_max if saturation else np.full(robot.n, np.inf)
        self.t = 0.0
        n = robot.n
        self._n = n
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
        rows = list(self._rows)
        self._q = [r[2 * n:3 * n] for r in rows]
        self._dq = [r[n:2 * n] for r in rows]
        self._all_s = self._rows[:, 4 * n:5 * n]
        self._all_u = self._rows[:, 5 * n:6 * n]
        self._all_derivatives = self._rows[:, 0:2 * n]   # (q̈ᵢ, q̇ᵢ) = d/dt (q̇ᵢ, qᵢ)
        self._state = rows[0][n:3 * n]
        self._friction = d.static_friction if np.any(d.Fs) else None
        if self._friction == "constant":
            self._rows[:, 3 * n:4 * n] = 1.0
        self._vs = np.full(n, d.static_friction_velocity)
        self._disturbed = bool(np.any(d.Td_amplitude))
        self._omega, self._phase = d.Td_omega.copy(), d.Td_phase.copy()
        self._arguments = np.zeros(4 * n)
        self._sines = self._arguments.reshape(4, n)
        self._tau = np.zeros(n)
        self._increment = np.zeros(2 * n)
        self._set_step(self.dt)
        self._kernel, self.backend, self.backend_note = None, "python", "asked for"
        if backend not in ("auto", "python", "compiled"):
            raise ValueError(f"backend must be auto, python or compiled, got {backend!r}")
        if backend != "python":
            from .. import kernel

            reason = kernel.unsupported_plant(robot)
            if reason is None:
                self._kernel, self.backend, self.backend_note = kernel.plant(robot), "compiled", ""
            elif backend == "compiled":
                from ..errors import KernelError

                raise KernelError(f"the compiled backend cannot run this plant: it {reason}",
                                  hint="build it with 'tdbs kernel build', or use backend "
                                       "'python' or 'auto'")
            else:
                self.backend_note = reason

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
        self._time = np.array([0.0, 1.0])

    def _advance_time(self, steps: int) -> float:
        t = self.t
        for _ in range(steps):      # as the Python loop adds it, step by step
            t = t + self._h
        return t


    @property
    def q(self) -> np.ndarray:
        """Joint positions [rad] (a copy)."""
        return self._q[0].copy()

    @q.setter
    def q(self, value):
        self._q[0][:] = value

    @property
    def dq(self) -> np.ndarray:
        """Joint velocities [rad/s] (a copy)."""
        return self._dq[0].copy()

    @dq.setter
    def dq(self, value):
        self._dq[0][:] = value

    @property
    def state(self) -> np.ndarray:
        """The live state (q̇, q) [rad/s, rad], shape (2n,): a view that :meth:`step` updates
        in place (copy it to keep it)."""
        return self._state

    def reset(self, t, q, dq):
        self.t = float(t)
        self._q[0][:] = np.asarray(q, dtype=float)
        self._dq[0][:] = np.asarray(dq, dtype=float)


    def step(self, u, steps: int = 1) -> None:
        """Advance ``steps`` RK4 steps with the applied voltage ``u`` [V] held constant."""
        if self.dt != self._h:
            self._set_step(float(self.dt))
        if self._kernel is not None:
            self._kernel.step(self._state, u, self.t, self._h, steps)
            self.t = self._advance_time(steps)
            return
        model, data, aba = self.robot.model, self.robot.data, pin.aba
        C, tau, y, vs = self._C, self._tau, self._state, self._vs
        tanh, sign = self._friction == "tanh", self._friction == "sign"
        multiply = np.multiply
        self._all_u[...] = u
        t = self.t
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
            t = t + self._h
        self.t = t
