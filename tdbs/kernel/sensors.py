"""The run's sensors (:class:`tdbs.sim.sensors.Sensors`) read in the compiled loop.

``Sensors`` of ``src/sensors.cpp`` computes each reading as the Python sensors do (the
encoder's quantisation, the joint velocity by differences or a velocity register, the task
from the encoders, the vision frames: noise, rate, latency, Ẋ by differences); their state
and random numbers stay the Python sensors': before each call of the compiled loop,
:meth:`SensorLink.before` hands the C++ sensors the Python ones' state (``Sensors.state()``'s
keys) and the random numbers of the frames those periods may take, drawn from the Python
sensors' own generator in its order (:meth:`~tdbs.sim.sensors.Sensors.frame_draws`); after
it, :meth:`SensorLink.after` gives the state back and moves the generator on by the frames
taken only. So a checkpoint, the Python loop taking over at a period out of the ordinary and
``tdbs continue`` see the sensors of one run, bit for bit, whichever loop read them.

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
            "velocity_noise": sensors.velocity_noise}


class SensorLink:
    """The C++ sensors of a run beside its Python ones (see the module docstring)."""

    def __init__(self, module, sensors):
        self.sensors = sensors
        #: the C++ object the compiled loop reads
        self.native = module.Sensors(_settings(sensors))
        self._vision = sensors.task_source == "vision"
        self._saved, self._count = None, 0

    def before(self, k: int, end: int) -> None:
        """Before periods k ≤ j < end: the Python sensors' state and the random numbers of
        the frames taken in those periods (at the j that are multiples of ``every``)."""
        sensors = self.sensors
        self._saved = sensors.state()
        self.native.restore(self._saved)
        every = sensors.every
        self._count = (end - 1) // every - (k - 1) // every if self._vision else 0
        self.native.set_draws(sensors.frame_draws(self._count))

    def after(self) -> None:
        """After them: the C++ sensors' state into the Python ones, whose generator has moved
        on by the frames taken (fewer than drawn where the loop stopped early)."""
        sensors, used = self.sensors, self.native.drawn
        if used < self._count:              # back, and on by the frames taken only
            sensors.restore(self._saved)
            sensors.frame_draws(used)
        state = self.native.state()
        state["rng"] = sensors.state()["rng"]
        sensors.restore(state)
