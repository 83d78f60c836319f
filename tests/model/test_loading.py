"""Bad robot folders raise the right tdbs error, naming the file, key or joint; the CLI turns
each into one line on stderr and exit code 4.

Each case copies robots/elbow into a temporary folder and breaks one thing in the copy.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from tdbs.cli import main
from tdbs.errors import EXIT_CODES, FrameNotFound, RobotModelError
from tdbs.model import load_robot

REPO = Path(__file__).resolve().parents[2]
ELBOW = REPO / "robots" / "elbow"


def elbow_copy(tmp_path: Path, name: str = "elbow") -> Path:
    folder = tmp_path.resolve() / name
    shutil.copytree(ELBOW, folder)
    return folder


def edit(folder: Path, file: str, old: str, new: str) -> None:
    path = folder / file
    text = path.read_text(encoding="utf-8")
    if old not in text:  # the case would not break what it says it breaks
        raise RuntimeError(f"'{old}' is not in {path}")
    path.write_text(text.replace(old, new, 1), encoding="utf-8")


def line_of(folder: Path, file: str, text: str) -> int:
    """1-based line number of the first line of ``file`` that contains ``text``."""
    lines = (folder / file).read_text(encoding="utf-8").splitlines()
    return next(i for i, line in enumerate(lines, 1) if text in line)


@dataclass(frozen=True)
class Case:
    """One broken robot folder: what to change and what the error must say."""

    file: str  # the file edited, and named by the error
    old: str | None  # None: delete the file
    new: str = ""
    error: type = RobotModelError
    says: tuple[str, ...] = ()  # substrings of str(error), besides the file path
    says_line_of: str | None = None  # the error names the line of the file holding this text
    cli: bool = True  # `tdbs info` (which skips mesh checks) fails on it too
    extra: dict = field(default_factory=dict)


CASES = {
    "missing URDF": Case("elbow.urdf", None, says=("URDF file not found", "'urdf'")),
    "URDF is not a robot": Case("elbow.urdf", "<robot name=\"elbow\">", "<robot>",
                                says=("URDF",)),
    "actuator YAML missing": Case("actuators.yaml", None, says=("not found",)),
    "unknown actuator key in defaults": Case(
        "actuators.yaml", "  Kb: 0.01", "  Kbb: 0.01",
        says=("'defaults.Kbb'", "unknown key", "did you mean 'Kb'?"), says_line_of="Kbb"),
    "unknown top-level actuator key": Case(
        "actuators.yaml", "static_friction: tanh", "static_fricton: tanh",
        says=("'static_fricton'", "did you mean 'static_friction'?")),
    "unknown robot.yaml key": Case(
        "robot.yaml", "gravity:", "gravty:", says=("'gravty'", "did you mean 'gravity'?"),
        says_line_of="gravty"),
    "unknown task key": Case(
        "robot.yaml", "  axes: [x, y]", "  axis: [x, y]", says=("'task.axis'",)),
    "actuator joint not in the URDF": Case(
        "actuators.yaml", "  joint2:", "  joint3:\n    Fd: 1.0\n  joint2:",
        says=("'joint3'", "joints.joint3", "joint1, joint2")),
    "joint without a drive": Case(
        "actuators.yaml", "  joint2:\n    Td: {constant: 10.0}", "",
        says=("joint 'joint2'", "no drive")),
    "missing motor parameter": Case(
        "actuators.yaml", "  Kb: 0.01", "", says=("'joints.joint1.Kb'", "not set")),
    "R = 0": Case(
        "actuators.yaml", "    Td: {constant: 10.0}", "    Td: {constant: 10.0}\n    R: 0.0",
        says=("'joints.joint2.R'", "joint 'joint2'", "must be > 0", "got 0.0")),
    "R < 0": Case(
        "actuators.yaml", "    Td: {amplitude: 10.0, omega: 1.0}",
        "    Td: {amplitude: 10.0, omega: 1.0}\n    R: -2.0",
        says=("'joints.joint1.R'", "joint 'joint1'", "must be > 0", "got -2.0")),
    "r = 0": Case(
        "actuators.yaml", "  joint1:\n", "  joint1:\n    r: 0\n",
        says=("'joints.joint1.r'", "gear ratio", "must be > 0")),
    "Fd < 0": Case(
        "actuators.yaml", "  joint2:\n", "  joint2:\n    Fd: -1.0\n",
        says=("'joints.joint2.Fd'", "must be >= 0")),
    "link mass 0": Case(
        "elbow.urdf", '<mass value="6"/>', '<mass value="0"/>',
        says=("link 'link2'", "mass must be > 0")),
    "link mass < 0": Case(
        "elbow.urdf", '<mass value="15"/>', '<mass value="-15"/>',
        says=("link 'link1'", "mass must be > 0", "-15")),
    "inertia not positive definite": Case(
        "elbow.urdf", 'izz="2"', 'izz="-2"', says=("link 'link2'", "inertia is not physical")),
    "inertia breaks the triangle inequality": Case(
        "elbow.urdf", 'ixx="0.5" ixy="0" ixz="0" iyy="5"', 'ixx="0.5" ixy="0" ixz="0" iyy="1"',
        says=("link 'link1'", "inertia is not physical")),
    "task frame not in the model": Case(
        "robot.yaml", "frame: tip ", "frame: tool0 ", error=FrameNotFound,
        says=("'tool0'", "'task.frame'", "frames that exist:", "tip", "link2", "joint1")),
    "YAML syntax error": Case(
        "actuators.yaml", "  Kb: 0.01", "  Kb: 0.01: 2", says=("YAML syntax error",),
        says_line_of="Kb: 0.01: 2"),
    "YAML bracket left open": Case(
        "actuators.yaml", "  Km: 0.01", "  Km: [0.01", says=("YAML syntax error",),
        says_line_of="Km: [0.01"),
    # the URDF's tree and numbers, read by tdbs before Pinocchio (tdbs/model/urdf.py)
    "two root links": Case(
        "elbow.urdf", '<link name="tip">', '<link name="stray"/>\n  <link name="tip">',
        says=("2 root links", "'base_link', 'stray'", "attach 'stray' with a joint")),
    "NaN in an origin": Case(
        "elbow.urdf", '<origin xyz="1 0 0" rpy="0 0 0"/>', '<origin xyz="nan 0 0" rpy="0 0 0"/>',
        says=("joint 'joint2' <origin>", 'xyz="nan 0 0"', "finite"),
        says_line_of='xyz="nan 0 0"'),
    "infinite mass": Case(
        "elbow.urdf", '<mass value="6"/>', '<mass value="inf"/>',
        says=("link 'link2' <mass>", 'value="inf"', "finite"), says_line_of='value="inf"'),
    "inertia not a number": Case(
        "elbow.urdf", 'izz="2"', 'izz="two"', says=("link 'link2' <inertia>", 'izz="two"')),
    "link defined twice": Case(
        "elbow.urdf", '<link name="tip">', '<link name="link1"/>\n  <link name="tip">',
        says=("link 'link1' is defined twice", "first at line 30")),
    "joint defined twice": Case(
        "elbow.urdf", '<joint name="tip_joint"', '<joint name="joint1"',
        says=("joint 'joint1' is defined twice", "first at line 23"),
        says_line_of='<joint name="joint1" type="fixed"'),
    "revolute joint without limit": Case(
        "elbow.urdf", '<limit lower="-6.283185307179586" upper="6.283185307179586" effort="1000"'
        ' velocity="10"/>\n  </joint>\n  <link name="link2">', '</joint>\n  <link name="link2">',
        says=("revolute joint 'joint2' has no <limit>", "effort"),
        says_line_of='<joint name="joint2"'),
    "limit without velocity": Case(
        "elbow.urdf", 'effort="1000" velocity="10"/>', 'effort="1000"/>',
        says=("joint 'joint1' <limit> has no 'velocity'",)),
    "zero axis": Case(
        "elbow.urdf", '<axis xyz="0 0 1"/>', '<axis xyz="0 0 0"/>',
        says=("joint 'joint1' has the zero axis",), says_line_of='<axis xyz="0 0 0"/>'),
    "lower limit above upper": Case(
        "elbow.urdf", 'lower="-6.283185307179586" upper="6.283185307179586"',
        'lower="1" upper="-1"', says=("joint 'joint1' has lower limit 1.0 > upper limit -1.0",)),
    "closed loop": Case(
        "elbow.urdf", "</robot>", '<joint name="brace" type="fixed"><parent link="base_link"/>'
        '<child link="tip"/></joint>\n</robot>',
        says=("link 'tip' is the child of joints 'tip_joint' and 'brace'", "closed loop"),
        says_line_of='name="brace"'),
    "joint type unknown": Case(
        "elbow.urdf", '<joint name="joint2" type="revolute">', '<joint name="joint2" type="hinge">',
        says=("joint 'joint2' has type 'hinge'", "revolute, continuous")),
    "parent link not defined": Case(
        "elbow.urdf", '<parent link="link2"/>', '<parent link="link_2"/>',
        says=("joint 'tip_joint': parent link 'link_2' is not defined",)),
    "driven joint mimics another": Case(
        "elbow.urdf", 'velocity="10"/>\n  </joint>\n  <link name="link2">',
        'velocity="10"/>\n    <mimic joint="joint1"/>\n  </joint>\n  <link name="link2">',
        says=("joint 'joint2'", "mimics joint 'joint1'", "locked_joints: {joint2: VALUE}")),
    "driven joint with an empty range": Case(
        "elbow.urdf", 'lower="-6.283185307179586" upper="6.283185307179586"',
        'lower="0" upper="0"', says=("joint 'joint1'", "lower limit = upper limit")),
    "driven joint moves no mass": Case(
        "elbow.urdf", '<inertial>\n      <origin xyz="0.5 0 0" rpy="0 0 0"/>\n      '
        '<mass value="6"/>\n      <inertia ixx="0.2" ixy="0" ixz="0" iyy="2" iyz="0" izz="2"/>\n'
        '    </inertial>', "", says=("joint 'joint2'", "moves no mass")),
    "missing mesh file": Case(
        "elbow.urdf", '<geometry><sphere radius="0.03"/></geometry>',
        '<geometry><mesh filename="meshes/tip.stl"/></geometry>',
        says=("mesh file not found", "meshes/tip.stl", "link 'tip'"), cli=False),
}


def broken(tmp_path: Path, name: str) -> tuple[Path, Case]:
    case = CASES[name]
    folder = elbow_copy(tmp_path)
    if case.old is None:
        (folder / case.file).unlink()
    else:
        edit(folder, case.file, case.old, case.new)
    return folder, case


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_robot_folder_raises_a_named_error(tmp_path, name):
    folder, case = broken(tmp_path, name)
    with pytest.raises(RobotModelError) as info:
        load_robot(folder)
    exc = info.value
    assert type(exc) is case.error
    text = str(exc)
    assert str(folder / case.file) in text
    assert exc.file == str(folder / case.file)
    for part in case.says:
        assert part in text, f"{part!r} not in {text!r}"
    if case.says_line_of is not None:
        line = line_of(folder, case.file, case.says_line_of)
        assert re.search(rf"\bline {line}\b", text), f"line {line} not in {text!r}"
    assert "\n" not in text


def test_missing_robot_folder(tmp_path):
    folder = tmp_path / "no_such_robot"
    with pytest.raises(RobotModelError) as info:
        load_robot(folder)
    assert "no_such_robot" in str(info.value)
    assert "not found" in str(info.value)


def test_mesh_check_can_be_skipped(tmp_path):
    folder, _ = broken(tmp_path, "missing mesh file")
    robot = load_robot(folder, check_meshes=False)
    assert robot.n == 2


def test_the_copied_elbow_loads(tmp_path):
    # Control for every case above: the unbroken copy is a valid robot.
    robot = load_robot(elbow_copy(tmp_path))
    assert robot.joint_names == ("joint1", "joint2")
    assert list(robot.K) == [1.0, 1.0]


# --- defects found while writing these tests (see the report of issue 2) --------------------
@pytest.mark.parametrize(("old", "new", "key", "suggestion"), [
    ("    Td: {constant: 10.0}", "    Kmm: 1.0", "'joints.joint2.Kmm'", "did you mean 'Km'?"),
    ("{constant: 10.0}", "{constnt: 10.0}", "'joints.joint2.Td.constnt'",
     "did you mean 'constant'?"),
])
def test_unknown_key_inside_a_joint_entry_suggests_the_closest_key(tmp_path, old, new, key,
                                                                   suggestion):
    folder = elbow_copy(tmp_path)
    edit(folder, "actuators.yaml", old, new)
    with pytest.raises(RobotModelError) as info:
        load_robot(folder)
    assert key in str(info.value)
    assert suggestion in str(info.value)


def test_bad_default_names_the_defaults_key(tmp_path):
    # The bad value is written under 'defaults:', so that is the key to name, not
    # 'joints.joint1.R', which does not exist in the file.
    folder = elbow_copy(tmp_path)
    edit(folder, "actuators.yaml", "  R: 1.0", "  R: -1.0")
    with pytest.raises(RobotModelError) as info:
        load_robot(folder)
    assert "'defaults.R'" in str(info.value)


MALFORMED_XML = '<?xml version="1.0"?>\n<robot name="elbow">\n  <link name="a">\n</robot\n'


def test_malformed_urdf_names_the_file_and_line(tmp_path):
    folder = elbow_copy(tmp_path)
    (folder / "elbow.urdf").write_text(MALFORMED_XML, encoding="utf-8")
    with pytest.raises(RobotModelError) as info:
        load_robot(folder)
    text = str(info.value)
    assert str(folder / "elbow.urdf") in text
    assert re.search(r"\bline [45]\b", text), text  # the unclosed <link> / the cut </robot


def test_cli_malformed_urdf_prints_one_line(tmp_path):
    # In a subprocess: the library's own log lines and Pinocchio's C++ messages go to the
    # process's stderr, which capsys does not see.
    folder = elbow_copy(tmp_path)
    (folder / "elbow.urdf").write_text(MALFORMED_XML, encoding="utf-8")
    done = subprocess.run([sys.executable, "-m", "tdbs.cli", "info", str(folder)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 4
    assert done.stdout == ""
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("tdbs: error: ") and "elbow.urdf" in lines[0]


# --- the command line -----------------------------------------------------------------------
CLI_CASES = sorted(name for name, case in CASES.items() if case.cli)


@pytest.mark.parametrize("name", CLI_CASES)
def test_cli_info_on_a_bad_folder_prints_one_line(tmp_path, capsys, name):
    folder, case = broken(tmp_path, name)
    code = main(["info", str(folder)])
    captured = capsys.readouterr()
    assert code == 4 == RobotModelError.exit_code
    assert "robot model error" in EXIT_CODES[code]
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("tdbs: error: ")
    assert str(folder / case.file) in lines[0]
    assert "Traceback" not in captured.err


def test_cli_info_on_a_missing_folder(tmp_path, capsys):
    code = main(["info", str(tmp_path / "no_such_robot")])
    captured = capsys.readouterr()
    assert code == 4
    lines = captured.err.splitlines()
    assert len(lines) == 1 and "no_such_robot" in lines[0]


def test_cli_info_on_the_elbow(capsys):
    code = main(["info", str(ELBOW)])
    captured = capsys.readouterr()
    assert code == 0
    assert captured.err == ""
    out = captured.out
    assert "K [N·m/V]" in out and "B [N·m·s/rad]" in out and "Jm/r² [kg·m²]" in out
    # Each joint has two rows: limits and body mass, then the drive constants.
    for joint, mass in (("joint1", 15.0), ("joint2", 6.0)):
        rows = [line.split()[1:] for line in out.splitlines() if line.startswith(joint + " ")]
        assert len(rows) == 2
        limits, constants = rows
        assert float(limits[2]) == mass  # [kg]
        K, B, Ja, u_max, Fd, Fs = map(float, constants)
        assert (K, B, Ja, u_max, Fd, Fs) == (1.0, 101.0, 1.0, 150.0, 1.0, 1.0)
    assert "tanh (v_s = 0.01 rad/s)" in out


# --- the URDF's tree: cases that need more than one edit ------------------------------------
def _chain(depth: int) -> str:
    """A URDF of ``depth`` fixed links under one revolute joint (Pinocchio's reader recurses
    per link: a few thousand overflow its stack)."""
    inertial = ('<inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" '
                'iyz="0"/></inertial>')
    parts = ['<robot name="deep"><link name="l0"/>',
             '<joint name="j0" type="revolute"><parent link="l0"/><child link="l1"/>'
             '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>',
             f'<link name="l1">{inertial}</link>']
    for i in range(1, depth):
        parts.append(f'<joint name="f{i}" type="fixed"><parent link="l{i}"/>'
                     f'<child link="l{i + 1}"/><origin xyz="0 0 0.01"/></joint>'
                     f'<link name="l{i + 1}">{inertial}</link>')
    return "\n".join(parts + ["</robot>"])


def _one_joint_robot(tmp_path: Path, urdf: str, frame: str = "l1") -> Path:
    folder = tmp_path / "arm"
    folder.mkdir(parents=True)
    (folder / "arm.urdf").write_text(urdf, encoding="utf-8")
    (folder / "robot.yaml").write_text(f"urdf: arm.urdf\ntask: {{frame: {frame}, axes: [x]}}\n")
    (folder / "actuators.yaml").write_text(
        "defaults: {r: 10, Jm: 1.0e-4, R: 1.0, Km: 0.1, Kb: 0.1, Bm: 0.0, u_max: 24}\n"
        "joints: {j0: {}}\n")
    return folder


def test_a_chain_deeper_than_tdbs_reads_is_refused_not_a_crash(tmp_path, capsys):
    from tdbs.model.urdf import MAX_DEPTH

    assert load_robot(_one_joint_robot(tmp_path / "ok", _chain(50))).n == 1  # control
    folder = _one_joint_robot(tmp_path, _chain(5000))   # Pinocchio alone: SIGSEGV
    assert main(["info", str(folder)]) == 4
    err = capsys.readouterr().err
    assert f"5001 links deep, more than the {MAX_DEPTH}" in err and "arm.urdf" in err


def test_a_urdf_without_a_movable_joint_says_so_not_the_actuator_file(tmp_path):
    folder = elbow_copy(tmp_path)
    edit(folder, "elbow.urdf", 'name="joint1" type="revolute"', 'name="joint1" type="fixed"')
    edit(folder, "elbow.urdf", 'name="joint2" type="revolute"', 'name="joint2" type="fixed"')
    with pytest.raises(RobotModelError, match="has no movable joint") as info:
        load_robot(folder)
    assert info.value.file == str(folder / "elbow.urdf")


def test_locking_every_joint_names_locked_joints(tmp_path):
    folder = elbow_copy(tmp_path)
    edit(folder, "robot.yaml", "gravity:", "locked_joints: {joint1: 0.0, joint2: 0.0}\ngravity:")
    with pytest.raises(RobotModelError) as info:
        load_robot(folder)
    assert "has no joint left to drive" in str(info.value)
    assert info.value.key == "locked_joints" and info.value.file == str(folder / "robot.yaml")


def test_a_locked_mimic_joint_is_fine(tmp_path):
    # a gripper's second finger mimics the first: locked, it needs no motor of its own
    folder = elbow_copy(tmp_path)
    edit(folder, "elbow.urdf", 'velocity="10"/>\n  </joint>\n  <link name="link2">',
         'velocity="10"/>\n    <mimic joint="joint1"/>\n  </joint>\n  <link name="link2">')
    edit(folder, "robot.yaml", "gravity:", "locked_joints: {joint2: 0.5}\ngravity:")
    edit(folder, "actuators.yaml", "  joint2:\n    Td: {constant: 10.0}", "")
    assert load_robot(folder).joint_names == ("joint1",)


def test_a_link_and_a_joint_of_the_same_name_mean_the_link(tmp_path):
    # ROS URDFs often name a fixed joint like its child link (the Unitree Z1's gripperStator):
    # Pinocchio then has two frames of that name; the task frame is the link's.
    folder = elbow_copy(tmp_path)
    edit(folder, "elbow.urdf", '<joint name="tip_joint" type="fixed">',
         '<joint name="tip" type="fixed">')
    edit(folder, "elbow.urdf", '<origin xyz="1 0 0" rpy="0 0 0"/>\n  </joint>\n  <link name="tip">',
         '<origin xyz="1 0 0" rpy="0 0 0"/>\n  </joint>\n  <joint name="end" type="fixed">\n'
         '    <parent link="tip"/><child link="end"/><origin xyz="0.2 0 0"/>\n  </joint>\n'
         '  <link name="end"/>\n  <link name="tip">')
    robot = load_robot(folder)
    frames = [f for f in robot.model.frames if f.name == "tip"]
    assert len(frames) == 2  # the joint's and the link's
    assert robot.model.frames[robot.frame_id].type == pin.FrameType.BODY
    q = np.array([0.3, -0.7])
    x = robot.task_position(q)
    l1 = l2 = 1.0  # Table 1: the tip of link 2
    expected = [l1 * np.cos(q[0]) + l2 * np.cos(q[0] + q[1]),
                l1 * np.sin(q[0]) + l2 * np.sin(q[0] + q[1])]
    assert np.allclose(x, expected, atol=1e-12)


def test_what_urdfdom_prints_is_the_message_not_noise_on_stderr(tmp_path, capfd, monkeypatch):
    # A URDF that passed tdbs's own check but that urdfdom refuses (here: the check is
    # skipped) gives urdfdom's reason in the one line, and nothing else on file descriptor 2.
    from tdbs.model import loading
    from tdbs.model.urdf import UrdfFacts

    monkeypatch.setattr(loading, "check_urdf", lambda *args, **kwargs: UrdfFacts())
    folder = elbow_copy(tmp_path)
    edit(folder, "elbow.urdf", '<axis xyz="0 0 1"/>', '<axis xyz="0 0 one"/>')
    assert main(["info", str(folder)]) == 4
    err = capfd.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert "Pinocchio cannot build the model: urdfdom says" in err and "axis" in err, err


def test_a_point_mass_and_a_material_defined_in_a_visual_are_accepted(tmp_path):
    # Baxter's and Talos's force-sensor links are point masses, a thin rod has one zero moment
    # (finger_edu); the Allegro hand defines 'black' in its palm's visual and names it after
    folder = elbow_copy(tmp_path)
    edit(folder, "elbow.urdf", '<inertia ixx="0.2" ixy="0" ixz="0" iyy="2" iyz="0" izz="2"/>',
         '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>')
    edit(folder, "elbow.urdf", '<inertia ixx="0.5" ixy="0" ixz="0" iyy="5" iyz="0" izz="5"/>',
         '<inertia ixx="0" ixy="0" ixz="0" iyy="5" iyz="0" izz="5"/>')
    edit(folder, "elbow.urdf", '<material name="orange"/>',
         '<material name="lit"><color rgba="1 1 0 1"/></material>')
    edit(folder, "elbow.urdf", '<material name="grey"/>\n    </visual>\n  </link>\n</robot>',
         '<material name="lit"/>\n    </visual>\n  </link>\n</robot>')
    robot = load_robot(folder)
    q = np.array([0.3, -0.7])
    # link 2 a point mass at lc2 = 0.5 m: D22 = m2 lc2² + Jr = 6 · 0.25 + 1 [kg·m²]
    assert robot.inertia(q)[1, 1] == pytest.approx(6 * 0.25 + 1.0, abs=1e-12)


def test_a_local_folder_that_hides_a_shipped_robot_is_named(tmp_path, monkeypatch):
    # a bare name is the current folder's first: an empty 'elbow/' there hides the shipped arm
    monkeypatch.chdir(tmp_path)
    (tmp_path / "elbow").mkdir()
    with pytest.raises(RobotModelError, match="hides the shipped robot 'elbow'"):
        load_robot("elbow")
    monkeypatch.chdir(tmp_path / "elbow")
    assert load_robot("elbow").n == 2            # elsewhere, the shipped one
