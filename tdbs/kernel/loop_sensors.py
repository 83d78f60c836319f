"""The run's sensors (:class:`tdbs.sim.sensors.Sensors`) read in the compiled loop.

``Sensors`` of ``src/sensors.cpp`` computes each reading as the Python sensors do (the
encoder's quantisation, the joint velocity by differences or a velocity register, the task
from the encoders, the vision frames: noise, rate, latency, Ẋ by differences); their state
and random numbers stay the Python sensors': :meth:`SensorLink.enter` hands the C++
sensors the Python ones' state (``Sensors.state()``'s keys), :meth:`SensorLink.hand` before
each call of the compiled loop the random numbers of the frames those periods may take,
drawn from the Python sensors' own generator in its order
(:meth:`~tdbs.sim.sensors.Sensors.frame_draws`), and :meth:`SensorLink.leave` gives the
state back, the generator moved on by the frames taken only, before a checkpoint and when
the compiled loop hands the run back. So a checkpoint, the Python loop taking over at a
period out of the ordinary and ``tdbs continue`` see the sensors of one run, bit for bit,
whichever loop read them.

Nothing here imports :mod:`tdbs.sim`: the sensors' public values are read.
"""

from __future__ import annotations

import numpy as np

__all__ = ["sensor_features", "SensorLink"]


def sensor_features(sensors) -> tuple[str, ...]:
    """The measurement models of ``sensors`` by the names of ``FEATURES["loop sensors"]``."""
    used = []
    if sensors.resolution is not None:
        used.append("encoder")
    if sensors.joint_velocity == "difference":
        used.append("velocity difference")
    if sensors.velocity_resolution is not None:
        used.append("velocity register")
    used.append("task from the encoders" if sensors.task_source == "encoders" else "vision")
    if getattr(sensors, "reads_rotors", False):
        used.append("motor-side encoder on a compliant gear")
    return tuple(used)


def _settings(sensors) -> dict:
    """The public values ``Sensors`` of ``src/sensors.cpp`` is built from."""
    return {"resolution": None if sensors.resolution is None else np.array(sensors.resolution),
            "joint_velocity": sensors.joint_velocity,
            "velocity_resolution": sensors.velocity_resolution,
            "task_source": sensors.task_source, "task_velocity": sensors.task_velocity,
            "pose": sensors.size == 7, "every": int(sensors.every), "delay": int(sensors.delay),
            "m": int(sensors.m), "period": float(sensors.period), "noise": sensors.noise,
            "orientation_noise": sensors.orientation_noise,
            "velocity_noise": sensors.velocity_noise,
            "reads_rotors": bool(getattr(sensors, "reads_rotors", False))}


class SensorLink:
    """The C++ sensors of a run beside its Python ones (see the module docstring): the C++
    ones read from :meth:`enter` on, each call of the loop with the random numbers of
    :meth:`hand`; the Python ones are brought up to date by :meth:`leave` (before a
    checkpoint, and when the compiled loop hands the run back)."""

    def __init__(self, module, sensors):
        self.sensors = sensors
        #: the C++ object the compiled loop reads
        self.native = module.Sensors(_settings(sensors))
        self._vision = sensors.task_source == "vision"
        self._before, self._count = None, 0

    def enter(self) -> None:
        """The Python sensors' state into the C++ ones (``Sensors.state()``'s keys)."""
        self.native.restore(self.sensors.state())
        self._count = 0

    def hand(self, k: int, end: int) -> None:
        """The random numbers of the frames taken in periods k ≤ j < end (at the j that are
        multiples of ``every``), drawn from the Python sensors' generator."""
        sensors = self.sensors
        self._before = sensors.rng_state
        every = sensors.every
        self._count = (end - 1) // every - (k - 1) // every if self._vision else 0
        self.native.set_draws(sensors.frame_draws(self._count))

    def leave(self) -> None:
        """The C++ sensors' state into the Python ones, whose generator has moved on by the
        frames taken (fewer than handed over where the loop stopped early)."""
        sensors, used = self.sensors, self.native.drawn
        state = self.native.state()
        if used < self._count:              # back, and on by the frames taken only
            sensors.rng_state = self._before
            sensors.frame_draws(used)
        state["rng"] = sensors.rng_state
        sensors.restore(state)
