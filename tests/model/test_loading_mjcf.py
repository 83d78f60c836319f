"""A robot described in MJCF (robot.yaml ``mjcf:``, Pinocchio's MJCF parser) is the same arm as
from URDF (issue #14): robots/elbow_mjcf against robots/elbow, the paper's elbow."""

from pathlib import Path

import numpy as np
import pytest
from conftest import CONFIGS, ELBOW
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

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


# --- what Pinocchio's model cannot represent (issue #20) -------------------------------------
#: sections MuJoCo honours and Pinocchio's model has no term for: (snippet, element named,
#: what the MuJoCo model then has beyond the original)
_SECTIONS = [
    ('<tendon><fixed name="t"><joint joint="joint1" coef="1"/><joint joint="joint2" '
     'coef="-1"/></fixed></tendon>', "<tendon>", lambda m: m.ntendon),
    ('<equality><joint joint1="joint1" joint2="joint2"/></equality>', "<equality> (<joint>)",
     lambda m: m.neq),
    ('<equality><weld body1="link2"/></equality>', "<equality> (<weld>)", lambda m: m.neq),
    ('<equality><connect body1="link2" anchor="1 0 0"/></equality>',
     "<equality> (<connect>)", lambda m: m.neq),
    ('<actuator><motor joint="joint1"/></actuator>', "<actuator>", lambda m: m.nu),
    ('<default><joint stiffness="5"/></default>', '<joint stiffness="5">',
     lambda m: m.jnt_stiffness.sum()),
]
#: attributes of the elbow's own elements: (element's opening, attribute, element named,
#: what the MuJoCo model then has)
_ATTRIBUTES = [
    ('<joint name="joint1"', "stiffness", "<joint stiffness=", lambda m: m.jnt_stiffness[0]),
    ('<joint name="joint2"', "stiffness", "<joint stiffness=", lambda m: m.jnt_stiffness[1]),
    ('<body name="link1"', "gravcomp", "<body gravcomp=", lambda m: m.body_gravcomp.sum()),
    ('<body name="link2"', "gravcomp", "<body gravcomp=", lambda m: m.body_gravcomp.sum()),
]


def _mutated_folder(tmp_path, text):
    import shutil
    import tempfile

    folder = Path(tempfile.mkdtemp(dir=tmp_path))
    (folder / "elbow.xml").write_text(text)
    shutil.copy(MJCF / "robot.yaml", folder / "robot.yaml")
    yaml_text = (folder / "robot.yaml").read_text().replace(
        "../elbow/actuators.yaml", str(ELBOW / "actuators.yaml"))
    (folder / "robot.yaml").write_text(yaml_text)
    return folder


def _inserted(text, where, snippet):
    """``text`` with ``snippet`` on its own line after the <compiler> line or before
    </mujoco>; the snippet's 1-based line."""
    lines = text.splitlines()
    at = (next(i for i, s in enumerate(lines) if "<compiler" in s) + 1 if where == "top"
          else next(i for i, s in enumerate(lines) if "</mujoco>" in s))
    lines.insert(at, "  " + snippet)
    return "\n".join(lines) + "\n", at + 1


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_mjcf_that_pinocchio_cannot_represent_is_refused_with_element_and_line(tmp_path, data):
    """Each element added to the elbow's MJCF: MuJoCo's model has it (so the two engines
    would differ), and load_robot refuses it naming the element and its line."""
    mujoco = pytest.importorskip("mujoco")
    text = (MJCF / "elbow.xml").read_text()
    if data.draw(st.booleans(), "a section"):
        snippet, named, present = data.draw(st.sampled_from(_SECTIONS))
        text, line = _inserted(text, data.draw(st.sampled_from(["top", "end"])), snippet)
    else:
        opening, attribute, named, present = data.draw(st.sampled_from(_ATTRIBUTES))
        value = data.draw(st.floats(0.01, 1e3) if attribute == "stiffness"
                          else st.sampled_from([0.5, 1.0]))
        assert opening in text
        text = text.replace(opening, f'{opening} {attribute}="{value:g}"', 1)
        line = text[:text.index(opening)].count("\n") + 1
    folder = _mutated_folder(tmp_path, text)
    assert present(mujoco.MjModel.from_xml_path(str(folder / "elbow.xml"))) > 0
    with pytest.raises(RobotModelError) as info:
        load_robot(folder)
    message = str(info.value)
    assert f"line {line}: {named}" in message and str(folder / "elbow.xml") in message


def test_an_included_file_is_refused_without_reading_it(tmp_path):
    outside = tmp_path / "outside.xml"
    outside.write_text("<mujoco><worldbody/></mujoco>\n")
    text, line = _inserted((MJCF / "elbow.xml").read_text(), "end",
                           f'<include file="{outside}"/>')
    with pytest.raises(RobotModelError, match=f"line {line}: <include>"):
        load_robot(_mutated_folder(tmp_path, text))


def test_a_joints_damping_armature_and_friction_are_the_drives_on_both_engines(tmp_path):
    """Not refused: the actuator file's drives replace them, on the MuJoCo plant as well."""
    pytest.importorskip("mujoco")
    from tdbs.sim.mujoco_plant import MujocoPlant

    text = (MJCF / "elbow.xml").read_text().replace(
        '<joint name="joint1"', '<joint name="joint1" damping="3" armature="0.5" '
        'frictionloss="2"', 1)
    robot = load_robot(_mutated_folder(tmp_path, text))
    plant = MujocoPlant(robot, 1e-3)
    np.testing.assert_allclose(plant.model.dof_damping, robot.drives.damping)
    np.testing.assert_allclose(plant.model.dof_armature, robot.drives.armature)
    np.testing.assert_array_equal(plant.model.dof_frictionloss, 0.0)   # F_s: tdbs's own
