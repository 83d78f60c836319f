"""The baseline controllers: config union, the estimated model only, closed forms of each law,
and ``tdbs compare``."""

import json

import numpy as np
import pytest
from conftest import CONFIGS

from tdbs import build, load_config
from tdbs.cli import main
from tdbs.compare import make_cases
from tdbs.control.computed_torque import ComputedTorque
from tdbs.control.joint_pid import JointPID
from tdbs.control.transpose_pd import JacobianTransposePD
from tdbs.errors import ConfigError
from tdbs.model.ik import inverse_kinematics

EXACT = [("uncertainty.kinematics", 1.0), ("uncertainty.mass", 1.0), ("uncertainty.com", 1.0),
         ("uncertainty.inertia", 1.0)]


def _run(overrides, duration=3.0, config="elbow.yaml"):
    config = load_config(CONFIGS / config, [("simulation.duration", duration), *overrides])
    experiment = build(config)
    return experiment, experiment.simulate()


@pytest.mark.parametrize("kind,cls", [("computed_torque", ComputedTorque),
                                      ("jacobian_transpose_pd", JacobianTransposePD),
                                      ("joint_pid", JointPID)])
def test_each_baseline_builds_on_the_estimated_model_only(kind, cls):
    config = load_config(CONFIGS / "elbow.yaml", [("controller", {"type": kind}),
                                                  ("payload.mass", 2.0)])
    experiment = build(config)
    assert isinstance(experiment.controller, cls)
    assert experiment.controller.model is experiment.estimated
    assert experiment.controller.model is not experiment.plant
    # the estimate has the 0.9 lengths and no payload; the plant has both true
    q = experiment.q0
    np.testing.assert_allclose(experiment.estimated.task_position(q),
                               0.9 * experiment.plant.task_position(q), rtol=1e-12)
    assert experiment.estimated.inertia(q)[0, 0] < experiment.plant.inertia(q)[0, 0]


def test_controller_section_without_type_is_the_paper_controller():
    config = load_config(CONFIGS / "elbow.yaml", [("controller", {"rho": 7.0})])
    assert config.controller.type == "tdc_backstepping" and config.controller.rho == 7.0
    assert config.controller.mu == 10.0


@pytest.mark.parametrize("section,fragment", [
    ({"type": "computed_torque", "rho": 5.0}, "controller.rho"),
    ({"type": "computed_torque", "kp": -1.0}, "controller.kp"),
    ({"type": "joint_pid", "ki": -1.0}, "controller.ki"),
    ({"type": "jacobian_transpose_pd", "kpp": 1.0}, "did you mean 'kp'"),
    ({"type": "pid"}, "does not match any of the expected tags"),
])
def test_bad_baseline_settings_name_the_key(section, fragment):
    with pytest.raises(ConfigError) as info:
        load_config(CONFIGS / "elbow.yaml", [("controller", section)])
    assert fragment in str(info.value)


def test_computed_torque_with_the_exact_model_is_the_linear_loop():
    # exact model and known disturbance: ë + k_d ė + k_p e = 0 with e(0) = 0,
    # ė(0) = −Ẋ_d(0) (|Ẋ_d(0)| = 0.15 m/s). Roots −10, −50: |e| = 0.15 (e^−10t − e^−50t)/40,
    # peak at t = ln 5 / 40 = 0.0402 s of 2.007 mm.
    t_peak = np.log(5) / 40
    peak = 0.15 * (np.exp(-10 * t_peak) - np.exp(-50 * t_peak)) / 40
    _, exact = _run([("controller", {"type": "computed_torque"}), *EXACT,
                     ("uncertainty.disturbance", 1.0)], duration=2.0)
    s = exact.summary
    assert s["max_error_m"] == pytest.approx(peak, rel=0.03)
    assert exact.t[np.argmax(exact.error_norm)] == pytest.approx(t_peak, abs=3e-3)
    assert s["max_error_after_transient_m"] < 5e-5
    # the paper's 0.9 estimate and unknown disturbance: the uncancelled mismatch stays
    _, estimated = _run([("controller", {"type": "computed_torque"})], duration=2.0)
    assert estimated.summary["max_error_after_transient_m"] > 100 * s[
        "max_error_after_transient_m"]
    assert estimated.summary["max_error_after_transient_m"] > 3e-3


def test_transpose_pd_settles_where_the_gravity_error_balances_the_spring():
    # a minimum-jerk move, then rest; no disturbance, so at rest K̂u = Ĵᵀ k_p (X_d − X) + Ĝ(q)
    # balances G(q): X_d − X = Ĵᵀ⁻¹ (G − Ĝ)(q) / k_p (zero when Ĝ = G)
    move = {"type": "min_jerk", "start": [0.95, 1.0], "goal": [1.1, 0.8], "duration": 1.0}
    common = [("trajectory", move), ("plant.disturbance", 0.0),
              ("controller", {"type": "jacobian_transpose_pd", "kp": 2000.0, "kd": 1000.0})]
    _, exact = _run([*common, *EXACT], duration=6.0)
    assert exact.error_norm[-1] < 2e-5
    experiment, off = _run(common, duration=6.0)
    q = off.q[-1]
    plant, model = experiment.plant, experiment.estimated
    offset = np.linalg.solve(model.jacobian(q).T,
                             plant.gravity_torque(q) - model.gravity_torque(q)) / 2000.0
    assert np.linalg.norm(offset) > 3e-3
    np.testing.assert_allclose(off.x_des[-1] - off.x[-1], offset, rtol=0.02, atol=2e-5)


def test_joint_pid_tracks_the_joint_path_of_the_wrong_kinematics():
    # the paper's first claim: q follows q_d with X̂(q_d) = X_d, but X(q_d) = X_d / 0.9
    experiment, result = _run([("controller", {"type": "joint_pid"})], duration=3.0)
    late = result.t >= 1.0
    x_of_qd = result.x_des[late] / 0.9
    joint_tracking = np.linalg.norm(result.x[late] - x_of_qd, axis=1).max()
    task_error = result.error_norm[late]
    assert joint_tracking < 2e-3
    # 11 % of the distance from the base, ~1.34 m on the paper's circle
    np.testing.assert_allclose(task_error, np.linalg.norm(result.x_des[late], axis=1) / 9,
                               atol=2e-3)
    assert task_error.min() > 0.14
    q_des, _ = inverse_kinematics(experiment.estimated, result.x_des[-1], result.q[-1])
    assert np.abs(q_des - result.q[-1]).max() < 2e-3
    # with the exact kinematics the same PID tracks in task space too
    _, exact = _run([("controller", {"type": "joint_pid"}), ("uncertainty.kinematics", 1.0)],
                    duration=3.0)
    assert exact.summary["max_error_after_transient_m"] < 1e-3


def test_compare_routes_per_controller_settings():
    cases = make_cases(CONFIGS / "elbow.yaml", ["law34", "law36", "computed_torque"],
                       ["law36.rho=25", "simulation.duration=0.5", "computed_torque.kp=800"])
    by_name = {c.name: dict(c.overrides) for c in cases}
    assert by_name["law34"]["controller"]["jacobian"] == "inverse"
    assert by_name["law36"]["controller"] == {**by_name["law34"]["controller"],
                                              "jacobian": "transpose", "velocity": "estimated"}
    assert by_name["law36"]["controller.rho"] == 25 and "controller.rho" not in by_name["law34"]
    assert by_name["computed_torque"]["controller"] == {"type": "computed_torque",
                                                        "period": 0.001}
    assert all(o["simulation.duration"] == 0.5 for o in by_name.values())
    with pytest.raises(ConfigError, match="unknown controller"):
        make_cases(CONFIGS / "elbow.yaml", ["law35"])
    with pytest.raises(ConfigError, match="not among --controllers"):
        make_cases(CONFIGS / "elbow.yaml", ["law34"], ["joint_pid.kp=5"])


def test_compare_command_writes_one_table_and_overlays(tmp_path, capsys):
    out = tmp_path / "cmp"
    args = ["compare", str(CONFIGS / "elbow.yaml"), "--controllers", "law34",
            "computed_torque", "joint_pid", "--out", str(out), "--jobs", "2",
            "--set", "simulation.duration=0.5", "--set", "output.plots=false"]
    assert main(args) == 0
    table = json.loads((out / "compare.json").read_text())
    assert [r["controller"] for r in table] == ["law34", "computed_torque", "joint_pid"]
    assert [r["type"] for r in table] == ["tdc_backstepping", "computed_torque", "joint_pid"]
    # a 0.5 s run is shorter than the 1 s transient: judged over its whole length, the PID's
    # 0.17 m (its voltages at the limit) is off track, the paper's law is ok
    assert [r["status"] for r in table][::2] == ["ok", "off_track"]
    err = {r["controller"]: r["max_error_m"] for r in table}
    assert err["law34"] < err["computed_torque"] < err["joint_pid"]
    for png in ("errors.png", "paths.png", "voltages.png"):
        assert (out / png).stat().st_size > 10_000
    assert "joint_pid" in capsys.readouterr().out
    # again: every entry resumed, the same table
    assert main(args) == 0
    assert json.loads((out / "compare.json").read_text()) == table
    assert main([*args[:3], "law35", *args[6:]]) == 3


def test_every_controller_type_has_a_builder():
    from tdbs.config import CONTROLLER_TYPES
    from tdbs.experiment import CONTROLLER_BUILDERS

    assert set(CONTROLLER_BUILDERS) == set(CONTROLLER_TYPES)


def test_plant_disturbance_scales_the_true_plant_only():
    config = load_config(CONFIGS / "elbow.yaml", [("plant.disturbance", 2.5),
                                                  ("uncertainty.disturbance", 1.0)])
    experiment = build(config)
    # Eq. (45) with Table 1: T_d1 = 10 sin t, T_d2 = 10 N·m
    np.testing.assert_allclose(experiment.plant.drives.Td_amplitude, [25.0, 0.0])
    np.testing.assert_allclose(experiment.plant.drives.Td_constant, [0.0, 25.0])
    np.testing.assert_allclose(experiment.estimated.drives.Td_amplitude, [10.0, 0.0])
    assert experiment.plant.inertia(experiment.q0)[0, 0] == pytest.approx(
        build(load_config(CONFIGS / "elbow.yaml")).plant.inertia(experiment.q0)[0, 0])


def test_per_controller_settings_leave_the_case_unchanged(tmp_path):
    # the entry's section is one override and its key another: applying the second must not
    # edit the first in place, or a resumed compare on one process sees other overrides
    from tdbs.sweep import run_cases

    cases = make_cases(CONFIGS / "elbow.yaml", ["law36"],
                       ["law36.rho=25", "simulation.duration=0.2", "output.plots=false"])
    before = json.dumps(cases[0].overrides)
    first = run_cases(cases, tmp_path, jobs=1)
    assert json.dumps(cases[0].overrides) == before
    assert first[0]["config"]["controller"]["rho"] == 25.0
    again = run_cases(cases, tmp_path, jobs=1)
    assert again[0]["status"] == "ok" and again[0]["resumed"]


@pytest.mark.parametrize("config", ["ur5.yaml", "panda.yaml", "planar3.yaml", "panda_pose.yaml"])
def test_baselines_run_on_every_shipped_arm(config):
    redundant = config != "ur5.yaml"
    for section in ({"type": "computed_torque", "jacobian": "dls" if redundant else "inverse"},
                    {"type": "jacobian_transpose_pd"}, {"type": "joint_pid"}):
        _, result = _run([("controller", section), ("simulation.check_workspace", False)],
                         duration=0.2, config=config)
        # a 0.2 s run is all transient, judged whole against the 5 mm default tolerance: a
        # baseline's start-up may be off track, but it runs to the end
        assert result.summary["status"] in ("ok", "off_track")
        assert result.summary["max_error_m"] < 0.2
    if redundant:
        with pytest.raises(ConfigError, match="use jacobian 'pinv' or 'dls'"):
            _run([("controller", {"type": "computed_torque"})], duration=0.1, config=config)


def test_computed_torque_with_params_keeps_or_changes_its_strategy():
    from tdbs import Uncertainty, estimate, load_robot
    from tdbs.control.computed_torque import ComputedTorque

    model = estimate(load_robot("planar3"), Uncertainty.links(0.9))
    controller = ComputedTorque(model, kp=10.0, kd=5.0, period=1e-3, jacobian="pinv")
    slower = controller.with_params(kp=1.0)
    assert (slower.kp, slower.kd, slower.strategy.name) == (1.0, 5.0, "pinv")
    assert controller.with_params(jacobian="dls").strategy.name == "dls"
    with pytest.raises(TypeError, match="no parameter"):
        controller.with_params(kq=1.0)
