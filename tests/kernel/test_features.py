"""The compiled backend's FEATURES table decides for issue 31's actuator models: the armature
current and the compliant gear's rotor run on the compiled plant (tests/kernel/
test_plant_states.py, test_compliant_plant.py) and on the compiled loop, as do the amplifier's
delay and PWM, with the Python loop's results.
A whole run says once why it falls back, and only once: the plant's notice where the plant
runs in Python, the loop's where the step and the plant run compiled but the loop cannot."""

import re
import warnings

import numpy as np
import pytest
from actuator_helpers import elbow_with, one_link

from tdbs import build, kernel, load_config
from tdbs.errors import BackendNotice, KernelError
from tdbs.sim.rk4 import resolve_plant

needs_kernel = pytest.mark.skipif(not kernel.available(), reason="the compiled backend is "
                                  "not built ('tdbs kernel build')")


def test_the_table_decides_for_the_plant_states(tmp_path, monkeypatch):
    plant = resolve_plant(one_link(tmp_path, inductance=1e-3, stiffness=1e4))
    assert plant.states == ("current", "rotor")
    assert kernel.lacking_plant(plant) is None
    features = dict(kernel.FEATURES)
    monkeypatch.setattr(kernel, "FEATURES", features)
    features["plant states"] = ("current",)
    assert kernel.lacking_plant(plant) == "lacks the compliant gear's rotor (stiffness)"
    features["plant states"] = ()
    assert kernel.lacking_plant(plant) == (
        "lacks the armature current (inductance, current_limit) and the compliant gear's "
        "rotor (stiffness)")
    assert resolve_plant(one_link(tmp_path / "rigid")).states == ()


@needs_kernel
def test_a_plant_with_a_compliant_gear_runs_compiled_without_a_notice(tmp_path):
    from tdbs.sim.plant import Plant

    with warnings.catch_warnings():
        warnings.simplefilter("error", BackendNotice)
        compliant = Plant(one_link(tmp_path / "k", stiffness=1e4), 1e-3)
        electrical = Plant(one_link(tmp_path / "L", inductance=1e-3), 1e-3)
    assert (compliant.backend, electrical.backend) == ("compiled", "compiled")


def _notices(caught):
    return [str(w.message) for w in caught if issubclass(w.category, BackendNotice)]


@needs_kernel
@pytest.mark.parametrize("keys,bits", [
    ({"pwm_bits": 12, "delay": 1}, (12, 12)), ({"pwm_bits": 6}, (6, 6)),
    ({"joints": {"joint1": {"pwm_bits": 8}}}, (8, None))],
    ids=["12 bits and a delay", "6 bits", "8 bits on joint1 only"])
def test_pwm_runs_on_the_compiled_loop_as_in_python(tmp_path, keys, bits):
    """The clip, then the nearest of the 2^bits levels within the drive's ±u_max
    (tdbs.model.amplifier.quantise) in C++: no notice, and the Python loop's log to 1e-9
    (a level taken otherwise would differ by the quantum, 0.07-4.7 V here); every applied
    voltage on its joint's levels."""
    keys = dict(keys)
    joints = keys.pop("joints", None)
    config = load_config(elbow_with(tmp_path, joints, **keys), [("simulation.duration", 0.3)])
    with warnings.catch_warnings():
        warnings.simplefilter("error", BackendNotice)
        compiled = build(config, "compiled").simulate()
    python = build(config, "python").simulate()
    assert compiled.summary["backend"] == {"controller": "compiled", "plant": "compiled",
                                           "loop": "compiled"}
    for name in ("q", "dq", "u", *(("u_pending",) if "delay" in keys else ())):
        np.testing.assert_allclose(compiled.arrays[name], python.arrays[name], rtol=0,
                                   atol=1e-9, err_msg=name)
    u = compiled.arrays["u"]                  # u_max = 150 V: a quantum of 300 V / 2^bits
    for j, b in enumerate(bits):
        if b is None:                 # a continuous voltage: not on a grid of levels
            assert np.any(np.abs(u[:, j] / (300.0 / 2**8) % 1 - 0.5) < 0.45)
            continue
        levels = u[:, j] / (300.0 / 2**b)
        np.testing.assert_allclose(levels, np.rint(levels), rtol=0, atol=1e-9)


@needs_kernel
@pytest.mark.parametrize("delays", [{"delay": 1}, {"delay": 2, "joints": {"joint2": {
    "delay": 0}}}], ids=["1 period", "2 periods on joint1 only"])
def test_a_delay_runs_on_the_compiled_loop_as_in_python(tmp_path, delays):
    """The commands on their way advance in C++ as Plant._delayed does: the same log (the
    pending commands included) as the Python loop and plant, to 1e-12, and no notice; a run
    stopped and continued from its checkpoint is the whole run, bit for bit."""
    keys = dict(delays)
    joints = keys.pop("joints", None)
    config = load_config(elbow_with(tmp_path, joints, **keys), [("simulation.duration", 0.3)])
    with warnings.catch_warnings():
        warnings.simplefilter("error", BackendNotice)
        compiled = build(config).simulate()
    python = build(config, "python").simulate()
    assert compiled.summary["backend"]["loop"] == "compiled"
    for name in ("q", "dq", "u", "u_pending"):
        a, b = python.arrays[name], compiled.arrays[name]
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * max(1.0, np.abs(a).max()),
                                   err_msg=name)
    calls = iter(range(10**6))
    first = build(config).simulate(stop=lambda: next(calls) >= 30)
    assert first.status == "interrupted" and set(first.checkpoint["plant"]) == {"u_pending"}
    rest = build(config).simulate(start=first.checkpoint)
    for name in ("q", "dq", "u", "u_pending"):
        joined = np.concatenate([first.arrays[name], rest.arrays[name]])
        assert np.array_equal(joined, compiled.arrays[name]), name


@needs_kernel
def test_a_run_with_a_compliant_gear_runs_whole_compiled_and_falls_back_by_the_table(
        tmp_path, monkeypatch):
    """``auto`` (what every command asks for): the controller, the plant and the loop
    compiled, no notice. Taken out of FEATURES' plant states, the rotor sends the plant to
    Python with the plant's one notice (no second one for the loop), and the compiled backend
    asked for by name refuses it (KernelError), as it refuses any subject it cannot run."""
    config = load_config(elbow_with(tmp_path, stiffness=1e4), [("simulation.duration", 0.02)])
    with warnings.catch_warnings():
        warnings.simplefilter("error", BackendNotice)
        result = build(config).simulate()
    assert result.summary["backend"] == {"controller": "compiled", "plant": "compiled",
                                         "loop": "compiled"}
    features = dict(kernel.FEATURES)
    features["plant states"] = ("current",)
    monkeypatch.setattr(kernel, "FEATURES", features)
    why = "the compliant gear's rotor (stiffness)"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = build(config).simulate()
    assert _notices(caught) == [f"the compiled backend lacks {why}: this plant runs in "
                                "Python (same results, slower)"]
    assert result.summary["backend"]["plant"] == "python"
    with pytest.raises(KernelError, match=re.escape(f"cannot run this plant: lacks {why}")):
        build(config, "compiled").simulate()


@needs_kernel
def test_a_motor_side_encoder_on_a_compliant_gear_runs_on_the_compiled_loop(tmp_path,
                                                                            monkeypatch):
    """The encoders then read the rotors (Sensors.attach): the loop's C++ sensors read them
    too, no notice, the Python loop's log (the readings included) to 1e-12; taken out of
    FEATURES' loop sensors, the loop's one notice and the same log."""
    config = load_config(elbow_with(tmp_path, stiffness=1e5, spring_damping=10.0),
                         [("simulation.duration", 0.2),
                          ("sensors.encoder.counts_per_rev", 4096),
                          ("sensors.encoder.side", "motor")])
    with warnings.catch_warnings():
        warnings.simplefilter("error", BackendNotice)
        compiled = build(config).simulate()
    assert compiled.summary["backend"] == {"controller": "compiled", "plant": "compiled",
                                           "loop": "compiled"}
    python = build(config, "python").simulate()
    # the readings are the rotors' (quantised), not the links'
    a = python.arrays
    assert np.abs(a["q_meas"] - a["rotor_q"]).max() < 2e-5 < np.abs(a["q_meas"] - a["q"]).max()
    features = dict(kernel.FEATURES)
    features["loop sensors"] = tuple(f for f in features["loop sensors"]
                                     if f != "motor-side encoder on a compliant gear")
    monkeypatch.setattr(kernel, "FEATURES", features)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        python_loop = build(config).simulate()
    assert _notices(caught) == [
        "the compiled loop lacks the sensors' motor-side encoder on a compliant gear: this "
        "run's loop runs in Python, its controller step and plant compiled (same results, "
        "slower)"]
    for name in ("q", "dq", "u", "q_meas", "dq_meas", "x_meas", "rotor_q", "rotor_dq"):
        for other in (python, python_loop):
            ref = other.arrays[name]
            np.testing.assert_allclose(compiled.arrays[name], ref, rtol=0,
                                       atol=1e-12 * max(1.0, np.abs(ref).max()), err_msg=name)


@needs_kernel
def test_a_rigid_run_with_every_part_compiled_gives_no_notice(tmp_path):
    config = load_config(elbow_with(tmp_path), [("simulation.duration", 0.02)])
    with warnings.catch_warnings():
        warnings.simplefilter("error", BackendNotice)
        result = build(config).simulate()
    assert result.summary["backend"]["loop"] == "compiled"


@needs_kernel
@pytest.mark.parametrize("capability,value,keys,log,lacks", [
    ("loop amplifier", "delay", {"delay": 1}, "u_pending", "the amplifier's delay"),
    ("loop amplifier", "pwm", {"pwm_bits": 10}, "u", "the amplifier's pwm"),
    ("loop plant states", "current", {"inductance": 1e-3}, "current", "the plant's current"),
    ("loop plant states", "rotor", {"stiffness": 1e5, "spring_damping": 10.0}, "rotor_q",
     "the plant's rotor")])
def test_each_loop_capability_of_the_actuators_decides(tmp_path, monkeypatch, capability,
                                                       value, keys, log, lacks):
    """Taken out of FEATURES, the loop runs in Python (step and plant still compiled) with
    the loop's one notice, and the same log."""
    config = load_config(elbow_with(tmp_path, **keys), [("simulation.duration", 0.1)])
    whole = build(config).simulate()
    features = dict(kernel.FEATURES)
    features[capability] = tuple(v for v in features[capability] if v != value)
    monkeypatch.setattr(kernel, "FEATURES", features)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        python_loop = build(config).simulate()
    assert _notices(caught) == [f"the compiled loop lacks {lacks}: this run's loop runs in "
                                "Python, its controller step and plant compiled (same results, "
                                "slower)"]
    assert (whole.summary["backend"]["loop"], python_loop.summary["backend"]["loop"]) == (
        "compiled", "python")
    for name in ("q", "dq", "u", log):
        a, b = python_loop.arrays[name], whole.arrays[name]
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * max(1.0, np.abs(a).max()),
                                   err_msg=name)
