"""Sensor realism (tdbs.sim.sensors) and the low-pass filter on the TDC's q̈ estimate, each
checked against its definition."""

import math

import numpy as np
import pytest
from conftest import CONFIGS

from tdbs import ConfigError, TDCBackstepping, build, inverse_kinematics, load_config, simulate
from tdbs.cli import main
from tdbs.config import TDCBacksteppingConfig
from tdbs.control.filters import LowPass
from tdbs.sim.sensors import Sensors

PERIOD = 1e-3


def _run(overrides, duration=0.3, config="elbow.yaml"):
    return build(load_config(CONFIGS / config, [*overrides,
                                                ("simulation.duration", duration)])).simulate()


def test_default_sensors_are_exact_and_change_nothing(elbow):
    assert Sensors(elbow, PERIOD).ideal
    plain = _run([])
    explicit = _run([("sensors", {"joint_velocity": "exact", "vision": {"noise": 0.0}})])
    assert "q_meas" not in plain.arrays
    for name, value in plain.arrays.items():
        assert np.array_equal(value, explicit.arrays[name], equal_nan=True), name


@pytest.mark.parametrize("side", ["motor", "joint"])
def test_encoder_gives_the_nearest_count(side):
    counts = 4096 if side == "motor" else 2**16
    r = _run([("sensors.encoder", {"counts_per_rev": counts, "side": side})])
    gear = 0.01 if side == "motor" else 1.0               # robots/elbow/actuators.yaml: r
    delta = 2 * math.pi * gear / counts
    ticks = r.q_meas / delta
    assert np.allclose(ticks, np.rint(ticks), rtol=0, atol=1e-6)   # on the grid
    assert np.abs(r.q_meas - r.q).max() <= delta / 2 * (1 + 1e-9)  # the nearest point of it
    assert np.abs(r.q_meas - r.q).max() > delta / 4                # and not the exact q
    assert np.array_equal(r.dq_meas, r.dq)                         # velocity still exact


def test_joint_velocity_from_encoder_differences():
    r = _run([("sensors.encoder", {"counts_per_rev": 4096}),
              ("sensors.joint_velocity", "difference")])
    assert np.array_equal(r.dq_meas[0], r.dq[0])                   # no earlier reading
    assert np.allclose(r.dq_meas[1:], np.diff(r.q_meas, axis=0) / PERIOD, rtol=1e-12,
                       atol=1e-12)


def test_a_velocity_register_rounds_to_its_unit():
    unit = 0.229 * 2 * math.pi / 60                                 # a DYNAMIXEL's 0.229 rpm
    r = _run([("sensors.velocity_resolution", unit)])
    units = r.dq_meas / unit
    assert np.allclose(units, np.rint(units), rtol=0, atol=1e-9)    # on the grid
    assert np.abs(r.dq_meas - r.dq).max() <= unit / 2 * (1 + 1e-9)  # the nearest unit
    assert np.abs(r.dq_meas - r.dq).max() > unit / 4


def test_the_task_from_the_encoders_is_their_forward_kinematics(elbow):
    r = _run([("sensors.encoder", {"counts_per_rev": 4096, "side": "joint"}),
              ("sensors.task", "encoders")])
    for k in (0, len(r.t) // 2, len(r.t) - 1):
        x, dx = elbow.measure(r.q_meas[k], r.dq_meas[k])            # the true arm's FK
        assert np.allclose(r.x_meas[k], x, rtol=0, atol=1e-12)
        assert np.allclose(r.dx_meas[k], dx, rtol=0, atol=1e-12)
    assert np.abs(r.x_meas - r.x).max() > 1e-5                      # not the exact X


def test_vision_frames_come_at_their_rate_and_late_by_the_latency():
    every, delay = 10, 20                                           # 100 Hz, 20 ms
    r = _run([("sensors.vision", {"rate": 100, "latency": 0.02})])
    for k in range(r.t.size):
        frame = max((k - delay) // every * every, 0)                # the last frame arrived
        assert np.array_equal(r.x_meas[k], r.x[frame]), k
        assert np.array_equal(r.dx_meas[k], r.dx[frame]), k
    assert np.array_equal(r.q_meas, r.q) and np.array_equal(r.dq_meas, r.dq)


def test_vision_velocity_from_frame_differences():
    r = _run([("sensors.vision", {"rate": 250, "noise": 1e-4, "velocity": "difference"})])
    frames = r.x_meas[::4]
    assert np.allclose(r.dx_meas[4::4], np.diff(frames, axis=0) / 0.004, rtol=1e-12, atol=1e-9)
    assert np.array_equal(r.dx_meas[0], r.dx[0])


def test_a_sample_is_read_once_and_a_continued_reader_goes_on_after_its_last(elbow):
    # a reading moves the noise, the frames and the differences on: reading sample k again
    # (the served plant answering a repeated HELLO did) would shift every later reading
    sensors = Sensors(elbow, PERIOD, noise=1e-4, rate=250, latency=0.004,
                      task_velocity="difference")
    q, dq, x, dx = np.array([1.6, -1.6]), np.zeros(2), np.array([0.9, 0.9]), np.zeros(2)
    sensors.reset(q, dq)
    sensors(0, q, dq, x, dx)
    saved = sensors.state()
    for k in (0, -1):
        with pytest.raises(RuntimeError, match=f"sample {k} read after sample 0"):
            sensors(k, q, dq, x, dx)
    first = [sensors(k, q, dq, x, dx)[2] for k in range(1, 9)]
    sensors.restore(saved)                          # a checkpoint taken after sample 0
    with pytest.raises(RuntimeError):
        sensors(0, q, dq, x, dx)
    np.testing.assert_array_equal([sensors(k, q, dq, x, dx)[2] for k in range(1, 9)], first)


@pytest.mark.parametrize("arm", ["elbow", "ur5"])
def test_a_block_of_frame_draws_is_the_frames_own_draws_in_their_order(arm):
    """Sensors.frame_draws (the compiled loop's random numbers) gives the numbers _frame
    draws one call at a time (position, orientation for a pose, velocity), frame after
    frame, and moves the generator on as those frames do."""
    from tdbs import load_robot

    robot = load_robot(arm)
    sensors = Sensors(robot, PERIOD, noise=1e-4, orientation_noise=1e-3, seed=11)
    sensors.reset(np.zeros(robot.n), np.zeros(robot.n))
    block = sensors.frame_draws(5)
    pose = robot.task.kind == "pose"
    widths = [3, 3, 6] if pose else [robot.m, robot.m]
    assert block.shape == (5, sum(widths)) == (5, sensors.frame_width)
    rng = np.random.default_rng(11)
    one_by_one = [np.concatenate([rng.standard_normal(w) for w in widths]) for _ in range(5)]
    assert np.array_equal(block, np.array(one_by_one))
    assert sensors.state()["rng"] == rng.bit_generator.state


def test_vision_noise_has_the_stated_deviation_and_follows_the_seed():
    sigma = 2e-4
    a = _run([("sensors.vision", {"noise": sigma, "velocity_noise": 1e-3}),
              ("sensors.seed", 5)], duration=2.0)
    noise = (a.x_meas - a.x).ravel()                                # 2 × 2001 draws
    assert abs(noise.mean()) < 4 * sigma / math.sqrt(noise.size)
    assert noise.std() == pytest.approx(sigma, rel=0.05)
    assert (a.dx_meas - a.dx).std() == pytest.approx(1e-3, rel=0.05)
    again = _run([("sensors.vision", {"noise": sigma, "velocity_noise": 1e-3}),
                  ("sensors.seed", 5)], duration=2.0)
    assert np.array_equal(a.x_meas, again.x_meas) and np.array_equal(a.u, again.u)
    other = _run([("sensors.vision", {"noise": sigma, "velocity_noise": 1e-3}),
                  ("sensors.seed", 6)], duration=2.0)
    assert not np.array_equal(a.x_meas, other.x_meas)
    # the same seed, twice the noise: the same random numbers, twice as large (first frame)
    double = _run([("sensors.vision", {"noise": 2 * sigma, "velocity_noise": 1e-3}),
                   ("sensors.seed", 5)], duration=0.0011)
    assert np.allclose(double.x_meas[0] - double.x[0], 2 * (a.x_meas[0] - a.x[0]), rtol=1e-9)


def test_orientation_noise_on_a_pose_task():
    sigma = 2e-3
    r = _run([("sensors.vision", {"orientation_noise": sigma})], duration=0.3,
             config="ur5.yaml")
    quat = r.x_meas[:, 3:]
    assert np.allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-12)
    # angle of q_meas ⊗ q̄: |n| for n ~ N(0, σ² I₃) has E|n|² = 3σ²
    dot = np.abs(np.einsum("ij,ij->i", quat, r.x[:, 3:]))
    angle = 2 * np.arccos(np.clip(dot, -1, 1))
    assert np.sqrt(np.mean(angle**2)) == pytest.approx(math.sqrt(3) * sigma, rel=0.1)
    assert np.array_equal(r.x_meas[:, :3], r.x[:, :3])


def test_sensor_settings_that_cannot_work_are_config_errors(capsys):
    with pytest.raises(ConfigError, match="whole number of control periods") as exc:
        build(load_config(CONFIGS / "elbow.yaml", [("sensors.vision.rate", 300)]))
    assert exc.value.key == "sensors"
    with pytest.raises(ConfigError, match="above the control rate"):
        build(load_config(CONFIGS / "elbow.yaml", [("sensors.vision.rate", 2000)]))
    with pytest.raises(ConfigError, match="latency must be a whole number"):
        build(load_config(CONFIGS / "elbow.yaml", [("sensors.vision.latency", 0.0015)]))
    with pytest.raises(ConfigError, match="Nyquist"):
        build(load_config(CONFIGS / "elbow.yaml",
                          [("controller.tde_filter", {"cutoff": 500})]))
    code = main(["run", str(CONFIGS / "elbow.yaml"), "--set", "sensors.encoder.counts=10"])
    assert code == 3
    assert "did you mean 'counts_per_rev'" in capsys.readouterr().err


@pytest.mark.parametrize("order", [1, 2])
def test_low_pass_filter_equals_scipy_lfilter(order):
    from scipy.signal import butter, lfilter

    x = np.random.default_rng(0).standard_normal((500, 3))
    f = LowPass(40.0, PERIOD, 3, order)
    y = np.array([f(row).copy() for row in x])
    b, a = butter(order, 40.0, fs=1 / PERIOD)
    assert np.allclose(y, lfilter(b, a, x, axis=0), rtol=0, atol=1e-12)
    f.reset()
    for _ in range(3000):                                   # DC gain 1
        out = f(np.ones(3))
    assert np.allclose(out, 1.0, atol=1e-9)


@pytest.mark.parametrize("target", ["estimate", "acceleration"])
def test_filtered_time_delay_estimate_follows_eq_8(elbow, elbow_estimated, target):
    """With q̈ₖ = (q̇ₖ − q̇ₖ₋₁)/λ from encoders and differenced velocities, ĥ is the
    Butterworth-filtered K̂ uₖ₋₁ − D̂(qₖ) q̈ₖ (``estimate``) or K̂ uₖ₋₁ − D̂(qₖ) q̈_f,k
    (``acceleration``), recomputed here from the run's log."""
    from scipy.signal import butter, lfilter

    from tdbs import paper_circle

    path = paper_circle()
    controller = TDCBackstepping.law34(elbow_estimated, tde_filter_cutoff=60.0,
                                       tde_filter_order=2, tde_filter_input=target)
    sensors = Sensors(elbow, PERIOD, counts_per_rev=4096, joint_velocity="difference")
    q0, _ = inverse_kinematics(elbow, path(0.0)[0], q_guess=[1.6, -1.6])
    r = simulate(elbow, controller, path, duration=0.2, period=PERIOD, q0=q0, sensors=sensors)
    b, a = butter(2, 60.0, fs=1 / PERIOD)
    ddq = np.vstack([np.zeros(2), np.diff(r.dq_meas, axis=0) / PERIOD])
    K = elbow_estimated.K
    D = np.array([elbow_estimated.inertia(q) for q in r.q_meas])
    tau_prev = np.vstack([np.zeros(2), K * r.u[:-1]])
    if target == "estimate":
        expected = lfilter(b, a, tau_prev - np.einsum("kij,kj->ki", D, ddq), axis=0)
    else:
        expected = tau_prev - np.einsum("kij,kj->ki", D, lfilter(b, a, ddq, axis=0))
    assert np.allclose(r.h_hat, expected, rtol=1e-9, atol=1e-9)
    assert np.abs(r.h_hat).max() > 1.0                      # a real estimate, not zeros


def test_the_filter_option_reaches_the_controller():
    config = load_config(CONFIGS / "elbow.yaml",
                         [("controller.tde_filter", {"cutoff": 50, "order": 2})])
    assert isinstance(config.controller, TDCBacksteppingConfig)
    controller = build(config).controller
    p = controller.params
    assert (p.tde_filter_cutoff, p.tde_filter_order, p.tde_filter_input) == (50, 2, "estimate")
    assert build(load_config(CONFIGS / "elbow.yaml")).controller.tde_filter_cutoff is None
    with pytest.raises(ConfigError, match="Input should be 'estimate' or 'acceleration'"):
        load_config(CONFIGS / "elbow.yaml",
                    [("controller.tde_filter", {"cutoff": 50, "input": "velocity"})])


# about 7 s (the docs' sensor study, every case); the sensor models' own tests run by default
@pytest.mark.slow
def test_the_sensor_study_of_the_docs_runs():
    """docs/examples/sensor_study.py (docs/sensors.md's table), on 50 ms runs."""
    import subprocess
    import sys

    from conftest import REPO

    out = subprocess.run([sys.executable, str(REPO / "docs" / "examples" / "sensor_study.py"),
                          "--duration", "0.05", "--jobs", "2"], capture_output=True,
                         text=True, check=True, cwd=REPO).stdout
    rows = [line for line in out.splitlines() if line.startswith("| ") and "law (3" in line]
    from importlib.util import module_from_spec, spec_from_file_location

    spec = spec_from_file_location("sensor_study", REPO / "docs/examples/sensor_study.py")
    study = module_from_spec(spec)
    spec.loader.exec_module(study)
    assert len(rows) == 2 * len(study.CASES)
    # every run went to its end; a 50 ms run is all transient and is judged over its whole
    # length (docs/configuration.md, simulation.transient), so a start-up error above the
    # 5 mm default tolerance is off_track
    assert all("| ok |" in row or "| off_track |" in row for row in rows)
    assert sum("| ok |" in row for row in rows) > len(rows) // 2
    docs = (REPO / "docs" / "sensors.md").read_text()
    for label in study.CASES:                     # the docs' table has every case
        assert f"| {label} | law (34) |" in docs and f"| {label} | law (36) |" in docs


def test_the_shipped_sensor_config_runs(tmp_path):
    code = main(["run", str(CONFIGS / "elbow_sensors.yaml"), "--out", str(tmp_path / "run"),
                 "--no-plots", "--set", "simulation.duration=0.3"])
    assert code == 0
    from tdbs import Result

    r = Result.load(tmp_path / "run")
    assert {"q_meas", "dq_meas", "x_meas", "dx_meas"} <= set(r.arrays)
    assert r.summary["config"]["controller"]["tde_filter"]["cutoff"] == 100.0
    # the start-up transient of docs/sensors.md's last row: 1.8 mm at most
    assert r.summary["status"] == "ok" and r.summary["max_error_m"] < 2.5e-3
