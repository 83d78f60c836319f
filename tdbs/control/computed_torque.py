r"""Task-space computed torque (feedback linearisation) on the estimated model.

The classical inverse-dynamics law in task space (Khatib 1987; Spong, Hutchinson & Vidyasagar
2006, Ch. 8), with the estimated model in place of the true one and no time-delay estimate:

.. math::
    a = \ddot X_d - k_d (V - \dot X_d) - k_p (X - X_d)

    K̂ u = \hat D(q)\, \mathcal{J}(\hat J)\,(a - \dot{\hat J}\dot q) + \hat h(q, \dot q, t)

with V the measured task velocity Ẋ (or Ĵ q̇), 𝒥 = Ĵ⁻¹ (or another
:mod:`~tdbs.control.jacobian` strategy) and ĥ = V̂_m q̇ + Ĝ + B̂ q̇ + F̂_d q̇ + F̂_s(q̇) + T̂_d of
Eq. (2) evaluated on the estimated model (its disturbance is zero unless
``uncertainty.disturbance`` says otherwise).

With an exact model this linearises the loop to ë + k_d ė + k_p e = 0. With the estimated one,
the torque mismatch (D − D̂) q̈ + h − ĥ is not cancelled: it is what the paper's conclusion
means by "feedback linearization … without realizing and canceling the uncertainties". The
TDC law differs from this one in one place only: ĥ is replaced by the time-delay estimate of
Eq. (8), which does see the mismatch.
"""

from __future__ import annotations

import numpy as np

from ..model.robot import Robot
from .base import (
    DEFAULT_PERIOD,
    Controller,
    positive_period,
    task_velocity,
    velocity_source,
    voltage_limits,
)
from .jacobian import JacobianStrategy, make_strategy

__all__ = ["ComputedTorque"]


class ComputedTorque(Controller):
    """Task-space computed torque with the estimated model only.

    Args:
        model: the estimated model (D̂, Ĵ, dĴ/dt·q̇, ĥ, K̂, u_max). Never the true plant.
        kp: position gain k_p [1/s²].
        kd: velocity gain k_d [1/s].
        velocity: ``measured`` (Ẋ from the sensor) or ``estimated`` (Ĵ q̇).
        jacobian: strategy name (``inverse``, ``pinv``, ``dls``) or instance.
        jacobian_options: passed to the strategy.
        voltage_limit: clip u to ±u_max (Constraint 2.1).
        period: the control period [s].
    """

    parameters = ("kp", "kd", "period", "velocity", "strategy", "voltage_limit", "K", "u_max")

    def __init__(self, model: Robot, *, kp=500.0, kd=60.0, velocity="measured",
                 jacobian: str | JacobianStrategy = "inverse", jacobian_options=None,
                 voltage_limit=True, period=DEFAULT_PERIOD):
        if not kp > 0 or not kd > 0:
            raise ValueError(f"kp and kd must be > 0, got kp = {kp}, kd = {kd}")
        self.model = model
        self.n, self.m = model.n, model.m
        self.kp, self.kd = float(kp), float(kd)
        self.period = positive_period(period)
        self.velocity = velocity_source(velocity)
        self.strategy = (jacobian if isinstance(jacobian, JacobianStrategy)
                         else make_strategy(jacobian, **(jacobian_options or {})))
        if self.strategy.name == "inverse" and self.m != self.n:
            raise ValueError(f"computed torque with the inverse needs a square Jacobian, this "
                             f"one is {self.m}×{self.n}: use jacobian 'pinv' or 'dls'")
        self.strategy.check_shape(self.m, self.n)
        self.voltage_limit = bool(voltage_limit)
        self.K = model.K.copy()
        self.u_max = voltage_limits(model, voltage_limit)
        self.u = np.zeros(self.n)

    def _init_parameters(self):
        return ("kp", "kd", "period", "velocity", "voltage_limit")

    def with_params(self, **changes):
        """As :meth:`Controller.with_params`; the strategy is given as ``jacobian`` (a
        :class:`JacobianStrategy` or a name), as to the constructor."""
        if "strategy" in changes:
            changes["jacobian"] = changes.pop("strategy")
        jacobian = changes.pop("jacobian", self.strategy)
        self._check_changes(changes)
        settings = {name: getattr(self, name) for name in self._init_parameters()}
        return type(self)(self.model, **{**settings, **changes, "jacobian": jacobian})

    def _reset(self, t, q, dq, u):
        self.u = u.copy()

    def _step(self, t, q, dq, x, x_des, dx_des, ddx_des, dx, u_applied):
        model = self.model
        J = model.jacobian(q)
        v = task_velocity(self.velocity, J, dq, dx)
        e = model.task_error(x, x_des)
        a = ddx_des - self.kd * (v - dx_des) - self.kp * e
        ddq_cmd = self.strategy(J, a - model.jacobian_drift(q, dq), t)
        tau = model.inertia(q) @ ddq_cmd + model.h(q, dq, t)
        self.u = np.clip(tau / self.K, -self.u_max, self.u_max)
        return self.u
