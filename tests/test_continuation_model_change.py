"""A run folder records the sha256 of its robot's files and config; 'tdbs continue' refuses a
run whose model changed since (ContinueError, exit 8) unless --allow-model-change."""

import shutil

import pytest
from conftest import CONFIGS, ELBOW

from tdbs.cli import main
from tdbs.continuation import continue_run
from tdbs.errors import ContinueError


@pytest.fixture
def run(tmp_path):
    """A short run of a copy of the elbow robot, and that copy's folder."""
    robot = tmp_path / "elbow"
    shutil.copytree(ELBOW, robot)
    out = tmp_path / "F"
    assert main(["run", str(CONFIGS / "elbow.yaml"), "--out", str(out), "--no-plots",
                 "--set", "simulation.duration=0.2", "--set", f"robot={robot}"]) == 0
    return out, robot


def test_the_run_records_the_hash_of_each_model_file(run):
    import json

    out, robot = run
    files = json.loads((out / "summary.json").read_text())["model_files"]
    assert {str((robot / name).resolve()) for name in
            ("robot.yaml", "elbow.urdf", "actuators.yaml")} | {
        str((CONFIGS / "elbow.yaml").resolve())} == set(files)


@pytest.mark.parametrize("name", ["elbow.urdf", "actuators.yaml", "robot.yaml"])
def test_continue_is_refused_after_a_robot_file_was_edited(run, name, capsys):
    out, robot = run
    with open(robot / name, "a") as f:
        f.write("\n<!-- edited -->\n" if name.endswith(".urdf") else "\n# edited\n")
    code = main(["continue", str(out), "--until", "0.3", "--no-plots"])
    assert code == ContinueError.exit_code == 8
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert f"the model changed since this run: {(robot / name).resolve()}" in line
    assert "--allow-model-change" in line
    with pytest.raises(ContinueError, match="the model changed"):     # the Python API too
        continue_run(out, until=0.3)
    assert main(["continue", str(out), "--until", "0.3", "--no-plots",
                 "--allow-model-change"]) == 0


def test_an_unchanged_model_continues(run):
    out, _ = run
    assert main(["continue", str(out), "--until", "0.3", "--no-plots"]) == 0
