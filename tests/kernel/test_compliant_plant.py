"""The compliant gear compiled (issue 31): a plant with a rotor behind a spring, a damper and a
dead zone runs its RK4 in C++ (``Plant.step_compliant`` of ``src/compliant_plant.cpp``), the
two-mass model, the sub-steps and the exact per-stage current of :mod:`tdbs.sim.actuated`.

Against the Python plant (the reference; the closed forms of a flexible joint's frequency and
of backlash's hysteresis run on whichever plant ``auto`` picks: tests/sim/test_actuated.py):

- the same voltages, period by period, through both plants of the elbow with a soft gear, a
  gear with an inductance and a current limit, a stiff backlashed gear and one compliant joint
  of two: the same links, rotors and currents to 1e-12 of their size, and the same sub-steps;
- the memory (q̇, q, rotors, currents) moves between the backends;
- Simulation 1 with such a gear, the controller compiled either way, on the compiled loop
  (which carries and logs the rotors) and on the Python loop and plant: the same log to 1e-12
  of its size; stopped and continued from its checkpoint, the compiled run is the whole run,
  bit for bit.
"""

import warnings

import numpy as np
import pytest
from actuator_helpers import elbow_with

from tdbs import build, kernel, load_config
from tdbs.errors import BackendNotice
from tdbs.sim.plant import Plant

pytestmark = pytest.mark.skipif(not kernel.available(), reason="the compiled backend is not "
                                "built ('tdbs kernel build')")

GEARS = {
    "soft": ({"stiffness": 1e4}, None),
    "inductance and a current limit": (
        {"stiffness": 1e5, "spring_damping": 10.0, "inductance": 1e-3},
        {"joint2": {"current_limit": 50.0}}),
    "stiff, backlashed": ({"stiffness": 3e7, "spring_damping": 100.0, "backlash": 2e-5}, None),
    "joint2 alone": ({}, {"joint2": {"stiffness": 1e5, "spring_damping": 30.0}}),
}


def _config(tmp_path, gear, duration=0.2):
    defaults, joints = GEARS[gear]
    return load_config(elbow_with(tmp_path, joints, **defaults),
                       [("simulation.duration", duration)])


def _plants(config):
    """The true robot's plant on both backends, reset to the config's start, and the
    voltages [V] of the run on the Python backend (to replay)."""
    python_run = build(config, "python")
    result = python_run.simulate()
    robot = python_run.plant
    plants = {}
    for backend in ("python", "compiled"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BackendNotice)
            plants[backend] = Plant(robot, config.simulation.step, backend=backend)
        plants[backend].reset(0.0, result.arrays["q"][0], result.arrays["dq"][0])
    assert plants["compiled"].backend == "compiled"
    return plants, result.arrays["u"]


def _close(a, b, what):
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * max(1.0, np.abs(a).max()),
                               err_msg=what)


@pytest.mark.parametrize("gear", GEARS)
def test_the_compiled_gear_steps_as_the_python_one(tmp_path, gear):
    config = _config(tmp_path, gear)
    plants, voltages = _plants(config)
    substeps = set()
    for u in voltages:
        python, compiled = plants["python"], plants["compiled"]
        q = python.state[python.robot.n:].copy()
        count = python.rk4_backend.substeps(config.simulation.step)
        assert compiled.rk4_backend.native.substeps(q, config.simulation.step) == count
        substeps.add(count)
        for plant in plants.values():
            plant.step(u)
        for name in ("state", "rotor_q", "rotor_dq", "current"):
            _close(getattr(python, name), getattr(compiled, name), name)
    # the gears as they were meant: sub-steps where stiff, a deflected spring, real currents
    if gear == "soft":
        assert substeps == {1}
    if gear == "stiff, backlashed":
        assert min(substeps) >= 10
    n = plants["python"].robot.n
    deflection = plants["python"].rotor_q - plants["python"].state[n:]
    assert np.any(np.abs(deflection) > 1e-6)
    assert np.abs(plants["python"].current).max() > 1.0


def test_the_memory_moves_between_the_backends(tmp_path):
    plants, voltages = _plants(_config(tmp_path, "inductance and a current limit", 0.05))
    python, compiled = plants["python"], plants["compiled"]
    for u in voltages[:30]:
        compiled.step(u)
    python.rk4_backend.restore(compiled.rk4_backend.memory())
    python.t = compiled.t                                # T_d(t) of Eq. (45) reads it
    for u in voltages[30:]:
        for plant in (python, compiled):
            plant.step(u)
    for name in ("state", "rotor_q", "rotor_dq", "current"):
        _close(getattr(python, name), getattr(compiled, name), name)


@pytest.mark.parametrize("gear", ["inductance and a current limit", "stiff, backlashed"])
def test_simulation_1_runs_the_compiled_gear_as_the_python_one(tmp_path, monkeypatch, gear):
    config = _config(tmp_path, gear)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BackendNotice)
        compiled = build(config).simulate()
        features = dict(kernel.FEATURES)
        features["plant states"] = ("current",)          # the rotor: the Python plant
        monkeypatch.setattr(kernel, "FEATURES", features)
        python_plant = build(config).simulate()
    assert compiled.summary["backend"] == {"controller": "compiled", "plant": "compiled",
                                           "loop": "compiled"}
    assert python_plant.summary["backend"] == {"controller": "compiled", "plant": "python",
                                               "loop": "python"}
    for name in ("q", "dq", "u", "rotor_q", "rotor_dq", "current"):
        if name in python_plant.arrays or name != "current":
            _close(python_plant.arrays[name], compiled.arrays[name], name)


def test_a_compiled_run_with_a_compliant_gear_continues_bit_for_bit(tmp_path):
    config = _config(tmp_path, "inductance and a current limit")
    whole = build(config).simulate()
    assert whole.summary["backend"]["loop"] == "compiled"
    calls = iter(range(10**6))
    first = build(config).simulate(stop=lambda: next(calls) >= 60)
    assert first.status == "interrupted"
    assert set(first.checkpoint["plant"]) == {"current", "rotor_q", "rotor_dq"}
    rest = build(config).simulate(start=first.checkpoint)
    for name in ("q", "dq", "u", "current", "rotor_q", "rotor_dq"):
        joined = np.concatenate([first.arrays[name], rest.arrays[name]])
        assert np.array_equal(joined, whole.arrays[name]), name
