"""Inverse kinematics of the task point, for start configurations and workspace checks."""

from __future__ import annotations

import numpy as np

from ..errors import TaskError
from .robot import Robot

__all__ = ["inverse_kinematics", "check_reachable", "check_within_limits", "miss", "distance"]


def inverse_kinematics(robot: Robot, x, q_guess, *, tol: float = 1e-10, iterations: int = 200,
                       damping: float = 1e-6):
    """Joint positions q [rad] with X(q) = x, by damped Newton steps from ``q_guess``.

    The branch found is the one the guess is nearest to (for the elbow, the sign of q₂).
    Joint limits are kept: a joint at a limit that a step would push further out is held
    there and the step is taken by the others (a projected Gauss-Newton step).

    Returns:
        (q, residual) with the residual ‖e(X(q), x)‖ (m, and rad for pose tasks).
    """
    from .._arguments import joint_vector, number, of_type, whole

    of_type(robot, "robot", Robot, "a Robot (tdbs.load_robot)")
    x = joint_vector(x, "x", robot.task.size, "m" if robot.task.kind == "position" else
                     "m, and a quaternion (x, y, z, w)", "task coordinate")
    q = joint_vector(q_guess, "q_guess", robot.n, "rad").copy()
    number(tol, "tol", "m")
    number(damping, "damping", "m²")
    whole(iterations, "iterations")
    lo, hi = robot.lower_limits, robot.upper_limits
    residual = np.inf
    for _ in range(iterations):
        err = -robot.task_error(robot.task_position(q), x)
        residual = float(np.linalg.norm(err))
        if residual < tol:
            break
        J = robot.jacobian(q)
        free = np.ones(len(q), dtype=bool)
        while True:  # joints at a limit that the step pushes further out are held there
            Jf = J[:, free]
            step = np.zeros(len(q))
            step[free] = Jf.T @ np.linalg.solve(Jf @ Jf.T + damping * np.eye(len(err)), err)
            blocked = free & (((q <= lo) & (step < 0)) | ((q >= hi) & (step > 0)))
            if not blocked.any():
                break
            free &= ~blocked
        norm = np.linalg.norm(step)
        if norm > 0.5:  # keep each step small enough that the linearisation holds
            step *= 0.5 / norm
        q = np.clip(q + step, lo, hi)
    return q, residual


def check_reachable(robot: Robot, trajectory, duration: float, q_start, *, samples: int = 400,
                    tol: float = 1e-6):
    """Raise :class:`TaskError` at the first sampled time where X_d(t) cannot be reached.

    Follows the path by inverse kinematics from ``q_start`` at ``samples`` evenly spaced times.
    """
    q = np.array(q_start, dtype=float)
    for t in np.linspace(0.0, duration, samples + 1):
        x = trajectory(float(t))[0]
        q, residual = inverse_kinematics(robot, x, q, tol=tol * 1e-2)
        if residual > tol:
            point = ", ".join(f"{v:.4f}" for v in x[:3])
            raise TaskError(f"the desired path leaves the reachable workspace at X_d = ({point})"
                            f" m: {miss(robot, q, x)}", time=float(t), key="trajectory",
                            hint="move or shrink the path, or check the robot's joint limits")


def check_within_limits(robot: Robot, q, *, key: str, what: str = "the start q0") -> None:
    """Raise :class:`TaskError` naming the first joint of ``q`` outside the robot's joint
    limits, with its value and its limits (rad for revolute joints, m for prismatic)."""
    q = np.asarray(q, dtype=float)
    lo, hi = robot.lower_limits, robot.upper_limits
    slack = 1e-9 * np.where(np.isfinite(hi - lo), np.maximum(hi - lo, 1.0), 1.0)
    for name, unit, qi, a, b, s in zip(robot.joint_names, robot.joint_units, q, lo, hi,
                                       slack, strict=True):
        if not a - s <= qi <= b + s:
            raise TaskError(f"{what} puts {name} at {qi:.6g} {unit}, outside its joint limits "
                            f"[{a:.6g}, {b:.6g}] {unit}", key=key, joint=name, time=0.0,
                            hint="give a start inside the limits of the robot's model (URDF "
                                 "or MJCF)")


def miss(robot: Robot, q, x) -> str:
    """How the configuration q misses the task value x, for error messages: the closest reach
    in position [mm] and, for pose tasks, orientation [mrad] apart, and the joints held at a
    limit (the usual cause when the point itself is within the arm's length)."""
    text = f"closest reach {distance(robot, q, x)} away"
    lo, hi = robot.lower_limits, robot.upper_limits
    span = np.where(np.isfinite(hi - lo), np.maximum(hi - lo, 1e-9), 1.0)  # one-sided: 1
    held = [f"{name} at its {side} limit {value:.4f}"
            for name, qi, a, b, s in zip(robot.joint_names, q, lo, hi, span, strict=True)
            for side, value in (("lower", a), ("upper", b))
            if np.isfinite(value) and abs(qi - value) <= 1e-6 * s]
    return text + ("; " + ", ".join(held) + " (rad or m)" if held
                   else "; no joint at a limit: beyond the arm's reach")


def distance(robot: Robot, q, x) -> str:
    """‖e‖ between X(q) and x as text: position in mm and, for pose tasks, orientation in
    mrad apart (never one number of mixed units)."""
    e = robot.task_error(robot.task_position(q), np.asarray(x, dtype=float))
    text = f"{np.linalg.norm(e[:3]) * 1e3:.2f} mm"
    if robot.task.kind == "pose":
        text += f" and {np.linalg.norm(e[3:]) * 1e3:.2f} mrad"
    return text
