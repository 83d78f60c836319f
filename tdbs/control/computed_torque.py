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

A :class:`~tdbs.control.task_law.TaskSpaceLaw`: the errors, 𝒥(Ĵ) with the optional
null-space posture term of a redundant arm, the voltage and the backends (``src/task_laws.cpp``
holds the compiled step, tested equal to this one) are the shared ones.
"""

from __future__ import annotations

from ..model.robot import Robot
from .base import DEFAULT_PERIOD
from .jacobian import JacobianStrategy
from .task_law import TaskSpaceLaw

__all__ = ["ComputedTorque"]


class ComputedTorque(TaskSpaceLaw):
    """Task-space computed torque with the estimated model only.

    Args:
        model: the estimated model (D̂, Ĵ, dĴ/dt·q̇, ĥ, K̂, u_max). Never the true plant.
        kp: position gain k_p [1/s²].
        kd: velocity gain k_d [1/s].
        velocity: ``measured`` (Ẋ from the sensor) or ``estimated`` (Ĵ q̇).
        jacobian: strategy name (``inverse``, ``pinv``, ``dls``) or instance.
        Other arguments: :class:`~tdbs.control.task_law.TaskSpaceLaw`.
    """

    gains = ("kp", "kd")
    kind = "computed_torque"

    def __init__(self, model: Robot, *, kp=500.0, kd=60.0, velocity="measured",
                 jacobian: str | JacobianStrategy = "inverse", jacobian_options=None,
                 posture_gain=0.0, posture_damping=None, q_rest=None, voltage_limit=True,
                 period=DEFAULT_PERIOD, backend="auto"):
        if not kp > 0 or not kd > 0:
            raise ValueError(f"kp and kd must be > 0, got kp = {kp}, kd = {kd}")
        name = jacobian.name if isinstance(jacobian, JacobianStrategy) else jacobian
        if name == "inverse" and model.m != model.n:
            raise ValueError(f"computed torque with the inverse needs a square Jacobian, this "
                             f"one is {model.m}×{model.n}: use jacobian 'pinv' or 'dls'")
        self._setup(model, velocity=velocity, jacobian=jacobian,
                    jacobian_options=jacobian_options, posture_gain=posture_gain,
                    posture_damping=posture_damping, q_rest=q_rest,
                    voltage_limit=voltage_limit, period=period)
        self.kp, self.kd = float(kp), float(kd)
        self._attach_backend(backend)

    def _values(self) -> dict:
        return {"kp": self.kp, "kd": self.kd}

    def _reset(self, t, q, dq, u):
        self.u = u.copy()

    def _step(self, t, q, dq, x, x_des, dx_des, ddx_des, dx, u_applied):
        model = self.model
        J, drift, e, de = self._errors(q, dq, x, x_des, dx_des, dx)
        a = ddx_des - self.kd * de - self.kp * e - drift
        ddq_cmd = self._joint_acceleration(J, a, q, dq, t)
        u = self._voltage(model.inertia(q) @ ddq_cmd + model.h(q, dq, t))
        self.u = u
        return u
