"""The scale K₁ from a run with a known payload on the last link (tdbs/identify/payload.py):
the payload's torque against Pinocchio's RNEA of the arm carrying it, and the elbow's K₁,
inertias and friction in physical units from a nominal whose K is 20 % off."""

import json
import re

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from identify_helpers import excitation_run, kinv_d_error, nominal_folder

import tdbs
from tdbs.cli import main
from tdbs.errors import IdentificationError
from tdbs.identify import identify
from tdbs.identify.payload import Payload
from tdbs.identify.regressor import layout

#: the payload of the runs below: a point mass at the elbow's tip (its task frame's origin)
MASS = 2.0


def _tip_in_link(robot, offset=(0.0, 0.0, 0.0)):
    """A point given in the task frame, in the last link's frame [m]."""
    model = robot.model
    link = model.frames[model.getFrameId(layout(robot).links[-1])].placement
    task = model.frames[robot.frame_id].placement
    return (link.inverse() * task).act(np.asarray(offset, dtype=float))


@settings(max_examples=25, deadline=None)
@given(name=st.sampled_from(["elbow", "panda"]), mass=st.floats(0.01, 5.0),
       offset=st.lists(st.floats(-0.2, 0.2), min_size=3, max_size=3),
       moments=st.lists(st.floats(0.0, 0.05), min_size=2, max_size=2),
       seed=st.integers(0, 2**31))
def test_the_payload_torque_is_what_the_arm_carrying_it_needs_more(name, mass, offset,
                                                                   moments, seed):
    # Robot.with_payload puts a point mass in the task frame; RNEA of both arms (the
    # rotational inertia added by hand) differs by τ_p
    robot = tdbs.load_robot(name)
    inertia = (moments[0], moments[1], moments[0] + moments[1])   # a flat disc: a body
    load = Payload(mass, _tip_in_link(robot, offset), inertia)
    arm = robot.with_payload(mass, offset).model.copy()
    frame = robot.model.frames[robot.model.getFrameId(layout(robot).links[-1])]
    arm.inertias[robot.n] += frame.placement.act(pin.Inertia(0.0, load.com,
                                                             np.diag(inertia)))
    rng = np.random.default_rng(seed)
    np.random.seed(seed % 2**32)
    q = pin.randomConfiguration(robot.model)
    dq, ddq = rng.normal(size=robot.n), rng.normal(size=robot.n)
    tau = load.torque(robot.model, layout(robot).links[-1], q, dq, ddq)[0]
    expected = pin.rnea(arm, arm.createData(), q, dq, ddq) - pin.rnea(
        robot.model, robot.data, q, dq, ddq)
    assert np.allclose(tau, expected, atol=1e-9 * max(1.0, np.abs(expected).max()))


@pytest.mark.parametrize("fields, what", [
    ({"mass": 0.0}, "mass must be > 0"), ({"mass": float("nan")}, "mass must be > 0"),
    ({"mass": None}, "mass is not given"),
    ({"mass": 1.0, "com": (0.0, 1.0)}, "centre of mass"),
    ({"mass": 1.0, "inertia": (1.0, 1.0, 3.0)}, "not a body's"),
    ({"mass": 1.0, "inertia": (-0.1, 1.0, 1.0)}, "not a body's"),
    ({"mass": 1.0, "inertia": (1.0, 2.0)}, "3 .* or 6")])
def test_a_payload_that_is_no_body_is_refused(fields, what):
    with pytest.raises(IdentificationError, match=what):
        Payload(**fields)


def _physical_d_error(true, identified, count=100, seed=0) -> float:
    """The largest relative Frobenius error of D̂(q) against D(q) (physical, armature in)."""
    np.random.seed(seed)
    worst = 0.0
    for _ in range(count):
        q = pin.randomConfiguration(true.model)
        D = true.inertia(q)
        worst = max(worst, float(np.linalg.norm(identified.inertia(q) - D) / np.linalg.norm(D)))
    return worst


@pytest.fixture(scope="module")
def elbow_runs(tmp_path_factory):
    """The elbow's nominal with K 20 % high, a 12 s excitation, and the same with the
    payload."""
    folder = tmp_path_factory.mktemp("elbow_payload")
    nominal = nominal_folder("elbow", folder / "nominal", K_factor=1.2)
    free = excitation_run("elbow", folder, 12.0, candidates=8)
    loaded = excitation_run("elbow", folder, 12.0, candidates=8, name="payload",
                            extra=[f"payload.mass={MASS}"])
    return folder, nominal, free, loaded


def _check_physical(robot, true):
    assert np.allclose(robot.K, true.K, rtol=0.02)
    assert _physical_d_error(true, robot) < 0.03
    assert np.allclose(robot.drives.damping, true.drives.damping, rtol=0.10)
    assert np.allclose(robot.drives.Fs, true.drives.Fs, rtol=0.10)


def test_the_elbow_in_physical_units_from_a_payload_run(elbow_runs, tmp_path, capsys):
    folder, nominal, free, loaded = elbow_runs
    true = tdbs.load_robot("elbow")
    com = _tip_in_link(true)
    code = main(["identify", str(free), "--robot", str(nominal), "--out", str(tmp_path / "id"),
                 "--payload", str(loaded), "--payload-mass", str(MASS), "--payload-com",
                 *map(str, com)])
    out = capsys.readouterr().out
    assert code == 0
    line = re.search(r"scale from the payload run: K1 = (\S+) ± (\S+) N·m/V", out)
    assert line and float(line[1]) == pytest.approx(true.K[0], rel=0.02)
    report = json.loads((tmp_path / "id" / "identification.json").read_text())
    scale = report["scale"]
    assert scale["how"] == "payload" and scale["payload"]["logs"] == [str(loaded)]
    assert scale["K1_N_m_per_V"] == pytest.approx(true.K[0], rel=0.02)
    assert 0 < scale["K1_std_N_m_per_V"] < 0.05 * scale["K1_N_m_per_V"]
    assert scale["K1_nominal_N_m_per_V"] == pytest.approx(1.2 * true.K[0])
    _check_physical(tdbs.load_robot(tmp_path / "id"), true)
    # K_2/K_1 identified too, from a nominal whose K_1 alone is 20 % off
    nominal_k1 = nominal_folder("elbow", tmp_path / "nominal_k1", K_factor=[1.2, 1.0])
    with_ratios = identify([free], nominal_k1, ratios=True, payload_logs=[loaded],
                           payload={"mass": MASS, "com": com})
    _check_physical(with_ratios.robot, true)
    # the held-out data of both runs, the payload run's predicted with the payload on
    assert np.all(with_ratios.nrmse_voltage < 0.05)
    assert np.all(with_ratios.nrmse_acceleration < 0.05)


def test_without_a_payload_the_datasheet_fixes_the_scale(elbow_runs):
    _, nominal, free, _ = elbow_runs
    true = tdbs.load_robot("elbow")
    result = identify([free], nominal)
    assert result.scale == "datasheet" and result.K1_std is None
    assert result.K1 == pytest.approx(1.2 * true.K[0])       # the nominal's, as it is
    assert "from the datasheet" in result.scale_text()
    assert kinv_d_error(true, result.robot) < 0.03          # K̂⁻¹D̂ needs no scale
    assert _physical_d_error(true, result.robot) > 0.15     # but D̂ carries the datasheet's


def test_a_payload_too_small_to_see_is_refused(elbow_runs, tmp_path, capsys):
    folder, nominal, free, _ = elbow_runs
    speck = excitation_run("elbow", folder, 12.0, candidates=8, name="speck",
                           extra=["payload.mass=0.001"])
    com = _tip_in_link(tdbs.load_robot("elbow"))
    code = main(["identify", str(free), "--robot", str(nominal), "--out", str(tmp_path / "id"),
                 "--payload", str(speck), "--payload-mass", "0.001", "--payload-com",
                 *map(str, com)])
    err = capsys.readouterr().err
    assert code == 21
    assert str(speck) in err and "lost in the noise" in err and "K1 only to ±" in err
    assert not (tmp_path / "id").exists()


def test_a_payload_run_needs_its_payload_and_the_runs_without_it(elbow_runs):
    _, nominal, free, loaded = elbow_runs
    with pytest.raises(IdentificationError, match="needs the payload"):
        identify([free], nominal, payload_logs=[loaded])
    with pytest.raises(IdentificationError, match="needs a payload run"):
        identify([free], nominal, scale="payload")
    # the payload run alone: its torque cannot be told from the last body's parameters
    with pytest.raises(IdentificationError, match="not told apart") as caught:
        identify([], nominal, payload_logs=[loaded], payload=Payload(MASS, (1, 0, 0)))
    assert str(loaded) in str(caught.value)


@pytest.mark.slow
def test_the_panda_in_physical_units_from_a_payload_run(tmp_path):
    # 1.5 kg at the tool centre point, 20 s with and without it; the nominal's K 20 % high
    true = tdbs.load_robot("panda")
    nominal = nominal_folder("panda", tmp_path / "nominal", K_factor=1.2)
    free = excitation_run("panda", tmp_path, 20.0)
    loaded = excitation_run("panda", tmp_path, 20.0, name="payload",
                            extra=["payload.mass=1.5"])
    result = identify([free], nominal, payload=Payload(1.5, _tip_in_link(true)),
                      payload_logs=[loaded])
    assert result.K1 == pytest.approx(true.K[0], rel=0.02)
    assert 0 < result.K1_std < 0.05 * result.K1
    _check_physical(result.robot, true)
    assert np.all(result.nrmse_voltage < 0.05) and np.all(result.nrmse_acceleration < 0.05)
