"""A payload picked up during the run (payload.pickup_time, tdbs/sim/payload.py) and the true
amplifier's limit (plant.u_max): the jump of the gravity torque at the pick-up against its
closed form m g × lever arm on both engines, the engines against each other, the run before
the pick-up against the run without a payload, the compiled plant against the Python one
(and its fallback where FEATURES lacks the pick-up), and the limit's clip."""

import warnings

import numpy as np
import pytest
from conftest import HAS_MUJOCO

from tdbs import build, load_config, load_robot
from tdbs.errors import BackendNotice, ConfigError, KernelError
from tdbs.kernel import available as kernel_available
from tdbs.sim.payload import Payload
from tdbs.sim.simulate import make_plant

G = 9.8                    # [m/s²], along −y in robots/elbow/robot.yaml
L1, L2 = 1.0, 1.0          # [m], Table 1
Q = np.array([0.3, 0.8])   # [rad]
ENGINES = ["pinocchio", pytest.param("mujoco", marks=pytest.mark.skipif(
    not HAS_MUJOCO, reason='the MuJoCo plant needs mujoco: pip install ".[mujoco]"'))]


@pytest.fixture(scope="module")
def elbow():
    return load_robot("elbow")


def _gravity_torque(plant) -> np.ndarray:
    """G(q) [N·m] of the dynamics the plant integrates at its state: the joint torque that
    holds it at rest (tdbs's plant: its model's RNEA; MuJoCo's: its bias force at rest)."""
    if plant.backend == "mujoco":
        import mujoco

        mujoco.mj_forward(plant.model, plant.data)
        return plant.data.qfrc_bias.copy()
    return plant.robot.gravity_torque(plant.q)


@pytest.mark.parametrize("engine", ENGINES)
def test_the_gravity_torque_jumps_by_m_g_times_the_lever_arm_at_the_pickup(elbow, engine):
    m, offset, t_p, dt = 2.0, np.array([0.1, 0.05, 0.0]), 0.01, 1e-3    # [kg], [m], [s], [s]
    plant = make_plant(elbow, dt, True, "python", engine, None, Payload(m, tuple(offset), t_p))
    plant.reset(0.0, Q, np.zeros(2))
    before = _gravity_torque(plant)
    plant.reset(t_p - dt, Q, np.zeros(2))
    plant.step(np.zeros(2))              # the period before t_p: without the payload
    assert plant.payload_held is False
    plant.step(np.zeros(2))              # the period that starts at t_p: with it
    assert plant.payload_held is True
    plant.reset(t_p, Q, np.zeros(2))     # at rest at Q, at the pick-up
    jump = _gravity_torque(plant) - before
    # the payload at the tip, its offset in the tip's frame (turned by q1 + q2), gravity −y
    a1, a12 = Q[0], Q[0] + Q[1]
    x_rel = L2 * np.cos(a12) + offset[0] * np.cos(a12) - offset[1] * np.sin(a12)
    x_abs = L1 * np.cos(a1) + x_rel
    assert jump == pytest.approx(m * G * np.array([x_abs, x_rel]), rel=1e-12, abs=1e-12)
    plant.reset(0.5 * t_p, Q, np.zeros(2))       # before the pick-up again: without it
    assert _gravity_torque(plant) == pytest.approx(before, rel=1e-14, abs=1e-14)


def _run(overrides=(), backend="python"):
    config = load_config("elbow", [("simulation.duration", 0.25), *overrides])
    return build(config, backend).simulate()


@pytest.fixture(scope="module")
def no_payload():
    return _run()


@pytest.mark.parametrize("engine", ENGINES)
def test_a_run_is_the_run_without_payload_until_the_pickup_and_not_after(engine, no_payload):
    pickup = [("plant.engine", engine), ("payload.mass", 2.0), ("payload.pickup_time", 0.12)]
    result = _run(pickup)
    before, after = result.t <= 0.12, result.t > 0.12 + 1e-3
    # the state of sample k comes from the periods before it: equal up to t = 0.2 s
    assert np.abs(result.q[before] - no_payload.q[before]).max() < 1e-12
    assert np.abs(result.q[after] - no_payload.q[after]).max() > 1e-6
    assert result.summary["status"] == "ok"


@pytest.mark.skipif(not HAS_MUJOCO, reason='the MuJoCo plant needs mujoco')
@pytest.mark.parametrize("drives", [[], [("plant.actuators.all.inductance", 1e-3)]],
                         ids=["paper's drives", "armature inductance (the actuated RK4)"])
def test_the_engines_agree_across_the_pickup(drives):
    pickup = [("payload.mass", 2.0), ("payload.offset", [0.05, -0.03, 0.0]),
              ("payload.pickup_time", 0.12), *drives]
    ours = _run(pickup)
    theirs = _run([("plant.engine", "mujoco"), *pickup])
    assert np.abs(ours.q - theirs.q).max() < 1e-9              # [rad]
    assert np.abs(ours.arrays["u"] - theirs.arrays["u"]).max() < 1e-6   # [V]


@pytest.mark.skipif(not HAS_MUJOCO, reason='the MuJoCo plant needs mujoco')
def test_a_payload_from_the_start_on_mujoco_is_tdbs_s_merged_payload():
    carried = [("payload.mass", 1.5), ("payload.offset", [0.0, 0.1, 0.0])]
    ours = _run(carried)                  # tdbs's plant: the payload in the robot's model
    theirs = _run([("plant.engine", "mujoco"), *carried])    # MuJoCo: a body of its own
    assert np.abs(ours.q - theirs.q).max() < 1e-9


@pytest.mark.skipif(not kernel_available(), reason="the compiled backend is not built")
@pytest.mark.parametrize("drives", [[], [("plant.actuators.all.inductance", 1e-3)]],
                         ids=["paper's drives", "armature inductance"])
def test_the_compiled_plant_picks_up_the_payload_as_the_python_one(drives):
    """The compiled RK4 takes the task frame's body with the payload at the pick-up period
    (CompiledRK4.set_body_inertia), as the Python RK4 takes its model's: the same run."""
    pickup = [("payload.mass", 2.0), ("payload.offset", [0.05, -0.03, 0.0]),
              ("payload.pickup_time", 0.12), *drives]
    ours, compiled = _run(pickup), _run(pickup, "compiled")
    assert compiled.summary["backend"] == {"controller": "compiled", "plant": "compiled",
                                           "loop": "compiled"}
    scale = np.abs(ours.arrays["u"]).max()
    np.testing.assert_allclose(compiled.q, ours.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(compiled.arrays["u"], ours.arrays["u"], rtol=0,
                               atol=1e-12 * scale)


@pytest.mark.skipif(not kernel_available(), reason="the compiled backend is not built")
def test_without_the_pickup_in_features_the_plant_runs_in_python_and_says_why(elbow,
                                                                            monkeypatch):
    from tdbs import kernel

    payload = Payload(2.0, time=0.5)
    assert make_plant(elbow, 1e-3, True, "auto", "pinocchio", None, payload).backend == \
        "compiled"
    monkeypatch.setattr(kernel, "FEATURES", {**kernel.FEATURES, "plant changes": ()})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        plant = make_plant(elbow, 1e-3, True, "auto", "pinocchio", None, payload)
    notices = [w for w in caught if issubclass(w.category, BackendNotice)]
    assert plant.backend == "python" and len(notices) == 1
    assert "payload.pickup_time" in str(notices[0].message)
    assert make_plant(elbow, 1e-3, True, "auto").backend == "compiled"     # without it
    with pytest.raises(KernelError, match="payload.pickup_time"):
        make_plant(elbow, 1e-3, True, "compiled", "pinocchio", None, payload)
    # and the loop with it: the compiled controller, the Python plant and loop
    config = load_config("elbow", [("simulation.duration", 0.05), ("payload.mass", 2.0),
                                   ("payload.pickup_time", 0.02)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BackendNotice)
        summary = build(config, "auto").simulate().summary
    assert summary["backend"]["plant"] == "python" and summary["backend"]["loop"] == "python"


def test_plant_u_max_is_the_true_amplifier_s_limit_only():
    experiment = build(load_config("elbow", [("plant.u_max", 60.0)]))
    assert np.all(experiment.plant.u_max == 60.0)                          # [V]
    assert np.all(experiment.estimated.u_max == 150.0)      # the law's model: the file's
    # the start of Simulation 1 asks for over 60 V: the amplifier clips there
    result = _run([("plant.u_max", 60.0), ("simulation.duration", 0.2)])
    assert np.abs(result.arrays["u"]).max() == pytest.approx(60.0, abs=1e-12)
    assert result.summary["saturation_fraction"] > 0
    assert np.abs(_run([("simulation.duration", 0.2)]).arrays["u"]).max() > 60.0


@pytest.mark.parametrize(("key", "value"), [("plant.u_max", -5.0), ("plant.u_max", 0.0),
                                            ("payload.pickup_time", -1.0)])
def test_a_bad_value_names_its_key(key, value):
    with pytest.raises(ConfigError) as err:
        load_config("elbow", [(key, value)])
    assert err.value.key == key


@pytest.mark.parametrize("backend", ["python", pytest.param("compiled", marks=pytest.mark.skipif(
    not kernel_available(), reason="the compiled backend is not built"))])
def test_a_copy_of_the_plant_after_the_pickup_carries_the_payload(elbow, backend):
    import copy

    plant = make_plant(elbow, 1e-3, True, backend, "pinocchio", None, Payload(2.0, time=0.002))
    plant.reset(0.0, Q, np.zeros(2))
    for k in range(5):
        plant.t = k * 1e-3
        plant.step(np.full(2, 10.0))
    twin = copy.deepcopy(plant)
    for p in (plant, twin):
        for k in range(5, 10):
            p.t = k * 1e-3
            p.step(np.full(2, 10.0))
    assert twin.payload_held and np.array_equal(twin.state, plant.state)
    assert elbow.model.inertias[2].mass == 6.0         # the caller's robot is not changed


@pytest.mark.slow    # 5 s: the UR5's MuJoCo model compiled, 240 Python RK4 steps of 6 joints
@pytest.mark.skipif(not HAS_MUJOCO, reason='the MuJoCo plant needs mujoco')
def test_the_engines_agree_on_the_ur5_s_turned_tool_frame():
    """The offset is in the task frame, which the UR5's tool0 turns against its link."""
    ur5 = load_robot("ur5")
    q0 = ur5.rest_posture + 0.3

    def free_fall(engine, payload):
        plant = make_plant(ur5, 1e-3, True, "python", engine, None, payload)
        plant.reset(0.0, q0, np.zeros(ur5.n))
        for k in range(60):
            plant.t = k * 1e-3
            plant.step(np.zeros(ur5.n))
        return plant.state.copy()

    payload = Payload(2.0, (0.05, -0.1, 0.03), 0.02)
    ours, theirs = free_fall("pinocchio", payload), free_fall("mujoco", payload)
    assert np.abs(ours - theirs).max() < 1e-12
    assert np.abs(ours - free_fall("pinocchio", None)).max() > 1e-5     # it acted
