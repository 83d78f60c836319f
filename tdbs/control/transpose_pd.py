r"""Jacobian-transpose PD with gravity compensation (Takegaki & Arimoto 1981).

A task-space spring and damper mapped to joint torques by the transpose of the estimated
Jacobian, plus the estimated gravity torque:

.. math::  K̂ u = \hat J(q)^T \big(k_p (X_d - X) + k_d (\dot X_d - V)\big) + \hat G(q)

with V = Ĵ q̇ (or the measured Ẋ). It needs neither the inverse Jacobian nor the inertia, and
for a set point it is asymptotically stable with any k_p, k_d > 0 when Ĝ = G; for a moving
path its error scales as the unmodelled torques (inertial, friction, back-EMF damping,
disturbance) divided by k_p, and Ĝ ≠ G adds a static offset.
"""

from __future__ import annotations

import numpy as np

from ..model.robot import Robot
from . import base
from .base import DEFAULT_PERIOD, Controller, task_velocity, voltage_limits

__all__ = ["JacobianTransposePD"]


class JacobianTransposePD(Controller):
    """Jacobian-transpose PD in task space, with the estimated model only.

    Args:
        model: the estimated model (Ĵ, Ĝ, K̂, u_max). Never the true plant.
        kp: task stiffness k_p [N/m] (for a pose task, the rotation rows in N·m/rad).
        kd: task damping k_d [N·s/m] (N·m·s/rad for rotation rows).
        velocity: ``estimated`` (Ĵ q̇) or ``measured`` (Ẋ from the sensor).
        gravity: add the estimated gravity torque Ĝ(q).
        voltage_limit: clip u to ±u_max (Constraint 2.1).
        period: the control period [s].
    """

    parameters = ("kp", "kd", "period", "velocity", "gravity", "voltage_limit", "K", "u_max")

    def __init__(self, model: Robot, *, kp=8000.0, kd=1000.0, velocity="estimated",
                 gravity=True, voltage_limit=True, period=DEFAULT_PERIOD):
        if not kp > 0 or not kd >= 0:
            raise ValueError(f"kp must be > 0 and kd >= 0, got kp = {kp}, kd = {kd}")
        self.model = model
        self.n, self.m = model.n, model.m
        self.kp, self.kd = float(kp), float(kd)
        self.period = base.positive_period(period)
        self.velocity = base.velocity_source(velocity)
        self.gravity = bool(gravity)
        self.voltage_limit = bool(voltage_limit)
        self.K = model.K.copy()
        self.u_max = voltage_limits(model, voltage_limit)
        self.u = np.zeros(self.n)

    def _reset(self, t, q, dq, u):
        self.u = u.copy()

    def _step(self, t, q, dq, x, x_des, dx_des, ddx_des, dx, u_applied):
        model = self.model
        J = model.jacobian(q)
        v = task_velocity(self.velocity, J, dq, dx)
        force = -self.kp * model.task_error(x, x_des) - self.kd * (v - dx_des)
        tau = J.T @ force
        if self.gravity:
            tau = tau + model.gravity_torque(q)
        self.u = np.clip(tau / self.K, -self.u_max, self.u_max)
        return self.u
