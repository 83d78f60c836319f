"""The command line: runs, overrides recorded, refusals, one-line errors with exit codes."""

import json

import numpy as np
import pytest
from conftest import CONFIGS, ELBOW

from tdbs.cli import main
from tdbs.results import Result

SHORT = ["--set", "simulation.duration=0.3", "--no-plots"]


def test_run_writes_the_run_folder(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", str(CONFIGS / "elbow.yaml"), "--out", str(out),
                 "--set", "simulation.duration=0.3"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in ("status", "max_error_m", "rms_error_m", "max_abs_u_V", "saturation_fraction",
                "duration_s", "steps", "wall_time_s", "real_time_factor"):
        assert key in summary
    assert summary["status"] == "ok" and summary["steps"] == 301
    result = Result.load(out)
    for name in ("t", "q", "dq", "x", "x_des", "u", "error_norm"):
        assert result.arrays[name].shape[0] == 301
    np.testing.assert_allclose(result.error_norm,
                               np.linalg.norm(result.x - result.x_des, axis=1))
    for png in ("path.png", "voltages.png", "error.png"):
        assert (out / png).stat().st_size > 10_000
    assert "tracking error" in capsys.readouterr().out


def test_overrides_are_applied_and_recorded(tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(CONFIGS / "elbow.yaml"), "--out", str(out), *SHORT,
                 "--set", "controller.rho=20"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["controller"]["rho"] == 20.0
    assert "controller.rho=20" in summary["overrides"]
    assert summary["config"]["simulation"]["duration"] == 0.3


def test_second_run_into_a_folder_is_refused_without_force(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", str(CONFIGS / "elbow.yaml"), "--out", str(out), *SHORT]
    assert main(args) == 0
    before = (out / "summary.json").read_bytes()
    capsys.readouterr()
    assert main(args) == 6
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--force" in err
    assert (out / "summary.json").read_bytes() == before
    assert main([*args, "--force"]) == 0


@pytest.mark.parametrize("text,fragment", [
    ("robot: ../robots/elbow\ntrajectory: {type: circle, center: [0.95, 0.95], radius: 0.05,"
     " omega: -3}\ncontroller: {rhoo: 5}\n", "did you mean 'rho'"),
    ("robot: ../robots/elbow\ntrajectory: {type: circle, center: [0.95, 0.95], radius: 0.05,"
     " omega: -3}\ncontroller: {sigma: -1}\n", "controller.sigma"),
    ("robot: ../robots/elbow\ncontroller: {rho: 5\n", "line 2"),
    ("robot: ../robots/nowhere\ntrajectory: {type: circle, center: [0.95, 0.95], radius: "
     "0.05, omega: -3}\n", "robot folder not found"),
    ("controller: {rho: 5}\ntrajectory: {type: circle, center: [0.95, 0.95], radius: 0.05, "
     "omega: -3}\n", "'robot'"),
])
def test_bad_config_gives_one_line_and_exit_3(tmp_path, capsys, text, fragment):
    (tmp_path / "configs").mkdir()
    (tmp_path / "robots").symlink_to(ELBOW.parent)
    path = tmp_path / "configs" / "bad.yaml"
    path.write_text(text)
    code = main(["run", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 3
    assert err.count("\n") == 1 and "Traceback" not in err
    assert fragment in err and "bad.yaml" in err


@pytest.mark.parametrize("setting,fragment", [
    ("controler.rho=5", "did you mean 'controller'"),
    ("controller.rho=[1,", "does not parse"),
    ("controller.rho", "key.path=value"),
    ("controller.rho=-2", "controller.rho"),
    ("simulation.step=0.0003", "whole number"),
])
def test_bad_override_gives_one_line_and_exit_3(tmp_path, capsys, setting, fragment):
    code = main(["run", str(CONFIGS / "elbow.yaml"), "--out", str(tmp_path / "o"),
                 "--set", setting])
    err = capsys.readouterr().err
    assert code == 3 and err.count("\n") == 1 and fragment in err


def test_singular_run_exits_10_and_keeps_results(tmp_path):
    out = tmp_path / "run"
    code = main(["run", str(CONFIGS / "elbow_singular.yaml"), "--out", str(out), "--no-plots",
                 "--set", "controller.jacobian=inverse", "--set", "controller.velocity=measured",
                 "--set", "simulation.duration=6"])
    assert code == 10
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "singular"
    assert Result.load(out).t[-1] > 4.5


def test_sweep_runs_cases_and_resumes(tmp_path, capsys):
    out = tmp_path / "sweep"
    args = ["sweep", str(CONFIGS / "elbow.yaml"), "--set", "controller.rho=5,20",
            "--set", "simulation.duration=0.5", "--out", str(out), "--jobs", "2"]
    assert main(args) == 0
    table = json.loads((out / "sweep.json").read_text())
    assert [row["case"] for row in table] == ["rho=5", "rho=20"]
    assert all(row["status"] == "ok" for row in table)
    assert table[1]["max_error_m"] < table[0]["max_error_m"]
    assert (out / "errors.png").exists()
    capsys.readouterr()
    assert main(args) == 0
    assert capsys.readouterr().out.count("(resumed)") == 2


def test_sweep_records_a_failing_case_and_goes_on(tmp_path):
    out = tmp_path / "sweep"
    code = main(["sweep", str(CONFIGS / "elbow.yaml"), "--set", "controller.rho=5,-1",
                 "--set", "simulation.duration=0.2", "--out", str(out), "--jobs", "1"])
    assert code == 12
    table = json.loads((out / "sweep.json").read_text())
    assert table[0]["status"] == "ok"
    assert table[1]["status"] == "error" and "controller.rho" in table[1]["message"]


def test_info_prints_the_drive_constants(capsys):
    assert main(["info", str(ELBOW)]) == 0
    out = capsys.readouterr().out
    assert "joint1" in out and "101" in out and "tip" in out


def test_info_at_a_configuration_prints_the_task_point(capsys):
    assert main(["info", str(ELBOW), "--at", "0.0,0.0"]) == 0
    out = capsys.readouterr().out
    # q = 0: the arm lies stretched along x, tip at (l1 + l2, 0) = (2, 0) m, a singular point:
    # J = [[0, 0], [2, 1]] has singular values √5 and 0
    assert "X(q): 2.0000, 0.0000" in out
    assert "singular values of J(q): 2.236, 0" in out
    assert main(["info", str(ELBOW), "--at", "0.0"]) == 3


def test_pose_run_reports_the_orientation_error(tmp_path, capsys):
    code = main(["run", str(CONFIGS / "ur5.yaml"), "--out", str(tmp_path / "r"), *SHORT])
    out = capsys.readouterr().out
    assert code == 0 and "orientation error: max" in out and "mrad" in out


def test_a_moving_start_is_taken_from_the_config(tmp_path):
    out = tmp_path / "run"
    assert main(["run", str(CONFIGS / "elbow.yaml"), "--out", str(out), *SHORT,
                 "--set", "simulation.initial.dq0=[0.1,-0.2]"]) == 0
    np.testing.assert_allclose(Result.load(out).dq[0], [0.1, -0.2])


def test_sweep_case_names_read_as_written():
    from tdbs.sweep import make_cases

    names = [c.name for c in make_cases([CONFIGS / "elbow.yaml"],
                                        ["controller.velocity=measured,estimated",
                                         "controller.rho=5,25"])]
    assert names == ["velocity=measured,rho=5", "velocity=measured,rho=25",
                     "velocity=estimated,rho=5", "velocity=estimated,rho=25"]


def test_a_relative_path_starts_where_the_arm_is(tmp_path):
    """trajectory.relative and orientation.start: initial place the path at X(q_guess)."""
    import yaml

    from tdbs import build, load_config

    q_guess = yaml.safe_load((CONFIGS / "ur5.yaml").read_text())["simulation"]["initial"][
        "q_guess"]
    experiment = build(load_config(CONFIGS / "ur5.yaml", [
        ("trajectory.relative", True), ("trajectory.center", [-0.05, 0.0, 0.0]),
        ("trajectory.orientation.start", "initial"), ("trajectory.orientation.goal", None)]))
    # X_d(0) = X(q_guess) + center + radius·x = X(q_guess): the start solves to q_guess
    np.testing.assert_allclose(experiment.trajectory(0.0)[0],
                               experiment.plant.task_position(np.array(q_guess)), atol=1e-12)
    np.testing.assert_allclose(experiment.q0, q_guess, atol=1e-6)
