"""The true plant integrated in time: classical RK4 with the voltages held over each period,
and the amplifier in front of it.

The amplifier (:class:`Amplifier`, every plant's) clips the command to ±u_max and, with
``pwm_bits``, quantises it (:mod:`tdbs.model.amplifier`); with a ``delay`` of d periods the
plant applies, in the period that a command is given to :meth:`Plant.step`, the command given
d calls before (0 V before the first has arrived): each :meth:`~Plant.step` call is one
control period. With currents or rotors (issue 31) the RK4 is :mod:`tdbs.sim.actuated`'s, and
the plant logs them each period (``current`` [A], ``rotor_q`` [rad], ``rotor_dq`` [rad/s] at the
link scale, ``u_pending`` [V], the commands on their way): a run's checkpoint carries them.

The RK4 runs in the backend chosen once, when the plant is built, from
:data:`~tdbs.sim.rk4.RK4_BACKENDS` (:mod:`tdbs.sim.rk4`: the Python reference, or the
optional compiled one, :mod:`tdbs.kernel`, equal to it to 1e-12).
"""

from __future__ import annotations

import numpy as np

from .._backends import RebuiltOnCopy, choose
from ..model.amplifier import quantise
from ..model.robot import Robot
from ..model.transmission import spring_deflection
from .rk4 import RK4_BACKENDS, PythonRK4, python_rk4, resolve_plant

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

    #: the amplifier's features beyond the clip: ``pwm``, ``delay`` (those the plant has on)
    amplifier_features: tuple[str, ...] = ()
    _pwm_step = None

    def _quantised(self, robot) -> None:
        """Set up the PWM quantisation of ``robot``'s drives (pwm_bits), if any."""
        d = robot.drives
        if np.any(d.pwm_step):
            self._pwm_step, self._pwm_limit = d.pwm_step, d.u_max
            self.amplifier_features = (*self.amplifier_features, "pwm")

    def _delaying(self, robot) -> None:
        """Set up the amplifier's delay of ``robot``'s drives (``delay`` periods), if any."""
        self._delays = robot.drives.delay.copy()
        self._dmax = int(self._delays.max())
        #: the commands given and not yet applied, oldest first [V], shape (max delay, n)
        self._pending = np.zeros((self._dmax, robot.n))
        if self._dmax:
            self.amplifier_features = (*self.amplifier_features, "delay")

    def _delayed(self, u: np.ndarray) -> np.ndarray:
        """The voltages applied in this period: joint j's command of ``delay_j`` calls ago."""
        pending, d = self._pending, self._delays
        applied = u.copy()
        late = d > 0
        applied[late] = pending[self._dmax - d[late], np.flatnonzero(late)]
        pending[:-1] = pending[1:]
        pending[-1] = u
        return applied

    @property
    def u_pending(self) -> np.ndarray:
        """The commands given and not yet applied [V], oldest first, flattened."""
        return self._pending.ravel().copy()

    @property
    def pending_buffer(self) -> tuple[np.ndarray, np.ndarray]:
        """(the live buffer of commands on their way [V], shape (max delay, n), oldest first;
        each joint's delay [periods]): what the compiled loop advances in place."""
        return self._pending, self._delays

    @property
    def pwm_levels(self) -> tuple[np.ndarray, np.ndarray]:
        """(each joint's PWM quantum [V], 0 for a continuous voltage; the drive's u_max [V]
        the levels lie within): what the compiled loop quantises with, as :meth:`apply`."""
        if self._pwm_step is None:
            zeros = np.zeros(np.shape(self._u_max))
            return zeros, zeros
        return (np.asarray(self._pwm_step, dtype=float),
                np.asarray(self._pwm_limit, dtype=float))

    def apply(self, u) -> np.ndarray:
        """The voltages the amplifier really gives for the command ``u`` [V] (a new array)."""
        if self._pwm_step is not None:
            return quantise(_clip(u, self._u_min, self._u_max), self._pwm_step,
                            self._pwm_limit)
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
        payload: a :class:`~tdbs.sim.payload.Payload` the plant picks up at its ``time`` [s]
            (from the start at 0), or None. One picked up during the run sets the inertia of
            the task frame's body at that instant (:meth:`pick_up`), on either RK4 backend.

    ``q`` and ``dq`` read as fresh copies of the state and can be assigned; :attr:`state` is
    the live state vector (q̇, q), updated in place by :meth:`step`. A copy (pickle,
    :func:`copy.deepcopy`) builds its own backend and carries the state.
    """

    def __init__(self, robot: Robot, dt: float, saturation: bool = True, backend: str = "auto",
                 payload=None):
        self.payload = None
        if payload is not None and payload.time <= 0:
            robot = robot.with_payload(payload.mass, payload.offset)
        elif payload is not None:
            # its own model (the caller's robot is not changed), whose body j the RK4 reads
            self.payload, robot = payload, robot.with_model(robot.model)
            j = robot.model.frames[robot.frame_id].parentJoint
            carrying = robot.with_payload(payload.mass, payload.offset).model.inertias[j]
            self._inertias = (j, robot.model.inertias[j].copy(), carrying)
        #: whether the plant carries :attr:`payload` now (None: not decided yet)
        self.payload_held = None
        self.robot = robot
        self.dt = float(dt)
        self.saturation = bool(saturation)
        self.u_max = robot.u_max if saturation else np.full(robot.n, np.inf)
        self.t = 0.0
        self._n = robot.n
        self._quantised(robot)
        self._delaying(robot)
        self._requested_backend = backend
        self._attach_backend(backend)
        widths = {}
        if "current" in self._rk4_states:
            widths["current"] = self._n
        if "rotor" in self._rk4_states:
            widths.update(rotor_q=self._n, rotor_dq=self._n)
        if self._dmax:
            widths["u_pending"] = self._dmax * self._n
        #: extra arrays simulate() logs each period (the Plant protocol)
        self.log_widths = widths
        #: those of them that are states: a checkpoint carries them (:meth:`restore_logged`)
        self.memory_logs = tuple(widths)

    def _attach_backend(self, requested: str) -> None:
        resolved = resolve_plant(self.robot, pickup=self.payload is not None)
        cls, note = choose(RK4_BACKENDS, requested, resolved, "plant", 4)
        self._rk4 = python_rk4(resolved) if cls is PythonRK4 else cls(resolved)
        self._rk4_states = resolved.states
        self._state = self._rk4.state
        self._advance = self._rk4.step
        self.backend = next(name for name, c in RK4_BACKENDS.items() if c is cls)
        self.backend_note = note

    _REBUILT = ("_rk4", "_state", "_advance", "backend", "backend_note", "_rk4_states")

    @property
    def rk4_backend(self):
        """The backend object that runs the RK4 (:mod:`tdbs.sim.rk4`)."""
        return self._rk4

    def _memory_state(self):
        return (self._rk4.memory(), self._pending.copy(), self.payload_held)

    def _restore_memory(self, state) -> None:
        state, pending, held = state
        self._rk4.restore(state)
        self._pending[...] = pending
        if held is not None:
            self._hold(held)

    def _hold(self, held: bool) -> None:
        """The task frame's body with the payload (``held``) or without, in the model the
        RK4 integrates (and :attr:`robot`'s, which the spring's rest deflection reads)."""
        j, without, carrying = self._inertias
        inertia = carrying if held else without
        self.robot.model.inertias[j] = inertia
        self._rk4.set_body_inertia(j, inertia)

    # --- the actuator states (issue 31), read by simulate() as logs ---------------------------
    @property
    def current(self) -> np.ndarray:
        """The armature currents [A] (a copy)."""
        return self._rk4.current.copy()

    def _rotor(self, which: int) -> np.ndarray:
        n, c = self._n, self._rk4._c
        out = self._state[which * n:(which + 1) * n].copy()   # (q̇, q): a rigid joint's own
        out[c] = self._rk4.rotor[which * len(c):(which + 1) * len(c)]
        return out

    @property
    def rotor_q(self) -> np.ndarray:
        """The rotor angles at the link scale, θ = r × the motor angle [rad] (a rigid joint's
        is its link's)."""
        return self._rotor(1)

    @property
    def rotor_dq(self) -> np.ndarray:
        """The rotor speeds at the link scale [rad/s]."""
        return self._rotor(0)

    def restore_logged(self, values: dict) -> None:
        """Set the actuator states from the logs of one sample (:attr:`memory_logs` → list),
        after :meth:`reset` to that sample's (q, q̇): a checkpoint's plant part."""
        n = self._n
        if "current" in values:
            self._rk4.current[...] = values["current"]
        if "rotor_q" in values:
            c, nc = self._rk4._c, len(self._rk4._c)
            self._rk4.rotor[:nc] = np.asarray(values["rotor_dq"], dtype=float)[c]
            self._rk4.rotor[nc:] = np.asarray(values["rotor_q"], dtype=float)[c]
        if "u_pending" in values:
            self._pending[...] = np.asarray(values["u_pending"], dtype=float).reshape(-1, n)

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
        """Start at time ``t`` [s] from q [rad], q̇ [rad/s]: the currents at 0 A, no command
        on its way, and each compliant joint's rotor moving with its link, its spring
        deflected to hold the link against gravity (θ = q + δ(G(q)), the spring's inverse)."""
        self.t = float(t)
        self._state[self._n:] = np.asarray(q, dtype=float)
        self._state[:self._n] = np.asarray(dq, dtype=float)
        self._pending[...] = 0.0
        if self.payload is not None:
            self.payload.pick_up_in(self, self._hold)
        if self._rk4_states:
            rk4 = self._rk4
            rk4.current[...] = 0.0
            c = rk4._c
            if len(c):
                G = self.robot.gravity_torque(self._state[self._n:])[c]
                rk4.rotor[:len(c)] = self._state[:self._n][c]
                rk4.rotor[len(c):] = self._state[self._n:][c] + spring_deflection(
                    G, rk4._k, rk4._half)

    def pick_up(self) -> None:
        """Give the RK4 the dynamics of the step that starts at :attr:`t` (the payload held
        from its time on, :meth:`Payload.pick_up_in <tdbs.sim.payload.Payload.pick_up_in>`),
        as :meth:`step` does: the compiled loop calls it before the periods it runs."""
        if self.payload is not None:
            self.payload.pick_up_in(self, self._hold)

    def step(self, u, steps: int = 1) -> None:
        """Advance ``steps`` RK4 steps of ``dt`` with the command ``u`` [V] held constant
        (applied now, or after the amplifier's delay: one call is one control period)."""
        if self._dmax:
            u = self._delayed(np.asarray(u, dtype=float))
        if self.payload is not None:
            self.payload.pick_up_in(self, self._hold)
        self._advance(u, self.t, self.dt, steps)
        self.t = self._advance_time(steps)
