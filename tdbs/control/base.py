"""The controller protocol: the same ``reset``/``step`` calls in simulation and on a robot."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

__all__ = ["Controller", "task_velocity", "voltage_limits", "VELOCITY_SOURCES"]

#: where a task-space law takes its task velocity from
VELOCITY_SOURCES = ("measured", "estimated")


class Controller(ABC):
    """A task-space tracking controller that outputs joint voltages.

    A real-time loop calls :meth:`reset` once with the measured initial state, then
    :meth:`step` every control period with the latest measurements and the reference.
    """

    #: number of joints (length of ``u``)
    n: int

    @abstractmethod
    def reset(self, t: float, q: np.ndarray, dq: np.ndarray, u: np.ndarray | None = None):
        """Start from time ``t`` [s], joint state ``q`` [rad], ``dq`` [rad/s] and, optionally,
        the voltages ``u`` [V] applied just before (zero if not given)."""

    @abstractmethod
    def step(self, t: float, q: np.ndarray, dq: np.ndarray, x: np.ndarray,
             x_des: np.ndarray, dx_des: np.ndarray, ddx_des: np.ndarray,
             dx: np.ndarray | None = None) -> np.ndarray:
        """One control period.

        Args:
            t: time [s].
            q, dq: measured joint positions [rad] and velocities [rad/s], shape (n,).
            x: measured task position [m], shape (m,) (a vision sensor, in the paper).
            x_des, dx_des, ddx_des: reference X_d [m], Ẋ_d [m/s], Ẍ_d [m/s²].
            dx: measured task velocity [m/s], when the law uses it (law 34).

        Returns:
            Joint voltages u [V], shape (n,), within ±u_max unless the limit is lifted.
        """

    #: the attributes (dotted for nested objects) that carry a run from one period to the
    #: next: what :meth:`state` saves and :meth:`restore` sets to continue a run
    state_attributes: tuple[str, ...] = ("u",)

    def state(self) -> dict:
        """The controller's memory after the last :meth:`step`, as JSON-ready values (arrays
        as lists, exact floats): with :meth:`restore`, a run continued later gives the same
        commands as one run."""
        out = {}
        for name in self.state_attributes:
            value = _get(self, name)
            out[name] = value.tolist() if isinstance(value, np.ndarray) else value
        return out

    def restore(self, state: dict) -> None:
        """Set the memory saved by :meth:`state` (on a controller built with the same
        settings and :meth:`reset`)."""
        missing = set(self.state_attributes) - set(state)
        if missing:
            raise ValueError(f"the saved controller state lacks {sorted(missing)}")
        for name in self.state_attributes:
            owner, _, attr = name.rpartition(".")
            obj = _get(self, owner) if owner else self
            value, current = state[name], getattr(obj, attr)
            if isinstance(current, np.ndarray) or isinstance(value, list):
                value = np.array(value, dtype=float)
                if isinstance(current, np.ndarray) and current.shape == value.shape:
                    current[...] = value          # buffers other objects may hold views of
                    continue
            setattr(obj, attr, value)


def _get(obj, dotted: str):
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def task_velocity(source: str, J: np.ndarray, dq: np.ndarray, dx: np.ndarray | None):
    """The task velocity a law uses [m/s]: the measured Ẋ (``measured``, law 34) or Ĵ q̇
    (``estimated``, law 36)."""
    if source == "measured":
        if dx is None:
            raise ValueError("velocity 'measured' needs the measured task velocity dx")
        return dx
    return J @ dq


def voltage_limits(model, enabled: bool) -> np.ndarray:
    """The ±u_max a law clips to [V] (Constraint 2.1), or ±∞ when the limit is lifted."""
    return model.u_max.copy() if enabled else np.full(model.n, np.inf)
