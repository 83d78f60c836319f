"""A robot described in MJCF (robot.yaml ``mjcf:``, Pinocchio's MJCF parser) is the same arm as
from URDF (issue #14): robots/elbow_mjcf against robots/elbow, the paper's elbow."""

import numpy as np
import pytest
from conftest import CONFIGS, ELBOW

from tdbs import build, load_config, load_robot
from tdbs.cli import main
from tdbs.errors import RobotModelError

MJCF = ELBOW.parent / "elbow_mjcf"


@pytest.fixture(scope="module")
def both():
    return load_robot(ELBOW), load_robot(MJCF)


def test_the_same_dynamics_and_kinematics_as_the_urdf(both):
    urdf, mjcf = both
    assert mjcf.joint_names == urdf.joint_names
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, dq = rng.uniform(-3, 3, 2), rng.uniform(-2, 2, 2)
        np.testing.assert_allclose(mjcf.inertia(q), urdf.inertia(q), atol=1e-12)
        np.testing.assert_allclose(mjcf.h(q, dq), urdf.h(q, dq), atol=1e-12)
        np.testing.assert_allclose(mjcf.jacobian(q), urdf.jacobian(q), atol=1e-12)
        np.testing.assert_allclose(mjcf.task_position(q), urdf.task_position(q), atol=1e-12)
    np.testing.assert_array_equal(mjcf.lower_limits, urdf.lower_limits)


def test_a_closed_loop_on_it_matches_the_urdf_arm(tmp_path):
    short = [("simulation.duration", 0.5)]
    runs = [build(load_config(CONFIGS / "elbow.yaml", [*short, ("robot", str(folder))]))
            .simulate() for folder in (ELBOW, MJCF)]
    for name in ("q", "u", "error_norm"):
        np.testing.assert_allclose(runs[1].arrays[name], runs[0].arrays[name], atol=1e-9)


def test_it_replays(tmp_path):
    assert main(["run", "elbow", "--out", str(tmp_path / "run"), "--no-plots", "--set",
                 "robot=elbow_mjcf", "--set", "simulation.duration=0.2"]) == 0
    assert main(["replay", str(tmp_path / "run"), "--html", str(tmp_path / "r.html")]) == 0
    assert (tmp_path / "r.html").stat().st_size > 10_000


@pytest.mark.parametrize("content, says", [
    ("<mujoco", "MJCF does not parse: line 1"),
    ("<robot name='x'/>", "MJCF root element is <robot>, not <mujoco>"),
    ("<mujoco><worldbody><body name='b'><freejoint/><inertial pos='0 0 0' mass='1' "
     "diaginertia='1 1 1'/></body></worldbody></mujoco>", "cannot be driven"),
])
def test_a_broken_mjcf_is_one_named_error(tmp_path, content, says):
    folder = tmp_path / "arm"
    folder.mkdir()
    (folder / "arm.xml").write_text(content)
    (folder / "robot.yaml").write_text("mjcf: arm.xml\ntask: {frame: b}\n")
    (folder / "actuators.yaml").write_text("joints: {}\n")
    with pytest.raises(RobotModelError, match=says) as info:
        load_robot(folder)
    assert str(folder / "arm.xml") in str(info.value)
