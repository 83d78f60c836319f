r"""Task Jacobian J = ∂X/∂q and drift J̇q̇ against central finite differences (Eqs. 12–13).

On the elbow (robots/elbow) and on example-robot-data's UR5 and Panda (7 arm joints, the two
finger joints locked), built here with simple DC-motor drives.

Tolerances. A central difference with step ``H`` has truncation error H²/6·|f'''| and rounding
error about eps·|f|/H (eps = 2.2e-16). With H = 1e-5 and |f| of order 1 m (or m/s²), both are
of order 1e-11 to 1e-10 for J; the measured maximum over the sampled states (all three robots)
is 3.4e-11 m/rad for J and 1.1e-9 m/s² for J̇q̇ (whose f''' carries q̇⁴: 6–7 joints at up to
1.5 rad/s). The bounds below are about 30× (J) and 90× (J̇q̇) those figures, far below the size
of what is compared (|J| entries reach 0.2 to 1.9 m/rad and |J̇q̇| 2.9 to 5.1 m/s² in these
samples, checked too, so a wrong sign or a missing term fails).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from tdbs.model import DCMotor, Drive, Drives, Robot, TaskSpace, load_robot

REPO = Path(__file__).resolve().parents[2]

H = 1e-5  # finite-difference step [rad] (position) or [s] along q + t·q̇
N_STATES = 25
J_TOL = 1e-9  # [m/rad]
DRIFT_TOL = 1e-7  # [m/s²]
DQ_MAX = 1.5  # [rad/s]

MOTOR = DCMotor(r=0.01, Jm=1e-4, R=1.0, Km=0.01, Kb=0.01, Bm=0.01, u_max=150.0)


def _with_drives(model: pin.Model, frame: str, name: str) -> Robot:
    names = [model.names[j] for j in range(1, model.njoints)]
    drives = Drives([Drive(joint=n, motor=MOTOR) for n in names])
    return Robot(model, drives, TaskSpace(frame=frame, axes=("x", "y", "z")), name=name)


def _ur5() -> Robot:
    import example_robot_data

    return _with_drives(example_robot_data.load("ur5").model, "tool0", "ur5")


def _panda() -> Robot:
    import example_robot_data

    full = example_robot_data.load("panda").model
    fingers = [full.getJointId(n) for n in ("panda_finger_joint1", "panda_finger_joint2")]
    model = pin.buildReducedModel(full, fingers, pin.neutral(full))
    return _with_drives(model, "panda_hand_tcp", "panda")


BUILDERS = {"elbow": lambda: load_robot(REPO / "robots" / "elbow"), "ur5": _ur5,
            "panda": _panda}


@pytest.fixture(scope="module", params=sorted(BUILDERS))
def robot(request):
    return BUILDERS[request.param]()


def _states(robot: Robot, seed: int):
    """Seeded (q, q̇) with q inside the joint limits (clipped to ±π where they are wider)."""
    rng = np.random.default_rng(seed)
    lower = np.maximum(robot.lower_limits, -np.pi)
    upper = np.minimum(robot.upper_limits, np.pi)
    for _ in range(N_STATES):
        yield rng.uniform(lower, upper), rng.uniform(-DQ_MAX, DQ_MAX, robot.n)


def fd_jacobian(robot: Robot, q) -> np.ndarray:
    J = np.empty((robot.m, robot.n))
    for i in range(robot.n):
        e = np.zeros(robot.n)
        e[i] = H
        plus = robot.task_position(pin.integrate(robot.model, q, e))
        minus = robot.task_position(pin.integrate(robot.model, q, -e))
        J[:, i] = (plus - minus) / (2 * H)
    return J


def fd_drift(robot: Robot, q, dq) -> np.ndarray:
    """d/dt [J(q + t q̇) q̇] at t = 0, by central difference."""
    plus = robot.jacobian(pin.integrate(robot.model, q, H * dq)) @ dq
    minus = robot.jacobian(pin.integrate(robot.model, q, -H * dq)) @ dq
    return (plus - minus) / (2 * H)


def test_robot_sizes(robot):
    expected = {"elbow": (2, 2), "ur5": (6, 3), "panda": (7, 3)}[robot.name]
    assert (robot.n, robot.m) == expected
    assert robot.jacobian(pin.neutral(robot.model)).shape == (robot.m, robot.n)


def test_jacobian_is_the_derivative_of_X(robot):
    errors, sizes = [], []
    for q, _ in _states(robot, seed=1):
        J = robot.jacobian(q)
        errors.append(np.max(np.abs(J - fd_jacobian(robot, q))))
        sizes.append(np.max(np.abs(J)))
    assert max(errors) < J_TOL
    assert min(sizes) > 0.05  # the compared quantity is far above the tolerance


def test_drift_is_the_time_derivative_of_J_along_dq(robot):
    errors, sizes = [], []
    for q, dq in _states(robot, seed=2):
        drift = robot.jacobian_drift(q, dq)
        errors.append(np.max(np.abs(drift - fd_drift(robot, q, dq))))
        sizes.append(np.max(np.abs(drift)))
    assert max(errors) < DRIFT_TOL
    assert max(sizes) > 0.5


def test_drift_is_the_second_derivative_of_X_along_dq(robot):
    # J̇q̇ = d²/dt² X(q + t q̇) at t = 0; a second difference with step 1e-4 s has error
    # ~ h²/12·|X''''| + 4 eps|X|/h² ≈ 1e-7 (measured max 6.7e-8), hence the looser 1e-6 m/s².
    h = 1e-4
    for q, dq in _states(robot, seed=3):
        X = [robot.task_position(pin.integrate(robot.model, q, s * h * dq)) for s in (-1, 0, 1)]
        second = (X[0] - 2 * X[1] + X[2]) / h**2
        assert np.max(np.abs(robot.jacobian_drift(q, dq) - second)) < 1e-6


def test_task_velocity_is_J_dq(robot):
    for q, dq in _states(robot, seed=4):
        assert np.array_equal(robot.task_velocity(q, dq), robot.jacobian(q) @ dq)


def test_drift_is_zero_at_rest_and_quadratic_in_dq(robot):
    for q, dq in _states(robot, seed=5):
        assert np.max(np.abs(robot.jacobian_drift(q, np.zeros(robot.n)))) == 0.0
        assert robot.jacobian_drift(q, 2.0 * dq) == pytest.approx(
            4.0 * robot.jacobian_drift(q, dq), rel=1e-12, abs=1e-12)
