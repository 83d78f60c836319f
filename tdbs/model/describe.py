"""Text reports of a robot: its joints, masses, task frame and drives, and its task-space
figures at one configuration (``tdbs info``)."""

from __future__ import annotations

__all__ = ["robot_info", "configuration_info"]


def configuration_info(robot, q) -> str:
    """X(q), the task frame's orientation and σ(J) at one configuration ``q`` [rad]."""
    import numpy as np
    import pinocchio as pin

    pose = robot.task_pose(q)
    sigma = np.linalg.svd(robot.jacobian(q), compute_uv=False)
    return "\n".join([
        "", "at q [rad] = " + ", ".join(f"{v:.4f}" for v in q),
        "  task frame position [m]: " + ", ".join(f"{v:.4f}" for v in pose.translation),
        "  task frame roll, pitch, yaw [rad]: " +
        ", ".join(f"{v:.4f}" for v in pin.rpy.matrixToRpy(pose.rotation)),
        "  X(q): " + ", ".join(f"{v:.4f}" for v in robot.task_position(q)),
        "  singular values of J(q): " + ", ".join(f"{v:.4g}" for v in sigma)])


def robot_info(robot) -> str:
    """A text report of a robot's joints, limits, masses, task frame and drive constants."""
    m = robot.model
    task = ("6-D pose" if robot.task.kind == "pose"
            else f"position, axes {''.join(robot.task.axes)}")
    lines = [f"robot: {robot.name}  ({robot.n} driven joints, task frame '{robot.task.frame}',"
             f" {task}, m = {robot.m})",
             f"{'mjcf' if robot.is_mjcf else 'urdf'}: {robot.urdf}",
             "gravity [m/s²]: " + ", ".join(f"{g:g}" for g in robot.gravity), "",
             f"{'joint':<16}{'lower [rad]':>12}{'upper [rad]':>12}{'body mass [kg]':>16}"]
    for j in range(1, m.njoints):
        lines.append(f"{m.names[j]:<16}{m.lowerPositionLimit[j - 1]:>12.4f}"
                     f"{m.upperPositionLimit[j - 1]:>12.4f}{m.inertias[j].mass:>16.4f}")
    lines += ["", f"{'drive':<16}{'K [N·m/V]':>11}{'B [N·m·s/rad]':>15}{'Jm/r² [kg·m²]':>15}"
              f"{'u_max [V]':>11}{'Fd':>8}{'Fs [N·m]':>10}"]
    d = robot.drives
    for i, name in enumerate(d.joint_names):
        lines.append(f"{name:<16}{d.K[i]:>11.4g}{d.B[i]:>15.4g}{d.armature[i]:>15.4g}"
                     f"{d.u_max[i]:>11.4g}{d.Fd[i]:>8.3g}{d.Fs[i]:>10.3g}")
    lines.append(f"static friction model: {d.static_friction}"
                 + (f" (v_s = {d.static_friction_velocity} rad/s)"
                    if d.static_friction == "tanh" else ""))
    return "\n".join(lines)
