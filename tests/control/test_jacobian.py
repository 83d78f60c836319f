"""The fast paths against independent computations (docs/performance.md).

The LAPACK-direct Jacobian strategies against numpy.linalg's inverses, the fused model calls
against Pinocchio's single ones, the quaternion pose error against rotation matrices, the
fused RK4 layout against the textbook RK4 scheme on Robot.forward_dynamics (tests/sim/test_plant.py
checks the physics against scipy's solve_ivp), the trajectories against their formulas, and a
one-period hand calculation of the law. The law itself exists once (tdbs/control/
tdc_backstepping.py); tests/control/test_tdc_backstepping.py checks it against the closed
forms of its own error dynamics.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from tdbs import SingularJacobian, TDCBackstepping
from tdbs.control import make_strategy
from tdbs.sim import Plant, simulate
from tdbs.trajectories import Circle, MinimumJerk, Pose


# --- plain references -------------------------------------------------------------------------
def plain_pose_error(x, x_des):
    """(p − p_d, log₃(R R_dᵀ)) with rotation matrices, as written in the TaskSpace docstring."""
    R = pin.Quaternion(x[6], x[3], x[4], x[5]).toRotationMatrix()
    R_des = pin.Quaternion(x_des[6], x_des[3], x_des[4], x_des[5]).toRotationMatrix()
    return np.concatenate([x[:3] - x_des[:3], pin.log3(R @ R_des.T)])


def plain_map(J, strategy, damping=0.05, w0=None, rcond=1e-6):
    """𝒥(Ĵ) as an explicit matrix, and the right inverse J# of the posture projector."""
    if strategy == "inverse":
        return np.linalg.inv(J), None
    if strategy == "transpose":
        return J.T, np.linalg.pinv(J)
    if strategy == "pinv":
        P = np.linalg.pinv(J, rcond=rcond)
        return P, P
    JJt = J @ J.T
    lam2 = damping**2
    if w0 is not None:
        w = np.sqrt(max(np.linalg.det(JJt), 0.0))
        lam2 = 0.0 if w >= w0 else damping**2 * (1 - (w / w0) ** 2)
    M = J.T @ np.linalg.inv(JJt + lam2 * np.eye(J.shape[0]))
    return M, M


def plain_rk4(robot, q, dq, u, t, h, steps=1):
    """The classical RK4 of Robot.forward_dynamics with u held (the plant as first written)."""
    f = robot.forward_dynamics
    for _ in range(steps):
        a1 = f(q, dq, u, t)
        q2, dq2 = q + 0.5 * h * dq, dq + 0.5 * h * a1
        a2 = f(q2, dq2, u, t + 0.5 * h)
        q3, dq3 = q + 0.5 * h * dq2, dq + 0.5 * h * a2
        a3 = f(q3, dq3, u, t + 0.5 * h)
        q4, dq4 = q + h * dq3, dq + h * a3
        a4 = f(q4, dq4, u, t + h)
        q = q + (h / 6.0) * (dq + 2.0 * dq2 + 2.0 * dq3 + dq4)
        dq = dq + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        t = t + h
    return q, dq


def test_diagonal_inertia_and_no_voltage_limit_equal_the_plain_law(elbow, elbow_estimated):
    """inertia='diagonal' uses diag D̂(q₀) as a constant; voltage_limit=False does not clip."""
    q0 = np.array([1.6, -1.6])
    ctrl = TDCBackstepping(elbow_estimated, jacobian="inverse", inertia="diagonal",
                           voltage_limit=False)
    ctrl.reset(0.0, q0, np.zeros(2))
    D_diag = np.diag(np.diag(elbow_estimated.inertia(q0)))
    x = elbow_estimated.task_position(q0)
    dq, dq_prev, Ku_prev = np.array([0.3, -0.2]), np.zeros(2), np.zeros(2)
    u = ctrl.step(0.0, q0, dq, x, x + 0.5, np.full(2, 20.0), np.zeros(2), dx=np.zeros(2))
    # by hand: Z = ė + μ e, ν = γ − μ ė − J̇q̇, u = (D ν' + K u_prev − D q̈_prev)/K
    e, de = -np.full(2, 0.5), -np.full(2, 20.0)
    Z = de + 10 * e
    nu = -5 * Z / np.linalg.norm(Z) - 10 * de - elbow_estimated.jacobian_drift(q0, dq)
    ddq = np.linalg.solve(elbow_estimated.jacobian(q0), nu)
    expected = (D_diag @ ddq + Ku_prev - D_diag @ ((dq - dq_prev) / 1e-3)) / elbow_estimated.K
    np.testing.assert_allclose(u, expected, rtol=1e-12)
    assert np.max(np.abs(u)) > 150.0  # not clipped


def test_published_values_are_fresh_arrays(elbow, elbow_estimated):
    """u, Z and ĥ of one period keep their values after the next (callers may keep them)."""
    ctrl = TDCBackstepping.law34(elbow_estimated)
    q = np.array([1.6, -1.6])
    ctrl.reset(0.0, q, np.zeros(2))
    x = elbow.task_position(q)
    u1 = ctrl.step(0.0, q, np.zeros(2), x, x + 0.01, np.zeros(2), np.zeros(2), dx=np.zeros(2))
    Z1, h1 = ctrl.Z, ctrl.h_hat
    kept = u1.copy(), Z1.copy(), h1.copy()
    ctrl.step(1e-3, q, np.full(2, 0.1), x, x - 0.02, np.ones(2), np.ones(2), dx=np.ones(2))
    for before, now in zip(kept, (u1, Z1, h1), strict=True):
        np.testing.assert_array_equal(before, now)
    assert ctrl.u is not u1 and ctrl.Z is not Z1


# --- strategies against numpy.linalg ----------------------------------------------------------
def _random_jacobians(rng, count=40):
    shapes = [(2, 2), (3, 3), (6, 6), (2, 3), (3, 7), (6, 7)]
    for i in range(count):
        m, n = shapes[i % len(shapes)]
        yield rng.normal(size=(m, n)) * rng.uniform(0.1, 3.0)


@pytest.mark.parametrize("name", ["transpose", "pinv", "dls"])
def test_strategies_and_their_posture_form_equal_numpy(name):
    rng = np.random.default_rng(11)
    strategy = make_strategy(name)
    for J in _random_jacobians(rng):
        m, n = J.shape
        nu, p = rng.normal(size=m), rng.normal(size=n)
        M, J_sharp = plain_map(J, name)
        np.testing.assert_allclose(strategy(J, nu), M @ nu, rtol=1e-11, atol=1e-12)
        if J_sharp is not None:
            np.testing.assert_allclose(strategy.generalized_inverse(J), J_sharp, rtol=1e-10,
                                       atol=1e-12)
            expected = M @ nu + (np.eye(n) - J_sharp @ J) @ p
            np.testing.assert_allclose(strategy.with_posture(J, nu, p), expected, rtol=1e-10,
                                       atol=1e-11)


def test_pinv_drops_the_same_singular_values_as_numpy():
    rng = np.random.default_rng(5)
    strategy = make_strategy("pinv", rcond=1e-6)
    for m, n in [(3, 7), (6, 6), (2, 3)]:
        U, _ = np.linalg.qr(rng.normal(size=(m, m)))
        V, _ = np.linalg.qr(rng.normal(size=(n, n)))
        s = np.geomspace(1.0, 1e-9, m)          # the smallest ones below the cut-off
        J = U @ np.diag(s) @ V[:m]
        nu = rng.normal(size=m)
        np.testing.assert_allclose(strategy(J, nu), np.linalg.pinv(J, rcond=1e-6) @ nu,
                                   rtol=1e-9, atol=1e-9)


def test_manipulability_damping_equals_the_plain_formula():
    rng = np.random.default_rng(2)
    strategy = make_strategy("dls", damping=0.1, manipulability_threshold=0.3)
    damped = 0
    for J in _random_jacobians(rng, 60):
        if J.shape[0] > J.shape[1]:
            continue
        J = J * rng.uniform(0.05, 1.0)
        nu = rng.normal(size=J.shape[0])
        M, _ = plain_map(J, "dls", damping=0.1, w0=0.3)
        np.testing.assert_allclose(strategy(J, nu), M @ nu, rtol=1e-9, atol=1e-12)
        damped += np.sqrt(max(np.linalg.det(J @ J.T), 0)) < 0.3
    assert damped > 5  # both branches were exercised


def test_inverse_strategy_singularity_measure_is_the_reciprocal_condition_number():
    """Exact 1/(‖J‖₁‖J⁻¹‖₁) for n ≤ 3, LAPACK's estimate (never below it, within 3×) above."""
    rng = np.random.default_rng(9)
    strategy = make_strategy("inverse")
    for n in (2, 3, 6):
        for _ in range(30):
            J = rng.normal(size=(n, n)) @ np.diag(np.geomspace(1, rng.uniform(1e-5, 1), n))
            exact = 1.0 / np.linalg.cond(J, 1)
            measured = strategy.reciprocal_condition(J)
            if n <= 3:
                assert measured == pytest.approx(exact, rel=1e-9)
            else:
                assert exact * (1 - 1e-12) <= measured <= 3 * exact
    # exactly singular, and below the threshold, raise; the solution is Ĵ⁻¹ ν otherwise
    with pytest.raises(SingularJacobian):
        strategy(np.array([[1.0, 2.0], [2.0, 4.0]]), np.ones(2))
    with pytest.raises(SingularJacobian):
        strategy(np.diag([1.0, 1e-4, 1.0]), np.ones(3))
    J = rng.normal(size=(6, 6))
    np.testing.assert_allclose(strategy(J, np.arange(6.0)), np.linalg.solve(J, np.arange(6.0)),
                               rtol=1e-10)


# --- the model's fused calls ------------------------------------------------------------------
@pytest.mark.parametrize("folder", ["elbow", "planar3", "ur5", "panda", "panda_pose"])
def test_fused_model_calls_equal_the_single_ones(folder):
    from conftest import REPO

    from tdbs.model import load_robot

    robot = load_robot(REPO / "robots" / folder)
    rng = np.random.default_rng(4)
    for _ in range(10):
        q = pin.randomConfiguration(robot.model)
        dq = rng.normal(size=robot.n)
        J, drift = robot.jacobian_and_drift(q, dq)
        np.testing.assert_allclose(J, robot.jacobian(q), atol=1e-14)
        np.testing.assert_allclose(drift, robot.jacobian_drift(q, dq), atol=1e-14)
        out = np.empty(robot.m)
        assert robot.jacobian_and_drift(q, dq, out)[1] is out
        x, dx = robot.measure(q, dq)
        np.testing.assert_allclose(x, robot.task_position(q), atol=1e-15)
        np.testing.assert_allclose(dx, robot.task_velocity(q, dq), atol=1e-13)
        if robot.task.kind == "pose":
            x_des = robot.task_position(pin.randomConfiguration(robot.model))
            np.testing.assert_allclose(robot.task_error(x, x_des), plain_pose_error(x, x_des),
                                       atol=1e-12)


def test_pose_error_on_quaternions_matches_the_matrices_near_pi_and_for_either_sign():
    from tdbs.model import TaskSpace

    task = TaskSpace("tool0", kind="pose")
    rng = np.random.default_rng(8)
    for angle in (1e-9, 1e-4, 0.5, 2.0, np.pi - 1e-6, np.pi - 1e-3):
        for _ in range(10):
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            R_des = pin.exp3(rng.normal(size=3))
            R = pin.exp3(angle * axis) @ R_des
            x = np.concatenate([rng.normal(size=3), pin.Quaternion(R).coeffs()])
            x_des = np.concatenate([rng.normal(size=3), pin.Quaternion(R_des).coeffs()])
            for sign in (1.0, -1.0):
                flipped = x.copy()
                flipped[3:] *= sign
                e = task.error(flipped, x_des)
                np.testing.assert_allclose(e, plain_pose_error(x, x_des), atol=1e-9)
                assert np.linalg.norm(e[3:]) == pytest.approx(angle, abs=1e-9)


# --- the plant --------------------------------------------------------------------------------
@pytest.mark.parametrize("folder", ["elbow", "planar3", "panda"])
@pytest.mark.parametrize("friction", ["tanh", "sign", "constant"])
def test_fused_rk4_equals_the_plain_rk4(folder, friction):
    """Friction models, the elbow's sin(t) disturbance and substeps, against the plain RK4."""
    from conftest import REPO

    from tdbs.model import Robot, load_robot

    robot = load_robot(REPO / "robots" / folder)
    drives = robot.drives
    robot = Robot(robot.model, type(drives)(drives.drives, friction,
                                            drives.static_friction_velocity), robot.task)
    rng = np.random.default_rng(1)
    h, substeps = 5e-4, 2
    plant = Plant(robot, h, saturation=False)
    q, dq = pin.neutral(robot.model) + 0.2, np.zeros(robot.n)
    plant.reset(0.0, q, dq)
    for k in range(200):
        u = rng.normal(size=robot.n) * robot.u_max * 0.2
        t = k * h * substeps
        plant.t = t
        plant.step(u, substeps)
        q, dq = plain_rk4(robot, q, dq, u, t, h, substeps)
        np.testing.assert_allclose(plant.q, q, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(plant.dq, dq, rtol=1e-10, atol=1e-10)
    assert plant.t == pytest.approx(200 * h * substeps)


def test_plant_state_reads_as_snapshots(elbow):
    plant = Plant(elbow, 1e-3)
    plant.reset(0.0, [0.3, 1.2], [0.0, 0.0])
    q, dq, live = plant.q, plant.dq, plant.state
    before = q.copy(), dq.copy(), live.copy()
    plant.step(np.array([100.0, 20.0]), 5)
    np.testing.assert_array_equal(q, before[0])
    np.testing.assert_array_equal(dq, before[1])
    assert not np.array_equal(live, before[2])          # the live view moved on
    np.testing.assert_array_equal(live, np.concatenate([plant.dq, plant.q]))
    plant.q = [0.0, 0.0]
    np.testing.assert_array_equal(plant.q, [0.0, 0.0])
    np.testing.assert_array_equal(plant.apply(np.array([200.0, -10.0])), [150.0, -10.0])


# --- trajectories -----------------------------------------------------------------------------
def test_circle_equals_its_formula():
    rng = np.random.default_rng(3)
    for m in (2, 3):
        axes = np.linalg.qr(rng.normal(size=(m, m)))[0][:2]
        c = Circle(rng.normal(size=m), 0.2, -2.5, 0.7, axes)
        for t in rng.uniform(0, 20, 20):
            a = -2.5 * t + 0.7
            x = c.center + 0.2 * (np.cos(a) * axes[0] + np.sin(a) * axes[1])
            dx = 0.2 * -2.5 * (-np.sin(a) * axes[0] + np.cos(a) * axes[1])
            ddx = -0.2 * 6.25 * (np.cos(a) * axes[0] + np.sin(a) * axes[1])
            for got, want in zip(c(t), (x, dx, ddx), strict=True):
                np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-15)
        first = c(0.3)
        kept = [a.copy() for a in first]
        c(1.3)
        for a, b in zip(first, kept, strict=True):
            np.testing.assert_array_equal(a, b)     # fresh arrays each call


def test_pose_trajectory_equals_its_formula():
    R0 = pin.rpy.rpyToMatrix(3.1, 0.1, -1.2)
    R1 = pin.rpy.rpyToMatrix(2.8, 0.3, -0.9)
    path = Pose(Circle([0.4, 0.0, 0.4], 0.1, 1.0), R0, R1, duration=2.0, t0=1.0)
    timing = MinimumJerk([0.0], [1.0], 2.0, 1.0)
    w = pin.log3(R0.T @ R1)
    for t in (0.0, 0.5, 1.0, 1.7, 2.9, 3.0, 5.0):
        s, ds, dds = (float(v[0]) for v in timing(t))
        p, dp, ddp = path.position(t)
        quat = pin.Quaternion(R0 @ pin.exp3(s * w)).coeffs()
        x, dx, ddx = path(t)
        np.testing.assert_array_equal(x, np.concatenate([p, quat]))
        np.testing.assert_allclose(dx, np.concatenate([dp, ds * (R0 @ w)]), atol=1e-15)
        np.testing.assert_allclose(ddx, np.concatenate([ddp, dds * (R0 @ w)]), atol=1e-15)


# --- the closed loop --------------------------------------------------------------------------
def test_simulate_hands_the_controller_snapshots_and_never_the_true_model(elbow, elbow_estimated,
                                                                         monkeypatch):
    """q, q̇ given to step keep their values; the controller's model calls (Ĵ, dĴ·q̇, D̂,
    fused or not) go to the estimated model only."""
    for name in ("inertia", "jacobian", "jacobian_drift", "jacobian_and_drift", "h"):
        def refuse(*args, _name=name, **kwargs):
            raise AssertionError(f"the controller called the true plant's {_name}")
        monkeypatch.setattr(elbow, name, refuse)

    class Keeping(TDCBackstepping):
        seen = []

        def _step(self, t, q, dq, *args):
            self.seen.append((q, q.copy(), dq, dq.copy()))
            return super()._step(t, q, dq, *args)

    ctrl = Keeping.law34(elbow_estimated)
    traj = Circle((0.95, 0.95), 0.05, omega=-3.0, phase=np.pi / 2)
    result = simulate(elbow, ctrl, traj, duration=0.2, period=1e-3,
                      q0=np.array([1.62081640, -1.61956566]))
    assert result.status == "ok" and result.t.size == 201
    for q, q_then, dq, dq_then in Keeping.seen:
        np.testing.assert_array_equal(q, q_then)
        np.testing.assert_array_equal(dq, dq_then)
    np.testing.assert_array_equal(result.q[-1], Keeping.seen[-1][1])
