"""Every way to run the same thing gives the same answer: the CLI and the Python API, a run
from the source folder and one from another folder, the Python and the compiled backend
(tests/cross/test_backends.py holds the last pair)."""

import os
import subprocess
import sys

import numpy as np
from conftest import CONFIGS

from tdbs import Result, build, load_config
from tdbs.cli import main

OVERRIDES = ["--set", "simulation.duration=1.0"]


def _api_run():
    return build(load_config(CONFIGS / "elbow.yaml", [("simulation.duration", 1.0)])).simulate()


def _same(a: Result, b: Result) -> None:
    assert a.summary["status"] == b.summary["status"] == "ok"
    assert a.summary["backend"] == b.summary["backend"]
    for key in ("t", "q", "dq", "x", "u", "h_hat", "error_norm"):
        np.testing.assert_array_equal(a.arrays[key], b.arrays[key], err_msg=key)


def test_cli_and_api_give_the_same_arrays(tmp_path):
    out = tmp_path / "cli"
    assert main(["run", str(CONFIGS / "elbow.yaml"), "--out", str(out), "--no-plots",
                 *OVERRIDES]) == 0
    _same(Result.load(out), _api_run())


def test_a_run_from_another_folder_equals_one_from_the_source_folder(tmp_path):
    """`tdbs run` in a fresh process whose working folder is not the checkout: the config's
    relative robot path resolves from the config's folder, and the numbers are the same."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    done = subprocess.run([sys.executable, "-m", "tdbs.cli", "run",
                           str(CONFIGS / "elbow.yaml"), "--out", "here", "--no-plots",
                           *OVERRIDES], cwd=elsewhere, capture_output=True, text=True,
                          env=os.environ.copy(), timeout=120)
    assert done.returncode == 0, done.stderr
    _same(Result.load(elsewhere / "here"), _api_run())


def test_a_shipped_name_and_its_path_give_the_same_run(tmp_path):
    by_name = build(load_config("elbow", [("simulation.duration", 1.0)])).simulate()
    _same(by_name, _api_run())


def test_cli_and_api_give_the_same_error(tmp_path, capsys):
    import pytest

    from tdbs import TdbsError, load_robot

    cases = [(["run", str(CONFIGS / "elbow.yaml"), "--set", "controller.rhoo=1"],
              lambda: load_config(CONFIGS / "elbow.yaml", [("controller.rhoo", 1)])),
             (["info", str(tmp_path / "missing")], lambda: load_robot(tmp_path / "missing")),
             (["check", str(CONFIGS / "elbow.yaml"), "--set", "plant.obstacle=null",
               "--set", "plant.static_friction=frictionloss"],
              lambda: load_config(CONFIGS / "elbow.yaml",
                                  [("plant.obstacle", None),
                                   ("plant.static_friction", "frictionloss")]))]
    for argv, api in cases:
        code = main(argv)
        err = capsys.readouterr().err.strip()
        with pytest.raises(TdbsError) as info:
            api()
        assert err == f"tdbs: error: {info.value}" and code == info.value.exit_code


def test_cli_check_and_the_python_check_agree(capsys):
    from tdbs.check import check_config

    assert main(["check", str(CONFIGS / "elbow_singular.yaml")]) == 16
    out = capsys.readouterr().out.splitlines()
    report = check_config(CONFIGS / "elbow_singular.yaml")
    assert out[-1] == report.verdict()
    assert out[1:-1] == report.table().splitlines()
