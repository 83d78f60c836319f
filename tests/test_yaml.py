"""Reading files: every file tdbs reads as YAML (run configs, robot.yaml, actuator files) goes
through one reader (tdbs/_yaml.py) that refuses, with one line naming the file, what it cannot
read: missing files, folders, binary, UTF-16 or Latin-1 text, duplicate keys, alias bombs and
self-referencing aliases (issue #13). The CLI's exit code is the file's kind: 3 for a run
config, 4 for a robot's files."""

import shutil
import time

import pytest
from conftest import CONFIGS, ELBOW
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tdbs.cli import main

BOMB = "".join(
    f"{name}: &{name} [" + ", ".join([f"*{prev}"] * 9 if prev else ['"lol"'] * 9) + "]\n"
    for prev, name in zip([None, *"abcdefg"], "abcdefgh", strict=True))

BROKEN = {
    "a folder": None,
    "binary": b"\x00\x01\x02robot: x\n",
    "UTF-16": "robot: x\n".encode("utf-16"),
    "Latin-1 comment": "# caf\xe9\nrobot: x\n".encode("latin-1"),
    "duplicate key": b"robot: a\nrobot: b\n",
    "alias bomb": BOMB.encode(),
    "self-reference": b"robot: &r [*r]\n",
    "5000-digit integer": b"robot: x\nrho: " + b"9" * 5000 + b"\n",
}

MESSAGES = {
    "a folder": "is a folder, not a file", "binary": "is binary, not UTF-8 text",
    "UTF-16": "is UTF-16, not UTF-8 text", "Latin-1 comment": "byte 0xe9 at line 1",
    "duplicate key": "given twice, at lines 1 and 2", "alias bomb": "expands to more than",
    "self-reference": "refers to the value that contains it",
    "5000-digit integer": "line 2, column 6: an integer of 5000 digits",
}


def _write(path, content):
    if content is None:
        path.mkdir()
    else:
        path.write_bytes(content)


def _one_line_error(capsys, name):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("tdbs: error: "), err
    assert "Traceback" not in err and "internal error" not in err
    assert name in err
    return err


@pytest.mark.parametrize("case", BROKEN, ids=list(BROKEN))
def test_a_broken_run_config_is_one_clear_line(tmp_path, capsys, case):
    path = tmp_path / "run.yaml"
    _write(path, BROKEN[case])
    start = time.perf_counter()
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 3
    # the message says the guard refused it; a bomb expanded (43 M values) would hang or
    # exhaust the memory: a generous limit, for that only, not for a busy machine
    assert time.perf_counter() - start < 300.0
    err = _one_line_error(capsys, "run.yaml")
    assert MESSAGES[case] in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("case", BROKEN, ids=list(BROKEN))
def test_a_broken_actuator_file_is_one_clear_line(tmp_path, capsys, case):
    robot = tmp_path / "elbow"
    shutil.copytree(ELBOW, robot)
    (robot / "actuators.yaml").unlink()
    _write(robot / "actuators.yaml", BROKEN[case])
    assert main(["info", str(robot)]) == 4
    err = _one_line_error(capsys, "actuators.yaml")
    assert MESSAGES[case] in err


def test_duplicate_key_in_a_nested_section_names_its_path(tmp_path, capsys):
    text = (CONFIGS / "elbow.yaml").read_text(encoding="utf-8")
    text = text.replace("  rho: 5.0", "  rho: 5.0\n  rho: 50.0")
    path = tmp_path / "elbow.yaml"
    path.write_text(text.replace("../robots/elbow", str(ELBOW)), encoding="utf-8")
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 3
    err = _one_line_error(capsys, "key 'controller.rho'")
    assert "given twice" in err


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(content=st.one_of(st.binary(max_size=64), st.text(max_size=64).map(str.encode)))
def test_any_bytes_as_a_config_get_a_documented_exit_and_one_line(tmp_path, capsys, content):
    path = tmp_path / "any.yaml"
    path.write_bytes(content)
    code = main(["run", str(path), "--out", str(tmp_path / "out"), "--no-plots"])
    assert code in (3, 4, 5), code
    _one_line_error(capsys, "any.yaml")


def test_an_unknown_actuator_joint_is_named_with_the_closest_driven_one(tmp_path, capsys):
    robot = tmp_path / "elbow"
    shutil.copytree(ELBOW, robot)
    path = robot / "actuators.yaml"
    path.write_text(path.read_text(encoding="utf-8").replace("  joint2:", "  Joint2:"),
                    encoding="utf-8")
    assert main(["info", str(robot)]) == 4
    err = _one_line_error(capsys, "joint 'Joint2'")
    assert "is not a driven joint of the robot's model (did you mean 'joint2'?" in err


def test_a_locked_joint_listed_among_the_drives_says_it_is_locked(tmp_path, capsys):
    robot = tmp_path / "panda"
    shutil.copytree(CONFIGS.parent / "robots" / "panda", robot)
    path = robot / "actuators.yaml"
    path.write_text(path.read_text(encoding="utf-8") + "  panda_finger_joint1: {}\n",
                    encoding="utf-8")
    assert main(["info", str(robot)]) == 4
    err = _one_line_error(capsys, "joint 'panda_finger_joint1'")
    assert "is locked (robot.yaml locked_joints) and needs no drive" in err
