"""Slotine–Li adaptive control: its regressor against Pinocchio's Christoffel matrix and the
plant's own dynamics, the projection on consistent parameters, its Lyapunov function along a
closed loop, and its estimate on a persistently exciting path."""

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from conftest import CONFIGS

from tdbs import build, load_config
from tdbs.control.adaptive import SlotineLiAdaptive, link_metric, project_consistent
from tdbs.identify.consistency import is_consistent, pseudo_inertia
from tdbs.identify.regressor import nominal_parameters
from tdbs.model.drives import JointFriction
from tdbs.trajectories import JointFourier


@pytest.fixture(scope="module")
def elbow():
    config = load_config(CONFIGS / "elbow.yaml", [("controller", {"type": "adaptive"}),
                                                  ("uncertainty.kinematics", 1.0),
                                                  ("plant.disturbance", 0.0)])
    return build(config)


def _truth(experiment, controller):
    """a of the true plant in the controller's layout, in torque units of K̂ u."""
    return nominal_parameters(experiment.plant, controller.layout) * float(
        experiment.estimated.K[0])


def test_the_regressor_is_the_slotine_li_form_with_the_christoffel_matrix(elbow):
    plant, controller = elbow.plant, elbow.controller
    a = _truth(elbow, controller)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, dq, dq_r, ddq_r = (rng.normal(size=2) for _ in range(4))
        # Pinocchio's Coriolis matrix is the Christoffel one (Ḋ − 2C skew): independent of
        # the polarisation the controller uses
        C = pin.computeCoriolisMatrix(plant.model, plant.data, q, dq)
        d = plant.drives
        expected = (plant.inertia(q) @ ddq_r + C @ dq_r + plant.gravity_torque(q)
                    + d.damping * dq_r + d.Fs * np.tanh(dq / d.static_friction_velocity)
                    + d.Td_constant)
        np.testing.assert_allclose(controller.regressor(q, dq, dq_r, ddq_r) @ a, expected,
                                   rtol=1e-12, atol=1e-10)
        # with q̇_r = q̇, q̈_r = q̈ it is the plant: K u of the forward dynamics
        u = rng.normal(scale=20.0, size=2)
        ddq = plant.forward_dynamics(q, dq, u)
        np.testing.assert_allclose(controller.regressor(q, dq, dq, ddq) @ a, plant.K * u,
                                   rtol=1e-10, atol=1e-9)


def test_the_projection_gives_consistent_parameters_no_farther_than_any_other():
    rng = np.random.default_rng(5)
    W0 = link_metric()
    body = np.array([2.0, 0.2, 0.0, 0.0, 0.05, 0.0, 0.3, 0.0, 0.0, 0.3])
    assert is_consistent(body)
    for _ in range(20):
        bad = body + rng.normal(scale=0.5, size=10)
        a = np.concatenate([bad, [-1.0, 2.0, -3.0, 4.0]])   # one link, then Ia, Bv, Fs, c
        projected = project_consistent(a.copy(), 1, 10)
        assert np.linalg.eigvalsh(pseudo_inertia(projected[:10]))[0] >= -1e-12
        np.testing.assert_array_equal(projected[10:], [0.0, 2.0, 0.0, 4.0])
        # the projection in the metric W₀ (‖J(π)‖²_F): no consistent body is nearer
        dist = (projected[:10] - bad) @ W0 @ (projected[:10] - bad)
        for _ in range(20):
            other = body + rng.normal(scale=0.3, size=10)
            if is_consistent(other):
                assert dist <= (other - bad) @ W0 @ (other - bad) + 1e-12
        if is_consistent(bad):
            np.testing.assert_allclose(projected[:10], bad)


def _without_static_friction(robot):
    d = robot.drives
    return robot.with_model(robot.model, d.replace(
        [dataclasses.replace(x, friction=JointFriction(x.friction.Fd, 0.0)) for x in d.drives]))


#: the Fourier coefficients of the exciting path [rad/s] (q̇ = Σ a cos + b sin), at rest at
#: t = 0 (Σ a = 0 and Σ l b = 0 per joint)
SINE = np.array([[0.6, -0.4, -0.2], [0.8, -0.5, -0.3]])
COSINE = np.array([[0.3, 0.0, -0.1], [-0.4, 0.5, -0.2]])


def _exciting_run(elbow, duration, period=4.0, scale=1 / 3, **gains):
    """The adaptive law on a joint Fourier path (3 harmonics of ``period`` [s], the
    coefficients times ``scale``) with the links estimated at 0.9, static friction left out
    of the plant and the model (its tanh over 0.01 rad/s flips within one period, which no
    zero-order hold cancels); the (q, s, â) of every period."""
    plant, estimated = (_without_static_friction(r) for r in (elbow.plant, elbow.estimated))
    path = JointFourier(elbow.q0, scale * SINE, scale * COSINE, period, robot=plant)
    # the Python step: the log reads s and â after every period, which the compiled loop keeps
    # in C++ to the end (tests/kernel/test_task_laws.py holds the two steps equal)
    controller = SlotineLiAdaptive(estimated, backend="python", **gains)
    log, step = [], controller._step

    def logged(t, q, dq, *args):
        u = step(t, q, dq, *args)
        log.append((q.copy(), controller.s.copy(), controller.estimate.copy()))
        return u

    object.__setattr__(controller, "_step", logged)
    config = elbow.config.model_copy(update={"simulation": elbow.config.simulation.model_copy(
        update={"duration": duration})})
    run = dataclasses.replace(elbow, config=config, plant=plant, estimated=estimated,
                              controller=controller, trajectory=path).simulate()
    assert run.summary["status"] == "ok" and run.summary["saturation_fraction"] == 0.0
    assert len(log) >= round(duration / controller.period)     # every period logged
    truth = nominal_parameters(plant, controller.layout) * float(estimated.K[0])
    return controller, path, truth, log


@pytest.mark.slow
def test_the_lyapunov_function_never_increases_beyond_the_discretisation(elbow):
    # V = ½ sᵀ D s + ½ ãᵀ Γ⁻¹ ã with the true D and a (here K̂ = K): V̇ = −sᵀ(K_D + B_v)s ≤ 0
    # in continuous time, the projection only shortens ã. At 1 kHz with a zero-order hold,
    # measured over 3 s: V falls by 26 %, rises in 3.3 % of the periods by at most 1.2e-7 V₀,
    # those rises 0.002 % of the fall (discretisation: with γ = 30, k_s = 10 the discrete loop
    # is no longer dissipative and V grows 50-fold in 20 s)
    controller, _, truth, log = _exciting_run(elbow, 3.0, adaptation=3.0)
    G = np.linalg.inv(controller.gamma)
    V = np.array([0.5 * s @ elbow.plant.inertia(q) @ s + 0.5 * (a - truth) @ G @ (a - truth)
                  for q, s, a in log])
    rises = np.diff(V)[np.diff(V) > 0]
    assert V[-1] < 0.95 * V[0]
    assert rises.max(initial=0.0) <= 1e-6 * V[0]
    assert rises.sum() <= 1e-3 * (V[0] - V[-1])


@pytest.fixture(scope="module")
def excited(elbow):
    """6 s on a faster exciting path (period 1 s, velocities a fifth of SINE, COSINE: the
    accelerations, hence the inertias, excited against the back-EMF damping), γ = 3: the
    estimate's relative error in the torques it predicts along the path, ‖W(â − a)‖/‖W a‖
    (W: the path's regressor, 400 samples of a period, the measure of an identification's
    fit), at the start and at the end."""
    controller, path, truth, log = _exciting_run(elbow, 6.0, period=1.0, scale=0.2,
                                                 adaptation=3.0)
    q, dq, ddq = path.joint_samples(np.linspace(0.0, path.period, 400))
    W = np.vstack([controller.regressor(qk, dqk, dqk, ddqk)
                   for qk, dqk, ddqk in zip(q, dq, ddq, strict=True)])
    error = lambda a: np.linalg.norm(W @ (a - truth)) / np.linalg.norm(W @ truth)  # noqa: E731
    return error(controller.initial_estimate), error(log[-1][2])


@pytest.mark.slow
def test_the_estimate_converges_to_the_identifications_truth_within_5_percent(excited):
    # measured: 16.2 % at the start (the links at 0.9), 5.0 % after 1 s, 2.0 % after 4 s,
    # 2.3-2.4 % at 8-12 s. On the slow path of the Lyapunov test (period 4 s) it stalls at
    # 5.3-5.5 % whatever γ (3, 10, 30): there the back-EMF damping dominates the torque and
    # the inertias are barely excited (docs/comparison.md)
    start, end = excited
    assert start > 0.1
    assert end < 0.05
