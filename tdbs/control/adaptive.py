r"""Slotine–Li adaptive control in task space, at the voltage level, on the identification's
regressor, its estimate kept physically consistent.

Slotine and Li (1987, "On the adaptive control of robot manipulators", Int. J. Robotics
Research 6(3)), with the task-space reference velocity of Slotine and Li (1991, "Applied
nonlinear control", §9.3) and the drive of Eq. (46):

.. math::
    \dot q_r = \mathcal J(\hat J)\,(\dot X_d - Λ e), \qquad
    \ddot q_r = \mathcal J(\hat J)\,(\ddot X_d - Λ \dot e - \dot{\hat J}(q,\dot q)\,\dot q_r),
    \qquad s = \dot q - \dot q_r

    \hat K u = Y(q, \dot q, \dot q_r, \ddot q_r)\,\hat a - K_D\, s, \qquad
    \dot{\hat a} = -Γ\, Y^T s \quad(\text{then projected, below})

with Y â = D̂(q) q̈_r + Ĉ(q, q̇) q̇_r + Ĝ(q) + Î_a q̈_r + B̂_v q̇_r + F̂_s s(q̇) + ĉ: the rigid-body
part in each link's 10 inertial parameters (Pinocchio's joint-torque regressor, as
:mod:`tdbs.identify.regressor`), C the Christoffel matrix (so Ḋ − 2C is skew), and the drive
columns of the identification (rotor inertia J_m/r², back-EMF plus viscous damping B + F_d,
static friction in the model's reading, a constant torque). C(q, q̇) q̇_r comes from the
regressor by polarisation, C being symmetric bilinear in its two velocities:
C(q, v) w = ¼ [c(v + w) − c(v − w)] with c(v) = C(q, v) v = RNEA(q, v, 0) − G(q).

**Scale.** K̂ u is the torque the estimated drive gains give; the true torque is K u. When
the torque constants are off by one common factor k = K_i/K̂_i (tdbs's actuator uncertainty
scales every drive alike), the plant is K̂ u = Y a with a = θ/k, θ the true parameters: â
estimates the identification's φ = θ/K₁ times K̂₁
(:func:`~tdbs.identify.regressor.nominal_parameters`). It starts at the estimated model's
own parameters.

**Lyapunov.** V = ½ sᵀ (D/k) s + ½ ãᵀ Γ⁻¹ ã, ã = â − a, has V̇ = −sᵀ (K_D + B_v/k) s ≤ 0 in
continuous time.

**Projection.** Γ = γ W⁻¹ with W block diagonal: for each link, the metric of its 4×4
pseudo-inertia J(π) (πᵀ W_j π = ‖J(π)‖²_F / ‖J(π̂₀)‖²_F, Wensing, Kim and Slotine 2018); for
the drive parameters, 1/(scale²). After each update â is projected, in the metric W, on the
physically consistent set: each link's pseudo-inertia positive semidefinite (its negative
eigenvalues set to zero, which is the W-projection) and I_a, B_v, F_s ≥ 0. The set is convex
and holds the true a, so the projection never increases ãᵀ Γ⁻¹ ã: V stays non-increasing
(tests/control/test_adaptive.py checks it on the closed loop).

K_D = k_s diag D̂(q₀) [N·m·s/rad], so k_s [1/s] is the rate at which s decays; Λ [1/s] the
rate of e once s = 0. Discrete time: â by explicit Euler, one step a period.

Default gains: Λ = 10 1/s and k_s = 50 1/s: law (34) inside its boundary layer is Ż = −(ρ/σ) Z
with Z = ė + μ e, the same two rates (μ = 10, ρ/σ = 50) on Simulation 1; γ = 1
[1/(N·m·rad)] (the adaptation gain's scale: W makes ãᵀWã the squared relative error).

Redundant arms (n > m): q̈_r drops the rate of change of 𝒥(Ĵ) beyond −𝒥 J̇̂ q̇_r (exact for a
square Ĵ⁻¹); the self-motion in s is damped by K_D, and ``posture_gain`` k_p [1/s] adds
(I − Ĵ⁺Ĵ) k_p (q_rest − q) to q̇_r (a velocity-level posture, without its rate in q̈_r).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..identify.consistency import from_pseudo_inertia, pseudo_inertia
from ..identify.regressor import DRIVE, layout, nominal_parameters
from ..model.robot import Robot
from .base import DEFAULT_PERIOD
from .task_law import TaskSpaceLaw, positive

__all__ = ["SlotineLiAdaptive", "link_metric", "project_consistent"]

_regressor = pin.computeJointTorqueRegressor
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def link_metric() -> np.ndarray:
    """W₀ (10×10): πᵀ W₀ π = ‖J(π)‖²_F, J the pseudo-inertia (J is linear in π)."""
    basis = [pseudo_inertia(np.eye(10)[k]) for k in range(10)]
    return np.array([[np.sum(a * b) for b in basis] for a in basis])


#: π ↦ J(π) as a matrix: the 16 entries of the pseudo-inertia from the 10 parameters
_PSEUDO = np.array([pseudo_inertia(np.eye(10)[k]).ravel() for k in range(10)]).T


def project_consistent(a: np.ndarray, n: int, links_size: int) -> np.ndarray:
    """``a`` with each link's pseudo-inertia made positive semidefinite (negative eigenvalues
    set to 0) and I_a, B_v, F_s clipped at 0 (in place; returned)."""
    links = a[:links_size].reshape(n, 10)
    J = (links @ _PSEUDO.T).reshape(n, 4, 4)
    lowest = np.linalg.eigvalsh(J)[:, 0]        # one batched call; most periods need no more
    for j in np.flatnonzero(lowest < 0.0):
        w, V = np.linalg.eigh(J[j])
        links[j] = from_pseudo_inertia((V * np.maximum(w, 0.0)) @ V.T)
    for what in ("Ia", "Bv", "Fs"):
        start = links_size + DRIVE.index(what) * n
        np.maximum(a[start:start + n], 0.0, out=a[start:start + n])
    return a


class SlotineLiAdaptive(TaskSpaceLaw):
    """Slotine–Li adaptive control in task space (see the module docstring).

    Args:
        model: the estimated model (its Pinocchio model for the regressor, its parameters as
            the first estimate, Ĵ, dĴ/dt, K̂, û_max). Never the plant.
        surface_gain: Λ [1/s]. k_s: K_D = k_s diag D̂(q₀) [1/s].
        adaptation: γ, the scale of Γ = γ W⁻¹ [1/(N·m·rad)].
        Other arguments: :class:`~tdbs.control.task_law.TaskSpaceLaw`.
    """

    gains = ("surface_gain", "k_s", "adaptation")
    kind = "adaptive"
    state_attributes = ("u", "estimate", "k_damping", "s", "t_prev")

    def __init__(self, model: Robot, *, surface_gain=10.0, k_s=50.0, adaptation=1.0,
                 velocity="measured", jacobian="pinv", jacobian_options=None,
                 posture_gain=0.0, posture_damping=None, q_rest=None, voltage_limit=True,
                 period=DEFAULT_PERIOD, backend="auto"):
        self._setup(model, velocity=velocity, jacobian=jacobian,
                    jacobian_options=jacobian_options, posture_gain=posture_gain,
                    posture_damping=posture_damping, q_rest=q_rest,
                    voltage_limit=voltage_limit, period=period)
        self.surface_gain = positive("surface_gain", surface_gain)
        self.k_s = positive("k_s", k_s)
        self.adaptation = positive("adaptation", adaptation)
        self._pin, self._data = model.model, model.model.createData()
        self.layout = layout(model, ratios=False)
        #: â₀: the estimated model's parameters, in torque units of K̂ u [kg, kg·m, kg·m²,
        #: kg·m², N·m·s/rad, N·m, N·m]
        self.initial_estimate = nominal_parameters(model, self.layout) * float(model.K[0])
        self.gamma = self.adaptation * np.linalg.inv(self._metric())
        self.estimate = self.initial_estimate.copy()
        self.k_damping = np.ones(self.n)
        self.s = np.zeros(self.n)
        self.t_prev = None
        self._zero = np.zeros(self.n)
        self._attach_backend(backend)

    def _values(self) -> dict:
        return {"surface_gain": self.surface_gain, "k_s": self.k_s,
                "adaptation": self.adaptation, "gamma": self.gamma,
                "initial_estimate": self.initial_estimate}

    def _metric(self) -> np.ndarray:
        """W (module docstring): link blocks ‖J(π)‖²_F / ‖J(π̂₀)‖²_F, drive 1/scale²."""
        lay, a0, n = self.layout, self.initial_estimate, self.n
        W = np.zeros((lay.size, lay.size))
        W0 = link_metric()
        for j in range(n):
            block = slice(10 * j, 10 * j + 10)
            W[block, block] = W0 / max(a0[block] @ W0 @ a0[block], 1e-12)
        torque = self.K * np.where(np.isfinite(self.model.u_max), self.model.u_max, 1.0)
        for what in DRIVE:
            for i in range(n):
                k = lay.drive_index(what, i)
                scale = abs(a0[k]) if a0[k] != 0.0 else 0.01 * torque[i]
                W[k, k] = 1.0 / scale**2
        return W

    def regressor(self, q, dq, dq_r, ddq_r) -> np.ndarray:
        """Y(q, q̇, q̇_r, q̈_r) (n × size): Y a = D q̈_r + C(q, q̇) q̇_r + G + I_a q̈_r + B_v q̇_r
        + F_s s(q̇) + c, C by polarisation (module docstring)."""
        model, data, zero, lay, n = self._pin, self._data, self._zero, self.layout, self.n
        Y = np.zeros((n, lay.size))
        links = Y[:, :lay.links_size]
        # R(q, v, a) π = D a + c(v) + G with c(v) = C(q, v) v; C symmetric bilinear, so
        # c(v + w) − c(v − w) = 4 C(v) w, and R is affine in a: three calls give
        # D q̈_r + C(q̇) q̇_r + G = ¼ R(q, q̇ + q̇_r, 4 q̈_r) − ¼ R(q, q̇ − q̇_r, 0) + R(q, 0, 0)
        links += 0.25 * _regressor(model, data, q, dq + dq_r, 4.0 * ddq_r)
        links -= 0.25 * _regressor(model, data, q, dq - dq_r, zero)
        links += _regressor(model, data, q, zero, zero)
        rows = np.arange(n)
        drives = self.model.drives
        if drives.static_friction == "tanh":
            shape = np.tanh(dq / drives.static_friction_velocity)
        elif drives.static_friction == "sign":
            shape = np.sign(dq)
        else:
            shape = self._zero
        start = lay.links_size
        Y[rows, start + rows] = ddq_r
        Y[rows, start + n + rows] = dq_r
        Y[rows, start + 2 * n + rows] = shape
        Y[rows, start + 3 * n + rows] = 1.0
        return Y

    def _reset(self, t, q, dq, u):
        self.u = u.copy()
        self.estimate = self.initial_estimate.copy()
        self.k_damping = self.k_s * np.diag(self.model.inertia(q))
        self.s = np.zeros(self.n)
        self.t_prev = None

    def _drift_along(self, q, dq, w) -> np.ndarray:
        """J̇̂(q, q̇) w [m/s²] (rows of the task)."""
        model, data = self._pin, self._data
        pin.computeJointJacobiansTimeVariation(model, data, q, dq)
        dJ = pin.getFrameJacobianTimeVariation(model, data, self.model.frame_id, _LWA)
        return dJ[self.model.task.rows] @ w

    def _step(self, t, q, dq, x, x_des, dx_des, ddx_des, dx, u_applied):
        J, _, e, de = self._errors(q, dq, x, x_des, dx_des, dx)
        lam = self.surface_gain
        v = dx_des - lam * e
        if self.posture_gain > 0.0:          # a velocity-level posture: k_p (q_rest − q) [rad/s]
            dq_r = self.strategy.with_posture(J, v, self.posture_gain * (self._q_rest - q), t)
        else:
            dq_r = self.strategy(J, v, t)
        ddq_r = self.strategy(J, ddx_des - lam * de - self._drift_along(q, dq, dq_r), t)
        s = dq - dq_r
        Y = self.regressor(q, dq, dq_r, ddq_r)
        u = self._voltage(Y @ self.estimate - self.k_damping * s)
        t_prev = self.t_prev
        dt = self.period if t_prev is None or t <= t_prev else t - t_prev
        estimate = self.estimate - dt * (self.gamma @ (Y.T @ s))
        self.estimate = project_consistent(estimate, self.n, self.layout.links_size)
        self.u, self.s, self.t_prev = u, s, t
        return u
