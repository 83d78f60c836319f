"""A copied controller is the same controller (issue 20).

A copy made mid-run (pickle, :func:`copy.deepcopy`, or ``with_params()`` given the memory by
``restore(state())``) must continue with the voltages the original gives, to 1e-12, whatever
the config, the Jacobian strategy, the backend or the controller class. (Unpickling once
turned the views of the Python law's buffers into copies: the copy tracked 264 mm off where
the original tracked 2 mm.) The measurements fed to both are those a short run of the config
logged, so the copy and the original see realistic inputs, identical for both.
"""

import copy
import functools
import pickle

import numpy as np
import pytest
from conftest import CONFIGS, HAS_MUJOCO, needs_engine_of
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tdbs import build, kernel, load_config
from tdbs.control import ComputedTorque, JacobianTransposePD, JointPID
from tdbs.sim.plant import Plant

SHIPPED = sorted(p.stem for p in CONFIGS.glob("*.yaml"))
BACKENDS = ["python", *(["compiled"] if kernel.available() else [])]
COPIES = ("pickle", "deepcopy", "with_params")
PERIODS = 120      # the logged run's length; copies are made within it


@functools.cache
def _logged(name: str):
    """The experiment of a shipped config and the measurements of its first periods."""
    config = load_config(CONFIGS / f"{name}.yaml", [("simulation.duration", PERIODS * 1e-3)])
    experiment = build(config, backend="python")
    a = experiment.simulate().arrays
    prefix = "_meas" if "q_meas" in a else ""
    inputs = [(float(t), a["q" + prefix][k], a["dq" + prefix][k], a["x" + prefix][k],
               a["x_des"][k], a["dx_des"][k], experiment.trajectory(t)[2], a["dx" + prefix][k],
               None if k == 0 else a["u"][k - 1]) for k, t in enumerate(a["t"])]
    return experiment, inputs


def _copy(controller, how: str):
    if how == "pickle":
        return pickle.loads(pickle.dumps(controller))
    if how == "deepcopy":
        return copy.deepcopy(controller)
    twin = controller.with_params()
    twin.restore(controller.state())
    return twin


def _continue_both(original, inputs, split: int, how: str) -> None:
    t0, q0, dq0 = inputs[0][:3]
    original.reset(t0, q0, dq0)
    for args in inputs[:split]:
        original.step(*args)
    twin = _copy(original, how)
    assert twin.backend == original.backend
    for args in inputs[split:]:
        u_twin, u = twin.step(*args), original.step(*args)
        np.testing.assert_allclose(u_twin, u, rtol=0, atol=1e-12 * max(1.0, np.abs(u).max()))


def _strategies_for(name: str) -> list[str]:
    experiment, _ = _logged(name)
    square = experiment.estimated.m == experiment.estimated.n
    return ["inverse", "transpose", "pinv", "dls"] if square else ["transpose", "pinv", "dls"]


CONFIG_NAMES = [n for n in SHIPPED if HAS_MUJOCO or n != "elbow_contact"]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(CONFIG_NAMES), data=st.data(),
       split=st.integers(1, PERIODS - 20), how=st.sampled_from(COPIES),
       backend=st.sampled_from(BACKENDS))
def test_a_copied_law_gives_the_voltages_of_the_original(name, data, split, how, backend):
    needs_engine_of(CONFIGS / f"{name}.yaml")
    experiment, inputs = _logged(name)
    jacobian = data.draw(st.sampled_from(_strategies_for(name)), label="jacobian")
    base = experiment.controller
    controller = type(base)(base.model, base.params.replace(jacobian=jacobian,
                                                            jacobian_options={}),
                            backend=backend)
    _continue_both(controller, inputs, split, how)


@settings(max_examples=20, deadline=None)
@given(kind=st.sampled_from(["computed_torque", "transpose_pd", "joint_pid"]),
       split=st.integers(1, PERIODS - 20), how=st.sampled_from(COPIES),
       jacobian=st.sampled_from(["inverse", "pinv", "dls"]))
def test_the_baselines_copy_too(kind, split, how, jacobian):
    experiment, inputs = _logged("elbow")
    model = experiment.estimated
    controller = {"computed_torque": lambda: ComputedTorque(model, jacobian=jacobian),
                  "transpose_pd": lambda: JacobianTransposePD(model),
                  "joint_pid": lambda: JointPID(model)}[kind]()
    _continue_both(controller, inputs, split, how)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_copied_plant_continues_the_original(backend, how, elbow):
    plant = Plant(elbow, 1e-3, backend=backend)
    plant.reset(0.0, [1.6, -1.6], [0.2, -0.1])
    rng = np.random.default_rng(3)
    for _ in range(30):
        plant.step(rng.uniform(-50, 50, size=2))
    twin = pickle.loads(pickle.dumps(plant)) if how == "pickle" else copy.deepcopy(plant)
    assert twin.backend == plant.backend and twin.t == plant.t
    for _ in range(30):
        u = rng.uniform(-50, 50, size=2)
        plant.step(u)
        twin.step(u)
        np.testing.assert_array_equal(twin.state, plant.state)
    twin.q = [0.0, 0.0]                      # the copy's state is its own
    assert plant.q[0] != 0.0


def test_the_copy_owns_its_buffers():
    """The bug itself: after unpickling, the Python law's rows e, ė, J̇q̇ are still views of
    its one buffer (writing the buffer changes them)."""
    experiment, _ = _logged("elbow")
    c = type(experiment.controller)(experiment.estimated, experiment.controller.params,
                                    backend="python")
    twin = pickle.loads(pickle.dumps(c))
    law = twin._backend
    law._S[...] = 7.0
    assert law._e[0] == law._de[0] == law._drift[0] == law._ede[1, 0] == 7.0
