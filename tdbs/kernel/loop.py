"""The whole closed loop compiled, where the run allows: :func:`compiled_loop`.

:func:`tdbs.sim.simulate` asks for it once; when the controller and the plant both run on
the compiled backend and the loop has what the run needs (:data:`tdbs.kernel.FEATURES`'
``loop …`` entries: the sensors' models, the plant's states and changes, the amplifier, the
task kind, the path type), the periods run in C++ (``run_loop`` of ``src/loop.cpp``): the
reference (a circle, line or minimum-jerk path, or a pose around one), the true plant's
measurement, the sensors (``src/sensors.cpp``, their state and random numbers the Python
sensors': :mod:`tdbs.kernel.loop_sensors`), the law, the amplifier (clip to ±u_max, PWM and its
delay: the commands on their way), the log into the simulator's preallocated arrays (the readings,
the armature currents and the pending commands too, where the run has them) and the RK4, in
the Python loop's order, so the log equals the Python loop's to 1e-12
(tests/cross/test_backends.py). A payload picked up during the run is the plant's own
(:meth:`tdbs.sim.plant.Plant.pick_up`, called before each call of ``run_loop``, one of which
starts at the pick-up period). The loop returns to Python every 1 % of the run (progress,
the ``stop`` callable, Ctrl-C) and at any period out of the ordinary (a state that is not
finite, an error beyond ``max_error``, a singular Jacobian): the Python loop then does that
period and says why, as without the compiled loop.

Nothing here imports :mod:`tdbs.control` or :mod:`tdbs.sim`: the controller and the plant
are asked for their backends (``law_backend``, ``rk4_backend``).
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import BackendNotice
from . import available
from .backends import CompiledLaw, CompiledRK4
from .loop_sensors import SensorLink, sensor_features

__all__ = ["compiled_loop", "unsupported_loop", "lacking_loop", "CompiledLoop"]


def _features() -> dict:
    from . import FEATURES  # read when asked: the table decides, as it is then

    return FEATURES


def _reference(trajectory) -> dict | None:
    """The public values of a shipped path type, for ``Reference``; None for another."""
    from ..trajectories import Circle, Line, MinimumJerk, Pose

    if type(trajectory) is Pose:
        position = _reference(trajectory.position)
        if position is None or "pose" not in _features()["loop references"]:
            return None
        timing = trajectory.timing
        return {"kind": "pose", "position": position, "R0": np.array(trajectory.R0),
                "w": np.array(trajectory.w), "axis_world": np.array(trajectory.axis_world),
                "slerp": timing is not None,
                "duration": 1.0 if timing is None else float(timing.duration),
                "t0": 0.0 if timing is None else float(timing.t0)}
    kind = {Circle: "circle", Line: "line", MinimumJerk: "min_jerk"}.get(type(trajectory))
    if kind is None or kind not in _features()["loop references"]:
        return None
    out = {"kind": kind, "m": int(trajectory.m)}
    if kind == "circle":
        out.update(omega=trajectory.omega, phase=trajectory.phase, W=np.array(trajectory._W))
    elif kind == "line":
        out.update(start=trajectory.start, velocity=trajectory.velocity)
    else:
        out.update(start=trajectory.start, goal=trajectory.goal,
                   duration=trajectory.duration, t0=trajectory.t0)
    return out


def unsupported_loop(plant, controller, trajectory, sensors) -> str | None:
    """Why the loop of this run cannot run compiled (one phrase), or None."""
    return (_not_compiled(plant, controller)
            or lacking_loop(plant, controller, trajectory, sensors))


def _not_compiled(plant, controller) -> str | None:
    """Why the controller or the plant does not run compiled (they said so themselves when
    they were built), or None."""
    if not available():
        return "the compiled backend is not there"
    law = getattr(controller, "law_backend", None)
    rk4 = getattr(plant, "rk4_backend", None)
    if not isinstance(law, CompiledLaw) or getattr(controller, "law_step", None) is not law.step:
        return "the controller does not run compiled"
    if not isinstance(rk4, CompiledRK4):
        return "the plant does not run compiled"
    return None


def lacking_loop(plant, controller, trajectory, sensors) -> str | None:
    """The capability of the loop's :data:`FEATURES` (``loop sensors``, ``loop plant
    states``, ``loop plant changes``, ``loop amplifier``, ``loop task kinds``, ``loop
    references``) this run needs and the compiled loop lacks (one phrase, "the loop lacks
    ..."), or None; the backends are not asked."""
    if sensors is not None:
        lacking = [s for s in sensor_features(sensors) if s not in _features()["loop sensors"]]
        if lacking:
            return f"the loop lacks the sensors' {' and '.join(lacking)}"
    if (getattr(plant, "payload", None) is not None
            and "payload pickup" not in _features()["loop plant changes"]):
        return "the loop lacks the payload's pick-up"
    states = [s for s in plant.rk4_backend.plant.states
              if s not in _features()["loop plant states"]]
    if states:
        return f"the loop lacks the plant's {' and '.join(states)}"
    amplifier = getattr(plant, "amplifier_features", ())
    lacking = [a for a in amplifier if a not in _features()["loop amplifier"]]
    if lacking:
        return f"the loop lacks the amplifier's {' and '.join(lacking)}"
    task_kind = controller.law_backend.law.task_kind
    if task_kind not in _features()["loop task kinds"]:
        return f"the loop lacks the task kind '{task_kind}'"
    if _reference(trajectory) is None:
        return f"the loop lacks the path {type(trajectory).__name__}"
    return None


def compiled_loop(plant, controller, trajectory, sensors):
    """A :class:`CompiledLoop` for this run, or None when the Python loop must run it.

    Where the controller and the plant both run compiled but the loop lacks what the run
    needs (a sensor model, a plant state, the amplifier's PWM, another path), one
    :class:`~tdbs.errors.BackendNotice` says why; where the controller or the plant runs in
    Python, its own notice (given when it was built) said so already."""
    if _not_compiled(plant, controller) is not None:
        return None
    lacking = lacking_loop(plant, controller, trajectory, sensors)
    if lacking is not None:
        warnings.warn(BackendNotice(
            f"the compiled {lacking.removeprefix('the ')}: this run's loop runs in Python, "
            "its controller step and plant compiled (same results, slower)"), stacklevel=3)
        return None
    from . import load

    module = load()
    return CompiledLoop(module, plant, controller, module.Reference(_reference(trajectory)),
                        None if sensors is None else SensorLink(module, sensors))


class CompiledLoop:
    """Runs periods of :func:`tdbs.sim.simulate`'s loop in C++ (see the module docstring)."""

    def __init__(self, module, plant, controller, reference, sensors=None):
        self._run = module.run_loop
        self._plant, self._controller, self.reference = plant, controller, reference
        self._sensors = sensors

    def run(self, k0, N, period, substeps, max_error, state_log, log, u_applied, tell_applied,
            progress=None, stop=None, between=None, between_every=256):
        """Periods k0 ≤ k < N until one needs the Python loop: (the first period not done,
        u_applied after the last one, None or (status, message) when ``stop`` or Ctrl-C
        ended the run after that period). ``between``: called with the next period's index
        after every ``between_every`` periods from k0 (the simulator's periodic
        checkpoint)."""
        plant, law = self._plant, self._controller.law_backend.native
        rk4 = plant.rk4_backend.native
        current = plant.rk4_backend.current          # empty without the state
        rotor = plant.rk4_backend.rotor              # empty without a compliant gear
        pending, delays = getattr(plant, "pending_buffer", (_NO_LOG, np.zeros(0, int)))
        delays = np.asarray(delays, dtype=np.int32)
        arrays = (state_log, log["x"], log["dx"], log["x_des"], log["dx_des"], log["u"],
                  log["h_hat"], log.get("current", _NO_LOG), log.get("rotor_q", _NO_LOG),
                  log.get("rotor_dq", _NO_LOG), log.get("u_pending", _NO_LOG),
                  *(log.get(name, _NO_LOG) for name in ("q_meas", "dq_meas", "x_meas",
                                                        "dx_meas")))
        link = self._sensors
        native_sensors = None if link is None else link.native
        pickup = _pickup_period(plant, k0, N, period)
        pwm = plant.pwm_levels                     # (quantum [V], limit [V]) per joint
        every = max(N // 100, 1)
        k, ended = k0, None
        if link is not None:
            link.enter()
        try:
            while k < N:
                end = min(N, (k // every + 1) * every)
                if between is not None:     # and where the simulator may save
                    end = min(end, k0 + ((k - k0) // between_every + 1) * between_every)
                if pickup is not None:      # the periods of a call carry the payload or not
                    if k < pickup:
                        end = min(end, pickup)
                    plant.t = k * period
                    plant.pick_up()
                if link is not None:
                    link.hand(k, end)
                done, u_applied = self._run(law, rk4, self.reference, native_sensors,
                                            plant.state, current, rotor, pending, delays,
                                            *arrays,
                                            k0, k, end, N, period, substeps, plant.dt,
                                            max_error, plant.u_max, *pwm, tell_applied,
                                            u_applied)
                if done > k:
                    plant.t = _advanced((done - 1) * period, plant.dt, substeps)
                k = done
                if done < end:
                    break                      # the Python loop does this period
                if progress is not None:
                    progress(done - 1, N)
                if between is not None and (done - k0) % between_every == 0:
                    if link is not None:
                        link.leave()         # the checkpoint's sensors
                    between(done)
                if stop is not None and stop():
                    ended = ("interrupted", f"stopped at t = {(done - 1) * period:.4f} s")
                    break
        except KeyboardInterrupt:
            ended = ("interrupted", f"interrupted at t = {k * period:.4f} s")
        finally:
            if link is not None:
                link.leave()
        return k, u_applied, ended


#: the log of a state the plant does not have
_NO_LOG = np.zeros((0, 0))


def _pickup_period(plant, k0: int, N: int, period: float) -> int | None:
    """The first period k0 ≤ k < N whose step carries the plant's payload when it is picked
    up during the run (``Payload.held`` at t = k λ, as the Python loop asks it), else None."""
    payload = getattr(plant, "payload", None)
    if payload is None:
        return None
    low, high = k0, N                   # held is monotone in k: the first held, by halves
    while low < high:
        middle = (low + high) // 2
        if payload.held(middle * period, plant.dt):
            high = middle
        else:
            low = middle + 1
    return low if low < N else None


def _advanced(t: float, h: float, steps: int) -> float:
    for _ in range(steps):              # as the plant adds it, step by step
        t = t + h
    return t
