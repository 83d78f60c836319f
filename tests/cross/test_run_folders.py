"""A run folder says how to make it again (issue #14): its ``config.yaml`` re-runs to the same
arrays from any folder, its summary records the versions, command and commit, its
``result.npz`` names its columns, and a run made in Python can be replayed from its folder.
The shipped configs and robots are found by name from any folder."""

import json
import os

import numpy as np
import pinocchio as pin
import pytest
from conftest import CONFIGS, ELBOW

from tdbs import Circle, TDCBackstepping, load_robot, simulate
from tdbs.cli import main
from tdbs.model import Uncertainty, estimate, load_arm
from tdbs.results import Result


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A short run of the shipped elbow config, by name, with an override."""
    folder = tmp_path_factory.mktemp("runs") / "first"
    assert main(["run", "elbow", "--out", str(folder), "--no-plots", "--set",
                 "simulation.duration=0.3", "--set", "controller.rho=6"]) == 0
    return folder


def test_config_yaml_runs_again_to_the_same_arrays_from_another_folder(run, tmp_path,
                                                                         monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)            # not the checkout: the config's paths are absolute
    assert main(["run", str(run / "config.yaml"), "--out", "again", "--no-plots"]) == 0
    first, again = Result.load(run), Result.load(tmp_path / "again")
    assert set(first.arrays) == set(again.arrays)
    for name in first.arrays:
        assert np.array_equal(first.arrays[name], again.arrays[name]), name
    assert again.summary["config"]["controller"]["rho"] == 6.0  # the override is in it


def test_the_summary_records_what_made_the_run(run):
    summary = json.loads((run / "summary.json").read_text())
    made = summary["provenance"]
    assert made["pinocchio"] == pin.__version__ and made["numpy"] == np.__version__
    assert made["command"][:3] == ["tdbs", "run", "elbow"]
    assert made["command"][-2:] == ["--set", "controller.rho=6"]
    assert made["date_utc"].endswith("+00:00")
    assert made["commit"] is None or len(made["commit"].split("+")[0]) == 40
    assert summary["backend"]["controller"] in ("python", "compiled")
    assert summary["joints"] == ["joint1", "joint2"] and summary["joint_units"] == ["rad"] * 2
    assert summary["robot_path"] == str(ELBOW.resolve())


def test_result_npz_names_its_columns_with_units(run):
    with np.load(run / "result.npz") as data:
        columns = json.loads(str(data["columns"]))
    assert columns["q"] == [["joint1", "rad"], ["joint2", "rad"]]
    assert columns["dq"] == [["joint1", "rad/s"], ["joint2", "rad/s"]]
    assert columns["u"] == [["joint1", "V"], ["joint2", "V"]]
    assert columns["x"] == [["x", "m"], ["y", "m"]] and columns["t"] == [["t", "s"]]
    assert "columns" not in Result.load(run).arrays   # labels, not a time series


def test_a_run_made_in_python_can_be_replayed_by_the_command(tmp_path, capsys):
    arm = load_arm(ELBOW / "elbow.urdf", ELBOW / "actuators.yaml", frame="tip",
                   axes=("x", "y"), gravity=(0.0, -9.8, 0.0))
    for robot, name in ((load_robot(ELBOW), "folder"), (arm, "arm")):
        estimated = estimate(robot, Uncertainty.links(0.9))
        controller = TDCBackstepping(estimated, period=1e-3)
        circle = Circle((0.95, 0.95), 0.05, omega=-3.0, phase=np.pi / 2)
        result = simulate(robot, controller, circle, duration=0.2, q0=[1.2, -1.6])
        folder = result.save(tmp_path / name)
        assert main(["replay", str(folder), "--html", str(tmp_path / f"{name}.html")]) == 0
        assert (tmp_path / f"{name}.html").stat().st_size > 10_000
    assert not (tmp_path / "folder" / "config.yaml").exists()  # no config: nothing to re-run


def test_shipped_names_work_from_any_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    for name in ("elbow", "panda", "ur5", "planar3"):
        assert f"  {name} " in out
    assert "anymal" not in out and "talos," not in out.replace("talos_arm", "")  # floating
    assert main(["info", "panda"]) == 0
    assert "panda_hand_tcp" in capsys.readouterr().out
    assert main(["run", "nonesuch", "--out", "x"]) == 3
    err = capsys.readouterr().err
    assert "is neither a file nor a config tdbs ships" in err and "elbow_transpose" in err


def test_init_copies_a_config_and_its_robot_that_then_run(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["init", "study", "--from", "panda_pose"]) == 0
    robot = tmp_path / "study" / "robots" / "panda_pose"
    assert (robot / "actuators.yaml").exists()   # panda_pose's ../panda/actuators.yaml
    assert "robot: robots/panda_pose" in (tmp_path / "study" / "panda_pose.yaml").read_text()
    assert load_robot(robot).n == 7
    assert main(["init", "study", "--from", "panda_pose"]) == 14   # not over the copy
    assert "exists already" in capsys.readouterr().err
    assert main(["init", "elbow_study"]) == 0
    assert main(["run", "elbow_study/elbow.yaml", "--out", "r", "--no-plots", "--set",
                 "simulation.duration=0.05"]) == 0


def test_version_and_python_m(capsys):
    import subprocess
    import sys

    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.startswith("tdbs ")
    done = subprocess.run([sys.executable, "-m", "tdbs", "robots"], capture_output=True,
                          text=True, timeout=120, cwd=os.path.dirname(CONFIGS))
    assert done.returncode == 0 and "shipped robots" in done.stdout


def _command_names():
    import argparse

    from tdbs.cli import _parser

    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sorted(sub.choices)


@pytest.mark.parametrize("command", _command_names())
def test_each_command_help_has_an_example_and_a_docs_page_that_exists(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    out = capsys.readouterr().out
    assert f"example:\n  tdbs {command}" in out
    page = out.rsplit("docs: ", 1)[1].split()[0]
    assert (CONFIGS.parent / page).is_file(), page


def test_the_run_config_chooses_the_task_of_a_robot_folder(tmp_path):
    # the UR5 folder has a pose task; a run config makes it a 3-D position task instead
    from tdbs import build, load_config

    config = load_config(CONFIGS / "ur5.yaml", [("task.kind", "position"),
                                                 ("trajectory.orientation", None)])
    experiment = build(config)
    assert experiment.plant.task.kind == "position" and experiment.plant.m == 3
    assert experiment.estimated.task == experiment.plant.task
    assert experiment.plant.task.frame == "tool0"
    swapped = build(load_config(CONFIGS / "planar3.yaml", [("task.axes", ["y", "x"]),
                                                           ("simulation.check_workspace",
                                                            False)]))
    assert swapped.plant.task.axes == ("y", "x")


def test_a_replay_uses_the_task_the_run_config_chose(tmp_path):
    from tdbs.replay import robot_of

    out = tmp_path / "run"
    assert main(["run", "ur5", "--out", str(out), "--no-plots", "--set", "task.kind=position",
                 "--set", "trajectory.orientation=null", "--set",
                 "simulation.duration=0.05"]) == 0
    robot = robot_of(Result.load(out))
    assert robot.task.kind == "position" and robot.m == 3     # robot.yaml's is a pose task
