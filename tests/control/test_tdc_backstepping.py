"""The TDC-backstepping controller: the estimator, the law against its closed-form error dynamics,
shapes for n ≠ 2, saturation bookkeeping and the singular-Jacobian error."""

import numpy as np
import pinocchio as pin
import pytest

from tdbs import SingularJacobian, TDCBackstepping, TimeDelayEstimator, paper_circle
from tdbs.control import make_strategy
from tdbs.model import DCMotor, Drive, Drives, Robot, TaskSpace, Uncertainty, estimate
from tdbs.model.ik import inverse_kinematics
from tdbs.sim import Plant, simulate


def _run_estimator(elbow, elbow_estimated, lam):
    """Drive the true elbow open-loop with slowly varying voltages; return max ‖ĥ − h̃‖."""
    plant = Plant(elbow, lam / 10, saturation=False)
    plant.reset(0.0, np.array([0.3, 1.2]), np.zeros(2))
    est = TimeDelayEstimator(2)
    K_hat = elbow_estimated.K
    u = np.zeros(2)
    est.reset(plant.dq, K_hat * u)
    worst = 0.0
    for k in range(int(round(1.0 / lam))):
        t = k * lam
        q, dq = plant.q, plant.dq
        D_hat = elbow_estimated.inertia(q)
        h_hat = est.estimate(D_hat, est.acceleration(dq, lam))
        if t > 0.05:
            # h̃(t) = K̂ u(t) − D̂ q̈(t) of Eq. (6), with the true q̈ at the held voltage u
            ddq = elbow.forward_dynamics(q, dq, u, t)
            h_tilde = K_hat * u - D_hat @ ddq
            worst = max(worst, float(np.linalg.norm(h_hat - h_tilde)))
        u = np.array([120 + 10 * np.sin(2 * t), 30 * np.cos(3 * t)])
        est.update(dq, K_hat, u)
        plant.step(u, 10)
    return worst


def test_time_delay_estimate_converges_to_h_tilde(elbow, elbow_estimated):
    """Eq. (8): ĥ(t) = Ku(t−λ) − D̂ q̈(t−λ) approaches h̃(t) as λ → 0, at first order in λ."""
    errors = [_run_estimator(elbow, elbow_estimated, lam) for lam in (4e-3, 2e-3, 1e-3)]
    # measured: 0.21, 0.11, 0.054 N·m (h̃ itself is ~130 N·m): first order in λ
    assert errors[0] > errors[1] > errors[2]
    assert errors[0] / errors[2] == pytest.approx(4.0, rel=0.25)
    assert errors[2] < 0.2


def _sliding_run(elbow, jacobian, duration=0.3, e0=(0.004, -0.003), backend="auto"):
    """Law (34) on the true elbow, with an exact estimate, on the paper's circle (0.15 m/s)
    from a start offset by e₀ at the path's velocity: (e, Z) sampled each period."""
    model = estimate(elbow, Uncertainty())          # a copy with the true parameters
    ctrl = TDCBackstepping(model, mu=10, sigma=0.1, rho=5, period=1e-3, jacobian=jacobian,
                           backend=backend)
    path = paper_circle()
    x_des0, dx_des0, _ = path(0.0)
    q0, _ = inverse_kinematics(elbow, x_des0 + np.array(e0), [1.6, -1.6])
    dq0 = np.linalg.solve(elbow.jacobian(q0), dx_des0)     # ė(0) = 0: Z₀ = μ e₀
    plant = Plant(elbow, 1e-4)
    plant.reset(0.0, q0, dq0)
    # the voltage that held h(q0, q̇0, 0) before t = 0 (Eq. 8 then starts from ĥ = h)
    ctrl.reset(0.0, q0, dq0, elbow.h(q0, dq0, 0.0) / elbow.K)
    es, Zs = [], []
    for k in range(int(round(duration / 1e-3)) + 1):
        q, dq = plant.q, plant.dq
        x, dx = elbow.measure(q, dq)
        x_des, dx_des, ddx_des = path(k * 1e-3)
        u = ctrl.step(k * 1e-3, q, dq, x, x_des, dx_des, ddx_des, dx=dx)
        es.append(x - x_des)
        Zs.append(ctrl.Z)
        plant.t = k * 1e-3
        plant.step(u, 10)
    return np.array(es), np.array(Zs)


def _closed_form(t, e0, mu=10.0, k=50.0):
    Z = mu * np.exp(-k * t)[:, None] * e0
    e = (np.exp(-mu * t) + mu * (np.exp(-mu * t) - np.exp(-k * t)) / (k - mu))[:, None] * e0
    return e, Z


@pytest.mark.parametrize("jacobian", ["inverse", "pinv"])
def test_sliding_variable_follows_its_closed_form(elbow, jacobian):
    """With η ≈ 0 (exact estimate, small λ), Eq. (26) inside the boundary layer (‖Z‖ < σ) is
    Ż = −(ρ/σ) Z, and Eq. (22) gives ė + μ e = Z: from rest at e₀ (Z₀ = μ e₀),

        Z(t) = μ e₀ exp(−k t),  e(t) = e₀ exp(−μ t) + μ e₀ (exp(−μ t) − exp(−k t))/(k − μ),

    k = ρ/σ = 50 1/s, μ = 10 1/s, along the paper's circle. Measured: e within 0.55 % of ‖e₀‖,
    Z within 0.98 % of μ‖e₀‖ (the loop is sampled, k λ = 0.05, and η = O(λ)). With ν built
    on the printed Ĵ q̇ instead of dĴ/dt·q̇ (the typo), e is off by 4.3 % and Z by 4.8 %."""
    e0 = np.array([0.004, -0.003])
    es, Zs = _sliding_run(elbow, jacobian, e0=tuple(e0))
    e_exact, Z_exact = _closed_form(np.arange(len(es)) * 1e-3, e0)
    scale = np.linalg.norm(e0)
    assert np.abs(es - e_exact).max() < 0.01 * scale
    assert np.abs(Zs - Z_exact).max() < 0.02 * 10.0 * scale
    assert np.linalg.norm(es[-1]) < 0.2 * scale        # and it did converge


def test_applied_voltage_feeds_the_estimate(elbow_estimated):
    """Ku(t−λ) in Eq. (8) is K̂ times the voltage after saturation, not the raw command."""
    ctrl = TDCBackstepping.law34(elbow_estimated, rho=5)
    q = np.array([0.1, 1.5])
    ctrl.reset(0.0, q, np.zeros(2))
    x = elbow_estimated.task_position(q)
    # a reference velocity of 30 m/s asks ν = μ·30 m/s², far more than 150 V can give
    u = ctrl.step(0.0, q, np.zeros(2), x, x, np.full(2, 30.0), np.zeros(2), dx=np.zeros(2))
    assert np.max(np.abs(u)) == pytest.approx(150.0)
    np.testing.assert_allclose(ctrl.state()["tau_prev"], elbow_estimated.K * u)


def test_inverse_law_at_a_singular_point_raises_tdbs_error(elbow_estimated):
    ctrl = TDCBackstepping.law34(elbow_estimated)
    q = np.array([0.3, np.pi])  # folded arm: det J = l1 l2 sin q2 = 0
    ctrl.reset(0.0, q, np.zeros(2))
    x = elbow_estimated.task_position(q)
    with pytest.raises(SingularJacobian, match="singular"):
        ctrl.step(0.0, q, np.zeros(2), x, x, np.zeros(2), np.zeros(2), dx=np.zeros(2))
    # the transpose law gives a finite command at the same point
    ctrl36 = TDCBackstepping.law36(elbow_estimated)
    ctrl36.reset(0.0, q, np.zeros(2))
    u = ctrl36.step(0.0, q, np.zeros(2), x, x + 0.01, np.zeros(2), np.zeros(2))
    assert np.all(np.isfinite(u)) and np.any(u != 0)


def _ur5_robot():
    import example_robot_data

    model = example_robot_data.load("ur5").model
    motor = DCMotor(r=0.01, Jm=1e-5, R=0.5, Km=0.05, Kb=0.05, Bm=1e-4, u_max=48.0)
    drives = Drives([Drive(model.names[j], motor) for j in range(1, model.njoints)])
    return Robot(model, drives, TaskSpace("tool0", ("x", "y", "z")), name="ur5")


@pytest.mark.parametrize("strategy", ["transpose", "pinv", "dls"])
def test_six_joint_arm_gets_finite_commands_of_the_right_shape(strategy):
    robot = _ur5_robot()
    ctrl = TDCBackstepping(robot, jacobian=strategy, velocity="estimated")
    rng = np.random.default_rng(3)
    q = pin.randomConfiguration(robot.model)
    ctrl.reset(0.0, q, np.zeros(6))
    for k in range(5):
        dq = rng.normal(scale=0.2, size=6)
        x = robot.task_position(q)
        u = ctrl.step(k * 1e-3, q, dq, x, x + 0.01, np.zeros(3), np.zeros(3))
        assert u.shape == (6,) and np.all(np.isfinite(u))
        assert np.all(np.abs(u) <= robot.u_max)


def test_inverse_strategy_refuses_a_non_square_jacobian():
    with pytest.raises(ValueError, match="square"):
        TDCBackstepping(_ur5_robot(), jacobian="inverse")
    with pytest.raises(ValueError, match="unknown Jacobian strategy"):
        make_strategy("adjugate")


def test_controller_never_reads_the_true_plant(elbow, elbow_estimated, monkeypatch):
    """The simulator gives the true plant's X, Ẋ and dynamics; the controller's model terms
    (D̂, Ĵ, dĴ/dt·q̇) must come from the estimated model only."""
    for name in ("inertia", "jacobian", "jacobian_drift", "jacobian_and_drift"):
        def refuse(*args, _name=name, **kwargs):
            raise AssertionError(f"the controller called the true plant's {_name}")
        monkeypatch.setattr(elbow, name, refuse)
    # the simulator's sensors read the true plant through Robot.measure, left open
    traj = paper_circle()
    q0 = np.array([1.62081640, -1.61956566])
    ctrl = TDCBackstepping.law34(elbow_estimated)
    result = simulate(elbow, ctrl, traj, duration=0.2, period=1e-3, q0=q0)
    assert result.status == "ok" and result.t.size == 201
    assert ctrl.model is elbow_estimated


def test_step_api_outside_a_simulator(elbow, elbow_estimated):
    """A real loop: reset from the measured state, then step with measurements each period."""
    ctrl = TDCBackstepping.law36(elbow_estimated, period=1e-3)
    q, dq = np.array([1.6, -1.6]), np.zeros(2)
    ctrl.reset(0.0, q, dq)
    x = elbow.task_position(q)
    u1 = ctrl.step(0.0, q, dq, x, x, np.zeros(2), np.zeros(2))
    u2 = ctrl.step(1e-3, q, dq, x, x, np.zeros(2), np.zeros(2))
    # at rest on target, the first command is zero (ĥ starts at 0); the second compensates
    # what the first period revealed: still nothing moved, so ĥ = K̂ u1 = 0 again
    np.testing.assert_allclose(u1, 0.0, atol=1e-12)
    np.testing.assert_allclose(u2, 0.0, atol=1e-12)
    # after a period in which the arm fell under gravity, the estimate pushes back
    dq_fall = elbow.forward_dynamics(q, dq, u2, 0.0) * 1e-3
    u3 = ctrl.step(2e-3, q, dq_fall, x, x, np.zeros(2), np.zeros(2))
    g = elbow.gravity_torque(q)
    assert np.all(np.sign(u3) == np.sign(g))


def test_robot_refuses_a_pose_task_below_six_joints_and_misordered_drives(elbow):
    from tdbs.errors import RobotModelError

    with pytest.raises(RobotModelError, match="at least 6 joints"):
        Robot(elbow.model, elbow.drives, TaskSpace("tip", kind="pose"))
    swapped = Drives(elbow.drives.drives[::-1])
    with pytest.raises(RobotModelError, match="joint order"):
        Robot(elbow.model, swapped, elbow.task)


def test_the_estimate_uses_the_voltage_the_amplifier_applied():
    """controller.voltage_limit false, plant.saturation true, on the q2 > 0 branch whose
    command passes 150 V (docs/reproduction.md): Eq. (8) must use K̂ u(t − λ) of what the
    amplifier applied (the logged u), not the law's unclipped command."""
    from conftest import CONFIGS

    from tdbs import build, load_config

    config = load_config(CONFIGS / "elbow.yaml", [
        ("simulation.duration", 2.0), ("simulation.initial.q_guess", [0.0, 1.6]),
        ("controller.voltage_limit", False), ("plant.saturation", True)])
    assert (config.law_voltage_limit, config.amplifier_saturation) == (False, True)
    experiment = build(config)
    result = experiment.simulate()
    u, q, dq, h = result.u, result.q, result.dq, result.h_hat
    clipped = np.flatnonzero(np.abs(u[:-1]).max(axis=1) >= 150.0 - 1e-9)
    assert clipped.size > 10                               # the amplifier did clip
    est = experiment.estimated
    for k in clipped[:20] + 1:                             # the periods after a clip
        ddq = (dq[k] - dq[k - 1]) / 1e-3
        expected = est.K * u[k - 1] - est.inertia(q[k]) @ ddq
        np.testing.assert_allclose(h[k], expected, rtol=1e-9, atol=1e-9)


def test_a_step_told_the_applied_voltage_without_dx_on_a_redundant_arm():
    # n = 3 joints, m = 2: the checked step's scratch space differs with and without dx
    from tdbs import TDCBackstepping, Uncertainty, estimate, load_robot

    robot = load_robot("planar3")
    law = TDCBackstepping(estimate(robot, Uncertainty.links(0.9)), jacobian="pinv",
                          velocity="estimated", period=1e-3)
    q, dq = np.array([0.6, -0.9, -0.9]), np.zeros(3)
    x = robot.task_position(q)
    law.reset(0.0, q, dq)
    u = law.step(0.001, q, dq, x, x + 0.01, np.zeros(2), np.zeros(2), None, np.full(3, 2.0))
    assert u.shape == (3,) and np.all(np.isfinite(u)) and np.any(u != 0)
