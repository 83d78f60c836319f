"""The task-space competitors compiled (issue 32): tdc, tde_asmc, adrc and stsmc in C++
(``src/task_laws.cpp``) and the baselines computed_torque, jacobian_transpose_pd and
joint_pid (``src/baselines.cpp``), chosen through the one backend registry, give what their
Python steps give (the reference), period by period and over whole closed loops.

- one law at a time (the adaptive one with its estimate, projection and all): 150 periods on
  seeded measurements around a posture, the commands and
  the time-delay estimate of the compiled step equal the Python step's to 1e-12 of their size
  (relative; the two sum matrix products in different orders, so the last bits differ), on
  the elbow, planar3 with the null-space posture term (3 joints, 2 task axes) and the UR5's
  pose task, each strategy a law takes by default, and with ``u_applied`` told or not;
- the memory (``state()``) has the same keys on both backends and moves between them: a run
  continued on the other backend gives the same commands;
- the joint PID's inverse kinematics: its q_d equals the Python solver's to 1e-12 rad every
  period, and its commands to k_p × 1e-12 rad (u = k_p (q_d − q) + ...: the solvers' last-bit
  differences of q_d, 1e-15 rad measured, times k_p = 3e4 V/rad, reach 4e-11 V on planar3);
- the closed loop: 0.3 s of the elbow and of planar3 with each law, the whole loop compiled,
  every logged array within 1e-8 of its size of the Python loop's. Measured: 2e-15 to 7e-14
  for tdc, adrc and stsmc, 1.9e-10 for tde_asmc on planar3 (its sgn(s) switches the gain's
  sign where s crosses zero, and a last-bit difference there grows); 1e-8 leaves room for
  that and still catches an error of the law, which shows at 1e-3 or more;
- the adaptive law's regressor: the compiled Y equals the Python one, and Y â₀ the
  estimated model's dynamics by CRBA, the Coriolis matrix and the gravity (not the regressor);
- the choice: ``auto`` picks the compiled law where ``FEATURES`` lists it, else Python with
  one notice that names the controller, or what it needs (the joint PID on a joint-space
  reference, a Python callable).
"""

import copy
import json
import pickle

import numpy as np
import pytest
from conftest import CONFIGS

from tdbs import Result, build, kernel, load_config, load_robot
from tdbs.control import BackendNotice
from tdbs.control.adaptive import SlotineLiAdaptive
from tdbs.control.adrc import ActiveDisturbanceRejection
from tdbs.control.computed_torque import ComputedTorque
from tdbs.control.joint_pid import JointPID
from tdbs.control.stsmc import SuperTwistingSlidingMode
from tdbs.control.tdc import TimeDelayControl
from tdbs.control.tde_asmc import TDEAdaptiveSlidingMode
from tdbs.control.transpose_pd import JacobianTransposePD
from tdbs.errors import KernelError
from tdbs.model import Uncertainty, estimate

pytestmark = pytest.mark.skipif(not kernel.available(), reason="the compiled backend is not "
                                "built ('tdbs kernel build')")

LAWS = {"tdc": TimeDelayControl, "tde_asmc": TDEAdaptiveSlidingMode,
        "adrc": ActiveDisturbanceRejection, "stsmc": SuperTwistingSlidingMode,
        "adaptive": SlotineLiAdaptive, "computed_torque": ComputedTorque,
        "jacobian_transpose_pd": JacobianTransposePD, "joint_pid": JointPID}
#: the laws that publish no time-delay estimate (h_hat None, logged as NaN)
NO_ESTIMATE = ("adrc", "stsmc", "adaptive", "computed_torque", "jacobian_transpose_pd",
               "joint_pid")
#: the arms: (robot, q₀ [rad], the laws' extra settings there, where a law takes them)
ARMS = {"elbow": ("elbow", [1.62, -1.62], {"jacobian": "inverse"}),
        "planar3": ("planar3", [0.4, 0.9, -0.8], {"jacobian": "pinv", "posture_gain": 25.0}),
        "ur5_pose": ("ur5", [0.0, -1.2, 1.4, -1.8, -1.57, 0.3], {"jacobian": "dls"})}


def _taken(make, settings):
    """The settings of ``settings`` the law ``make`` takes (``TaskSpaceLaw.shared``; the
    strategy as ``jacobian``)."""
    return {k: v for k, v in settings.items()
            if ("strategy" if k == "jacobian" else k) in make.shared}


def _estimated(robot):
    return estimate(load_robot(robot), Uncertainty.links(0.9))


@pytest.fixture(scope="module")
def models():
    return {name: _estimated(robot) for name, (robot, _, _) in ARMS.items()}


def _drive(controller, model, q0, steps=150, told=False, start=0, seed=3, after=None):
    """(commands, time-delay estimates) of ``steps`` periods on seeded measurements near
    ``q0``, the reference a few mm and mm/s off; ``told``: the amplifier's own clip of the
    command is passed as ``u_applied``; ``after``: called with the controller after each
    period."""
    rng = np.random.default_rng(seed)
    n, lam = model.n, controller.period
    if start == 0:
        controller.reset(0.0, q0, np.zeros(n))
    u_prev, out, h = None, [], []
    q, dq = q0 + rng.normal(scale=0.02, size=n), rng.normal(scale=0.1, size=n)
    for k in range(start, start + steps):
        t = k * lam
        dq = dq + rng.normal(scale=2e-3, size=n)       # q̈ of a few rad/s²: a drive's own
        q = q + lam * dq
        x, dx = model.measure(q, dq)
        x_des = x.copy()
        x_des[:3 if model.task.kind == "pose" else model.m] += rng.normal(scale=3e-3,
                                                                          size=min(3, model.m))
        dx_des = dx + rng.normal(scale=3e-3, size=model.m)
        ddx_des = rng.normal(scale=0.05, size=model.m)
        applied = None if not told or u_prev is None else np.clip(u_prev, -20.0, 20.0)
        u = controller.step(t, q, dq, x, x_des, dx_des, ddx_des, dx, applied)
        u_prev = u.copy()
        if after is not None:
            after(controller)
        out.append(u_prev)
        h.append(np.full(n, np.nan) if controller.h_hat is None else controller.h_hat.copy())
    return np.array(out), np.array(h)


def _close(compiled, python, what, scale=1.0):
    """Within 1e-12 of the values' size (at least ``scale``)."""
    scale = max([scale, *np.abs(python[np.isfinite(python)])])
    np.testing.assert_allclose(compiled, python, rtol=0, atol=1e-12 * scale, err_msg=what)


def _command_scale(controller) -> float:
    """The size a command's last bits are judged against: 1 V, or for the joint PID its k_p
    times 1 rad (a 1e-12-rad difference of the inverse kinematics' q_d moves u by k_p·1e-12)."""
    return controller.kp if isinstance(controller, JointPID) else 1.0


def _pair(law, arm, models, **kw):
    robot, q0, settings = ARMS[arm]
    model = models[arm]
    make = LAWS[law]
    settings = _taken(make, {**settings, **kw})
    return model, np.array(q0), make(model, backend="python", **settings), \
        make(model, backend="compiled", **settings)


@pytest.mark.parametrize("told", [False, True], ids=["own command", "u_applied told"])
@pytest.mark.parametrize("arm", sorted(ARMS))
@pytest.mark.parametrize("law", sorted(LAWS))
def test_each_compiled_law_gives_its_python_step(law, arm, told, models):
    model, q0, python, compiled = _pair(law, arm, models)
    assert (python.backend, compiled.backend) == ("python", "compiled")
    u_py, h_py = _drive(python, model, q0, told=told)
    u_c, h_c = _drive(compiled, model, q0, told=told)
    assert np.abs(u_py).max() > 1.0                  # real commands, not zeros
    _close(u_c, u_py, "u", _command_scale(python))
    _close(h_c, h_py, "h_hat")
    assert np.isnan(h_py).all() == (law in NO_ESTIMATE)   # those estimate no ĥ
    a, b = python.state(), compiled.state()
    assert sorted(a) == sorted(b) == sorted(python.state_attributes)
    for key in a:
        if a[key] is None or isinstance(a[key], bool):
            assert b[key] == a[key], key
        else:
            _close(np.array(b[key], dtype=float), np.array(a[key], dtype=float), key)


@pytest.mark.parametrize("law", sorted(LAWS))
def test_the_voltage_limit_and_its_lifting_are_the_same(law, models):
    """With the limit lifted the commands are those of the law alone; with it on (the
    default above) they are clipped at ±û_max on both backends."""
    model, q0, python, compiled = _pair(law, "elbow", models, voltage_limit=False)
    _close(_drive(compiled, model, q0)[0], _drive(python, model, q0)[0], "u",
           _command_scale(python))


@pytest.mark.parametrize("law", sorted(LAWS))
def test_the_memory_moves_between_the_backends(law, models):
    """50 periods on one backend, the state carried (as JSON) to a fresh controller on the
    other, 50 more: the commands of one Python controller that ran all 100."""
    model, q0 = models["planar3"], np.array(ARMS["planar3"][1])
    make = LAWS[law]
    settings = _taken(make, ARMS["planar3"][2])
    reference = make(model, backend="python", **settings)
    _drive(reference, model, q0, steps=50)
    expected = _drive(reference, model, q0, steps=50, start=50, seed=4)[0]
    for first, second in (("python", "compiled"), ("compiled", "python")):
        before = make(model, backend=first, **settings)
        _drive(before, model, q0, steps=50)
        after = make(model, backend=second, **settings)
        after.reset(0.0, q0, np.zeros(model.n))
        after.restore(json.loads(json.dumps(before.state())))
        _close(_drive(after, model, q0, steps=50, start=50, seed=4)[0], expected,
               f"{first} → {second}", _command_scale(reference))


@pytest.mark.parametrize("law", sorted(LAWS))
def test_a_compiled_law_copies_with_its_memory(law, models):
    model, q0, _, compiled = _pair(law, "elbow", models)
    _drive(compiled, model, q0, steps=30)
    for twin in (pickle.loads(pickle.dumps(compiled)), copy.deepcopy(compiled)):
        assert twin.backend == "compiled" and twin.state() == compiled.state()
        _close(_drive(twin, model, q0, steps=20, start=30, seed=9)[0],
               _drive(copy.deepcopy(compiled), model, q0, steps=20, start=30, seed=9)[0], "u")


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_the_joint_pid_solves_the_inverse_kinematics_as_in_python(arm, models):
    """q_d, the compiled solver's answer, every period within 1e-12 rad of the Python
    solver's (tdbs.model.ik), from the same warm start; and q̇_d to 1e-12 of its size."""
    model, q0, python, compiled = _pair("joint_pid", arm, models)
    traces = []
    for controller in (python, compiled):
        trace = []
        _drive(controller, model, q0, steps=60, after=lambda c, trace=trace: trace.append(
            (c.state()["q_des"], c.state()["dq_des"])))
        traces.append(np.array(trace))
    (q_py, dq_py), (q_c, dq_c) = ((t[:, 0], t[:, 1]) for t in traces)
    assert np.abs(q_py - q0).max() > 1e-3            # the reference moves: a real solve
    np.testing.assert_allclose(q_c, q_py, rtol=0, atol=1e-12)
    _close(dq_c, dq_py, "dq_des")


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_the_compiled_regressor_is_the_python_one_and_gives_the_dynamics(arm, models):
    """Y(q, q̇, q̇_r, q̈_r) of the compiled adaptive law equals the Python one (1e-12 of its
    size) on random states, and Y â₀ (the estimated model's own parameters) equals
    D̂ q̈_r + Ĉ(q, q̇) q̇_r + Ĝ + B̂ q̇_r + F̂_s s(q̇), with D̂ by CRBA, Ĉ Pinocchio's Christoffel
    Coriolis matrix and Ĝ, not the regressor (the drives' disturbance is zero here)."""
    import pinocchio as pin

    model, q0, python, compiled = _pair("adaptive", arm, models)
    drives, n = model.drives, model.n
    assert not np.any(drives.Td_constant) and not np.any(drives.Td_amplitude)
    data = model.model.createData()
    rng = np.random.default_rng(11)
    for _ in range(5):
        q = q0 + rng.normal(scale=0.3, size=n)
        dq, dq_r, ddq_r = (rng.normal(size=n) for _ in range(3))
        Y = compiled.law_backend.native.regressor(q, dq, dq_r, ddq_r)
        _close(Y, python.regressor(q, dq, dq_r, ddq_r), "Y")
        C = pin.computeCoriolisMatrix(model.model, data, q, dq)
        expected = (model.inertia(q) @ ddq_r + C @ dq_r + model.gravity_torque(q)
                    + drives.damping * dq_r + drives.passive_torque(dq, 0.0)
                    - drives.damping * dq)
        _close(Y @ compiled.initial_estimate, expected, "Y a0")


def _config_keys(law, arm):
    """The controller keys of a closed-loop run on ``arm`` (the planar3's strategy and
    posture, where the section has them)."""
    if arm != "planar3" or law in ("jacobian_transpose_pd", "joint_pid"):
        return {}
    return {"jacobian": "pinv"} if law == "computed_torque" else {"posture_gain": 25.0}


@pytest.mark.parametrize("arm", ["elbow", "planar3"])
@pytest.mark.parametrize("law", sorted(LAWS))
def test_the_closed_loop_runs_compiled_as_in_python(law, arm):
    config = load_config(CONFIGS / f"{arm}.yaml", [
        ("simulation.duration", 0.3), ("controller", {"type": law, **_config_keys(law, arm)})])
    runs = {b: build(config, backend=b).simulate() for b in ("python", "compiled")}
    python, compiled = runs["python"], runs["compiled"]
    assert python.summary["backend"]["loop"] == "python"
    assert compiled.summary["backend"] == {**compiled.summary["backend"],
                                           "controller": "compiled", "loop": "compiled"}
    # the whole run on both; its verdict 'off_track' for computed torque and the joint PID
    # (their errors of the uncertain model exceed simulation.tolerance), the same on both
    assert python.status == compiled.status
    assert python.status == "ok" or law in ("computed_torque", "joint_pid")
    assert python.arrays["u"].shape == compiled.arrays["u"].shape
    for key in ("q", "dq", "x", "dx", "x_des", "u", "h_hat"):
        a, b = python.arrays[key], compiled.arrays[key]
        if key == "h_hat" and law in NO_ESTIMATE:
            assert np.isnan(a).all() and np.isnan(b).all()
            continue
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-8 * max(1.0, np.abs(a).max()),
                                   err_msg=key)


def test_a_law_the_kernel_does_not_list_runs_in_python_with_one_notice(models, monkeypatch):
    model = models["elbow"]
    features = dict(kernel.FEATURES)
    features["controllers"] = tuple(c for c in features["controllers"]
                                    if c != "TimeDelayControl")
    monkeypatch.setattr(kernel, "FEATURES", features)
    with pytest.warns(BackendNotice, match="lacks the controller TimeDelayControl"):
        assert TimeDelayControl(model, jacobian="inverse").backend == "python"
    assert TDEAdaptiveSlidingMode(model, jacobian="inverse").backend == "compiled"


def test_the_joint_pid_on_a_joint_space_reference_runs_in_python_with_one_notice(models):
    """Its reference is a Python callable (tdbs excite's joint path): the compiled backend
    lacks it and says so; asked for by name, it refuses."""
    model = models["elbow"]
    path = lambda t: (np.array([1.6, -1.6]), np.zeros(2), np.zeros(2))   # noqa: E731
    with pytest.warns(BackendNotice, match=r"lacks a joint-space reference \(a Python "
                      r"callable\): this controller runs in Python"):
        assert JointPID(model, reference=path).backend == "python"
    assert JointPID(model).backend == "compiled"
    with pytest.raises(KernelError, match="lacks a joint-space reference"):
        JointPID(model, reference=path, backend="compiled")


@pytest.mark.parametrize("law", ["adaptive", "computed_torque", "jacobian_transpose_pd",
                                 "joint_pid"])
def test_a_checkpoint_of_one_backend_continues_on_the_other(law):
    """A run's checkpoint at t = 0.123 s (through JSON, as through a run folder) continued
    to 0.3 s on the other backend (the compiled loop, or the Python loop) gives the one run
    of the first backend, every logged array within 1e-8 of its size (the closed loop's
    bound above)."""
    def experiment(backend, end):
        return build(load_config(CONFIGS / "elbow.yaml", [
            ("simulation.duration", end), ("controller", {"type": law})]), backend=backend)

    for first, second in (("python", "compiled"), ("compiled", "python")):
        whole = experiment(first, 0.3).simulate()
        piece = experiment(first, 0.123).simulate()
        start = json.loads(json.dumps(piece.checkpoint))
        rest = experiment(second, 0.3).simulate(start=start)
        joined = Result.concatenate(piece, rest)
        assert joined.arrays["u"].shape == whole.arrays["u"].shape
        for key in ("q", "dq", "x", "u"):
            a = whole.arrays[key]
            np.testing.assert_allclose(joined.arrays[key], a, rtol=0,
                                       atol=1e-8 * max(1.0, np.abs(a).max()),
                                       err_msg=f"{first} → {second}: {key}")
