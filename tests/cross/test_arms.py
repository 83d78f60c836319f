r"""The shipped arms: UR5 (6-D pose), Panda (3-D position, redundant), planar3 (redundant,
planar) and the elbow's singular circle with manipulability-dependent damped least squares.

Every run goes through the shipped config (``configs/<arm>.yaml``), links estimated at 0.9 as
in the paper's Section 7, drives known. "Measured" numbers are this code's on these configs
(``docs/arms.md`` has the full tables). Each bound is either the paper's claim where one
applies (Simulation 1: "maximum value of 1.6 mm") or a stated margin over the measurement.
Errors "after the transient" exclude the first second, where every run starts at rest on a
path that is already moving.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CONFIGS

from tdbs import build, load_config

PANDA_REST = np.array([0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398])


def _run(name, **overrides):
    experiment = build(load_config(CONFIGS / f"{name}.yaml", list(overrides.items())))
    result = experiment.simulate()
    assert result.status == "ok", result.summary["message"]
    return experiment, result


def _margin(experiment, q) -> np.ndarray:
    """Per joint, the smallest distance to a joint limit over the run [rad] (< 0: violated)."""
    lo, hi = experiment.plant.lower_limits, experiment.plant.upper_limits
    return np.minimum(q - lo, hi - q).min(axis=0)


def _lap_drift(result, lap: float) -> list[float]:
    """‖q(t + T) − q(t)‖ [rad] at t = 0, T, 2T, …: zero when the joint motion repeats per lap."""
    k = int(round(lap / (result.t[1] - result.t[0])))
    q = result.q
    return [float(np.linalg.norm(q[i + k] - q[i])) for i in range(0, len(q) - k, k)]


# --- UR5, 6-D pose --------------------------------------------------------------------------
# configs/ur5.yaml: a 0.1 m/s horizontal circle of tool0 while its orientation is slerped
# through 0.54 rad (t = 1–3 s), 5 s. Measured, max / after 1 s:
#   pinv, inverse: 1.238 / 0.035 mm, 0.186 / 0.186 mrad; dls: 1.268 / 0.046 mm, 0.191 mrad;
#   peak voltages 5.9, 9.1, 9.7, 4.1, 2.6, 5.1 V (limit 48 V).
# Bounds: max position error 1.6 mm (the paper's Simulation 1 claim for law 34); after the
# transient 0.1 mm (2× the worst measured) and 0.5 mrad (2.6×).
@pytest.mark.parametrize("strategy", ["pinv", "inverse", "dls"])
def test_ur5_tracks_a_pose_trajectory_with_estimated_links(strategy):
    experiment, result = _run("ur5", **{"controller.jacobian": strategy})
    s = result.summary
    assert experiment.plant.m == 6 and experiment.estimated.task.kind == "pose"
    assert s["max_error_m"] < 1.6e-3
    assert s["max_error_after_transient_m"] < 1e-4
    assert s["max_orientation_error_rad"] < 5e-4
    assert s["saturation_fraction"] == 0.0
    # the orientation really turned (the slerp is tracked, not ignored): 0.54 rad
    x0, x1 = result.x[0], result.x[-1]
    assert np.linalg.norm(experiment.plant.task_error(x1, x0)[3:]) > 0.5


# --- Panda, 3-D position, posture term ------------------------------------------------------
PANDA_LAP = 2 * np.pi / 1.5  # [s], configs/panda.yaml


@pytest.fixture(scope="module")
def panda_runs():
    """Two laps with and without the posture term (k_p = 25 1/s², k_d = 10 1/s)."""
    duration = 2 * PANDA_LAP + 0.01
    return {kp: _run("panda", **{"simulation.duration": duration,
                                 "controller.posture_gain": kp}) for kp in (25.0, 0.0)}


def test_panda_tip_tracks_and_the_posture_term_keeps_joints_inside_limits(panda_runs):
    # Measured: 2.003 mm max (start-up), 0.041 mm after 1 s; smallest limit margin 0.66 rad
    # (joint 4); ‖q(2T) − q(T)‖ = 4.4e-5 rad. Bounds: 2.5 mm, 0.1 mm, 0.3 rad, 1e-3 rad.
    experiment, result = panda_runs[25.0]
    s = result.summary
    assert experiment.plant.n == 7 and experiment.plant.m == 3
    assert s["max_error_m"] < 2.5e-3 and s["max_error_after_transient_m"] < 1e-4
    assert np.all(_margin(experiment, result.q) > 0.3)
    assert _lap_drift(result, PANDA_LAP)[-1] < 1e-3          # the joint motion repeats
    assert np.abs(result.q - PANDA_REST).max() < 0.6          # measured 0.50 rad (joint 2)


def test_panda_without_the_posture_term_drifts_out_of_its_joint_limits(panda_runs):
    # Measured: the tip tracks as well (0.041 mm after 1 s), but the 4-D self-motion is free
    # (TDC cancels the drives' damping, so nothing stops a null-space velocity): joint 6
    # reaches 4.45 rad, 0.69 rad past its upper limit 3.75, joint 4 −3.12 rad, 0.05 rad past
    # its lower limit −3.07, and ‖q(2T) − q(T)‖ = 2.10 rad.
    # Bounds: past a limit by > 0.3 rad, drift > 1 rad.
    experiment, result = panda_runs[0.0]
    assert result.summary["max_error_after_transient_m"] < 1e-4
    margin = _margin(experiment, result.q)
    assert margin.min() < -0.3
    assert _lap_drift(result, PANDA_LAP)[-1] > 1.0


# --- planar3: pinv / dls with the posture term ----------------------------------------------
PLANAR3_LAP = 2 * np.pi / 1.5  # [s], configs/planar3.yaml


@pytest.fixture(scope="module")
def planar3_runs():
    duration = 3 * PLANAR3_LAP + 0.01
    return {(j, kp): _run("planar3", **{"simulation.duration": duration,
                                        "controller.jacobian": j,
                                        "controller.posture_gain": kp})
            for j, kp in (("pinv", 25.0), ("dls", 25.0), ("pinv", 0.0))}


@pytest.mark.parametrize("strategy", ["pinv", "dls"])
def test_planar3_tracks_with_the_posture_term(planar3_runs, strategy):
    # Measured (pinv and dls alike: w = √det(ĴĴᵀ) stays in 0.23–0.33 m², above w₀ = 0.02 m²,
    # so dls adds no damping): 6.434 mm max (start-up: X_d moves at 0.3 m/s from t = 0),
    # 0.081 mm after 1 s; limit margins ≥ 1.01 rad; lap-to-lap drift 1e-4 rad after the first
    # lap (the first, 0.09 rad, is the pull from q₀ to q_rest). Peak voltages 31, 15, 7 V.
    # Bounds: 8 mm, 0.2 mm, 0.5 rad, 1e-3 rad.
    experiment, result = planar3_runs[(strategy, 25.0)]
    s = result.summary
    assert s["max_error_m"] < 8e-3 and s["max_error_after_transient_m"] < 2e-4
    assert np.all(_margin(experiment, result.q) > 0.5)
    assert max(_lap_drift(result, PLANAR3_LAP)[1:]) < 1e-3
    assert max(s["max_abs_u_V"]) < 48.0


def test_planar3_dls_equals_pinv_above_the_manipulability_threshold(planar3_runs):
    a, b = planar3_runs[("pinv", 25.0)][1], planar3_runs[("dls", 25.0)][1]
    np.testing.assert_allclose(a.q, b.q, atol=1e-9)


def test_planar3_without_the_posture_term_drifts_lap_after_lap(planar3_runs):
    # Measured: the tip still tracks (0.085 mm after 1 s), but the self-motion grows:
    # 0.02, 0.28, 0.78 rad per lap. Bound: the third lap's drift > 0.3 rad and growing.
    experiment, result = planar3_runs[("pinv", 0.0)]
    assert result.summary["max_error_after_transient_m"] < 2e-4
    drift = _lap_drift(result, PLANAR3_LAP)
    assert drift[-1] > 0.3 and drift[-1] > drift[-2] > drift[0]


# --- elbow: Fig. 8's singular circle with dls -----------------------------------------------
# configs/elbow_singular.yaml with jacobian=dls, λ_max = 0.1 m, w₀ = 0.1 m² (the elbow's
# estimated w = |det Ĵ| = 0.81 |sin q₂| m²) and the measured velocity. Measured: status ok over
# the whole lap, q₂ crosses −π at t = 5 s; 13.569 mm max (start-up, t = 0.10 s, u₁ at 150 V:
# the same as the inverse law's start), 0.088 mm after 1 s, also at the singular point; peak
# voltages after 1 s 107.8, 25.4 V. With pinv instead, the same run reaches 150 V on both
# joints near the singular point and 2.25 mm. Bounds: 0.3 mm after 1 s, 15 mm max, 140 V.
DLS = {"controller.jacobian": "dls", "controller.velocity": "measured",
       "controller.damping": 0.1, "controller.manipulability_threshold": 0.1}


def test_dls_passes_the_singular_circle_of_figure_8():
    experiment, result = _run("elbow_singular", **DLS)
    s = result.summary
    assert result.t[-1] == pytest.approx(10.0)
    q2 = result.q[:, 1]
    assert q2.max() > -np.pi > q2.min()                 # through the fold
    assert s["max_error_m"] < 15e-3
    assert s["max_error_after_transient_m"] < 3e-4
    late = result.t >= 1.0
    assert np.abs(result.u[late]).max() < 140.0
    # the damping did act: w fell below w₀ near t = 5 s
    est = experiment.estimated
    w = [abs(np.linalg.det(est.jacobian(q))) for q in result.q[4900:5100:10]]
    assert min(w) < 0.1 * 0.1
