"""Checks of the arguments of tdbs's Python functions: each wrong argument is one
:class:`~tdbs.errors.ArgumentError` (a ValueError too) that names it, its unit and what it
needs, raised before any work (never a numpy broadcasting error or a MemoryError)."""

from __future__ import annotations

import math
import numbers

import numpy as np

from .errors import ArgumentError, ArgumentTypeError

__all__ = ["number", "whole", "joint_vector", "of_type", "trajectory_shapes"]


def number(value, name: str, unit: str, *, low: float = 0.0, strict: bool = True,
           high: float = math.inf) -> float:
    """``value`` as a finite float in (low, high] (``strict``) or [low, high]."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ArgumentTypeError(f"{name} must be a number [{unit}], got {value!r}", key=name)
    value = float(value)
    below = value <= low if strict else value < low
    if not math.isfinite(value) or below or value > high:
        need = f"{'>' if strict else '>='} {low:g}" + (
            f" and <= {high:g}" if math.isfinite(high) else "")
        raise ArgumentError(f"{name} must be finite and {need} [{unit}], got {value!r}",
                            key=name)
    return value


def whole(value, name: str, *, low: int = 1, high: int | None = None) -> int:
    """``value`` as an int in [low, high]; a bool or a float is refused."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ArgumentTypeError(f"{name} must be a whole number >= {low}, got {value!r}",
                                key=name)
    if value < low or (high is not None and value > high):
        bound = f">= {low}" + ("" if high is None else f" and <= {high:,}")
        raise ArgumentError(f"{name} must be a whole number {bound}, got {value!r}", key=name)
    return int(value)


def joint_vector(value, name: str, size: int, unit: str, what: str = "joint") -> np.ndarray:
    """``value`` as a finite float array of ``size`` entries (one per ``what``)."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentTypeError(f"{name} must be {size} numbers [{unit}], one per {what}, "
                                f"got {value!r}", key=name) from None
    if array.ndim != 1 or array.size != size:
        raise ArgumentError(f"{name} needs {size} values [{unit}], one per {what}, got shape "
                            f"{array.shape}", key=name)
    if not np.all(np.isfinite(array)):
        raise ArgumentError(f"{name} must be finite [{unit}], got {array.tolist()}", key=name)
    return array


def of_type(value, name: str, kind: type, what: str):
    """``value`` itself if it is a ``kind``."""
    if not isinstance(value, kind):
        raise ArgumentTypeError(f"{name} must be {what}, got {type(value).__name__}",
                                key=name)
    return value


def trajectory_shapes(trajectory, size: int, m: int, name: str = "trajectory") -> None:
    """``trajectory(0.0)`` returns (X_d, Ẋ_d, Ẍ_d) of sizes (size, m, m), finite."""
    if not callable(trajectory):
        raise ArgumentTypeError(f"{name} must be callable, t [s] → (X_d, Ẋ_d, Ẍ_d), got "
                                f"{type(trajectory).__name__}", key=name)
    out = trajectory(0.0)
    if not isinstance(out, (tuple, list)) or len(out) != 3:
        raise ArgumentError(f"{name}(t) must return three arrays (X_d, Ẋ_d, Ẍ_d), got "
                            f"{type(out).__name__}" + (f" of {len(out)}" if isinstance(
                                out, (tuple, list)) else ""), key=name)
    for label, value, width in zip(("X_d", "Ẋ_d", "Ẍ_d"), out, (size, m, m), strict=True):
        array = np.asarray(value, dtype=float)
        if array.shape != (width,):
            raise ArgumentError(f"{name}(0) returns {label} of shape {array.shape}; the "
                                f"robot's task needs ({width},)", key=name,
                                hint="a task of the robot's axes (robot.task)")
        if not np.all(np.isfinite(array)):
            raise ArgumentError(f"{name}(0) returns a non-finite {label}: {array.tolist()}",
                                key=name)
