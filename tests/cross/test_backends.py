"""The optional compiled backend gives what the Python code gives, and every backend behaves
the same to its user: the same numbers (to 1e-12), the same errors, the same refusal to change
a gain after the build, and a notice (never an error) where the compiled one lacks a feature.

The Python code is the reference; the tests that need the built backend are skipped without it
(CI builds it with ``tdbs kernel build`` and runs them; TDBS_REQUIRE_KERNEL=1 turns the skip
into a failure there, so a broken build cannot hide).
"""

import os
import pickle
import warnings

import numpy as np
import pytest
from conftest import CONFIGS, REPO, needs_engine_of

from tdbs import (
    ControllerInputError,
    KernelError,
    ParameterLocked,
    SingularJacobian,
    TDCBackstepping,
    build,
    load_config,
    load_robot,
)
from tdbs import kernel as kernel_module
from tdbs.control import BackendNotice, TransposeJacobian
from tdbs.model import Uncertainty, estimate
from tdbs.sim.plant import Plant

needs_kernel = pytest.mark.skipif(not kernel_module.available(),
                                  reason="the compiled backend is not built "
                                         "('tdbs kernel build')")


def test_the_kernel_is_built_where_ci_asks_for_it():
    if not os.environ.get("TDBS_REQUIRE_KERNEL"):
        pytest.skip("TDBS_REQUIRE_KERNEL is not set: the compiled backend is optional")
    assert kernel_module.available(), kernel_module.status()


SHIPPED = sorted(p.stem for p in CONFIGS.glob("*.yaml"))
#: the shipped configs whose whole loop runs compiled (a position or pose task on one of the
#: shipped path types, the Pinocchio plant, no compliant gear): the others run the Python loop
COMPILED_LOOPS = {"elbow", "elbow_montecarlo", "elbow_sensors", "elbow_singular",
                  "elbow_transpose", "openmanipulator_x", "planar3", "panda", "panda_pose",
                  "ur5"}


def _replay_through(controller, experiment, result):
    """The commands ``controller`` gives for the measurements a run logged, period by period."""
    a = result.arrays
    measured = "q_meas" in a
    q, dq = (a["q_meas"], a["dq_meas"]) if measured else (a["q"], a["dq"])
    x, dx = (a["x_meas"], a["dx_meas"]) if measured else (a["x"], a["dx"])
    controller.reset(0.0, q[0], dq[0])
    out = []
    for k, t in enumerate(a["t"]):
        ddx_des = experiment.trajectory(t)[2]
        out.append(controller.step(t, q[k], dq[k], x[k], a["x_des"][k], a["dx_des"][k],
                                   ddx_des, dx[k], None if k == 0 else a["u"][k - 1]))
    return np.array(out)


@needs_kernel
@pytest.mark.parametrize("name", SHIPPED)
def test_both_backends_agree_on_every_shipped_config(name):
    """One simulated second of each shipped config, on each backend: every logged array
    agrees to 1e-12 of its size (or the run stops at the same period with the same status).

    With encoder quantisation a reading is a step function of q, so a last-bit difference can
    move it a count and the two closed loops part (docs/sensors.md): there each backend's
    controller is given the Python run's logged measurements instead, and the compiled
    commands must equal the Python ones to 1e-12, and the Python run's log too where the
    amplifier does not quantise (with ``pwm_bits``, the OpenManipulator-X, the log holds the
    PWM levels applied, not the law's commands, and the replay tells the law those levels
    where the run may have told it its own command: the two replays are compared only)."""
    needs_engine_of(CONFIGS / f"{name}.yaml")
    config = load_config(CONFIGS / f"{name}.yaml", [("simulation.duration", 1.0)])
    if config.sensors.encoder is not None:
        experiment = build(config, backend="python")
        result = experiment.simulate()
        compiled = build(config, backend="compiled").controller
        assert compiled.backend == "compiled"
        u = _replay_through(compiled, experiment, result)
        u_python = _replay_through(build(config, backend="python").controller, experiment,
                                   result)
        scale = max(1.0, np.abs(result.u).max())
        np.testing.assert_allclose(u, u_python, rtol=0, atol=1e-12 * scale)
        if not np.any(experiment.plant.drives.pwm_step):
            np.testing.assert_allclose(u_python, result.u, rtol=0, atol=1e-12 * scale)
        return
    runs = {}
    for backend in ("python", "compiled"):
        experiment = build(config, backend=backend)
        assert experiment.controller.backend == backend
        runs[backend] = experiment.simulate()
        plant = "mujoco" if config.plant.engine == "mujoco" else backend   # no backend choice
        loop = "compiled" if backend == "compiled" and name in COMPILED_LOOPS else "python"
        assert runs[backend].summary["backend"] == {"controller": backend, "plant": plant,
                                                    "loop": loop}
    python, compiled = runs["python"], runs["compiled"]
    assert python.status == compiled.status and python.t.size == compiled.t.size > 100
    for key in ("q", "dq", "x", "u", "h_hat"):
        a, b = python.arrays[key], compiled.arrays[key]
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * max(1.0, np.abs(a).max()),
                                   err_msg=key)


def _gain_script(backend):
    """Build the controller of configs/elbow.yaml, try to set ρ = 20, then get a controller
    with ρ = 20 the way the error says, and simulate 1 s."""
    experiment = build(load_config(CONFIGS / "elbow.yaml", [("simulation.duration", 1.0)]),
                       backend=backend)
    with pytest.raises(ParameterLocked, match="with_params"):
        experiment.controller.rho = 20.0
    assert experiment.controller.rho == 5.0               # the attribute says what runs
    experiment.controller = experiment.controller.with_params(rho=20.0)
    assert experiment.controller.rho == 20.0 and experiment.controller.backend == backend
    return experiment.controller, experiment.simulate()


@pytest.mark.parametrize("backend", ["python", pytest.param("compiled", marks=needs_kernel)])
def test_a_gain_cannot_change_behind_the_law_on_any_backend(backend):
    controller, result = _gain_script(backend)
    # ρ = 20 runs: 1.079 mm max over the first second (ρ = 5 gives 2.004 mm)
    assert result.summary["max_error_m"] == pytest.approx(1.0791e-3, rel=1e-3)
    for name in ("mu", "sigma", "period", "K", "u_max", "strategy", "params",
                 "jacobian_options", "voltage_limit"):
        with pytest.raises(ParameterLocked):
            setattr(controller, name, 1.0)


def test_strategy_options_and_arrays_are_fixed_too(elbow_estimated):
    c = TDCBackstepping.law34(elbow_estimated, backend="python")
    with pytest.raises(ParameterLocked, match="make_strategy"):
        c.strategy.rcond = 0.5
    with pytest.raises(ValueError):                        # K, u_max are read-only arrays
        c.K[0] = 1.0
    with pytest.raises(ValueError):
        c.u_max[0] = 1.0
    twin = c.with_params(jacobian="dls", jacobian_options={"damping": 0.1})
    assert twin.strategy.name == "dls" and twin.strategy.damping == 0.1
    assert c.strategy.name == "inverse"


def _misuses(x):
    q, z = [1.6, -1.6], [0.0, 0.0]
    return {
        "x too long": lambda c: c.step(0.0, q, z, [*x, 0.0], x, z, z, dx=z),
        "x not numbers": lambda c: c.step(0.0, q, z, [x[0], "a"], x, z, z, dx=z),
        "q a matrix": lambda c: c.step(0.0, [q, q], z, x, x, z, z, dx=z),
        "dq with NaN": lambda c: c.step(0.0, q, [0.0, np.nan], x, x, z, z, dx=z),
        "dx short": lambda c: c.step(0.0, q, z, x, x, z, z, dx=[0.0]),
        "dx missing": lambda c: c.step(0.0, q, z, x, x, z, z),
        "t not finite": lambda c: c.step(np.inf, q, z, x, x, z, z, dx=z),
        "u_applied long": lambda c: c.step(0.0, q, z, x, x, z, z, dx=z, u_applied=[1, 2, 3]),
        "reset q short": lambda c: c.reset(0.0, [1.6], z),
        "reset u NaN": lambda c: c.reset(0.0, q, z, [np.nan, 0.0]),
    }


@needs_kernel
def test_every_misuse_gets_the_same_error_on_both_backends(elbow_estimated):
    x = list(elbow_estimated.task_position(np.array([1.6, -1.6])))
    errors = {}
    for backend in ("python", "compiled"):
        c = TDCBackstepping.law34(elbow_estimated, backend=backend)
        c.reset(0.0, [1.6, -1.6], [0.0, 0.0])
        for name, call in _misuses(x).items():
            with pytest.raises(ControllerInputError) as info:
                call(c)
            errors.setdefault(name, []).append(str(info.value))
    for name, (python, compiled) in errors.items():
        assert python == compiled, name
    assert "x needs 2 values [m], got 3 values" in errors["x too long"][0]
    assert "dq is not finite" in errors["dq with NaN"][0]


def test_misuse_errors_name_the_argument(elbow_estimated):
    """Without the compiled backend too: one clear error per misuse, never numpy's."""
    x = list(elbow_estimated.task_position(np.array([1.6, -1.6])))
    c = TDCBackstepping.law34(elbow_estimated, backend="python")
    c.reset(0.0, [1.6, -1.6], [0.0, 0.0])
    for name, call in _misuses(x).items():
        with pytest.raises(ControllerInputError) as info:
            call(c)
        assert str(info.value).split()[0] in ("x", "q", "dq", "dx", "t", "u_applied", "u",
                                              "TDCBackstepping"), name
    # lists are taken as arrays
    u = c.step(0.0, [1.6, -1.6], [0, 0], x, x, [0, 0], [0, 0], dx=[0, 0])
    assert u.shape == (2,)


class ScaledTranspose(TransposeJacobian):
    """A user's strategy the compiled backend does not know: 2 Ĵᵀ ν."""

    name = "scaled_transpose"

    def __call__(self, J, nu, t=0.0):
        return 2.0 * super().__call__(J, nu, t)


def test_a_strategy_the_kernel_lacks_runs_in_python_with_one_notice(elbow_estimated):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        c = TDCBackstepping(elbow_estimated, jacobian=ScaledTranspose(), velocity="estimated",
                            voltage_limit=False)
    notices = [w for w in caught if issubclass(w.category, BackendNotice)]
    assert c.backend == "python"
    if kernel_module.available():
        assert len(notices) == 1
        assert "lacks the Jacobian strategy ScaledTranspose" in str(notices[0].message)
        with pytest.raises(KernelError, match="ScaledTranspose"):
            TDCBackstepping(elbow_estimated, jacobian=ScaledTranspose(), backend="compiled")
    else:
        assert notices == [] and c.backend_note in ("is not built",
                                                    "is turned off (TDBS_KERNEL=0)")
    q = np.array([1.6, -1.6])
    x = elbow_estimated.task_position(q)
    c.reset(0.0, q, np.zeros(2))
    plain = TDCBackstepping.law36(elbow_estimated, backend="python", voltage_limit=False)
    plain.reset(0.0, q, np.zeros(2))
    args = (0.0, q, np.array([0.1, 0.0]), x, x + 0.01, np.zeros(2), np.zeros(2))
    u_scaled, u_plain = c.step(*args), plain.step(*args)
    h = plain.h_hat
    np.testing.assert_allclose(u_scaled - h / c.K, 2 * (u_plain - h / c.K), rtol=1e-12)


def test_compiled_without_the_backend_is_a_clear_error(elbow_estimated, monkeypatch):
    monkeypatch.setenv("TDBS_KERNEL", "0")
    assert TDCBackstepping.law34(elbow_estimated).backend == "python"
    with pytest.raises(KernelError, match="tdbs kernel build"):
        TDCBackstepping.law34(elbow_estimated, backend="compiled")
    with pytest.raises(KernelError, match="tdbs kernel build"):
        Plant(load_robot(REPO / "robots" / "elbow"), 1e-3, backend="compiled")


@needs_kernel
@pytest.mark.parametrize("friction", ["tanh", "sign", "constant"])
@pytest.mark.parametrize("substeps", [1, 4])
def test_compiled_plant_equals_the_python_rk4(friction, substeps):
    from dataclasses import replace

    robot = load_robot(REPO / "robots" / "elbow")       # with the disturbance of Eq. (45)
    drives = robot.drives
    robot = robot.with_model(robot.model, type(drives)(
        [replace(d) for d in drives.drives], static_friction=friction,
        static_friction_velocity=drives.static_friction_velocity))
    plants = [Plant(robot, 1e-3 / substeps, backend=b) for b in ("python", "compiled")]
    assert [p.backend for p in plants] == ["python", "compiled"]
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
def test_both_backends_stop_at_the_same_singular_period():
    config = load_config(CONFIGS / "elbow_singular.yaml",
                         [("controller.jacobian", "inverse"),
                          ("controller.velocity", "measured")])
    python, compiled = (build(config, backend=b).simulate() for b in ("python", "compiled"))
    assert python.status == compiled.status == "singular"
    assert python.t.size == compiled.t.size                 # the same period (t = 4.995 s)
    assert python.summary["message"] == compiled.summary["message"]
    np.testing.assert_allclose(compiled.x, python.x, rtol=0, atol=1e-9)


@needs_kernel
def test_the_compiled_backend_raises_the_same_singular_error(elbow_estimated):
    errors = []
    for backend in ("python", "compiled"):
        c = TDCBackstepping.law34(elbow_estimated, backend=backend)
        q = np.array([0.3, 0.0])                            # q2 = 0: stretched, singular
        c.reset(0.0, q, np.zeros(2))
        x = elbow_estimated.task_position(q)
        with pytest.raises(SingularJacobian) as info:
            c.step(0.25, q, np.zeros(2), x, x, np.zeros(2), np.zeros(2), dx=np.zeros(2))
        assert info.value.time == 0.25 and info.value.exit_code == 10
        errors.append(str(info.value))
    assert errors[0] == errors[1]


def _stepped(model, backend, steps, **kw):
    c = TDCBackstepping(model, backend=backend, **kw)
    q0 = np.array([1.62, -1.62])
    c.reset(0.0, q0, np.zeros(2))
    rng = np.random.default_rng(4)
    for k in range(steps):
        q = q0 + rng.normal(scale=0.02, size=2)
        dq = rng.normal(scale=0.3, size=2)
        x, dx = model.measure(q, dq)
        c.step(k * 1e-3, q, dq, x, x + 1e-3, rng.normal(size=2), np.zeros(2), dx=dx,
               u_applied=rng.uniform(-100, 100, size=2) if k % 3 == 0 else None)
    return c


@needs_kernel
@pytest.mark.parametrize("kw", [{}, {"inertia": "diagonal"},
                                {"tde_filter_cutoff": 40.0, "tde_filter_order": 2}],
                         ids=["plain", "diagonal", "filter"])
def test_memory_is_the_same_on_both_backends_and_moves_between_them(elbow_estimated, kw):
    python, compiled = (_stepped(elbow_estimated, b, 50, **kw) for b in ("python", "compiled"))
    sp, sc = python.state(), compiled.state()
    assert sp.keys() == sc.keys()
    for key in sp:
        if sp[key] is None:
            assert sc[key] is None, key
        else:
            np.testing.assert_allclose(np.asarray(sc[key]), np.asarray(sp[key]), rtol=1e-10,
                                       atol=1e-9, err_msg=key)
    # a run saved on one backend continues on the other
    fresh = TDCBackstepping(elbow_estimated, backend="compiled", **kw)
    fresh.reset(0.0, np.array([1.62, -1.62]), np.zeros(2))
    fresh.restore(sp)
    q, dq = np.array([1.61, -1.63]), np.array([0.1, 0.2])
    x, dx = elbow_estimated.measure(q, dq)
    args = (0.05, q, dq, x, x + 1e-3, np.ones(2), np.zeros(2))
    np.testing.assert_allclose(fresh.step(*args, dx=dx), python.step(*args, dx=dx),
                               rtol=1e-12, atol=1e-9)


@needs_kernel
def test_a_compiled_controller_pickles_with_its_memory(elbow_estimated):
    c = _stepped(elbow_estimated, "compiled", 5, tde_filter_cutoff=40.0)
    twin = pickle.loads(pickle.dumps(c))
    assert twin.backend == "compiled"
    q, dq = np.array([1.6, -1.6]), np.array([0.1, 0.2])
    x = elbow_estimated.task_position(q)
    args = (5e-3, q, dq, x, x + 1e-3, np.ones(2), np.zeros(2))
    np.testing.assert_array_equal(twin.step(*args, dx=np.zeros(2)),
                                  c.step(*args, dx=np.zeros(2)))


def test_info_and_kernel_status_say_which_backend_runs(capsys, monkeypatch):
    from tdbs.cli import main

    assert main(["info", str(REPO / "robots" / "elbow")]) == 0
    line = [ln for ln in capsys.readouterr().out.splitlines() if "compiled backend" in ln][0]
    assert ("run compiled" in line) == kernel_module.available()
    monkeypatch.setenv("TDBS_KERNEL", "0")
    assert main(["kernel", "status"]) == 0
    assert "turned off by TDBS_KERNEL=0" in capsys.readouterr().out


def test_the_chosen_backend_reads_the_controllers_model(elbow):
    """The backend reads the controller's model, never another: a controller on a 0.9-model
    and one on the true model give different commands."""
    est = estimate(elbow, Uncertainty.links(0.9))
    q = np.array([1.6, -1.6])
    x = elbow.task_position(q)
    out = []
    for model in (est, elbow):
        c = TDCBackstepping.law34(model, voltage_limit=False)
        c.reset(0.0, q, np.zeros(2))
        out.append(c.step(0.0, q, np.array([0.1, 0.1]), x, x + 1e-3, np.zeros(2),
                          np.zeros(2), dx=np.zeros(2)))
    assert np.abs(out[0] - out[1]).max() > 1e-3


def test_plant_and_controller_give_the_same_reason_when_the_backend_is_off(monkeypatch):
    from tdbs.model import load_robot

    monkeypatch.setenv("TDBS_KERNEL", "0")   # read at each load: no module then
    robot = load_robot("elbow")
    plant = Plant(robot, 1e-3)
    law = TDCBackstepping(estimate(robot, Uncertainty.links(0.9)), period=1e-3)
    assert plant.backend == law.backend == "python"
    assert plant.backend_note == law.backend_note == kernel_module.unsupported_law(law.law) == \
        "is turned off (TDBS_KERNEL=0)"
