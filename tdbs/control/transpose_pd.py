r"""Jacobian-transpose PD with gravity compensation (Takegaki & Arimoto 1981).

A task-space spring and damper mapped to joint torques by the transpose of the estimated
Jacobian, plus the estimated gravity torque:

.. math::  K̂ u = \hat J(q)^T \big(k_p (X_d - X) + k_d (\dot X_d - V)\big) + \hat G(q)

with V = Ĵ q̇ (or the measured Ẋ). It needs neither the inverse Jacobian nor the inertia, and
for a set point it is asymptotically stable with any k_p, k_d > 0 when Ĝ = G; for a moving
path its error scales as the unmodelled torques (inertial, friction, back-EMF damping,
disturbance) divided by k_p, and Ĝ ≠ G adds a static offset.

A :class:`~tdbs.control.task_law.TaskSpaceLaw` without a Jacobian strategy (Ĵᵀ is the law)
or a posture term: the errors, the voltage and the backends are the shared ones
(``src/task_laws.cpp`` holds the compiled step, tested equal to this one).
"""

from __future__ import annotations

from ..model.robot import Robot
from .base import DEFAULT_PERIOD
from .task_law import TaskSpaceLaw

__all__ = ["JacobianTransposePD"]


class JacobianTransposePD(TaskSpaceLaw):
    """Jacobian-transpose PD in task space, with the estimated model only.

    Args:
        model: the estimated model (Ĵ, Ĝ, K̂, u_max). Never the true plant.
        kp: task stiffness k_p [N/m] (for a pose task, the rotation rows in N·m/rad).
        kd: task damping k_d [N·s/m] (N·m·s/rad for rotation rows).
        velocity: ``estimated`` (Ĵ q̇) or ``measured`` (Ẋ from the sensor).
        gravity: add the estimated gravity torque Ĝ(q).
        voltage_limit: clip u to ±u_max (Constraint 2.1).
        period: the control period [s].
        backend: as :class:`~tdbs.control.task_law.TaskSpaceLaw`'s.
    """

    gains = ("kp", "kd", "gravity")
    kind = "jacobian_transpose_pd"
    shared = ("period", "velocity", "voltage_limit")

    def __init__(self, model: Robot, *, kp=8000.0, kd=1000.0, velocity="estimated",
                 gravity=True, voltage_limit=True, period=DEFAULT_PERIOD, backend="auto"):
        if not kp > 0 or not kd >= 0:
            raise ValueError(f"kp must be > 0 and kd >= 0, got kp = {kp}, kd = {kd}")
        self._setup(model, velocity=velocity, jacobian="transpose", jacobian_options=None,
                    posture_gain=0.0, posture_damping=None, q_rest=None,
                    voltage_limit=voltage_limit, period=period)
        self.kp, self.kd = float(kp), float(kd)
        self.gravity = bool(gravity)
        self._attach_backend(backend)

    def _values(self) -> dict:
        return {"kp": self.kp, "kd": self.kd, "gravity": float(self.gravity)}

    def _reset(self, t, q, dq, u):
        self.u = u.copy()

    def _step(self, t, q, dq, x, x_des, dx_des, ddx_des, dx, u_applied):
        J, _, e, de = self._errors(q, dq, x, x_des, dx_des, dx)
        tau = J.T @ (-self.kp * e - self.kd * de)
        if self.gravity:
            tau = tau + self.model.gravity_torque(q)
        u = self._voltage(tau)
        self.u = u
        return u
