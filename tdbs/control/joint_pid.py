r"""Joint-space PID on the inverse kinematics of the task path, solved on the estimated model.

The usual industrial scheme: the task path X_d(t) is turned into a joint path by inverse
kinematics, and each joint follows it with a PID on the voltage:

.. math::
    \hat X(q_d) = X_d, \qquad \dot q_d = \hat J(q_d)^{+} \dot X_d

    u = k_p (q_d - q) + k_i \int (q_d - q)\,dt + k_d (\dot q_d - \dot q) \; [+ \hat G(q)/K̂]

A joint-space path (``reference``, e.g. :class:`~tdbs.trajectories.JointFourier`'s ``joint``,
the excitation of ``tdbs excite``) gives q_d(t), q̇_d(t) directly, in place of the inverse
kinematics.

Otherwise q_d and q̇_d come from the estimated kinematics (:func:`tdbs.model.ik.inverse_kinematics`
on the estimated :class:`~tdbs.model.robot.Robot`, warm-started from the previous period). When
the kinematics are uncertain, even a perfect joint tracker (q = q_d) puts the tip at
X(q_d) ≠ X_d: for the elbow with both lengths estimated at 0.9, X(q_d) = X_d / 0.9, an error
of 11 % of the distance from the base. That is the first claim of the paper's conclusion.

The integral stops growing in a joint whose voltage is at the limit and whose error would push
it further (conditional integration, against wind-up). Where X_d is out of the estimated
model's reach, q_d is the closest point the solver finds.

A :class:`~tdbs.control.task_law.TaskSpaceLaw` without strategy, task velocity or posture
term, for its backends and checkpoints: the compiled step (``src/task_laws.cpp``) solves
the same inverse kinematics, the same damped Newton steps from the same warm start with the
same tolerances (:data:`IK_SETTINGS`, passed to it from here), tested equal to this one. A
joint-space ``reference`` (a Python callable) runs in Python.
"""

from __future__ import annotations

import numpy as np

from ..model.ik import inverse_kinematics
from ..model.robot import Robot
from .base import DEFAULT_PERIOD
from .task_law import TaskSpaceLaw

__all__ = ["JointPID", "IK_SETTINGS"]

#: the inverse kinematics of q_d each period (:func:`tdbs.model.ik.inverse_kinematics`):
#: residual tolerance [m, rad], Newton iterations at most, damping [m²]
IK_SETTINGS = {"tol": 1e-10, "iterations": 200, "damping": 1e-6}


class JointPID(TaskSpaceLaw):
    """Joint PID on the estimated-kinematics inverse of the task path.

    Args:
        model: the estimated model (its kinematics for the inverse; Ĝ, K̂ when ``gravity``).
        kp: proportional gain [V/rad].
        ki: integral gain [V/(rad·s)].
        kd: derivative gain [V·s/rad].
        period: control period [s], the integration step of the integral term.
        gravity: add the estimated gravity feed-forward Ĝ(q)/K̂ [V].
        voltage_limit: clip u to ±u_max (Constraint 2.1).
        reference: a joint path, t [s] → (q_d [rad], q̇_d [rad/s], q̈_d [rad/s²]), followed
            in place of the inverse kinematics of the task path; None: the task path.
        backend: as :class:`~tdbs.control.task_law.TaskSpaceLaw`'s.
    """

    gains = ("kp", "ki", "kd", "gravity")
    kind = "joint_pid"
    shared = ("period", "voltage_limit")
    state_attributes = ("u", "integral", "q_des", "dq_des", "_guess")

    def __init__(self, model: Robot, *, kp=30000.0, ki=300000.0, kd=300.0,
                 period=DEFAULT_PERIOD, gravity=False, voltage_limit=True, reference=None,
                 backend="auto"):
        if not kp > 0 or not ki >= 0 or not kd >= 0 or not period > 0:
            raise ValueError(f"needs kp > 0, ki >= 0, kd >= 0, period > 0; got kp = {kp}, "
                             f"ki = {ki}, kd = {kd}, period = {period}")
        self._setup(model, velocity="estimated", jacobian="transpose", jacobian_options=None,
                    posture_gain=0.0, posture_damping=None, q_rest=None,
                    voltage_limit=voltage_limit, period=period)
        self.kp, self.ki, self.kd = float(kp), float(ki), float(kd)
        self.gravity = bool(gravity)
        self.integral = np.zeros(self.n)
        #: last joint reference q_d [rad] and q̇_d [rad/s], for logging
        self.q_des = np.zeros(self.n)
        self.dq_des = np.zeros(self.n)
        self._guess = None
        self.reference = reference
        self._attach_backend(backend)

    def _init_parameters(self):
        return (*super()._init_parameters(), "reference")

    def _values(self) -> dict:
        return {"kp": self.kp, "ki": self.ki, "kd": self.kd, "gravity": float(self.gravity),
                "lower": self.model.lower_limits, "upper": self.model.upper_limits,
                **{f"ik_{k}": float(v) for k, v in IK_SETTINGS.items()}}

    def _needs(self) -> tuple[str, ...]:
        return () if self.reference is None else ("a joint-space reference (a Python "
                                                   "callable)",)

    def _reset(self, t, q, dq, u):
        self.u = u.copy()
        self.integral = np.zeros(self.n)
        self._guess = np.array(q, dtype=float)

    def joint_reference(self, x_des, dx_des):
        """q_d [rad] and q̇_d [rad/s] for X_d, Ẋ_d by the estimated kinematics: q_d by
        inverse kinematics from the start q (the first period) or the last q_d; q̇_d the
        minimum-norm least-squares solution of Ĵ(q_d) q̇_d = Ẋ_d."""
        guess = self.q_des if self._guess is None else self._guess
        q_des, _ = inverse_kinematics(self.model, x_des, guess, **IK_SETTINGS)
        dq_des = np.linalg.lstsq(self.model.jacobian(q_des), dx_des, rcond=None)[0]
        self._guess = None
        return q_des, dq_des

    def _step(self, t, q, dq, x, x_des, dx_des, ddx_des, dx, u_applied):
        if self.reference is not None:
            q_des, dq_des, _ = self.reference(t)
        else:
            q_des, dq_des = self.joint_reference(x_des, dx_des)
        self.q_des, self.dq_des = q_des, dq_des
        e = q_des - q
        u = self.kp * e + self.ki * self.integral + self.kd * (dq_des - dq)
        if self.gravity:
            u = u + self.model.gravity_torque(q) / self.K
        winding_up = (np.abs(u) >= self.u_max) & (np.sign(e) == np.sign(u))
        self.integral = self.integral + np.where(winding_up, 0.0, e * self.period)
        u = np.clip(u, -self.u_max, self.u_max)
        self.u = u
        return u
