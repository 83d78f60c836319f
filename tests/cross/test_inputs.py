"""Command-line and config values that cannot make a run get one clear error, in the layer
that reads them (argparse types, the config schema), never an internal error (issue #13)."""

import numpy as np
import pinocchio as pin
import pytest
from conftest import CONFIGS

from tdbs.cli import main

ELBOW = str(CONFIGS / "elbow.yaml")


@pytest.mark.parametrize("argv, text", [
    (["sweep", ELBOW, "--jobs", "0"], "--jobs: needs at least 1, got 0"),
    (["montecarlo", ELBOW, "--jobs", "-1"], "--jobs: needs at least 1, got -1"),
    (["montecarlo", ELBOW, "--samples", "0"], "--samples: needs at least 1"),
    (["replay", "runs/x", "--port", "99999"], "a TCP port is 1 to 65535, got 99999"),
    (["continue", "runs/x", "--until", "nan"], "needs a finite time >= 0 [s], got nan"),
    (["continue", "runs/x", "--until", "inf"], "needs a finite time >= 0 [s], got inf"),
    (["check", ELBOW, "--plot", "c.jpg"], "a plot is written as png, svg, pdf"),
    (["check", ELBOW, "--monte-carlo", "-2"], "--monte-carlo: needs 0 or more, got -2"),
    (["tune", ELBOW, "--robust", "-1"], "--robust: needs 0 or more, got -1"),
])
def test_usage_errors_exit_2_naming_the_option(argv, text, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    assert text in capsys.readouterr().err


@pytest.mark.parametrize("sets, text", [
    (["name="], "key 'name': is empty"),
    (["name=''"], "a run name is one folder name"),
    (["name=/tmp/elsewhere"], "a run name is one folder name"),
    (["name=.."], "a run name is one folder name"),
    (["simulation.duration=1e12"], "more than the 5e+07 a run holds"),
    (["simulation.duration=0.0001"], "is longer than simulation.duration"),
    (["simulation.voltage_limit=0"], "Input should be a valid boolean (got 0)"),
    (["plant.saturation=1"], "Input should be a valid boolean (got 1)"),
    (["sensors.seed=-1"], "key 'sensors.seed'"),
    (["trajectory.axes=[[1,1],[0,1]]"], "must have length 1, got [1.414214 1."),
    (["trajectory.axes=[[1,0],[1,0]]"], "must be orthogonal, their dot product is 1"),
    (["trajectory.axes=[[1,0,0],[0,1,0]]"], "needs two vectors of 2 values"),
    (["simulation.duration=" + "9" * 5000], "an integer of 5000 digits"),
    (["plant.joint_limits=false"], "key 'plant.joint_limits': from --set: plant.joint_limits "
     "is a setting of the MuJoCo plant"),
])
def test_config_values_that_cannot_run_are_config_errors(tmp_path, capsys, sets, text):
    argv = ["run", ELBOW, "--out", str(tmp_path / "out")]
    for item in sets:
        argv += ["--set", item]
    assert main(argv) == 3
    err = capsys.readouterr().err
    assert text in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out" / "result.npz").exists()


def test_info_at_a_configuration_that_is_not_finite(capsys):
    assert main(["info", str(CONFIGS.parent / "robots" / "elbow"), "--at", "nan,nan"]) == 3
    assert "is not finite" in capsys.readouterr().err


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    from tdbs import load_config, run_experiment

    folder = tmp_path_factory.mktemp("inputs") / "run"
    run_experiment(load_config(CONFIGS / "elbow.yaml", [("simulation.duration", 0.2)]),
                   folder, plots=False)
    return folder


def test_replay_never_replaces_a_file_of_a_run_folder(short_run, capsys):
    """The writer refuses: summary.json stays as it was (issue #13)."""
    before = (short_run / "summary.json").read_bytes()
    assert main(["replay", str(short_run), "--html", str(short_run / "summary.json")]) == 6
    assert "would replace a file of a run folder" in capsys.readouterr().err
    assert (short_run / "summary.json").read_bytes() == before
    under_a_file = short_run / "summary.json" / "replay.html"
    # not an earlier run in the way (exit 6) but a path that cannot be written (exit 14)
    assert main(["replay", str(short_run), "--html", str(under_a_file)]) == 14
    assert "is a file, not a folder" in capsys.readouterr().err
    assert main(["replay", str(short_run), "--html", str(short_run)]) == 14
    assert "is a folder, not a file to write" in capsys.readouterr().err
    # an HTML replay there may be written, and written again
    for _ in range(2):
        assert main(["replay", str(short_run), "--html", str(short_run / "replay.html")]) == 0


def _copy_run(short_run, tmp_path):
    import shutil

    folder = tmp_path / "copy"
    shutil.copytree(short_run, folder)
    return folder


@pytest.mark.parametrize("damage, text", [
    (lambda f: (f / "result.npz").write_bytes((f / "result.npz").read_bytes()[:500]),
     "result.npz cannot be read (truncated"),
    (lambda f: (f / "checkpoint.json").write_text("[1, 2]"),
     "checkpoint.json holds a list, not the dict tdbs writes"),
    (lambda f: (f / "checkpoint.json").write_text('{"format": 2}'), "checkpoint.json lacks"),
    (lambda f: (f / "checkpoint.json").write_text(
        (f / "checkpoint.json").read_text().replace('"state": [', '"state": [NaN, ', 1)),
     "'state' holds a value that is not finite"),
    (lambda f: (f / "summary.json").write_text("{ not json"), "summary.json is not valid JSON"),
])
def test_a_damaged_run_folder_is_refused_by_continue_in_one_line(short_run, tmp_path, capsys,
                                                                damage, text):
    folder = _copy_run(short_run, tmp_path)
    (folder / "manifest.json").unlink()   # read file by file (with a manifest: exit 19)
    damage(folder)
    assert main(["continue", str(folder), "--until", "0.4"]) == 8
    err = capsys.readouterr().err
    assert text in err and len(err.strip().splitlines()) == 1, err


# --- an unreachable path says why: the joints held at a limit, position and orientation apart
def _elbow_with_joint2_limits(tmp_path, lower, upper):
    import shutil

    folder = tmp_path / "elbow"
    shutil.copytree(CONFIGS.parent / "robots" / "elbow", folder)
    urdf = folder / "elbow.urdf"
    text = urdf.read_text(encoding="utf-8")
    limits = 'lower="-6.283185307179586" upper="6.283185307179586"'
    head, joint2 = text.split('<joint name="joint2"')
    urdf.write_text(head + '<joint name="joint2"' + joint2.replace(
        limits, f'lower="{lower}" upper="{upper}"', 1), encoding="utf-8")
    return folder


def test_a_start_out_of_reach_says_no_joint_is_at_a_limit(tmp_path, capsys):
    argv = ["run", ELBOW, "--out", str(tmp_path / "out"), "--set", "trajectory.center=[2.2,0.5]"]
    assert main(argv) == 5
    err = capsys.readouterr().err
    assert "closest reach 271.25 mm away; no joint at a limit" in err, err


def test_a_start_behind_a_joint_limit_names_the_joint(tmp_path, capsys):
    # the circle needs |q2| ≈ 1.6-1.74 rad; with q2 in [-1, 1] the elbow cannot bend enough
    robot = _elbow_with_joint2_limits(tmp_path, -1.0, 1.0)
    argv = ["run", ELBOW, "--out", str(tmp_path / "out"), "--set", f"robot={robot}"]
    assert main(argv) == 5
    err = capsys.readouterr().err
    # closest: the elbow bent to its limit, |X| = √(l₁² + l₂² + 2 l₁l₂ cos 1) with l₁ = l₂ = 1 m
    gap = np.sqrt(2.0 + 2.0 * np.cos(1.0)) - np.hypot(0.95, 1.0)
    assert f"closest reach {gap * 1e3:.2f} mm away; joint2 at its lower limit -1.0000" in err
    assert "joint1" not in err, err


def test_a_path_that_leaves_the_range_of_a_joint_names_it(tmp_path):
    from tdbs import Circle, check_reachable, inverse_kinematics, load_robot
    from tdbs.errors import TaskError

    robot = load_robot(_elbow_with_joint2_limits(tmp_path, 1.0, 1.65))
    circle = Circle((0.95, 0.95), 0.05, omega=-3.0, phase=np.pi / 2)
    q0, off = inverse_kinematics(robot, circle(0.0)[0], [0.0, 1.6])
    assert off < 1e-9  # the start (|q2| = 1.62 rad) is within the range
    with pytest.raises(TaskError) as info:
        check_reachable(robot, circle, 2.0, q0)
    assert "joint2 at its upper limit 1.6500" in str(info.value)
    assert 0.0 < info.value.time < 2.0


def test_a_pose_miss_gives_millimetres_and_milliradians_apart():
    from tdbs import load_robot
    from tdbs.model.ik import distance

    robot = load_robot(CONFIGS.parent / "robots" / "ur5")
    q = np.array([0.1, -1.2, 1.4, -0.3, 1.1, 0.2])
    pose = robot.task_pose(q)
    moved = pin.SE3(pin.exp3(np.array([0.0, 0.0, 0.010])) @ pose.rotation,
                    pose.translation + np.array([0.001, 0.0, 0.0]))
    x = np.concatenate([moved.translation, pin.Quaternion(moved.rotation).coeffs()])
    assert distance(robot, q, x) == "1.00 mm and 10.00 mrad"


def test_a_check_of_several_keys_in_a_section_names_the_key_and_its_line(tmp_path, capsys):
    path = tmp_path / "run.yaml"
    path.write_text("robot: elbow\nplant:\n  static_friction: frictionloss\n")
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 3
    assert "key 'plant.static_friction': line 3:" in capsys.readouterr().err


def test_a_joint_with_one_finite_limit_is_not_reported_at_it():
    from tdbs import load_robot
    from tdbs.model.ik import miss

    robot = load_robot(CONFIGS.parent / "robots" / "elbow")
    model = robot.model
    model.upperPositionLimit[:] = np.inf          # one-sided limits: only the lower is finite
    robot.data = model.createData()
    text = miss(robot, np.array([2.0, 2.0]), robot.task_position(np.array([0.1, 0.1])))
    assert "no joint at a limit" in text, text
