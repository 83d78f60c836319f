"""Issue #20, round 3 of the hardening: every run is judged, a start outside the joint limits
is refused, the work a request may ask for is bounded (and a large one announced), the Python
API's errors name the argument, and the rest of the catalogue (sweep --out a file, continue
--until far away, a replay's arrays of different lengths, an obstacle around the tip's start,
a non-YAML actuator file)."""

import math
import re

import numpy as np
import pytest
from conftest import CONFIGS, ELBOW
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tdbs import (
    Circle,
    TDCBackstepping,
    Uncertainty,
    estimate,
    inverse_kinematics,
    load_config,
    load_robot,
    simulate,
)
from tdbs.cli import main
from tdbs.errors import (
    ArgumentError,
    ConfigError,
    ContinueError,
    ReplayError,
    RobotModelError,
    TaskError,
    TdbsError,
)

#: the paper's circle (Table 2) and the elbow's start on it, q2 < 0 (Simulation 1)
CIRCLE = Circle([0.95, 0.95], 0.05, -3.0, math.pi / 2)
Q0 = np.array([1.6208164, -1.61956566])


@pytest.fixture(scope="module")
def law34(elbow_estimated):
    return TDCBackstepping.law34(elbow_estimated)


# --- every run is judged ---------------------------------------------------------------------
def test_a_run_no_longer_than_its_transient_is_judged_over_its_whole_length(elbow, law34):
    """The error the verdict rests on is the run's own maximum (from its arrays), and the
    message says it was judged over the whole run."""
    result = simulate(elbow, law34, CIRCLE, duration=0.2, q0=Q0, transient=1.0,
                      tolerance=1e-3)
    peak = float(result.arrays["error_norm"].max())
    assert peak > 1e-3                              # the start-up error of Simulation 1
    assert result.summary["max_error_after_transient_m"] is None
    assert result.summary["status"] == "off_track"
    assert result.summary["judged_over"] == "whole_run"
    assert f"{peak * 1e3:.3g} mm" in result.summary["message"]
    assert "over the whole run" in result.summary["message"]
    ok = simulate(elbow, law34, CIRCLE, duration=0.2, q0=Q0, transient=1.0,
                  tolerance=2 * peak)
    assert ok.summary["status"] == "ok" and ok.summary["judged_over"] == "whole_run"


def test_the_default_transient_is_a_second_or_half_a_shorter_run(elbow, law34):
    from tdbs.config import default_transient

    assert default_transient(10.0) == 1.0 and default_transient(0.3) == 0.15
    result = simulate(elbow, law34, CIRCLE, duration=0.3, q0=Q0)
    t, err = result.arrays["t"], result.arrays["error_norm"]
    assert result.summary["transient_s"] == 0.15
    assert result.summary["max_error_after_transient_m"] == float(err[t >= 0.15].max())
    assert result.summary["judged_over"] == "after_transient"
    config = load_config(CONFIGS / "elbow.yaml", [("simulation.duration", 0.3)])
    assert config.simulation.transient is None and config.simulation.transient_s == 0.15


def test_tune_refuses_a_run_that_ends_inside_its_transient_before_any_trial(tmp_path):
    from tdbs.tune import tune

    out = tmp_path / "tune"
    with pytest.raises(ConfigError, match="ends before simulation.transient") as info:
        tune(CONFIGS / "elbow.yaml", out, trials=15,
             fixed=[("simulation.duration", 0.3), ("simulation.transient", 0.5)])
    assert info.value.key == "simulation.duration" and "--objective max" in str(info.value)
    assert not out.exists() or not any(out.iterdir())   # no trial ran


def test_tune_draws_its_trials_when_none_has_an_error_after_the_transient(tmp_path):
    """``--objective max`` of runs inside their transient: the plot uses the whole-run
    error (it raised a log-scale ValueError after every trial)."""
    from tdbs.tune import plot_pareto

    rows = [{"trial": i, "max_abs_u_V": 10.0 + i, "max_error_after_transient_m": math.inf,
             "max_error_m": 1e-3 * (1 + i), "feasible": i % 2 == 0} for i in range(4)]
    plot_pareto({"trials": rows, "baseline": rows[0], "best_row": rows[2]},
                tmp_path / "pareto.png", u_max=150.0)
    assert (tmp_path / "pareto.png").stat().st_size > 1000


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(joint=st.integers(0, 1), side=st.sampled_from([-1, 1]),
       beyond=st.floats(1e-6, 3.0))
def test_a_start_outside_the_joint_limits_names_the_joint_its_value_and_limits(
        elbow, joint, side, beyond):
    """q0 given outside the limits, with the path's start check and the workspace check off:
    a TaskError naming the joint, its value and its limits (not the path)."""
    from tdbs.experiment import initial_configuration

    lo, hi = elbow.lower_limits[joint], elbow.upper_limits[joint]
    q0 = Q0.copy()
    q0[joint] = (hi if side > 0 else lo) + side * beyond
    config = load_config(CONFIGS / "elbow.yaml", [
        ("simulation.initial.q0", q0.tolist()), ("simulation.initial.tolerance", 1e3),
        ("simulation.check_workspace", False)])
    with pytest.raises(TaskError) as info:
        initial_configuration(config, elbow, CIRCLE)
    name = elbow.joint_names[joint]
    assert info.value.joint == name and info.value.key == "simulation.initial.q0"
    assert f"{q0[joint]:.6g} rad" in str(info.value)
    assert f"[{lo:.6g}, {hi:.6g}] rad" in str(info.value)


def test_a_start_on_a_limit_is_inside(elbow):
    from tdbs.model.ik import check_within_limits

    check_within_limits(elbow, elbow.upper_limits, key="q0")
    check_within_limits(elbow, elbow.lower_limits, key="q0")


# --- bounded work ----------------------------------------------------------------------------
def test_a_replay_at_a_huge_frame_rate_is_refused_before_it_allocates():
    from tdbs.budget import MAX_FRAMES
    from tdbs.replay.scene import frames_of

    t = np.arange(4001) * 1e-3
    q = np.zeros((t.size, 2))
    with pytest.raises(ReplayError, match=f"{MAX_FRAMES:,}") as info:
        frames_of(t, q, 1e9)
    assert info.value.key == "fps" and "only interpolate" in str(info.value)
    highest = float(info.value.hint.split()[-1])   # the hint's fps gives a replay in bounds
    assert len(frames_of(t, q, highest).t) <= MAX_FRAMES


def test_a_large_request_is_announced_in_one_line_before_it_starts(capsys, monkeypatch):
    from tdbs import budget
    from tdbs.replay.scene import frames_of

    t = np.arange(1001) * 1e-3
    frames_of(t, np.zeros((t.size, 2)), 1000.0)     # 1001 frames: below the notice
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(budget, "NOTICE_S", 0.5)    # 1001 × 0.7 ms: above it
    frames_of(t, np.zeros((t.size, 2)), 999.0)
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert "1,000 frames" in err and "about 0.7 s" in err and "MB of memory" in err


@pytest.mark.parametrize("count, unit", [(1e8, "path points")])
def test_check_refuses_more_points_than_its_bound_at_once(count, unit):
    from tdbs import build
    from tdbs.check import check

    experiment = build(load_config(CONFIGS / "elbow.yaml"))
    with pytest.raises(ConfigError, match=f"1e\\+08 {unit}, more than the 100,000"):
        check(experiment, samples=int(count))
    with pytest.raises(ConfigError, match="whole number"):
        check(experiment, samples=2.5)


def test_monte_carlo_tune_and_sweep_bound_their_runs_before_planning(tmp_path):
    from tdbs.montecarlo import make_samples
    from tdbs.sweep import make_cases
    from tdbs.tune import tune

    with pytest.raises(ConfigError, match="1e\\+06 samples, more than the 100,000"):
        make_samples(CONFIGS / "elbow_montecarlo.yaml", 1_000_000, 0)
    out = tmp_path / "study"
    with pytest.raises(ConfigError, match="trials, more than the 50,000") as info:
        tune(CONFIGS / "elbow_montecarlo.yaml", out, trials=60_000, robust=1)
    assert "1 + --robust" in str(info.value)
    assert not out.exists()          # refused: the folder it made for the study is gone
    kept = tmp_path / "kept"
    (kept / "notes.txt").parent.mkdir()
    (kept / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError):
        tune(CONFIGS / "elbow_montecarlo.yaml", kept, trials=60_000, robust=1)
    assert (kept / "notes.txt").read_text() == "mine"   # a folder it did not make: kept
    axis = "controller.rho=" + ",".join(str(v) for v in range(400))
    with pytest.raises(ConfigError, match="1.6e\\+05 cases"):
        make_cases([CONFIGS / "elbow.yaml"], [axis, axis.replace("rho", "mu")])


def test_continue_until_far_away_is_bounded_like_a_run(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["run", str(CONFIGS / "elbow.yaml"), "--out", str(run), "--no-plots",
                 "--set", "simulation.duration=0.05"]) == 0
    capsys.readouterr()
    assert main(["continue", str(run), "--until", "1e12"]) == 8
    err = capsys.readouterr().err
    assert "1e+15 samples, more than the 5e+07" in err and "Traceback" not in err
    from tdbs.continuation import continue_run

    with pytest.raises(ContinueError, match="at most 50000 s"):
        continue_run(run, until=1e12)


# --- the Python API --------------------------------------------------------------------------
def _bad_calls(elbow, law34):
    """(argument name, a call with a bad value of it) pairs."""
    def sim(**kw):
        args = dict(duration=0.01, q0=Q0)
        args.update(kw)
        return lambda: simulate(elbow, law34, args.pop("trajectory", CIRCLE), **args)

    def wrong_path(x, dx, ddx):
        return lambda t: (np.zeros(x), np.zeros(dx), np.zeros(ddx))

    numbers = st.one_of(st.floats(max_value=0.0), st.just(math.nan), st.just(math.inf),
                        st.floats(1e6, 1e15))
    return st.one_of(
        numbers.map(lambda v: ("duration", sim(duration=v))),
        st.one_of(st.floats(max_value=0.0), st.just(math.nan)).map(
            lambda v: ("max_error", sim(max_error=v))),
        st.one_of(st.integers(max_value=0), st.floats(0.5, 3.0), st.just(True)).map(
            lambda v: ("substeps", sim(substeps=v))),
        st.lists(st.floats(-3, 3), max_size=6).filter(lambda v: len(v) != 2).map(
            lambda v: ("q0", sim(q0=v))),
        st.sampled_from([math.nan, math.inf, -math.inf]).map(
            lambda v: ("q0", sim(q0=[v, 0.0]))),
        st.sampled_from([math.nan, math.inf]).map(lambda v: ("dq0", sim(dq0=[0.0, v]))),
        st.lists(st.floats(-1, 1), min_size=3, max_size=5).map(
            lambda v: ("dq0", sim(dq0=v))),
        st.tuples(st.integers(0, 4), st.integers(0, 4), st.integers(0, 4)).filter(
            lambda s: s != (2, 2, 2)).map(
            lambda s: ("trajectory", sim(trajectory=wrong_path(*s)))),
        st.just(("trajectory", sim(trajectory=lambda t: np.zeros(2)))),
        st.just(("engine", sim(engine="bullet"))),
        st.lists(st.floats(-2, 2), max_size=4).filter(lambda v: len(v) != 2).map(
            lambda v: ("x", lambda: inverse_kinematics(elbow, v, Q0))),
        st.lists(st.floats(-2, 2), max_size=4).filter(lambda v: len(v) != 2).map(
            lambda v: ("q_guess", lambda: inverse_kinematics(elbow, [1.0, 1.0], v))),
        st.integers(max_value=0).map(
            lambda v: ("iterations", lambda: inverse_kinematics(elbow, [1.0, 1.0], Q0,
                                                                iterations=v))),
        st.sampled_from([None, 3, "elbow", Uncertainty]).map(
            lambda v: ("uncertainty", lambda: estimate(elbow, v))),
        st.sampled_from([None, 3, ELBOW]).map(
            lambda v: ("robot", lambda: estimate(v, Uncertainty()))),
        st.sampled_from([None, 3, 2.5]).map(lambda v: ("source", lambda: load_robot(v))),
        st.sampled_from([-1.0, 0.0, math.nan, math.inf]).map(
            lambda v: ("mu", lambda: TDCBackstepping.law34(law34.model, mu=v))),
        st.sampled_from([-1.0, math.nan]).map(
            lambda v: ("rho", lambda: TDCBackstepping.law36(law34.model, rho=v))),
        st.just(("muu", lambda: TDCBackstepping.law36(law34.model, muu=1.0))),
        st.sampled_from([None, ELBOW]).map(
            lambda v: ("model", lambda: TDCBackstepping.law34(v))),
    )


@settings(max_examples=120, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_every_bad_argument_is_a_tdbs_error_that_names_it(elbow, law34, data):
    name, call = data.draw(_bad_calls(elbow, law34))
    with pytest.raises(TdbsError) as info:
        call()
    assert name in str(info.value), str(info.value)
    assert isinstance(info.value, ValueError)      # as the numpy errors it replaces
    assert info.value.exit_code == 9


def test_argument_errors_are_value_errors_and_type_errors_where_python_says_so():
    with pytest.raises(TypeError):
        load_robot(None)
    with pytest.raises(ValueError):
        load_robot(None)
    assert issubclass(ArgumentError, ValueError)


# --- the rest of the catalogue ---------------------------------------------------------------
def test_a_sweep_into_a_file_is_an_output_error(tmp_path, capsys):
    target = tmp_path / "a_file"
    target.write_text("not a folder\n")
    assert main(["sweep", str(CONFIGS / "elbow.yaml"), "--set", "controller.rho=5,6",
                 "--out", str(target), "--set", "simulation.duration=0.05", "--jobs",
                 "1"]) == 14
    err = capsys.readouterr().err
    assert "is a file, not a folder" in err and "Traceback" not in err
    assert target.read_text() == "not a folder\n"


def test_a_replay_whose_arrays_differ_in_length_says_so():
    from tdbs.replay.scene import frames_of

    with pytest.raises(ReplayError, match="t has 5 samples, q 4"):
        frames_of(np.arange(5) * 0.1, np.zeros((4, 2)), 30)
    with pytest.raises(ReplayError, match="no samples"):
        frames_of(np.zeros(0), np.zeros((0, 2)), 30)


def _sphere_box_overlap(center, radius, box_center, half):
    """How deep [m] a sphere reaches into a box (negative: the gap), in closed form."""
    d = np.abs(np.asarray(center) - box_center) - half
    outside = np.linalg.norm(np.maximum(d, 0.0))
    inside = min(float(d.max()), 0.0)
    return radius - (outside + inside)


@settings(max_examples=8, deadline=None)
@given(offset=st.tuples(st.floats(-0.03, 0.03), st.floats(-0.03, 0.03)),
       half=st.floats(0.005, 0.05), radius=st.floats(0.002, 0.02))
def test_an_obstacle_around_the_tips_start_is_refused_with_the_overlap(offset, half, radius):
    pytest.importorskip("mujoco")
    from tdbs import build

    start = np.array([0.95, 1.0, 0.0])               # X_d(0) of configs/elbow_contact.yaml
    center = start + [offset[0], offset[1], 0.0]
    depth = _sphere_box_overlap(start, radius, center, np.full(3, half))
    if abs(depth) < 1e-4:                             # a touch: too close to call either way
        return
    config = load_config(CONFIGS / "elbow_contact.yaml", [
        ("plant.obstacle", {"center": center.tolist(), "half_size": [half] * 3,
                            "tip_radius": radius})])
    if depth < 0:
        build(config)                                 # clear of the tip: it runs
        return
    with pytest.raises(ConfigError) as info:
        build(config)
    assert info.value.key == "plant.obstacle" and info.value.file
    assert f"by {depth * 1e3:.3g} mm" in str(info.value)


def test_an_actuator_file_that_is_not_yaml_is_described_in_one_line_never_quoted(tmp_path):
    import shutil

    folder = tmp_path / "elbow"
    shutil.copytree(ELBOW, folder)
    notes = "this is a plain text file, not the actuators of the arm\n" * 200
    (folder / "notes.txt").write_text(notes)
    text = (folder / "robot.yaml").read_text()
    (folder / "robot.yaml").write_text(
        "\n".join("actuators: notes.txt" if line.startswith("actuators:") else line
                  for line in text.splitlines()) + "\n")
    with pytest.raises(RobotModelError, match="is not YAML keys and values") as info:
        load_robot(folder)
    message = str(info.value)
    assert "\n" not in message and len(message) < 300 + len(str(folder))
    assert "this is a plain text file" not in message      # a foreign file is never quoted
    assert re.search(r"reads as text of \d+ characters", message)


def test_a_runs_estimate_is_of_the_backend_it_will_run_on(monkeypatch):
    # issue 32: 'tdbs benchmark beyond' announced about 1.4 h for what took 10 min compiled
    from tdbs import budget, kernel

    config = load_config(CONFIGS / "elbow.yaml")
    python_s, samples = budget.run_cost(config, compiled=False)
    compiled_s, _ = budget.run_cost(config, compiled=True)
    assert samples == 10_000 and compiled_s < python_s / 2
    assert budget.run_cost(config)[0] == (compiled_s if kernel.available() else python_s)
    monkeypatch.setenv("TDBS_KERNEL", "0")                 # turned off: the Python code's
    assert budget.run_cost(config)[0] == python_s
