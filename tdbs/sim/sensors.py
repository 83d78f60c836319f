r"""What the controller measures of the true plant: encoders and a vision sensor.

The paper assumes exact measurements of q, q̇ (encoders) and X, Ẋ (a vision sensor). A real
arm gives less; :class:`Sensors` models the usual losses, each off by default:

- **encoder quantisation**: q̃ = Δ · round(q / Δ), the nearest count, with Δ = 2π r / N for an
  encoder of N counts per revolution on the motor (gear ratio r = link speed / motor speed
  from the actuator file) or Δ = 2π / N on the joint;
- **joint velocity from position differences**: q̇̃ₖ = (q̃ₖ − q̃ₖ₋₁) / λ (the backward
  difference a drive computes; it lags by λ/2 and amplifies the quantisation to Δ/λ);
- **a servo's velocity register**: q̇̃ = Δ_v · round(q̇ / Δ_v), the nearest unit of a
  velocity the drive reports (a DYNAMIXEL's Present Velocity: Δ_v = 0.229 rev/min);
- **the task from the encoders** (``task_source: encoders``, an arm without a camera): X̃, Ẋ̃
  are the forward kinematics of q̃, q̇̃ on the arm's model (its kinematics as built), as
  ``tdbs hil`` computes them from an arm's sample without X; the vision settings then unused;
- **vision**: white Gaussian noise on each axis of the task position [m] (and, for pose
  tasks, a rotation exp(n) with n ~ N(0, σ_R² I) [rad] applied to the measured orientation),
  a frame rate below the control rate (the last frame is held) and a latency (a frame taken
  at t reaches the controller at t + latency). The task velocity is the sensor's own
  (true Ẋ at the frame's time, plus noise) or the difference of successive frames.

Before the first frame has arrived (t < latency) the controller sees the frame taken at
t = 0: the arm is taken to have been at its start state before the run. The noise comes from
one seeded generator, drawn in a fixed order for every frame whatever the noise levels, so
the same seed gives the same run, and two runs that differ only in a noise level share their
random numbers.

Each sample is read once: a reading draws the frame's noise, queues the frame and moves the
difference of the joint velocity on, so a reading of sample k taken twice would shift every
later one. Reading a sample number that is not above the last one raises; a caller that
sends a reading again (``tdbs serve-plant`` answering a repeated HELLO) resends it.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import pinocchio as pin

from ..model.robot import Robot

__all__ = ["Sensors"]

JOINT_VELOCITY_SOURCES = ("exact", "difference")
TASK_VELOCITY_SOURCES = ("sensor", "difference")
TASK_SOURCES = ("vision", "encoders")


def _whole_periods(value: float, period: float, what: str) -> int:
    ratio = value / period
    count = int(round(ratio))
    if abs(ratio - count) > 1e-6 * max(1.0, ratio):
        raise ValueError(f"{what} must be a whole number of control periods λ = {period} s, "
                         f"got {value / period:.6g} periods")
    return count


class Sensors:
    """Encoders and a vision sensor between the true plant and the controller.

    Args:
        robot: the true plant (its gear ratios give a motor encoder's resolution at the joint).
        period: the control period λ [s]; the sensors are read once per period.
        counts_per_rev: encoder counts per revolution (after quadrature decoding); None: exact
            joint positions.
        encoder_side: ``motor`` (resolution 2π r / N at the joint) or ``joint`` (2π / N).
        joint_velocity: ``exact`` or ``difference`` (q̇ from successive encoder readings).
        noise: standard deviation of each task-position axis [m].
        orientation_noise: standard deviation of each axis of the orientation error [rad]
            (pose tasks).
        task_velocity: ``sensor`` (the sensor's Ẋ) or ``difference`` (of successive frames).
        velocity_noise: standard deviation of each axis of the sensor's Ẋ [m/s; rad/s for
            the angular part of a pose task] (``task_velocity: sensor``).
        rate: vision frames per second [Hz]; None: one per control period. 1/rate must be a
            whole number of periods.
        latency: the vision sensor's delay [s], a whole number of periods.
        seed: seed of the noise.
        velocity_resolution: the unit Δ_v of a drive's velocity register [rad/s]; None:
            q̇̃ unrounded.
        task_source: ``vision`` (the sensor above) or ``encoders`` (X̃, Ẋ̃ from q̃, q̇̃ by the
            forward kinematics of ``robot``).
    """

    def __init__(self, robot: Robot, period: float, *, counts_per_rev=None,
                 encoder_side="motor", joint_velocity="exact", noise=0.0,
                 orientation_noise=0.0, task_velocity="sensor", velocity_noise=0.0,
                 rate=None, latency=0.0, seed=0, velocity_resolution=None,
                 task_source="vision"):
        if joint_velocity not in JOINT_VELOCITY_SOURCES:
            raise ValueError(f"joint_velocity must be one of {JOINT_VELOCITY_SOURCES}")
        if task_velocity not in TASK_VELOCITY_SOURCES:
            raise ValueError(f"task_velocity must be one of {TASK_VELOCITY_SOURCES}")
        if encoder_side not in ("motor", "joint"):
            raise ValueError("encoder_side must be 'motor' or 'joint'")
        for name, value in (("noise", noise), ("orientation_noise", orientation_noise),
                            ("velocity_noise", velocity_noise), ("latency", latency)):
            if not value >= 0:
                raise ValueError(f"{name} must be >= 0, got {value}")
        if counts_per_rev is not None and not counts_per_rev > 0:
            raise ValueError(f"counts_per_rev must be > 0, got {counts_per_rev}")
        if rate is not None and not rate > 0:
            raise ValueError(f"rate must be > 0 Hz, got {rate}")
        if velocity_resolution is not None and not velocity_resolution > 0:
            raise ValueError(f"velocity_resolution must be > 0 rad/s, got {velocity_resolution}")
        if task_source not in TASK_SOURCES:
            raise ValueError(f"task_source must be one of {TASK_SOURCES}")
        self.velocity_resolution = (None if velocity_resolution is None
                                    else float(velocity_resolution))
        self.task_source = task_source
        self._robot = robot
        self.period = float(period)
        self.encoder_side = encoder_side
        self.n, self.m, self.size = robot.n, robot.m, robot.task.size
        self._pose = robot.task.kind == "pose"
        self.resolution = None
        if counts_per_rev is not None:
            gear = np.array([d.motor.r for d in robot.drives.drives])
            scale = gear if encoder_side == "motor" else np.ones(self.n)
            #: encoder resolution Δ at the joint [rad]
            self.resolution = 2.0 * math.pi * scale / float(counts_per_rev)
        self.joint_velocity = joint_velocity
        self.task_velocity = task_velocity
        self.noise, self.orientation_noise = float(noise), float(orientation_noise)
        self.velocity_noise = float(velocity_noise)
        if rate is not None and rate * self.period > 1 + 1e-9:
            raise ValueError(f"the vision rate {rate} Hz is above the control rate "
                             f"{1 / self.period:g} Hz")
        self.every = 1 if rate is None else _whole_periods(1.0 / rate, self.period,
                                                           "1 / vision rate")
        self.delay = _whole_periods(latency, self.period, "the vision latency")
        self.seed = seed
        self.ideal = (counts_per_rev is None and joint_velocity == "exact"
                      and velocity_resolution is None and task_source == "vision"
                      and task_velocity == "sensor" and self.every == 1 and self.delay == 0
                      and not (noise or orientation_noise or velocity_noise))
        self._rng = np.random.default_rng(seed)
        self._rotor = None

    @property
    def reads_rotors(self) -> bool:
        """Whether the encoders read the plant's compliant rotors (:meth:`attach`)."""
        return self._rotor is not None

    def attach(self, plant) -> None:
        """Read a motor-side encoder (``encoder_side: motor``, with ``counts_per_rev``) on
        ``plant``'s rotors where its gears are compliant (issue 31): the angle and speed the
        encoder sees are then θ, θ̇ at the link scale, not the link's q, q̇."""
        compliant = np.asarray(getattr(plant.robot.drives, "compliant", ()), dtype=bool)
        self._rotor = None
        if (self.resolution is not None and self.encoder_side == "motor"
                and compliant.any() and hasattr(plant, "rotor_q")):
            self._rotor = plant

    # --- the run ----------------------------------------------------------------------------
    def reset(self, q, dq):
        """Start from the true state q [rad], q̇ [rad/s] at t = 0; the first joint readings
        (q̃, q̇̃): the quantised q and the initial velocity (no earlier reading to differ)."""
        self._rng = np.random.default_rng(self.seed)
        self._q_prev = self._quantise(np.asarray(q, dtype=float))
        self._dq0 = np.array(dq, dtype=float)
        self._frames = deque()
        self._frame_prev = None
        self._current = None
        self._first = True
        self._k = -1                     # the last sample read
        return self._q_prev.copy(), self._dq0.copy()

    def __call__(self, k: int, q, dq, x, dx):
        """The readings (q̃, q̇̃, X̃, Ẋ̃) at sample k, from the true values at that time
        (the joint readings from the rotors when :meth:`attach` says so); k above the last
        sample read (a RuntimeError otherwise: see the module's docstring)."""
        if k <= self._k:
            raise RuntimeError(f"sensors: sample {k} read after sample {self._k}: a reading "
                               "moves the sensors' state on (noise, frames, differences); "
                               "send the reading of a sample again, do not read it again")
        self._k = k
        if self._rotor is not None:
            q, dq = self._rotor.rotor_q, self._rotor.rotor_dq
        q_m = self._quantise(q)
        if self.joint_velocity == "exact":
            dq_m = np.array(dq, dtype=float)
        elif self._first:
            dq_m = self._dq0.copy()      # no earlier reading: the initial velocity
        else:
            dq_m = (q_m - self._q_prev) / self.period
        if self.velocity_resolution is not None:
            dq_m = self.velocity_resolution * np.rint(dq_m / self.velocity_resolution)
        self._q_prev = q_m
        self._first = False
        if self.task_source == "encoders":
            x_m, dx_m = self._robot.measure(q_m, dq_m)
            return q_m, dq_m, x_m, dx_m
        if k % self.every == 0:
            self._frames.append((k, *self._frame(x, dx)))
        while self._frames and (self._current is None or self._frames[0][0] + self.delay <= k):
            self._current = self._frames.popleft()
        _, x_m, dx_m = self._current
        return q_m, dq_m, x_m.copy(), dx_m.copy()

    @property
    def frame_width(self) -> int:
        """How many random numbers a vision frame draws: the position's, the orientation's
        (3, pose tasks) and the velocity's, in that order (:meth:`_frame`)."""
        return (3 if self._pose else self.m) + (3 if self._pose else 0) + self.m

    @property
    def rng_state(self) -> dict:
        """The noise generator's state (numpy's ``bit_generator.state``; :meth:`state`'s
        ``rng``), to be set back."""
        return self._rng.bit_generator.state

    @rng_state.setter
    def rng_state(self, value: dict) -> None:
        self._rng = np.random.default_rng()
        self._rng.bit_generator.state = value

    def frame_draws(self, count: int) -> np.ndarray:
        """The random numbers of the next ``count`` frames, shape (count,
        :attr:`frame_width`), a frame a row, drawn from the sensors' generator (which moves
        on as :meth:`_frame` would move it for those frames: numpy's ``Generator`` draws a
        block of normals as the same numbers one by one), for a reader that makes the
        frames itself (the compiled loop, :mod:`tdbs.kernel.loop_sensors`)."""
        return self._rng.standard_normal((count, self.frame_width))

    def _quantise(self, q):
        if self.resolution is None:
            return np.array(q, dtype=float)
        return self.resolution * np.rint(q / self.resolution)

    def _frame(self, x, dx):
        """One vision frame from the true X, Ẋ: noise, and Ẋ from the previous frame."""
        rng = self._rng
        x_m = np.array(x, dtype=float)
        p = 3 if self._pose else self.m
        x_m[:p] += self.noise * rng.standard_normal(p)
        if self._pose:
            rotation = pin.exp3(self.orientation_noise * rng.standard_normal(3))
            quat = pin.Quaternion(x_m[6], x_m[3], x_m[4], x_m[5]).toRotationMatrix()
            x_m[3:] = pin.Quaternion(rotation @ quat).coeffs()
        velocity_noise = self.velocity_noise * rng.standard_normal(self.m)
        if self.task_velocity == "sensor":
            dx_m = np.asarray(dx, dtype=float) + velocity_noise
        elif self._frame_prev is None:
            dx_m = np.array(dx, dtype=float)          # the first frame: the sensor at rest
        else:
            dt = self.every * self.period
            prev = self._frame_prev
            dx_m = np.empty(self.m)
            dx_m[:p] = (x_m[:p] - prev[:p]) / dt
            if self._pose:                             # ω from R_j R_{j−1}ᵀ, world axes
                R = pin.Quaternion(x_m[6], x_m[3], x_m[4], x_m[5]).toRotationMatrix()
                R_prev = pin.Quaternion(prev[6], prev[3], prev[4], prev[5]).toRotationMatrix()
                dx_m[3:] = pin.log3(R @ R_prev.T) / dt
        self._frame_prev = x_m
        return x_m, dx_m

    # --- continuing a run -------------------------------------------------------------------
    def state(self) -> dict:
        """Everything the next reading depends on, as JSON-ready values (exact floats)."""
        return {
            "q_prev": self._q_prev.tolist(), "dq0": self._dq0.tolist(), "first": self._first,
            "frames": [[k, x.tolist(), dx.tolist()] for k, x, dx in self._frames],
            "current": (None if self._current is None else
                        [self._current[0], self._current[1].tolist(),
                         self._current[2].tolist()]),
            "frame_prev": None if self._frame_prev is None else self._frame_prev.tolist(),
            "rng": self.rng_state, "k": self._k,
        }

    def restore(self, state: dict) -> None:
        """Continue from :meth:`state` of an earlier run with the same settings."""
        self._q_prev = np.array(state["q_prev"], dtype=float)
        self._dq0 = np.array(state["dq0"], dtype=float)
        self._first = bool(state["first"])
        self._frames = deque((k, np.array(x, float), np.array(dx, float))
                             for k, x, dx in state["frames"])
        current = state["current"]
        self._current = (None if current is None else
                         (current[0], np.array(current[1], float), np.array(current[2], float)))
        prev = state["frame_prev"]
        self._frame_prev = None if prev is None else np.array(prev, dtype=float)
        self.rng_state = state["rng"]
        self._k = int(state.get("k", -1))     # checkpoints before it was kept: unchecked
