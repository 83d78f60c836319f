"""The compiled kernel (tdbs/_kernel.cpp) computes what the Python code computes.

The controller's step and the plant's RK4 step run in C++ when the kernel is built; the
Python code stays the reference. The controller checks give both the same inputs each step
(their memory, ĥ and the filter, carries over); the plant checks let each integrate its own
state for 300 steps. Both agree to 1e-12 of the values' size.
"""

import os
import pickle
import shutil
import sysconfig

import numpy as np
import pytest
from conftest import CONFIGS, REPO

from tdbs import SingularJacobian, TDCBackstepping, build, load_config, load_robot
from tdbs import kernel as kernel_module
from tdbs.model import Uncertainty, estimate
from tdbs.sim.plant import Plant

needs_kernel = pytest.mark.skipif(not kernel_module.available(),
                                  reason="the compiled kernel is not built")


def test_the_kernel_is_built_where_a_compiler_is():
    """An install on a machine with a C++ compiler must build the kernel (else a silent
    fallback would hide a broken build)."""
    compiler = (os.environ.get("CXX") or sysconfig.get_config_var("CXX") or "c++").split()[0]
    if shutil.which(compiler) is None:
        pytest.skip(f"no C++ compiler ({compiler}) on this machine: the Python loop runs")
    assert kernel_module.available(), "a C++ compiler is here but tdbs._kernel was not built"


def _controllers(robot, strategy, **kw):
    model = estimate(robot, Uncertainty.links(0.9))
    velocity = "estimated" if strategy == "transpose" else "measured"
    return [TDCBackstepping(model, jacobian=strategy, velocity=velocity, kernel=flag, **kw)
            for flag in (False, True)]


CASES = [
    ("elbow", "inverse", {}), ("elbow", "transpose", {}), ("elbow", "pinv", {}),
    ("elbow", "dls", {"jacobian_options": {"damping": 0.05, "manipulability_threshold": 0.3}}),
    ("elbow", "inverse", {"inertia": "diagonal"}),
    ("elbow", "inverse", {"tde_filter_cutoff": 50.0, "tde_filter_order": 2}),
    ("elbow", "transpose", {"tde_filter_cutoff": 80.0, "tde_filter_input": "acceleration"}),
    ("elbow", "inverse", {"voltage_limit": False}),
    ("planar3", "pinv", {"posture_gain": 25.0}), ("planar3", "dls", {"posture_gain": 25.0}),
    ("planar3", "transpose", {"posture_gain": 25.0}),
    ("ur5", "inverse", {}), ("ur5", "pinv", {}), ("ur5", "dls", {}),
    ("panda", "pinv", {"posture_gain": 25.0}), ("panda_pose", "dls", {"posture_gain": 25.0}),
    ("panda_pose", "pinv", {}),
    # near the stretched elbow (cond(J) in the hundreds): the kernel's pinv takes the SVD;
    # with a cut-off of 0.3 it also drops the small singular value, as numpy's pinv does
    ("elbow-stretched", "pinv", {}),
    ("elbow-stretched", "pinv", {"jacobian_options": {"rcond": 0.3}}),
]


@needs_kernel
@pytest.mark.parametrize("name, strategy, kw", CASES,
                         ids=[f"{n}-{s}-{'-'.join(k) or 'plain'}" for n, s, k in CASES])
def test_kernel_step_equals_the_python_step(name, strategy, kw):
    robot = load_robot(REPO / "robots" / name.split("-")[0])
    python, compiled = _controllers(robot, strategy, **kw)
    assert python._kernel is None and compiled._kernel is not None
    rng = np.random.default_rng(1)
    q0 = 0.5 * (np.clip(robot.lower_limits, -2, 2) + np.clip(robot.upper_limits, -2, 2))
    if name == "elbow":
        q0 = np.array([1.62, -1.62])
    if name == "ur5":                                     # away from its singular zero pose
        q0 = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.3])
    if name == "elbow-stretched":
        q0 = np.array([0.3, 0.02])
    for c in (python, compiled):
        c.reset(0.0, q0, np.zeros(robot.n))
    for k in range(200):                     # the same inputs to both, step after step
        q = q0 + rng.normal(scale=0.01 if "stretched" in name else 0.05, size=robot.n)
        dq = rng.normal(scale=0.3, size=robot.n)
        x, dx = robot.measure(q, dq)
        x_des = x.copy()
        p = min(3, x.size)
        x_des[:p] += rng.normal(scale=1e-3, size=p)
        if robot.task.kind == "pose":
            x_des[3:] = x[3:] + rng.normal(scale=1e-3, size=4)
            x_des[3:] /= np.linalg.norm(x_des[3:])
        dx_des, ddx_des = rng.normal(size=robot.m), rng.normal(size=robot.m)
        args = (k * 1e-3, q, dq, x, x_des, dx_des, ddx_des)
        u_py = python.step(*args, dx=dx)
        u_c = compiled.step(*args, dx=dx)
        scale = max(1.0, np.abs(u_py).max())
        np.testing.assert_allclose(u_c, u_py, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(compiled.h_hat, python.h_hat, rtol=0,
                                   atol=1e-12 * max(1.0, np.abs(python.h_hat).max()))
        np.testing.assert_allclose(compiled.Z, python.Z, rtol=0, atol=1e-12)
    assert python.state().keys() == compiled.state().keys()
    for key, value in python.state().items():
        np.testing.assert_allclose(np.asarray(compiled.state()[key], dtype=float),
                                   np.asarray(value, dtype=float), rtol=1e-10, atol=1e-9)


@needs_kernel
@pytest.mark.parametrize("friction", ["tanh", "sign", "constant"])
@pytest.mark.parametrize("substeps", [1, 4])
def test_kernel_plant_equals_the_python_rk4(friction, substeps):
    from dataclasses import replace

    robot = load_robot(REPO / "robots" / "elbow")       # with the disturbance of Eq. (45)
    drives = robot.drives
    robot = robot.with_model(robot.model, type(drives)(
        [replace(d) for d in drives.drives], static_friction=friction,
        static_friction_velocity=drives.static_friction_velocity))
    plants = [Plant(robot, 1e-3 / substeps, kernel=flag) for flag in (False, True)]
    assert plants[0]._kernel is None and plants[1]._kernel is not None
    rng = np.random.default_rng(2)
    for p in plants:
        p.reset(0.0, [1.6, -1.6], [0.2, -0.1])
    for k in range(300):
        u = rng.uniform(-100, 100, size=2)
        for p in plants:
            p.t = k * 1e-3
            p.step(u, substeps)
        np.testing.assert_allclose(plants[1].state, plants[0].state, rtol=1e-12, atol=1e-12)
        assert plants[1].t == plants[0].t


@needs_kernel
def test_kernel_stops_at_the_singular_point_like_python(monkeypatch):
    config = load_config(CONFIGS / "elbow_singular.yaml",
                         [("controller.jacobian", "inverse"),
                          ("controller.velocity", "measured")])
    runs = []
    for flag in ("0", "1"):
        monkeypatch.setenv("TDBS_KERNEL", flag)
        experiment = build(config)
        assert (experiment.controller._kernel is not None) == (flag == "1")
        runs.append(experiment.simulate())
    python, compiled = runs
    assert python.status == compiled.status == "singular"
    assert python.t.size == compiled.t.size                 # the same period (t = 4.995 s)
    assert python.summary["message"][:60] == compiled.summary["message"][:60]
    np.testing.assert_allclose(compiled.x, python.x, rtol=0, atol=1e-9)


@needs_kernel
def test_kernel_raises_the_tdbs_error(elbow_estimated):
    c = TDCBackstepping.law34(elbow_estimated, kernel=True)
    c.reset(0.0, np.array([0.3, 0.0]), np.zeros(2))     # q2 = 0: the arm stretched, singular
    x = elbow_estimated.task_position(np.array([0.3, 0.0]))
    with pytest.raises(SingularJacobian, match="reciprocal condition number") as info:
        c.step(0.25, np.array([0.3, 0.0]), np.zeros(2), x, x, np.zeros(2), np.zeros(2),
               dx=np.zeros(2))
    assert info.value.time == 0.25 and info.value.exit_code == 10
    with pytest.raises(ValueError, match="needs the measured task velocity"):
        c.step(0.0, np.array([1.6, -1.6]), np.zeros(2), x, x, np.zeros(2), np.zeros(2))


@needs_kernel
def test_a_controller_with_its_kernel_pickles(elbow_estimated):
    c = TDCBackstepping.law34(elbow_estimated, tde_filter_cutoff=40.0)
    c.reset(0.0, np.array([1.6, -1.6]), np.zeros(2))
    x = elbow_estimated.task_position(np.array([1.6, -1.6]))
    args = (0.0, np.array([1.6, -1.6]), np.array([0.1, 0.2]), x, x + 1e-3, np.ones(2),
            np.zeros(2))
    c.step(*args, dx=np.zeros(2))
    twin = pickle.loads(pickle.dumps(c))
    assert twin._kernel is not None
    later = (1e-3, *args[1:])
    np.testing.assert_array_equal(twin.step(*later, dx=np.zeros(2)),
                                  c.step(*later, dx=np.zeros(2)))


def test_the_kernel_can_be_turned_off(elbow_estimated, monkeypatch):
    monkeypatch.setenv("TDBS_KERNEL", "0")
    assert TDCBackstepping.law34(elbow_estimated)._kernel is None
    with pytest.raises(ValueError, match="kernel is not available"):
        TDCBackstepping.law34(elbow_estimated, kernel=True)


@needs_kernel
def test_kernel_names_a_wrong_size(elbow_estimated):
    c = TDCBackstepping.law34(elbow_estimated, kernel=True)
    c.reset(0.0, np.array([1.6, -1.6]), np.zeros(2))
    x = elbow_estimated.task_position(np.array([1.6, -1.6]))
    with pytest.raises(ValueError, match="q needs 2 values, got 3"):
        c.step(0.0, [1.6, -1.6, 0.0], [0, 0], x, x, [0, 0], [0, 0], dx=[0, 0])
    with pytest.raises(ValueError, match="dx needs 2 values, got 1"):
        c.step(0.0, [1.6, -1.6], [0, 0], x, x, [0, 0], [0, 0], dx=[0])
    u = c.step(0.0, [1.6, -1.6], [0, 0], list(x), list(x), [0, 0], [0, 0], dx=[0, 0])
    assert u.shape == (2,)                                   # lists are taken as arrays


def test_a_stale_kernel_is_refused():
    """A kernel built from another version of tdbs/_kernel.cpp is not used."""

    class Built:
        SOURCE_SHA256 = "0" * 64

    assert not kernel_module._fresh(Built)
    if kernel_module.available():
        assert kernel_module._fresh(kernel_module._kernel)   # this one was built from this source


def test_info_says_whether_the_kernel_runs(capsys, monkeypatch):
    from tdbs.cli import main

    assert main(["info", str(REPO / "robots" / "elbow")]) == 0
    line = [ln for ln in capsys.readouterr().out.splitlines() if "compiled kernel" in ln][0]
    assert ("yes" in line) == kernel_module.available()
    monkeypatch.setenv("TDBS_KERNEL", "0")
    assert main(["info", str(REPO / "robots" / "elbow")]) == 0
    out = capsys.readouterr().out
    assert ("turned off by TDBS_KERNEL=0" in out) or not kernel_module.available()
