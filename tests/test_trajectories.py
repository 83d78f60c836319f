"""Each trajectory's Ẋ_d and Ẍ_d are the time derivatives of its X_d."""

import numpy as np
import pytest

from tdbs.trajectories import (
    Circle,
    JointFourier,
    Line,
    MinimumJerk,
    paper_circle,
    singular_circle,
)

CASES = [
    paper_circle(),
    singular_circle(),
    Circle([0.1, 0.2, 0.3], 0.2, 1.5, 0.3, axes=[[1, 0, 0], [0, 0.6, 0.8]]),
    Line([0.0, 1.0], [0.1, -0.2]),
    MinimumJerk([0.0, 0.0, 0.0], [0.3, -0.1, 0.2], duration=2.0, t0=0.5),
]


@pytest.mark.parametrize("traj", CASES, ids=lambda c: type(c).__name__)
def test_derivatives_match_finite_differences(traj):
    eps = 1e-5
    # times off the grid of 0.5 s, where the minimum-jerk move starts and ends (its jerk
    # jumps there, so the central difference of Ẍ_d is off by ~jerk·eps there)
    for t in np.linspace(0.0, 3.0, 31) + 0.013:
        x, dx, ddx = traj(t)
        xp, dxp, _ = traj(t + eps)
        xm, dxm, _ = traj(t - eps)
        # central differences: error O(eps²·x''') ≈ 1e-10 for these paths
        np.testing.assert_allclose((xp - xm) / (2 * eps), dx, atol=1e-8)
        np.testing.assert_allclose((dxp - dxm) / (2 * eps), ddx, atol=1e-6)


def test_paper_circle_is_table_2():
    traj = paper_circle()
    for t in np.linspace(0, 5, 11):
        x = traj(t)[0]
        np.testing.assert_allclose(x, [0.95 + 0.05 * np.sin(3 * t), 0.95 + 0.05 * np.cos(3 * t)],
                                   atol=1e-15)
    np.testing.assert_allclose(traj(0.0)[0], [0.95, 1.0], atol=1e-15)


def test_singular_circle_passes_the_singular_point():
    traj = singular_circle(lap_time=10.0)
    np.testing.assert_allclose(traj(0.0)[0], [1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(traj(5.0)[0], [0.0, 0.0], atol=1e-15)


def test_minimum_jerk_rests_at_both_ends():
    traj = MinimumJerk([0.0, 0.0], [1.0, 2.0], duration=1.0)
    for t, goal in ((0.0, [0, 0]), (1.0, [1, 2]), (3.0, [1, 2])):
        x, dx, ddx = traj(t)
        np.testing.assert_allclose(x, goal, atol=1e-15)
        np.testing.assert_allclose(dx, 0.0, atol=1e-15)
        np.testing.assert_allclose(ddx, 0.0, atol=1e-12)


@pytest.mark.parametrize("axes, text", [
    ([[1, 1], [0, 1]], "must have length 1"),       # radius and speed would be off by √2
    ([[1, 0], [1, 0]], "must be orthogonal"),       # a line, not a circle
    ([[1, 0, 0], [0, 1, 0]], "needs two vectors of 2 values"),
    ([[1, 0], [0, np.nan]], "must be finite"),
])
def test_a_circle_refuses_a_plane_that_is_not_orthonormal(axes, text):
    with pytest.raises(ValueError, match=text):
        Circle([0.0, 0.0], 0.1, 1.0, axes=axes)


def test_the_circle_radius_is_the_one_asked_for():
    c = Circle([0.1, 0.2, 0.3], 0.2, 1.5, axes=[[1, 0, 0], [0, 0.6, 0.8]])
    for t in np.linspace(0.0, 4.0, 9):
        assert np.linalg.norm(c(t)[0] - c.center) == pytest.approx(0.2, rel=1e-12)


def test_joint_fourier_at_many_times_is_the_path_at_each():
    rng = np.random.default_rng(4)
    path = JointFourier(rng.normal(size=3), rng.normal(size=(3, 5)), rng.normal(size=(3, 5)),
                        period=2.5)
    times = np.linspace(0.0, 7.0, 50)
    many = path.joint_samples(times)
    for k, t in enumerate(times):
        for at_once, alone in zip(many, path.joint(t), strict=True):
            assert np.allclose(at_once[k], alone, rtol=1e-12, atol=1e-12)
    # q̇ and q̈ are the derivatives of q (central differences, h = 1e-5 s)
    h = 1e-5
    qp, dqp, _ = path.joint_samples(times + h)
    qm, dqm, _ = path.joint_samples(times - h)
    assert np.allclose((qp - qm) / (2 * h), many[1], atol=1e-6)
    assert np.allclose((dqp - dqm) / (2 * h), many[2], atol=1e-5)
    assert np.allclose(many[0][0], path.start)                 # q(0) = start
