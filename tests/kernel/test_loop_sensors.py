"""The sensors read in the compiled loop (issue 32: tdbs/kernel/loop_sensors.py, src/sensors.cpp):
every measurement model of tdbs.sim.sensors gives the Python loop's log and leaves the
sensors in the Python loop's state, bit for bit (the random numbers are the Python sensors'
own, handed over in blocks: tests/sim/test_sensors.py shows a block is the frames' own
draws), a run moves between the two loops through its checkpoint, a period out of the
ordinary is read once, and each capability of ``FEATURES["loop sensors"]`` decides.

The reference is the Python loop with the same compiled step and plant (the loop's
capability taken out of FEATURES), so the two runs differ only in which loop read the
sensors; the Python sensors themselves are checked against their definitions in
tests/sim/test_sensors.py."""

import json
import warnings

import numpy as np
import pytest
from conftest import CONFIGS

from tdbs import build, kernel, load_config
from tdbs.errors import BackendNotice

pytestmark = pytest.mark.skipif(not kernel.available(), reason="the compiled backend is not "
                                "built ('tdbs kernel build')")

KEYS = ("q", "dq", "x", "dx", "x_des", "dx_des", "u", "h_hat", "q_meas", "dq_meas", "x_meas",
        "dx_meas")
VISION = {"noise": 1e-4, "rate": 250.0, "latency": 0.004, "velocity": "difference"}
SETUPS = {
    "the shipped sensors (encoder, q̇ by differences, vision, TDE filter)": (
        "elbow_sensors", []),
    "a joint encoder, vision's own Ẋ with noise, 2 ms late at 500 Hz": ("elbow", [
        ("sensors.encoder", {"counts_per_rev": 65536, "side": "joint"}),
        ("sensors.vision", {"noise": 2e-4, "velocity_noise": 1e-3, "rate": 500.0,
                            "latency": 0.002}), ("sensors.seed", 3)]),
    "a velocity register": ("elbow", [
        ("sensors.encoder", {"counts_per_rev": 4096}), ("sensors.velocity_resolution", 0.02)]),
    "the task from the encoders": ("elbow", [
        ("sensors.encoder", {"counts_per_rev": 4096}), ("sensors.joint_velocity", "difference"),
        ("sensors.task", "encoders")]),
    "a pose task: orientation noise, frame differences": ("ur5", [
        ("sensors.vision", {**VISION, "orientation_noise": 1e-3}), ("sensors.seed", 5)]),
}


def _without(monkeypatch, capability, value=None):
    """FEATURES without ``value`` in ``capability`` (without all of it when None)."""
    features = dict(kernel.FEATURES)
    features[capability] = tuple(v for v in features[capability]
                                 if value is not None and v != value)
    monkeypatch.setattr(kernel, "FEATURES", features)


def _config(name, overrides, duration):
    return load_config(CONFIGS / f"{name}.yaml", [*overrides, ("simulation.duration", duration)])


def _loops(monkeypatch, config, **simulate):
    """The run on the compiled loop, then on the Python loop (the step and plant compiled)."""
    compiled = build(config, backend="compiled").simulate(**simulate)
    with monkeypatch.context() as patch:
        _without(patch, "loop sensors")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BackendNotice)
            python = build(config, backend="compiled").simulate(**simulate)
    assert compiled.summary["backend"]["loop"] == "compiled"
    assert python.summary["backend"] == {"controller": "compiled", "plant": "compiled",
                                         "loop": "python"}
    return python, compiled


def _numbers(state) -> np.ndarray:
    """The sensors' state's numbers but the generator's, in order."""
    def flat(value):
        if isinstance(value, (list, tuple)):
            return [v for item in value for v in flat(item)]
        return [] if value is None or isinstance(value, dict) else [float(value)]

    return np.array(flat([state[key] for key in sorted(state) if key != "rng"]))


def _same(python, compiled):
    assert python.status == compiled.status
    assert python.summary["message"] == compiled.summary["message"]
    assert python.t.size == compiled.t.size
    for key in KEYS:
        a, b = python.arrays[key], compiled.arrays[key]
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * max(1.0, np.abs(a).max()),
                                   err_msg=key)


@pytest.mark.parametrize("setup", SETUPS, ids=list(SETUPS))
def test_each_sensor_model_reads_in_the_compiled_loop_as_in_python(setup, monkeypatch):
    name, overrides = SETUPS[setup]
    python, compiled = _loops(monkeypatch, _config(name, overrides, 0.3))
    assert python.status == "ok"
    _same(python, compiled)
    # the state the next reading depends on (noise generator, frames on their way, the last
    # count): the same, bit for bit, whichever loop read the sensors; a pose's values to
    # 1e-12 (numpy's and Eigen's 3×3 products of the noise's rotation differ in the last
    # bit, and the two closed loops with them; Ẋ by frame differences multiplies it by
    # 1/(4 λ): the log above agrees to 1e-12 of its size)
    ours, theirs = compiled.checkpoint["sensors"], python.checkpoint["sensors"]
    if name != "ur5":
        assert ours == theirs
    else:
        assert ours.keys() == theirs.keys()
        for key in ("rng", "k", "first"):
            assert ours[key] == theirs[key], key
        np.testing.assert_allclose(_numbers(ours), _numbers(theirs), rtol=0, atol=1e-12)


@pytest.mark.parametrize("first, then", [("compiled", "python"), ("python", "compiled")])
def test_a_run_with_sensors_moves_between_the_loops_through_its_checkpoint(
        first, then, monkeypatch):
    """Stopped on one loop at a period that is no multiple of the frames' (frames on their
    way), continued through JSON on the other: the run made in one piece, bit for bit."""
    config = _config("elbow_sensors", [], 0.3)
    whole = build(config, backend="compiled").simulate()
    calls = iter(range(10**6))

    def on(loop, **simulate):
        with monkeypatch.context() as patch:
            if loop == "python":
                _without(patch, "loop sensors")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", BackendNotice)
                result = build(config, backend="compiled").simulate(**simulate)
        assert result.summary["backend"]["loop"] == loop
        return result

    # the compiled loop asks every 1 % (3 periods); the Python one every period
    part = on(first, stop=lambda: next(calls) >= (36 if first == "compiled" else 110))
    assert part.status == "interrupted" and part.t.size == 111
    assert part.checkpoint["sensors"]["frames"]               # frames on their way
    rest = on(then, start=json.loads(json.dumps(part.checkpoint)))
    for key in KEYS:
        joined = np.concatenate([part.arrays[key], rest.arrays[key]])
        assert np.array_equal(joined, whole.arrays[key]), key


def test_a_periodic_checkpoint_holds_the_sensors_the_python_loop_would_hold(monkeypatch):
    """The checkpoint saved while the compiled loop runs (output.checkpoint_every) holds the
    sensors' state at its sample as the Python loop's checkpoint does, bit for bit, and the
    run continued from it on the Python loop is the run made in one piece."""
    config = _config("elbow_sensors", [("output.checkpoint_every", 1e-9)], 0.3)
    whole = build(config, backend="compiled").simulate()
    saved = {"compiled": [], "python": []}
    for loop in saved:
        with monkeypatch.context() as patch:
            if loop == "python":
                _without(patch, "loop sensors")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", BackendNotice)
                build(config, backend="compiled").simulate(checkpoint=saved[loop].append)
    first, theirs = saved["compiled"][0].checkpoint, saved["python"][0].checkpoint
    assert first["k"] == theirs["k"] == 256                  # the first save, both loops
    assert first["sensors"] == theirs["sensors"] and first["sensors"]["frames"]
    with monkeypatch.context() as patch:
        _without(patch, "loop sensors")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", BackendNotice)
            rest = build(config, backend="compiled").simulate(
                start=json.loads(json.dumps(first)))
    part = saved["compiled"][0]
    for key in KEYS:
        joined = np.concatenate([part.arrays[key], rest.arrays[key]])
        assert np.array_equal(joined, whole.arrays[key]), key


def test_a_divergence_with_sensors_stops_both_loops_at_the_same_period(monkeypatch):
    """The period beyond max_error returns to Python unread: the Python loop reads it."""
    config = _config("elbow_sensors", [("simulation.max_error", 1.7e-3)], 0.3)
    python, compiled = _loops(monkeypatch, config)
    assert python.status == "diverged" and 10 < python.t.size < 40
    _same(python, compiled)


def test_a_singular_jacobian_with_sensors_stops_both_loops_at_the_same_period(monkeypatch):
    """The law stops at a period whose sensors the compiled loop had read: the reading is
    undone there, and the Python loop reads that period as its own."""
    config = load_config(CONFIGS / "elbow_singular.yaml", [
        ("controller.jacobian", "inverse"), ("controller.velocity", "measured"),
        ("sensors.encoder", {"counts_per_rev": 4096}), ("sensors.vision", VISION)])
    python, compiled = _loops(monkeypatch, config)
    assert python.status == compiled.status == "singular"
    _same(python, compiled)


@pytest.mark.parametrize("capability", kernel.FEATURES["loop sensors"])
def test_each_loop_sensor_capability_decides(capability, monkeypatch):
    """Taken out of FEATURES, a run that uses it runs the Python loop with one notice."""
    overrides = [("sensors.encoder", {"counts_per_rev": 4096}),
                 ("sensors.joint_velocity", "difference"),
                 ("sensors.velocity_resolution", 0.02), ("sensors.vision", VISION)]
    if capability == "task from the encoders":
        overrides.append(("sensors.task", "encoders"))
    if capability == "motor-side encoder on a compliant gear":   # the encoders read rotors
        overrides += [("sensors.encoder", {"counts_per_rev": 4096, "side": "motor"}),
                      ("plant.actuators.all.stiffness", 1e5),
                      ("plant.actuators.all.spring_damping", 10.0)]
    config = _config("elbow", overrides, 0.05)
    _without(monkeypatch, "loop sensors", capability)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = build(config, backend="compiled").simulate()
    notices = [str(w.message) for w in caught if issubclass(w.category, BackendNotice)]
    assert notices == [f"the compiled loop lacks the sensors' {capability}: this run's loop "
                       "runs in Python, its controller step and plant compiled (same results, "
                       "slower)"]
    assert result.summary["backend"]["loop"] == "python"
