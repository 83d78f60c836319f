r"""Energy of the elbow arm under the RK4 plant: conserved when passive, dissipated when damped.

With u = 0, no friction, no disturbance and B = 0 (drives with Bm = 0 and Kb = 0), Eq. (1) is a
conservative mechanical system, so Robot.energy (kinetic with the reflected rotor inertia,
plus gravity) is a first integral. This checks the dynamics (Robot.forward_dynamics) and the
energy (Robot.energy) against each other: a missing armature or a wrong gravity sign in either
makes the energy drift by joules, not by RK4's O(dt⁴).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tdbs.model import DCMotor, Drive, Robot, load_robot
from tdbs.sim import Plant

REPO = Path(__file__).resolve().parents[2]
DT = 1e-3  # [s]
DURATION = 3.0  # [s]

# Measured: over 3 s at dt = 1e-3 s, max |E(t) − E(0)| = 2.5e-9 J for E(0) = 79 J (relative
# 3e-11), and 4.0e-8 J at dt = 2e-3 s (×16: RK4's fourth order). The bound is 10× that.
PASSIVE_DRIFT_TOL = 2.5e-8  # [J]


@pytest.fixture(scope="module")
def elbow():
    return load_robot(REPO / "robots" / "elbow")


def passive(elbow) -> Robot:
    """The elbow with B = Fd = Fs = 0 and no disturbance; Jm/r² = 1 kg·m² kept."""
    motor = DCMotor(r=0.01, Jm=1e-4, R=1.0, Km=0.01, Kb=0.0, Bm=0.0, u_max=150.0)
    drives = elbow.drives.replace([Drive(joint=n, motor=motor) for n in elbow.joint_names])
    return Robot(elbow.model, drives, elbow.task, name="passive elbow")


def damped(elbow) -> Robot:
    """The elbow of Table 1 (B = 101, Fd = Fs = 1) without the disturbance, which adds energy."""
    drives = elbow.drives.replace([Drive(joint=d.joint, motor=d.motor, friction=d.friction)
                                   for d in elbow.drives.drives])
    return Robot(elbow.model, drives, elbow.task, name="damped elbow")


def run(robot: Robot, q0, dq0, dt=DT, duration=DURATION):
    """Integrate with u = 0; return energies [J], joint angles [rad] and velocities [rad/s]."""
    plant = Plant(robot, dt, saturation=False)
    plant.reset(0.0, q0, dq0)
    u = np.zeros(robot.n)
    E, q, dq = [robot.energy(plant.q, plant.dq)], [plant.q], [plant.dq]
    for _ in range(int(round(duration / dt))):
        plant.step(u)
        E.append(robot.energy(plant.q, plant.dq))
        q.append(plant.q)
        dq.append(plant.dq)
    return np.array(E), np.array(q), np.array(dq)


INITIAL = [  # (q [rad], q̇ [rad/s]): none is an equilibrium
    (np.array([0.3, 1.2]), np.array([1.0, -2.0])),
    (np.array([-0.5, 2.5]), np.zeros(2)),
    (np.array([1.0, -0.7]), np.array([-1.5, 0.5])),
]


def test_passive_drives_have_no_damping(elbow):
    robot = passive(elbow)
    assert list(robot.drives.B) == [0.0, 0.0]
    assert list(robot.drives.armature) == [1.0, 1.0]
    dq = np.array([0.7, -1.1])
    assert not np.any(robot.drives.passive_torque(dq, 2.0))


@pytest.mark.parametrize(("q0", "dq0"), INITIAL)
def test_passive_elbow_conserves_energy(elbow, q0, dq0):
    robot = passive(elbow)
    E, q, dq = run(robot, q0, dq0)
    assert np.max(np.abs(E - E[0])) < PASSIVE_DRIFT_TOL
    # Not vacuous: kinetic and potential energy trade tens of joules.
    kinetic = np.array([0.5 * v @ robot.inertia(x) @ v for x, v in zip(q, dq, strict=True)])
    assert np.ptp(kinetic) > 10.0


def test_passive_energy_error_is_fourth_order(elbow):
    robot = passive(elbow)
    q0, dq0 = INITIAL[0]
    drift = [np.max(np.abs(E - E[0])) for E, _, _ in (run(robot, q0, dq0, dt=dt)
                                                       for dt in (2e-3, 1e-3))]
    assert 8.0 < drift[0] / drift[1] < 32.0  # 2⁴ = 16 for RK4


@pytest.mark.parametrize(("q0", "dq0"), INITIAL)
def test_damped_elbow_loses_energy_monotonically(elbow, q0, dq0):
    robot = damped(elbow)
    E, _, dq = run(robot, q0, dq0)
    # dE/dt = −q̇ᵀ(B + Fd)q̇ − Fs tanh(q̇/v_s)·q̇ ≤ 0. Per step the decrease is at least 4.9e-6 J
    # in the measured runs while the RK4 energy error per step is below 1e-11 J (the passive
    # drift above over 3000 steps), so each step may rise by at most 1e-9 J.
    assert np.all(np.diff(E) <= 1e-9)
    assert E[-1] < E[0] - 50.0  # the arm falls and stops: most of its energy is gone
    assert np.max(np.abs(dq[-1])) < 0.5


def test_damped_energy_balance(elbow):
    # E(t) − E(0) = −∫ q̇·(B q̇ + Fd q̇ + Fs tanh(q̇/v_s)) dt. The trapezoid rule at dt = 1e-3 s
    # over the stored steps is the error here (measured 2.9e-3 J of 236 J dissipated); the
    # bound is 10× that.
    robot = damped(elbow)
    q0, dq0 = INITIAL[0]
    E, _, dq = run(robot, q0, dq0)
    power = np.array([v @ robot.drives.passive_torque(v, 0.0) for v in dq])
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * DT)])
    assert np.max(np.abs(E - E[0] + work)) < 3e-2
    assert work[-1] > 200.0
