r"""Desired task-space paths X_d(t), with Ẋ_d(t) and Ẍ_d(t) in closed form.

Every trajectory is called as ``traj(t)`` and returns ``(X_d, dX_d, ddX_d)`` in m, m/s, m/s²,
each of shape ``(m,)`` (pose paths: X_d of size 7), fresh arrays on each call.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["Trajectory", "Circle", "Line", "MinimumJerk", "Pose", "JointFourier",
           "paper_circle", "singular_circle"]


class Trajectory:
    """Base class: a desired task-space path of dimension ``m``."""

    m: int

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def sample(self, t: np.ndarray) -> np.ndarray:
        """X_d at the times ``t`` [s], shape (len(t), m)."""
        return np.array([self(float(s))[0] for s in np.atleast_1d(t)])


class Circle(Trajectory):
    r"""X_d(t) = c + ρ (cos(ωt + φ) a₁ + sin(ωt + φ) a₂).

    Args:
        center: c [m], shape (m,).
        radius: ρ [m].
        omega: angular rate ω [rad/s]; negative runs clockwise in the (a₁, a₂) plane.
        phase: φ [rad], the angle at t = 0.
        axes: the plane's unit vectors (a₁, a₂), shape (2, m), orthogonal; default the first
            two axes.

    Raises:
        ValueError: axes of another shape, not of unit length or not orthogonal (within
            1e-9): the radius and the speed would silently not be those asked for.

    The paper's Table 2, ``X_d = 0.95 + 0.05 sin 3t``, ``Y_d = 0.95 + 0.05 cos 3t``, is
    ``Circle((0.95, 0.95), 0.05, omega=-3, phase=π/2)``.
    """

    def __init__(self, center, radius: float, omega: float, phase: float = 0.0, axes=None):
        self.center = np.asarray(center, dtype=float)
        self.m = self.center.size
        self.radius = float(radius)
        self.omega = float(omega)
        self.phase = float(phase)
        self.axes = _plane(axes, self.m)
        # (cos, sin, 1) · W = (X_d, Ẋ_d, Ẍ_d) side by side: one product per call
        a1, a2 = self.axes
        r, w, zero = self.radius, self.omega, np.zeros(self.m)
        self._W = np.array([np.concatenate([r * a1, r * w * a2, -r * w * w * a1]),
                            np.concatenate([r * a2, -r * w * a1, -r * w * w * a2]),
                            np.concatenate([self.center, zero, zero])])

    def __call__(self, t):
        a = self.omega * t + self.phase
        out = np.array((math.cos(a), math.sin(a), 1.0)).dot(self._W)
        m = self.m
        return out[:m], out[m:2 * m], out[2 * m:]


def _plane(axes, m: int) -> np.ndarray:
    """The circle's (a₁, a₂), checked: shape (2, m), unit, orthogonal."""
    if axes is None:
        if m < 2:
            raise ValueError(f"a circle needs a task of at least 2 axes, this one has {m}")
        return np.eye(m)[:2]
    a = np.asarray(axes, dtype=float)
    if a.shape != (2, m):
        raise ValueError(f"needs two vectors of {m} values (the circle's plane), got shape "
                         f"{a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("the plane's vectors must be finite")
    norms = np.linalg.norm(a, axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-9):
        unit = [[round(float(v), 6) for v in row / n] if n > 0 else None
                for row, n in zip(a, norms, strict=True)]
        raise ValueError(f"the plane's vectors must have length 1, got {np.round(norms, 6)}"
                         + (f"; as unit vectors: {unit}" if all(n > 0 for n in norms) else ""))
    if abs(float(a[0] @ a[1])) > 1e-9:
        raise ValueError(f"the plane's two vectors must be orthogonal, their dot product is "
                         f"{float(a[0] @ a[1]):.6g}")
    return a


class Line(Trajectory):
    """A straight line at constant velocity: X_d(t) = start + velocity·t [m]."""

    def __init__(self, start, velocity):
        self.start = np.asarray(start, dtype=float)
        self.velocity = np.asarray(velocity, dtype=float)
        self.m = self.start.size
        if self.velocity.shape != self.start.shape:
            raise ValueError("start and velocity must have the same length")

    def __call__(self, t):
        return self.start + self.velocity * t, self.velocity.copy(), np.zeros(self.m)


class MinimumJerk(Trajectory):
    r"""A point-to-point move of minimum jerk from ``start`` to ``goal`` [m] in ``duration`` [s].

    s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ with τ = (t − t₀)/T, at rest before t₀ and after t₀ + T
    (Flash & Hogan, 1985).
    """

    def __init__(self, start, goal, duration: float, t0: float = 0.0):
        self.start = np.asarray(start, dtype=float)
        self.goal = np.asarray(goal, dtype=float)
        self.m = self.start.size
        self.duration = float(duration)
        self.t0 = float(t0)
        if self.duration <= 0:
            raise ValueError("duration must be > 0")

    def profile(self, t: float) -> tuple[float, float, float]:
        """The timing law (s, ṡ [1/s], s̈ [1/s²]) at t [s], as floats."""
        T = self.duration
        tau = min(max((t - self.t0) / T, 0.0), 1.0)
        s = tau**3 * (10 - 15 * tau + 6 * tau**2)
        ds = 30 * tau**2 * (1 - tau) ** 2 / T
        dds = 60 * tau * (1 - tau) * (1 - 2 * tau) / T**2
        return s, ds, dds

    def __call__(self, t):
        s, ds, dds = self.profile(t)
        d = self.goal - self.start
        return self.start + s * d, ds * d, dds * d


class Pose(Trajectory):
    r"""A 6-D pose path: a 3-D position trajectory plus a fixed or slerped orientation.

    X_d = (p_d [m], quaternion x, y, z, w); Ẋ_d = (ṗ_d, ω_d), Ẍ_d = (p̈_d, α_d) with the
    angular velocity and acceleration in the world frame [rad/s, rad/s²].

    The orientation goes from R₀ to R₁ along the geodesic R(t) = R₀ Exp(s(t) w),
    w = log₃(R₀ᵀ R₁), with minimum-jerk timing s(t) over ``duration`` from ``t0``; then
    ω = ṡ R₀ w and α = s̈ R₀ w (since Exp(s w) w = w). With no goal it stays at R₀.

    Args:
        position: a trajectory of dimension 3.
        start: R₀ as roll, pitch, yaw [rad] (Pinocchio's rpy convention) or a 3×3 matrix.
        goal: R₁ likewise, or None.
        duration, t0: timing of the slerp [s].
    """

    def __init__(self, position: Trajectory, start, goal=None, duration: float = 1.0,
                 t0: float = 0.0):
        import pinocchio as pin

        if position.m != 3:
            raise ValueError("a pose trajectory needs a 3-D position trajectory")
        self.position = position
        self.m = 6
        as_matrix = lambda r: (np.asarray(r, float) if np.shape(r) == (3, 3)  # noqa: E731
                               else pin.rpy.rpyToMatrix(*np.asarray(r, float)))
        self.R0 = as_matrix(start)
        self.axis_world = np.zeros(3)
        self.w = np.zeros(3)
        self.timing = None
        if goal is not None:
            self.w = pin.log3(self.R0.T @ as_matrix(goal))
            self.axis_world = self.R0 @ self.w
            self.timing = MinimumJerk([0.0], [1.0], duration, t0)
        self._exp3 = pin.exp3
        self._quat = pin.Quaternion
        # the orientation before and after the slerp (s = 0 and s = 1), computed once
        self._quat_at = {0.0: self._orientation(0.0), 1.0: self._orientation(1.0)}

    def _orientation(self, s: float) -> np.ndarray:
        """Quaternion (x, y, z, w) of R₀ Exp(s w)."""
        return self._quat(self.R0 @ self._exp3(s * self.w)).coeffs().copy()

    def __call__(self, t):
        p, dp, ddp = self.position(t)
        if self.timing is None:
            s, ds, dds = 0.0, 0.0, 0.0
        else:
            s, ds, dds = self.timing.profile(t)
        quat = self._quat_at.get(s)
        if quat is None:
            quat = self._orientation(s)
        x, dx, ddx = np.empty(7), np.empty(6), np.empty(6)
        x[:3], x[3:], dx[:3], ddx[:3] = p, quat, dp, ddp
        np.multiply(self.axis_world, ds, dx[3:])
        np.multiply(self.axis_world, dds, ddx[3:])
        return x, dx, ddx


class JointFourier(Trajectory):
    r"""A joint-space periodic path, a finite Fourier series per joint (Swevers, Ganseman,
    Tukel, De Schutter, Van Brussel, IEEE T-RA 13(5), 1997), for identification:

    .. math::  \dot q_i(t) = \sum_{l=1}^{L} a_{il} \cos(l\omega t) + b_{il} \sin(l\omega t),
               \qquad q_i(t) = c_i + \sum_{l=1}^{L} \frac{a_{il}}{l\omega}\sin(l\omega t)
               - \frac{b_{il}}{l\omega}\cos(l\omega t)

    with ω = 2π / period and c chosen so that q(0) = ``start``.

    Args:
        start: q(0) [rad], shape (n,).
        sine, cosine: a and b [rad/s], shape (n, L) (``sine`` multiplies the sines of q).
        period: the base period 2π/ω [s].
        robot: the kinematics that give the task path X_d = X(q_d) that the simulator logs
            and measures the error on (the arm's nominal model); the joint path itself is
            :meth:`joint`.
    """

    def __init__(self, start, sine, cosine, period: float, robot=None):
        self.start = np.asarray(start, dtype=float)
        self.a = np.atleast_2d(np.asarray(sine, dtype=float))
        self.b = np.atleast_2d(np.asarray(cosine, dtype=float))
        n = self.start.size
        if self.a.shape != self.b.shape or self.a.shape[0] != n:
            raise ValueError(f"sine and cosine need {n} rows (one per joint) of the same "
                             f"length, got shapes {self.a.shape} and {self.b.shape}")
        if not period > 0:
            raise ValueError(f"period must be > 0 s, got {period}")
        self.period = float(period)
        self.omega = 2 * np.pi / self.period
        self.lw = self.omega * np.arange(1, self.a.shape[1] + 1)          # l ω [rad/s]
        self.offset = self.start + (self.b / self.lw).sum(axis=1)
        self.robot = robot
        self.m = robot.m if robot is not None else n

    def joint(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d [rad], q̇_d [rad/s], q̈_d [rad/s²]) at t [s]."""
        c, s = np.cos(self.lw * t), np.sin(self.lw * t)
        q = self.offset + ((self.a * s - self.b * c) / self.lw).sum(axis=1)
        dq = (self.a * c + self.b * s).sum(axis=1)
        ddq = ((-self.a * s + self.b * c) * self.lw).sum(axis=1)
        return q, dq, ddq

    def joint_samples(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`joint` at each of ``times`` [s] at once: three arrays of shape (N, n)."""
        phase = np.multiply.outer(np.asarray(times, dtype=float), self.lw)     # (N, L)
        c, s = np.cos(phase), np.sin(phase)
        q = self.offset + (s @ (self.a / self.lw).T - c @ (self.b / self.lw).T)
        dq = c @ self.a.T + s @ self.b.T
        ddq = (c @ (self.b * self.lw).T) - (s @ (self.a * self.lw).T)
        return q, dq, ddq

    def __call__(self, t):
        q, dq, ddq = self.joint(t)
        if self.robot is None:
            return q, dq, ddq
        J, drift = self.robot.jacobian_and_drift(q, dq)
        return self.robot.task_position(q), J @ dq, J @ ddq + drift


def paper_circle() -> Circle:
    """Table 2: centre (0.95, 0.95) m, radius 0.05 m, 3 rad/s clockwise, X_d(0) = (0.95, 1.0)."""
    return Circle((0.95, 0.95), 0.05, omega=-3.0, phase=np.pi / 2)


def singular_circle(lap_time: float = 10.0) -> Circle:
    """Figure 8: radius 0.5 m centred at (0.5, 0), through the elbow's singular point (0, 0).

    The paper gives neither speed nor start; tdbs starts at (1, 0) and runs counter-clockwise,
    one lap in ``lap_time`` [s], so it passes (0, 0) at ``lap_time / 2``.
    """
    return Circle((0.5, 0.0), 0.5, omega=2 * np.pi / lap_time, phase=0.0)
