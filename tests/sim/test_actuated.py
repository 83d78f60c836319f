"""Issue 31's actuator models in tdbs's own plant (tdbs/sim/actuated.py, tdbs/sim/plant.py),
against closed forms: the armature current's step, a flexible joint's frequency, the width of
backlash, the delay, the PWM levels, the current limit, and Simulation 1 unchanged."""

import math
import warnings

import numpy as np
import pytest
from actuator_helpers import elbow_with, one_link
from conftest import CONFIGS

from tdbs import build, load_config
from tdbs.errors import BackendNotice
from tdbs.sim.plant import Plant


def _quiet_plant(robot, dt=1e-3, **keywords):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BackendNotice)
        return Plant(robot, dt, **keywords)


def _run(config, duration, backend="auto"):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BackendNotice)
        return build(load_config(config, [("simulation.duration", duration)]),
                     backend).simulate()


@pytest.mark.parametrize("backend", ["python", "auto"])
def test_keys_off_leave_simulation_1_bit_for_bit(tmp_path, backend):
    # every new key at its 'off' value: the same arrays to the last bit as the shipped config
    # (checked against main's code too when the models were added: the 10 s result.npz
    # arrays hash the same on both backends)
    off = elbow_with(tmp_path, inductance=0.0, delay=0, efficiency=1.0, backlash=0.0,
                     spring_damping=0.0)
    a, b = _run(CONFIGS / "elbow.yaml", 0.1, backend), _run(off, 0.1, backend)
    assert a.summary["backend"] == b.summary["backend"]
    assert sorted(a.arrays) == sorted(b.arrays)
    for name in a.arrays:
        assert np.array_equal(a.arrays[name], b.arrays[name]), name


@pytest.mark.parametrize("tau_e", [2e-3, 1e-5])
def test_current_step_of_a_blocked_rotor_is_the_closed_form(tmp_path, tau_e):
    # K_b = 0: L di/dt = u − R i whatever the rotor does, the blocked rotor's equation;
    # i(t) = (u/R)(1 − e^(−tR/L)) from i(0) = 0, also for L/R 100× shorter than the step
    R, u = 2.0, 10.0
    robot = one_link(tmp_path, R=R, Kb=0.0, inductance=tau_e * R)
    plant = _quiet_plant(robot)
    plant.reset(0.0, [0.0], [0.0])
    assert plant.current[0] == 0.0
    worst = 0.0
    for k in range(1, 21):
        plant.step(np.array([u]))
        t = k * 1e-3
        worst = max(worst, abs(plant.current[0] - u / R * -math.expm1(-t / tau_e)))
    assert worst < 1e-9


def test_flexible_joint_oscillates_at_the_two_mass_frequency(tmp_path):
    # rotor J_r = Jm/r² = 1 kg·m², link J_l = 0.5 kg·m², k = 1000 N·m/rad, no damping
    # (K_b = B_m = 0): ω = √(k (J_r + J_l)/(J_r J_l)) = 54.77 rad/s, read from the spectrum
    # of the deflection θ − q (a Hann window, the peak refined on a fine frequency grid)
    k, Jr, Jl = 1000.0, 1.0, 0.5
    robot = one_link(tmp_path, Izz=Jl, Kb=0.0, Bm=0.0, stiffness=k)
    N, dt = 1000, 2e-3                   # ω h = 0.11: one RK4 step a period
    plant = _quiet_plant(robot, dt)
    plant.reset(0.0, [0.0], [0.0])
    plant.restore_logged({"rotor_q": [0.01], "rotor_dq": [0.0]})
    deflection = np.empty(N)
    for i in range(N):
        deflection[i] = plant.rotor_q[0] - plant.q[0]
        plant.step(np.zeros(1))
    t = np.arange(N) * dt
    w = deflection * np.hanning(N)
    omega = np.linspace(50.0, 60.0, 2001)
    power = np.abs(np.exp(-1j * np.outer(omega, t)) @ w)
    measured = omega[np.argmax(power)]
    expected = math.sqrt(k * (Jr + Jl) / (Jr * Jl))
    assert abs(measured / expected - 1) < 1e-3, measured / expected - 1
    # the two masses swap momentum about a still centre: J_r θ̇ + J_l q̇ = 0 throughout
    assert abs(Jr * plant.rotor_dq[0] + Jl * plant.dq[0]) < 1e-9


def test_backlash_gives_a_hysteresis_of_its_width(tmp_path):
    # a slow sinusoidal voltage turns the rotor back and forth; the link (viscous friction,
    # and a damped contact, ζ ≈ 0.5, so that it does not rattle in the gap) follows once the
    # rotor has crossed the dead zone: at the same link angle, θ on the way up minus θ on the
    # way down is b (plus the spring's deflection under the friction, 2 F_d q̇ / k ≈ 4e-5 rad)
    b = 0.01
    robot = one_link(tmp_path, Izz=0.1, stiffness=1e4, backlash=b, Fd=0.5,
                     spring_damping=30.0)
    plant = _quiet_plant(robot)
    plant.reset(0.0, [0.0], [0.0])
    N = 2000
    theta, q, dq = np.empty(N), np.empty(N), np.empty(N)
    for i in range(N):
        theta[i], q[i], dq[i] = plant.rotor_q[0], plant.q[0], plant.dq[0]
        plant.step(np.array([40.0 * math.sin(2 * math.pi * 1.0 * i * 1e-3)]))
    late = np.arange(N) >= 1000                        # the second cycle
    up, down = late & (dq > 1e-3), late & (dq < -1e-3)
    level = 0.5 * (q[late].max() + q[late].min())
    near = 0.05 * (q[late].max() - q[late].min())
    width = (theta[up & (abs(q - level) < near)].mean()
             - theta[down & (abs(q - level) < near)].mean())
    assert width == pytest.approx(b, rel=0.01)


def test_delay_applies_the_command_of_d_periods_ago(tmp_path):
    # delay d = 2: the plant fed u_0, u_1, ... moves as a plant without delay fed 0, 0, u_0, ...
    late = _quiet_plant(one_link(tmp_path / "a", delay=2))
    now = _quiet_plant(one_link(tmp_path / "b"))
    assert late.amplifier_features == ("delay",)
    commands = [np.array([10.0 * math.sin(0.3 * k)]) for k in range(12)]
    for p in (late, now):
        p.reset(0.0, [0.0], [0.0])
    for k, u in enumerate(commands):
        late.step(u)
        now.step(commands[k - 2] if k >= 2 else np.zeros(1))
        assert np.array_equal(late.state, now.state)


def test_pwm_quantises_to_its_levels_within_the_limit(tmp_path):
    plant = _quiet_plant(one_link(tmp_path, pwm_bits=8))
    step = 2 * 150.0 / 2**8
    u = plant.apply(np.array([12.3456]))
    assert u[0] == pytest.approx(step * round(12.3456 / step), abs=1e-12)
    assert plant.apply(np.array([1e4]))[0] == 150.0
    assert plant.apply(np.array([0.1 * step]))[0] == 0.0


def test_current_limit_holds_the_current(tmp_path):
    # 150 V into 1 Ω would drive 150 A; the driver holds |i| ≤ 3 A, with and without L
    for name, L in (("a", 0.0), ("b", 1e-3)):
        plant = _quiet_plant(one_link(tmp_path / name, current_limit=3.0, inductance=L))
        plant.reset(0.0, [0.0], [0.0])
        currents = []
        for _ in range(50):
            plant.step(np.array([150.0]))
            currents.append(plant.current[0])
        assert max(abs(c) for c in currents) <= 3.0
        assert currents[-1] == pytest.approx(3.0)
        # the link torque is then K_m i_max / r = 3 N·m against J = 1 + 1e-? kg·m²


def test_continuing_a_run_carries_the_actuator_states_bit_for_bit(tmp_path):
    config = elbow_with(tmp_path, inductance=1e-3, stiffness=1e5, spring_damping=100.0,
                        delay=1)
    whole = _run(config, 0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", BackendNotice)
        experiment = build(load_config(config, [("simulation.duration", 0.2)]))
        calls = iter(range(10**6))
        first = experiment.simulate(stop=lambda: next(calls) >= 30)   # per period or per 1 %
        assert first.summary["status"] == "interrupted"
        assert set(first.checkpoint["plant"]) == {"current", "rotor_q", "rotor_dq",
                                                  "u_pending"}
        rest = build(load_config(config, [("simulation.duration", 0.2)])).simulate(
            start=first.checkpoint)
    for name in ("q", "dq", "u", "current", "rotor_q", "rotor_dq", "u_pending"):
        joined = np.concatenate([first.arrays[name], rest.arrays[name]])
        assert np.array_equal(joined, whole.arrays[name]), name


def test_a_copy_of_the_plant_carries_its_actuator_states(tmp_path):
    import pickle

    plant = _quiet_plant(one_link(tmp_path, inductance=1e-3, stiffness=1e3, delay=1))
    plant.reset(0.0, [0.1], [0.0])
    for k in range(5):
        plant.step(np.array([float(k)]))
    copy = pickle.loads(pickle.dumps(plant))
    for p in (plant, copy):
        p.step(np.array([3.0]))
    for name in ("state", "current", "rotor_q", "rotor_dq", "u_pending"):
        assert np.array_equal(getattr(plant, name), getattr(copy, name)), name


def test_a_motor_side_encoder_reads_the_rotor(tmp_path):
    from tdbs.sim.sensors import Sensors

    robot = one_link(tmp_path, stiffness=1e3)
    plant = _quiet_plant(robot)
    plant.reset(0.0, [0.0], [0.0])
    plant.restore_logged({"rotor_q": [0.02], "rotor_dq": [0.0]})
    for side, expected in (("motor", plant.rotor_q), ("joint", plant.q)):
        sensors = Sensors(robot, 1e-3, counts_per_rev=2**20, encoder_side=side)
        sensors.attach(plant)
        sensors.reset(plant.q, plant.dq)
        q, *_ = sensors(1, plant.q, plant.dq, np.zeros(2), np.zeros(2))
        assert q[0] == pytest.approx(expected[0], abs=1e-5)


@pytest.mark.slow
def test_vanishing_inductance_gives_simulation_1(tmp_path):
    # L → 0 (L/R = 0.1 µs, 10⁴ times shorter than the step): the paper's inductance-free
    # drive, Simulation 1's 2.004 mm and 0.085 mm (configs/elbow.yaml) to the printed digit
    s = _run(elbow_with(tmp_path, inductance=1e-7), 10.0).summary
    assert s["status"] == "ok"
    assert round(s["max_error_m"] * 1e3, 3) == 2.004
    assert round(s["max_error_after_transient_m"] * 1e3, 3) == 0.085


@pytest.mark.slow
def test_a_stiff_gear_gives_simulation_1(tmp_path):
    # k → ∞ (10⁸ N·m/rad, damped ζ ≈ 0.1: 70 RK4 sub-steps a period): Simulation 1's whole
    # 10 s gives the rigid gear's 2.004 / 0.085 mm (configs/elbow.yaml) to the printed digit.
    # 2.3 s on the compiled loop; in Python about 5 min idle, 13 min on the loaded machine
    s = _run(elbow_with(tmp_path, stiffness=1e8, spring_damping=1400.0), 10.0).summary
    assert s["status"] == "ok"
    assert round(s["max_error_m"] * 1e3, 3) == 2.004
    assert round(s["max_error_after_transient_m"] * 1e3, 3) == 0.085


def test_a_rigid_joints_rotor_is_its_link(tmp_path):
    # joint 2 compliant, joint 1 rigid: the logs give joint 1's rotor as its link's q and q̇
    result = _run(elbow_with(tmp_path, joints={"joint2": {"stiffness": 1e5}}), 0.05)
    a = result.arrays
    np.testing.assert_array_equal(a["rotor_q"][:, 0], a["q"][:, 0])
    np.testing.assert_array_equal(a["rotor_dq"][:, 0], a["dq"][:, 0])
    assert not np.array_equal(a["rotor_q"][:, 1], a["q"][:, 1])
