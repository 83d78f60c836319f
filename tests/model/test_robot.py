r"""The elbow arm's model against the paper's closed forms (Section 7, Eqs. 38–49, Table 1).

Every quantity of :class:`tdbs.model.Robot` that the controller or the plant uses is compared,
at seeded random states, with the formulas printed in the paper, written out here by hand from
Table 1 (nothing is read back from the model). Pinocchio's recursive algorithms and the closed
forms agree to rounding (measured max deviation 1.1e-13, in h, over 200 states); the tolerance is
1e-9 in the unit of each quantity.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from tdbs.errors import RobotModelError
from tdbs.model import Uncertainty, estimate, load_robot

REPO = Path(__file__).resolve().parents[2]
ELBOW = REPO / "robots" / "elbow"

N_STATES = 200
ATOL = 1e-9  # [unit of the quantity]; rounding is ~1e-13 (see module docstring)
g = 9.8  # [m/s²], Table 1; gravity along -y (robots/elbow/robot.yaml)


@dataclass(frozen=True)
class Links:
    """Link parameters of Table 1 [m, kg, kg·m²] and the reflected rotor inertia Jm/r² [kg·m²]."""

    l1: float = 1.0
    l2: float = 1.0
    lc1: float = 0.5
    lc2: float = 0.5
    m1: float = 15.0
    m2: float = 6.0
    I1: float = 5.0
    I2: float = 2.0
    Ja1: float = 1e-4 / 0.01**2  # Jm1 / r1²
    Ja2: float = 1e-4 / 0.01**2  # Jm2 / r2²

    def scaled(self, k: float) -> Links:
        """Every link parameter (l, lc, m, I) times k; the drives (Jm/r²) exact."""
        return replace(self, l1=k * self.l1, l2=k * self.l2, lc1=k * self.lc1,
                       lc2=k * self.lc2, m1=k * self.m1, m2=k * self.m2, I1=k * self.I1,
                       I2=k * self.I2)


TABLE_1 = Links()


# --- the paper's closed forms ---------------------------------------------------------------
def D_closed(q, p: Links) -> np.ndarray:
    """Eqs. (38)–(40)."""
    c2 = np.cos(q[1])
    D11 = (p.m1 * p.lc1**2 + p.m2 * (p.l1**2 + p.lc2**2 + 2 * p.l1 * p.lc2 * c2)
           + p.I1 + p.I2 + p.Ja1)
    D12 = p.m2 * (p.lc2**2 + p.l1 * p.lc2 * c2) + p.I2
    D22 = p.m2 * p.lc2**2 + p.I2 + p.Ja2
    return np.array([[D11, D12], [D12, D22]])


def Vm_dq_closed(q, dq, p: Links) -> np.ndarray:
    """V_m(q, q̇) q̇ with V_m of Eq. (41)."""
    k = p.m2 * p.l1 * p.lc2 * np.sin(q[1])
    V = np.array([[-k * dq[1], -k * (dq[0] + dq[1])],
                  [k * dq[0], 0.0]])
    return V @ dq


def G_closed(q, p: Links) -> np.ndarray:
    """Eq. (42)."""
    c1, c12 = np.cos(q[0]), np.cos(q[0] + q[1])
    return np.array([(p.m1 * p.lc1 + p.m2 * p.l1) * g * c1 + p.m2 * p.lc2 * g * c12,
                     p.m2 * p.lc2 * g * c12])


def X_closed(q, p: Links) -> np.ndarray:
    """Eq. (49)."""
    q1, q12 = q[0], q[0] + q[1]
    return np.array([p.l1 * np.cos(q1) + p.l2 * np.cos(q12),
                     p.l1 * np.sin(q1) + p.l2 * np.sin(q12)])


def J_closed(q, p: Links) -> np.ndarray:
    """Eq. (48)."""
    q1, q12 = q[0], q[0] + q[1]
    return np.array([[-p.l1 * np.sin(q1) - p.l2 * np.sin(q12), -p.l2 * np.sin(q12)],
                     [p.l1 * np.cos(q1) + p.l2 * np.cos(q12), p.l2 * np.cos(q12)]])


def drift_closed(q, dq, p: Links) -> np.ndarray:
    """J̇(q, q̇) q̇: Eq. (48) differentiated in time by hand."""
    q1, q12 = q[0], q[0] + q[1]
    w1, w12 = dq[0], dq[0] + dq[1]
    return np.array([-p.l1 * np.cos(q1) * w1**2 - p.l2 * np.cos(q12) * w12**2,
                     -p.l1 * np.sin(q1) * w1**2 - p.l2 * np.sin(q12) * w12**2])


def passive_closed(dq, t) -> np.ndarray:
    """B q̇ + F_d q̇ + F_s tanh(q̇/v_s) + T_d(t), Table 1 and Eqs. (43)–(46)."""
    B, Fd, Fs, v_s = 101.0, 1.0, 1.0, 0.01
    Td = np.array([10.0 * np.sin(t), 10.0])
    return B * dq + Fd * dq + Fs * np.tanh(dq / v_s) + Td


# --- fixtures -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def elbow():
    return load_robot(ELBOW)


@pytest.fixture(scope="module")
def states():
    """Seeded random (q [rad], q̇ [rad/s], u [V], t [s])."""
    rng = np.random.default_rng(20240601)
    q = rng.uniform(-np.pi, np.pi, (N_STATES, 2))
    dq = rng.uniform(-3.0, 3.0, (N_STATES, 2))
    u = rng.uniform(-150.0, 150.0, (N_STATES, 2))
    t = rng.uniform(0.0, 10.0, N_STATES)
    return list(zip(q, dq, u, t, strict=True))


def max_deviation(states, model_fn, closed_fn) -> float:
    return max(float(np.max(np.abs(model_fn(*s) - closed_fn(*s)))) for s in states)


# --- dynamics, Eqs. (38)–(42) ---------------------------------------------------------------
def test_inertia_is_eqs_38_to_40(elbow, states):
    err = max_deviation(states, lambda q, *_: elbow.inertia(q),
                        lambda q, *_: D_closed(q, TABLE_1))
    assert err < ATOL


def test_inertia_takes_the_reflected_rotor_inertia(elbow):
    # D22 does not depend on q: m2 lc2² + I2 + Jm2/r2² = 1.5 + 2 + 1 kg·m².
    for q2 in (-2.0, 0.0, 1.3):
        assert elbow.inertia(np.array([0.4, q2]))[1, 1] == pytest.approx(4.5, abs=ATOL)


def test_gravity_torque_is_eq_42(elbow, states):
    err = max_deviation(states, lambda q, *_: elbow.gravity_torque(q),
                        lambda q, *_: G_closed(q, TABLE_1))
    assert err < ATOL


def test_coriolis_gravity_is_eqs_41_42(elbow, states):
    err = max_deviation(
        states, lambda q, dq, *_: elbow.coriolis_gravity(q, dq),
        lambda q, dq, *_: Vm_dq_closed(q, dq, TABLE_1) + G_closed(q, TABLE_1))
    assert err < ATOL


def test_coriolis_alone_is_eq_41(elbow, states):
    err = max_deviation(
        states, lambda q, dq, *_: elbow.coriolis_gravity(q, dq) - elbow.gravity_torque(q),
        lambda q, dq, *_: Vm_dq_closed(q, dq, TABLE_1))
    assert err < ATOL
    # Not vacuous: the centrifugal terms reach tens of N·m at these speeds.
    assert max(np.max(np.abs(Vm_dq_closed(q, dq, TABLE_1))) for q, dq, *_ in states) > 10.0


# --- drives, Eqs. (46)–(47) -----------------------------------------------------------------
def test_drive_constants_eqs_46_47(elbow):
    # K = Km/(r R) = 0.01/(0.01·1) and Jm/r² = 1e-4/0.01² are exact in floating point.
    assert list(elbow.K) == [1.0, 1.0]
    assert list(elbow.drives.armature) == [1.0, 1.0]
    # B = (Bm + Kb Km/R)/r² = (0.01 + 1e-4)/1e-4 = 101; the division rounds to 1 ulp below.
    assert np.all(np.abs(elbow.drives.B - 101.0) <= 2 * np.spacing(101.0))
    for drive in elbow.drives.drives:
        assert drive.motor.K == 1.0
        assert drive.motor.reflected_inertia == 1.0
        assert abs(drive.motor.B - 101.0) <= 2 * np.spacing(101.0)
    assert list(elbow.u_max) == [150.0, 150.0]
    assert list(elbow.model.armature) == [1.0, 1.0]


def test_h_is_eq_2(elbow, states):
    err = max_deviation(
        states, lambda q, dq, u, t: elbow.h(q, dq, t),
        lambda q, dq, u, t: (Vm_dq_closed(q, dq, TABLE_1) + G_closed(q, TABLE_1)
                             + passive_closed(dq, t)))
    assert err < ATOL


def test_h_disturbance_is_eq_45(elbow):
    # At rest, h - G is T_d(t) + Fs tanh(0) = (10 sin t, 10).
    q, dq = np.array([0.2, -0.4]), np.zeros(2)
    for t in (0.0, 0.5, np.pi / 2, 4.0):
        assert elbow.h(q, dq, t) - G_closed(q, TABLE_1) == pytest.approx(
            [10.0 * np.sin(t), 10.0], abs=ATOL)


def test_forward_dynamics_is_eq_3(elbow, states):
    def closed(q, dq, u, t):
        h = Vm_dq_closed(q, dq, TABLE_1) + G_closed(q, TABLE_1) + passive_closed(dq, t)
        return np.linalg.solve(D_closed(q, TABLE_1), 1.0 * u - h)

    err = max_deviation(states, elbow.forward_dynamics, closed)
    assert err < ATOL


# --- kinematics, Eqs. (48)–(49) and the drift of Eq. (13) -----------------------------------
def test_task_position_is_eq_49(elbow, states):
    err = max_deviation(states, lambda q, *_: elbow.task_position(q),
                        lambda q, *_: X_closed(q, TABLE_1))
    assert err < ATOL


def test_jacobian_is_eq_48(elbow, states):
    err = max_deviation(states, lambda q, *_: elbow.jacobian(q),
                        lambda q, *_: J_closed(q, TABLE_1))
    assert err < ATOL


def test_jacobian_drift_is_eq_48_differentiated(elbow, states):
    err = max_deviation(states, lambda q, dq, *_: elbow.jacobian_drift(q, dq),
                        lambda q, dq, *_: drift_closed(q, dq, TABLE_1))
    assert err < ATOL


def test_task_velocity_is_eq_12(elbow, states):
    err = max_deviation(states, lambda q, dq, *_: elbow.task_velocity(q, dq),
                        lambda q, dq, *_: J_closed(q, TABLE_1) @ dq)
    assert err < ATOL


# --- the estimated model of Section 7 --------------------------------------------------------
def _snapshot(robot, states):
    """Every value the model gives at the states, and its Pinocchio parameters."""
    values = [np.concatenate([robot.inertia(q).ravel(), robot.h(q, dq, t),
                              robot.task_position(q), robot.jacobian(q).ravel(),
                              robot.jacobian_drift(q, dq), robot.forward_dynamics(q, dq, u, t)])
              for q, dq, u, t in states]
    m = robot.model
    params = [np.concatenate([m.inertias[i].toDynamicParameters(),
                              m.jointPlacements[i].translation]) for i in range(1, m.njoints)]
    params += [f.placement.translation.copy() for f in m.frames]
    params.append(np.array(m.armature))
    return np.concatenate(values), np.concatenate(params)


def test_estimated_elbow_is_the_closed_forms_at_09(elbow, states):
    before = _snapshot(elbow, states)
    hat = estimate(elbow, Uncertainty.links(0.9))
    p = TABLE_1.scaled(0.9)
    checks = {
        "D": (hat.inertia, lambda q: D_closed(q, p)),
        "G": (hat.gravity_torque, lambda q: G_closed(q, p)),
        "X": (hat.task_position, lambda q: X_closed(q, p)),
        "J": (hat.jacobian, lambda q: J_closed(q, p)),
    }
    for name, (model_fn, closed_fn) in checks.items():
        err = max(float(np.max(np.abs(model_fn(q) - closed_fn(q)))) for q, *_ in states)
        assert err < ATOL, name
    err = max_deviation(states, lambda q, dq, *_: hat.coriolis_gravity(q, dq),
                        lambda q, dq, *_: Vm_dq_closed(q, dq, p) + G_closed(q, p))
    assert err < ATOL
    err = max_deviation(states, lambda q, dq, *_: hat.jacobian_drift(q, dq),
                        lambda q, dq, *_: drift_closed(q, dq, p))
    assert err < ATOL
    # The actuators are known (K, B, Jm/r² exact); the estimate knows no disturbance.
    assert np.array_equal(hat.K, elbow.K)
    assert np.array_equal(hat.drives.B, elbow.drives.B)
    assert list(hat.drives.armature) == [1.0, 1.0]
    assert not np.any(hat.drives.disturbance_torque(1.0))
    # Not vacuous: the estimate differs from the truth (the tip is 0.2 m closer when stretched).
    assert hat.task_position(np.zeros(2)) == pytest.approx([1.8, 0.0], abs=ATOL)
    # The true robot is unchanged, value for value.
    after = _snapshot(elbow, states)
    assert np.array_equal(before[0], after[0])
    assert np.array_equal(before[1], after[1])
    err = max_deviation(states, lambda q, *_: elbow.inertia(q),
                        lambda q, *_: D_closed(q, TABLE_1))
    assert err < ATOL


# --- payload --------------------------------------------------------------------------------
def point_mass(mass: float, distance: float) -> Links:
    """A point mass on link 2 at ``distance`` [m] from joint 2, in the terms of Eqs. (38)–(42)."""
    return Links(m1=0.0, I1=0.0, lc1=0.0, m2=mass, lc2=distance, I2=0.0, Ja1=0.0, Ja2=0.0)


@pytest.mark.parametrize(("mass", "offset"), [(2.0, 0.0), (0.5, 0.3), (10.0, -0.25)])
def test_payload_adds_a_point_mass_at_the_tip(elbow, states, mass, offset):
    before = _snapshot(elbow, states)
    loaded = elbow.with_payload(mass, offset=(offset, 0.0, 0.0))
    p = point_mass(mass, TABLE_1.l2 + offset)
    err = max(float(np.max(np.abs(loaded.inertia(q) - D_closed(q, TABLE_1) - D_closed(q, p))))
              for q, *_ in states)
    assert err < ATOL
    err = max_deviation(
        states, lambda q, dq, *_: loaded.coriolis_gravity(q, dq),
        lambda q, dq, *_: (Vm_dq_closed(q, dq, TABLE_1) + G_closed(q, TABLE_1)
                           + Vm_dq_closed(q, dq, p) + G_closed(q, p)))
    assert err < ATOL
    # The task point is still the tip, and the true robot is unchanged.
    err = max_deviation(states, lambda q, *_: loaded.task_position(q),
                        lambda q, *_: X_closed(q, TABLE_1))
    assert err < ATOL
    after = _snapshot(elbow, states)
    assert np.array_equal(before[0], after[0]) and np.array_equal(before[1], after[1])
    # Body 2 now weighs m2 + m_p.
    assert loaded.model.inertias[2].mass == pytest.approx(TABLE_1.m2 + mass, abs=ATOL)


def test_payload_of_2kg_at_the_tip_by_hand(elbow):
    # q = (0, 0): D_p = m_p [[(l1 + l2)², l2 (l1 + l2)], [., l2²]] = [[8, 4], [4, 2]].
    loaded = elbow.with_payload(2.0)
    q = np.zeros(2)
    assert loaded.inertia(q) - elbow.inertia(q) == pytest.approx(
        np.array([[8.0, 4.0], [4.0, 2.0]]), abs=ATOL)
    # Stretched horizontally, the payload adds m_p g (l1 + l2, l2) = (39.2, 19.6) N·m.
    assert loaded.gravity_torque(q) - elbow.gravity_torque(q) == pytest.approx(
        [39.2, 19.6], abs=ATOL)


def test_negative_payload_is_refused(elbow):
    with pytest.raises(RobotModelError, match="payload"):
        elbow.with_payload(-1.0)


def test_energy_is_kinetic_plus_potential(elbow, states):
    # E = ½ q̇ᵀ D q̇ + g (m1 y_c1 + m2 y_c2), up to the constant Pinocchio's zero of potential.
    def closed(q, dq):
        p = TABLE_1
        y_c1 = p.lc1 * np.sin(q[0])
        y_c2 = p.l1 * np.sin(q[0]) + p.lc2 * np.sin(q[0] + q[1])
        return 0.5 * dq @ D_closed(q, p) @ dq + g * (p.m1 * y_c1 + p.m2 * y_c2)

    errs = [elbow.energy(q, dq) - closed(q, dq) for q, dq, *_ in states]
    assert max(abs(e) for e in errs) < ATOL
    assert pin.computePotentialEnergy(elbow.model, elbow.data, np.zeros(2)) == pytest.approx(
        0.0, abs=ATOL)
