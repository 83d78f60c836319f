"""The compiled backends behind the interfaces of :mod:`tdbs.control.law` and
:mod:`tdbs.sim.rk4`: :class:`CompiledLaw` and :class:`CompiledRK4`.

Registered by name (``compiled``) by the registries of :mod:`tdbs.control.backends` and
:mod:`tdbs.sim.rk4` through a guarded import; nothing here imports :mod:`tdbs.control` or
:mod:`tdbs.sim` (the interfaces are followed, not inherited). What they can run is decided by
:data:`tdbs.kernel.FEATURES` alone (:func:`tdbs.kernel.unsupported_law`,
:func:`tdbs.kernel.unsupported_plant`), checked against the resolved law or plant.
"""

from __future__ import annotations

import functools

import numpy as np

from . import arm_description, available, load, unsupported_law, unsupported_plant

__all__ = ["CompiledLaw", "CompiledRK4"]


class _Compiled:
    """What both compiled backends say of themselves: the registry name, chosen by ``auto``,
    there when the module is built, whole and not turned off."""

    name = "compiled"
    automatic = True
    available = staticmethod(available)


def _strategy(law) -> dict:
    options = law.strategy.options
    return {"strategy": law.strategy.name, "rcond": float(options.get("rcond", 0.0)),
            "damping": float(options.get("damping", 0.0)),
            "w0": options.get("manipulability_threshold")}


def _drives(drives) -> dict:
    """The public parameters of a :class:`~tdbs.model.drives.Drives` the C++ side reads."""
    return {"K": drives.K, "damping": drives.damping, "Fs": drives.Fs,
            "static_friction": drives.static_friction,
            "static_friction_velocity": float(drives.static_friction_velocity),
            "Td_constant": drives.Td_constant, "Td_amplitude": drives.Td_amplitude,
            "Td_omega": drives.Td_omega, "Td_phase": drives.Td_phase}


def _tdc(module, law):
    """``TDC`` of ``src/tdc.cpp`` for a TDC-backstepping :class:`~tdbs.control.law.ResolvedLaw`."""
    settings = {
        "mu": law.mu, "sigma": law.sigma, "rho": law.rho, "period": law.period,
        **_strategy(law), "measured": law.measured, "diagonal": law.inertia == "diagonal",
        "inertia_diagonal": None if law.inertia_diagonal is None
        else np.array(law.inertia_diagonal),
        "posture": law.posture, "K": np.array(law.K), "u_max": np.array(law.u_max),
        "kp": np.full(law.n, law.kp), "kd": np.full(law.n, law.kd),
        "q_rest": np.array(law.q_rest),
        "filter_input": {None: 0, "estimate": 1, "acceleration": 2}[law.filter_input],
        "filter_b": np.array(law.filter_b), "filter_a": np.array(law.filter_a)}
    return module.TDC(arm_description(law.model), settings)


def _task_law(module, law):
    """``TaskLaw`` of ``src/task_laws.cpp`` for a task law's
    :class:`~tdbs.control.task_law.ResolvedTaskLaw` (its ``kind`` names the C++ law)."""
    settings = {
        "period": law.period, **_strategy(law), "measured": law.measured,
        "posture": law.posture, "limited": law.limited, "kp_post": law.kp, "kd_post": law.kd,
        "K": np.array(law.K), "u_max": np.array(law.u_max), "q_rest": np.array(law.q_rest),
        "values": {k: np.array(v) for k, v in law.values.items()},
        "drives": _drives(law.model.drives)}
    return module.TaskLaw(law.kind, arm_description(law.model), settings)


class CompiledLaw(_Compiled):
    """A controller's step in C++, built from its resolved law only: laws (34)/(36) (``TDC``
    of ``tdbs/kernel/src/tdc.cpp``) from a :class:`~tdbs.control.law.ResolvedLaw`, a task
    law (``TaskLaw`` of ``src/task_laws.cpp``) from a
    :class:`~tdbs.control.task_law.ResolvedTaskLaw`. Both are the C++ ``Law`` the compiled
    loop steps."""

    unsupported = staticmethod(unsupported_law)

    def __init__(self, law):
        self.law = law
        build = _task_law if hasattr(law, "values") else _tdc
        self._native = build(load(), law)
        #: the C++ object (the compiled loop steps it itself)
        self.native = self._native
        self.step = self._native.step           # the bound C++ method: no Python frame
        self.state, self.restore = self._native.state, self._native.restore

    def reset(self, t, q, dq, u) -> None:
        self._native.reset(q, dq, u)

    @property
    def u(self):
        return self._native.u

    @property
    def Z(self):
        return self._native.Z

    @property
    def h_hat(self):
        return self._native.h_hat

    def __reduce__(self):                 # a C++ object: rebuilt from the law and its memory
        return (_rebuilt, (type(self), self.law, self._native.state()))


def _electrical(drives) -> dict:
    """The armature current's parameters (``ActuatedRK4`` of :mod:`tdbs.sim.actuated`)."""
    inductive = drives.inductance > 0
    return {"rate": np.where(inductive, drives.R / np.where(inductive, drives.inductance, 1.0),
                             0.0),
            "R": drives.R, "Kb_r": drives.Kb / drives.r,
            "Km_r": drives.efficiency * drives.Km / drives.r,
            "Bm_r2": drives.efficiency * drives.Bm / drives.r**2, "Fd": drives.Fd,
            "i_max": drives.current_limit}


def _compliant(drives, c) -> dict:
    """The parameters of the compliant gears ``c`` (``ActuatedRK4`` of
    :mod:`tdbs.sim.actuated`)."""
    return {"joints": [int(j) for j in c], "Jr": drives.armature[c],
            "k": drives.stiffness[c], "c": drives.spring_damping[c],
            "half": 0.5 * drives.backlash[c]}


class CompiledRK4(_Compiled):
    """The plant's RK4 in C++ (``Plant`` of ``tdbs/kernel/src/plant.cpp``) on a
    :class:`~tdbs.sim.rk4.ResolvedPlant`: it advances the live state vector (q̇, q) of the
    plant in place and, with an inductance or a current limit (the plant state
    ``current``), the armature currents :attr:`current` [A] as :mod:`tdbs.sim.actuated`
    integrates them (``step_electrical``); with a compliant gear (the plant state ``rotor``)
    the rotors :attr:`rotor` and the currents of every joint as well
    (``step_compliant``, ``src/compliant_plant.cpp``), the rotors' inertia out of the arm's
    armature as in ``ActuatedRK4``."""

    unsupported = staticmethod(unsupported_plant)

    def __init__(self, plant):
        self.plant = plant
        n, drives = plant.robot.n, plant.robot.drives
        settings = _drives(drives)
        electrical, compliant = "current" in plant.states, "rotor" in plant.states
        arm = arm_description(plant.robot)
        #: the compliant joints, their stiffnesses and half backlashes (as Plant.reset reads)
        self._c = np.flatnonzero(drives.compliant) if compliant else np.zeros(0, dtype=int)
        self._k, self._half = drives.stiffness[self._c], 0.5 * drives.backlash[self._c]
        if electrical or compliant:
            settings["electrical"] = _electrical(drives)
        if compliant:
            settings["compliant"] = _compliant(drives, self._c)
            arm["armature"][self._c] = 0.0          # their rotors are states of their own
        self._rk4 = load().Plant(arm, settings)
        #: the C++ object (the compiled loop steps it itself)
        self.native = self._rk4
        #: the live state (q̇, q) [rad/s, rad], advanced in place
        self.state = np.zeros(2 * n)
        #: the armature currents [A] (zeros without the state), advanced in place
        self.current = np.zeros(n if electrical or compliant else 0)
        #: the rotors of the compliant joints (θ̇, θ) at the link scale [rad/s, rad]
        self.rotor = np.zeros(2 * len(self._c))
        # step(u, t, h, steps): the C++ step on these arrays, with no Python frame in between
        if compliant:
            self.step = functools.partial(self._rk4.step_compliant, self.state, self.rotor,
                                          self.current)
        elif electrical:
            self.step = functools.partial(self._rk4.step_electrical, self.state, self.current)
        else:
            self.step = functools.partial(self._rk4.step, self.state)

    def set_body_inertia(self, joint: int, inertia) -> None:
        """Body ``joint``'s inertia (a ``pinocchio.Inertia``) from the next step on (a
        payload picked up: :class:`~tdbs.sim.plant.Plant`'s pick-up)."""
        self._rk4.set_body_inertia(int(joint), float(inertia.mass), np.array(inertia.lever),
                                   np.array(inertia.inertia))

    def memory(self) -> np.ndarray:
        """Everything the next step depends on: (q̇, q, the rotors, the currents), a copy
        (the layout of ``ActuatedRK4.memory``)."""
        return np.concatenate([self.state, self.rotor, self.current])

    def restore(self, memory) -> None:
        memory = np.asarray(memory, dtype=float)
        a, b = self.state.size, self.state.size + self.rotor.size
        self.state[...] = memory[:a]
        self.rotor[...] = memory[a:b]
        self.current[...] = memory[b:]

    def __reduce__(self):
        return (_rebuilt_rk4, (type(self), self.plant, self.memory()))


def _rebuilt(cls, law, state):
    backend = cls(law)
    backend.restore(state)
    return backend


def _rebuilt_rk4(cls, plant, memory):
    backend = cls(plant)
    backend.restore(memory)
    return backend
