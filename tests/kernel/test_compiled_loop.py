"""The whole closed loop compiled (issue 23): the reference of the shipped path types, the
true plant's measurement, the law, the amplifier and the log run in C++ where the run
allows, and give the Python loop's log to 1e-12, stop where it stops and say what it says.

Every shipped config is compared in tests/cross/test_backends.py; here the path types no shipped
config uses (line, minimum jerk), the amplifier's saturation, the stops (divergence, a
singular Jacobian, ``stop``) and the continuation of a stopped run. The Python loop is the
reference.
"""

import numpy as np
import pytest
from conftest import CONFIGS
from hypothesis import given, settings
from hypothesis import strategies as st

from tdbs import build, kernel, load_config
from tdbs.trajectories import Circle, Line, MinimumJerk, Pose

pytestmark = pytest.mark.skipif(not kernel.available(), reason="the compiled backend is not "
                                "built ('tdbs kernel build')")

KEYS = ("q", "dq", "x", "dx", "x_des", "dx_des", "u", "h_hat")


def _pair(overrides=(), trajectory=None, config="elbow", **simulate):
    """The same run on the Python loop and on the compiled one."""
    config = load_config(CONFIGS / f"{config}.yaml", [("simulation.duration", 1.0),
                                                      *overrides])
    runs = {}
    for backend in ("python", "compiled"):
        experiment = build(config, backend=backend)
        if trajectory is not None:
            experiment.trajectory = trajectory(experiment)
        runs[backend] = (experiment.simulate(**simulate) if not simulate else
                         _simulate(experiment, **simulate))
    python, compiled = runs["python"], runs["compiled"]
    assert python.summary["backend"]["loop"] == "python"
    assert compiled.summary["backend"]["loop"] == "compiled"
    return python, compiled


def _simulate(experiment, **kw):
    from tdbs.sim import simulate

    c = experiment.config
    return simulate(experiment.plant, experiment.controller, experiment.trajectory,
                    duration=c.simulation.duration, q0=experiment.q0, backend=experiment.backend,
                    substeps=c.substeps, saturation=c.amplifier_saturation, **kw)


def _same(python, compiled):
    assert python.status == compiled.status and python.summary["message"] == \
        compiled.summary["message"]
    assert python.t.size == compiled.t.size
    for key in KEYS:
        a, b = python.arrays[key], compiled.arrays[key]
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * max(1.0, np.abs(a).max()),
                                   err_msg=key)


def _start(experiment):
    return experiment.trajectory(0.0)[0]


@pytest.mark.parametrize("path", ["line", "min_jerk"])
def test_the_other_path_types_run_compiled_as_in_python(path):
    def trajectory(experiment):
        x0 = _start(experiment)
        if path == "line":
            return Line(x0, [0.04, -0.03])
        return MinimumJerk(x0, x0 + [0.05, -0.04], duration=0.6, t0=0.2)

    _same(*_pair(trajectory=trajectory))


def test_a_saturating_amplifier_runs_compiled_as_in_python():
    """Amplifier limits below the law's: it clips, and the law is told what it applied."""
    python, compiled = _pair([("controller.rho", 60.0), ("controller.voltage_limit", False)])
    assert python.summary["saturation_fraction"] > 0        # the amplifier did clip
    _same(python, compiled)


def test_a_divergence_stops_both_loops_at_the_same_period():
    python, compiled = _pair(max_error=2e-3)
    assert python.status == "diverged" and 10 < python.t.size < 1000
    _same(python, compiled)


def test_a_singular_jacobian_stops_both_loops_at_the_same_period():
    config = load_config(CONFIGS / "elbow_singular.yaml",
                         [("controller.jacobian", "inverse"), ("controller.velocity",
                                                                "measured")])
    python, compiled = (build(config, backend=b).simulate() for b in ("python", "compiled"))
    assert compiled.summary["backend"]["loop"] == "compiled"
    assert python.status == compiled.status == "singular"
    _same(python, compiled)


def test_a_stopped_compiled_run_continues_to_the_uninterrupted_one():
    config = load_config(CONFIGS / "elbow.yaml", [("simulation.duration", 1.0)])
    whole = build(config, backend="compiled").simulate()
    calls = []
    experiment = build(config, backend="compiled")
    stopped = experiment.simulate(stop=lambda: calls.append(1) or len(calls) >= 30)
    assert stopped.status == "interrupted" and 0 < stopped.t.size < whole.t.size
    assert stopped.summary["message"] == f"stopped at t = {stopped.t[-1]:.4f} s"
    rest = build(config, backend="compiled").simulate(start=stopped.checkpoint)
    assert rest.summary["backend"]["loop"] == "compiled"
    for key in KEYS:
        joined = np.concatenate([stopped.arrays[key], rest.arrays[key]])
        np.testing.assert_allclose(joined, whole.arrays[key], rtol=0, atol=1e-12 * max(
            1.0, np.abs(whole.arrays[key]).max()), err_msg=key)


def test_a_pose_task_runs_compiled_as_in_python():
    """The UR5's 6-D pose task with its slerp inside the run (s = 0, 0 < s < 1, s = 1)."""
    python, compiled = _pair([("simulation.duration", 0.3),
                              ("trajectory.orientation.t0", 0.05),
                              ("trajectory.orientation.duration", 0.15)], config="ur5")
    _same(python, compiled)
    np.testing.assert_allclose(compiled.arrays["orientation_error"],
                               python.arrays["orientation_error"], rtol=0, atol=1e-12)


def test_a_payload_picked_up_runs_compiled_as_in_python():
    """The Python plant's pick-up (its model's inertia) against the compiled RK4's, in the
    compiled loop: one call of it ends at the pick-up period, the next starts with it."""
    python, compiled = _pair([("payload.mass", 2.0), ("payload.offset", [0.05, 0.02, 0.0]),
                              ("payload.pickup_time", 0.5)])
    assert compiled.summary["backend"]["plant"] == "compiled"
    _same(python, compiled)
    plain = build(load_config(CONFIGS / "elbow.yaml", [("simulation.duration", 1.0)]),
                  backend="compiled").simulate()
    before, after = compiled.t <= 0.5, compiled.t > 0.501
    assert np.array_equal(compiled.q[before], plain.q[before])     # the same run until then
    assert np.abs(compiled.q[after] - plain.q[after]).max() > 1e-6   # and it acted


@settings(max_examples=40, deadline=None)
@given(t=st.floats(0.0, 5.0), a=st.floats(-2.0, 2.0), b=st.floats(0.05, 3.0),
       slerp=st.booleans(), line=st.booleans())
def test_the_compiled_pose_reference_is_the_python_one(t, a, b, slerp, line):
    from tdbs.kernel.loop import _reference

    position = (Line([a, b, 0.1], [b, -a, 0.5]) if line
                else Circle([0.4, 0.1 + a, 0.4], b / 10, omega=a * 3, phase=a + b))
    goal = [a, 0.3 * b, -a] if slerp else None
    path = Pose(position, [3.1, 0.1 * a, -1.5], goal, duration=b, t0=abs(a))
    compiled = kernel.load().Reference(_reference(path))
    for ours, theirs in zip(compiled(t), path(t), strict=True):
        np.testing.assert_allclose(ours, theirs, rtol=1e-13, atol=1e-13)


@settings(max_examples=60, deadline=None)
@given(kind=st.sampled_from(["circle", "line", "min_jerk"]),
       t=st.floats(0.0, 20.0), a=st.floats(-2.0, 2.0), b=st.floats(0.05, 3.0))
def test_the_compiled_reference_is_the_python_one(kind, t, a, b):
    from tdbs.kernel.loop import _reference

    path = {"circle": lambda: Circle([0.9 + a, 0.4], b / 10, omega=a * 3, phase=a + b),
            "line": lambda: Line([a, b, 0.1], [b, -a, 0.5]),
            "min_jerk": lambda: MinimumJerk([a, b], [b, a], duration=b, t0=abs(a))}[kind]()
    compiled = kernel.load().Reference(_reference(path))
    for ours, theirs in zip(compiled(t), path(t), strict=True):
        np.testing.assert_allclose(ours, theirs, rtol=1e-13, atol=1e-13)


PICKUP = [("payload.mass", 2.0), ("payload.pickup_time", 0.2)]


@pytest.mark.parametrize("capability, value, name, overrides", [
    ("loop references", "circle", "elbow", []), ("loop task kinds", "position", "elbow", []),
    ("loop references", "pose", "ur5", []), ("loop task kinds", "pose", "ur5", []),
    ("loop plant changes", "payload pickup", "elbow", PICKUP)])
def test_each_loop_capability_decides(capability, value, name, overrides, monkeypatch):
    """Taken out of FEATURES, the loop runs in Python (law and plant still compiled), with
    the same log."""
    config = load_config(CONFIGS / f"{name}.yaml", [("simulation.duration", 0.3),
                                                    *overrides])
    compiled = build(config, backend="compiled").simulate()
    assert compiled.summary["backend"]["loop"] == "compiled"
    features = dict(kernel.FEATURES)
    features[capability] = tuple(v for v in features[capability] if v != value)
    monkeypatch.setattr(kernel, "FEATURES", features)
    python = build(config, backend="compiled").simulate()
    assert python.summary["backend"] == {"controller": "compiled", "plant": "compiled",
                                         "loop": "python"}
    _same(python, compiled)
