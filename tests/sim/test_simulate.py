"""Closed loops on the elbow against the paper's Simulations 1–2 and Figure 8.

Figures measured with tdbs 0.1 (elbow-up start, q2 < 0, see configs/elbow.yaml) are given in
the comments; the bounds are the paper's claims with the margins stated, not tuned values.
docs/reproduction.md discusses every difference from the paper.
"""

import json

import numpy as np
import pytest
from conftest import CONFIGS

from tdbs import build, load_config


def run(config, **overrides):
    sets = [(k.replace("__", "."), v) for k, v in overrides.items()]
    experiment = build(load_config(CONFIGS / config, sets))
    return experiment.simulate()


@pytest.fixture(scope="module")
def law34_rho():
    return {rho: run("elbow.yaml", controller__rho=rho, simulation__voltage_limit=False)
            for rho in (5.0, 10.0, 20.0)}


@pytest.fixture(scope="module")
def law36_rho():
    return {rho: run("elbow_transpose.yaml", controller__rho=rho,
                     simulation__voltage_limit=False) for rho in (5.0, 25.0)}


def test_law34_error_is_of_the_order_of_the_paper(law34_rho):
    s = law34_rho[5.0].summary
    assert s["status"] == "ok" and s["steps"] == 10001
    # paper (Fig. 4): max 1.6 mm. tdbs: 2.00 mm, all of it in the start-up transient (the arm
    # starts at rest while Ẋ_d(0) = 0.15 m/s); within a factor 2 of the paper:
    assert 0.8e-3 < s["max_error_m"] < 3.2e-3
    # after the first second: 0.085 mm, well below the paper's figure
    assert s["max_error_after_transient_m"] < 0.2e-3


def test_law34_error_falls_as_rho_rises(law34_rho):
    # Fig. 5: ρ = 5, 10, 20 → tdbs max 2.00, 1.15, 0.62 mm
    errors = [law34_rho[rho].summary["max_error_m"] for rho in (5.0, 10.0, 20.0)]
    assert errors[0] > errors[1] > errors[2]
    late = [law34_rho[rho].summary["max_error_after_transient_m"] for rho in (5.0, 10.0, 20.0)]
    assert late[0] > late[1] > late[2]


def test_law34_inputs_stay_under_150_volts(law34_rho):
    # Fig. 3 (elbow-up start): peak |u| 92.8 V and 60.0 V, no saturation even unlimited
    s = law34_rho[5.0].summary
    assert max(s["max_abs_u_V"]) < 150.0 and s["saturation_fraction"] == 0.0


def test_law36_error_is_of_the_order_of_the_paper_and_falls_with_rho(law36_rho):
    s5, s25 = law36_rho[5.0].summary, law36_rho[25.0].summary
    # paper (Fig. 6): max 2 mm. tdbs: 4.17 mm (2.93 mm after 1 s), larger because Ĵᵀ is not an
    # inverse: the loop gain J Ĵᵀ differs from I (docs/reproduction.md)
    assert 1.0e-3 < s5["max_error_m"] < 5.0e-3
    # Fig. 7: ρ = 25 lowers it (tdbs 1.72 mm)
    assert s25["max_error_m"] < 0.6 * s5["max_error_m"]


def test_law36_passes_the_singular_point():
    result = run("elbow_singular.yaml")
    s = result.summary
    # the full lap, through (0, 0) at t = 5 s; tdbs: max 13.7 mm (at start-up), 3.9 mm after 1 s
    assert s["status"] == "ok" and s["duration_s"] == pytest.approx(10.0)
    assert s["max_error_m"] < 20e-3 and s["max_error_after_transient_m"] < 6e-3
    near = np.abs(result.t - 5.0) < 0.5
    assert np.max(result.error_norm[near]) < 6e-3
    # the desired path really passes the singularity: det Ĵ ∝ sin q2 there
    assert np.min(np.abs(np.sin(result.q[:, 1]))) < 0.05


def test_inverse_law_stops_at_the_singular_point_and_keeps_its_results():
    result = run("elbow_singular.yaml", controller__jacobian="inverse",
                 controller__velocity="measured")
    s = result.summary
    assert s["status"] == "singular" and "singular" in s["message"]
    # tdbs: stops at t = 4.995 s, 5 ms before X_d reaches (0, 0)
    assert 4.5 < result.t[-1] < 5.0
    assert result.t.size == s["steps"] and np.all(np.isfinite(result.u))


def test_ok_promises_tracking_within_the_tolerance(tmp_path, capsys):
    """Issue #13: a run that reaches its end but does not track is `off_track` (exit 15),
    with a warning when it spent long at the voltage limit; `ok` means within
    simulation.tolerance (default 10 % of the path's extent: 14.1 mm on the paper's circle)."""
    from tdbs.cli import main

    q2_positive = ["--set", "simulation.initial.q_guess=[0.0,1.6]", "--set",
                   "simulation.duration=3.0", "--no-plots"]
    out = tmp_path / "branch"
    assert main(["run", str(CONFIGS / "elbow.yaml"), "--out", str(out), *q2_positive]) == 15
    text = capsys.readouterr().out
    assert "status off_track" in text and "exceeds the tolerance 14.1 mm" in text
    assert "% of the periods at the voltage limit" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "off_track" and summary["tolerance_m"] == pytest.approx(
        0.1 * 0.1 * np.sqrt(2), rel=1e-3)
    # the same run with a tolerance that admits its 20.5 mm is ok
    assert main(["run", str(CONFIGS / "elbow.yaml"), "--out", str(tmp_path / "wide"),
                 *q2_positive, "--set", "simulation.tolerance=0.05"]) == 0


def test_the_api_judges_a_start_off_the_path_too(elbow, elbow_estimated):
    """simulate() from 6 cm off the path with a slow law: not 'ok' without a word."""
    from tdbs import TDCBackstepping, paper_circle, simulate
    from tdbs.model.ik import inverse_kinematics

    path = paper_circle()
    q0, _ = inverse_kinematics(elbow, path(0.0)[0] + np.array([0.06, 0.0]), [1.6, -1.6])
    slow = TDCBackstepping.law34(elbow_estimated, mu=0.2, rho=0.0)
    result = simulate(elbow, slow, path, duration=2.0, q0=q0)
    assert result.summary["status"] == "off_track"
    assert result.summary["max_error_after_transient_m"] > result.summary["tolerance_m"]
