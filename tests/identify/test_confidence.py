"""tdbs check over what was identified: ρ(I − M) over the identified parameters' confidence
set (tdbs/identify/confidence.py), against the plain check with a known arm as the plant; and
Simulation 1 with the identified estimate in place of the paper's 0.9 one."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
from identify_helpers import excitation_run, nominal_folder

import tdbs
from tdbs.check import check, check_config
from tdbs.cli import main
from tdbs.config import load_config
from tdbs.experiment import build
from tdbs.identify import identify
from tdbs.identify.regressor import layout, nominal_parameters

ELBOW_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "elbow.yaml"


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    """An elbow identified from a 12 s excitation, and Simulation 1's config with it as the
    estimate."""
    folder = tmp_path_factory.mktemp("elbow_id")
    nominal = nominal_folder("elbow", folder / "nominal")
    result = identify([excitation_run("elbow", folder, 12.0, candidates=8)], nominal)
    result.write(folder / "elbow_id")
    text = ELBOW_CONFIG.read_text().replace(
        "robot: ../robots/elbow", f"robot: {ELBOW_CONFIG.parents[1] / 'robots' / 'elbow'}\n"
        "estimate: elbow_id")
    (folder / "sim1.yaml").write_text(text)
    return folder


def _finding(report, name):
    return next(f for f in report.findings if f.name == name)


def test_check_states_the_bound_with_its_confidence(identified, capsys):
    report = check_config(identified / "sim1.yaml")
    f = _finding(report, "time-delay (identified)")
    assert re.search(r"ρ\(I − M\) ≤ [0-9.e-]+ with 95 % confidence \(200 samples of the "
                     r"identified parameters", f.text)
    assert 0.0 < f.value < 1.0 and f.status == "ok"
    # the arm simulated is the truth, one point of the set: its ρ is below the 95 % bound
    assert _finding(report, "time-delay estimate").value < f.value
    assert main(["check", str(identified / "sim1.yaml")]) == 0
    assert "with 95 % confidence" in capsys.readouterr().out


def _edited(folder, tmp, edit) -> Path:
    """A copy of the identified folder (and the config) with identification.json edited."""
    import shutil

    shutil.copytree(folder / "elbow_id", tmp / "elbow_id")
    shutil.copy(folder / "sim1.yaml", tmp / "sim1.yaml")
    path = tmp / "elbow_id" / "identification.json"
    report = json.loads(path.read_text())
    edit(report)
    path.write_text(json.dumps(report))
    return tmp / "sim1.yaml"


def test_a_set_that_is_the_truth_gives_the_plain_check_against_the_truth(identified,
                                                                          tmp_path):
    # every sample the true elbow (no spread, its parameters as the values): the bound is
    # ρ of the plain check, whose plant is the true elbow (D by Pinocchio's CRBA)
    true = tdbs.load_robot("elbow")
    lay = layout(true, ratios=False)
    phi = nominal_parameters(true, lay) * true.K[0]

    def edit(report):
        for name, v in zip(lay.names, phi, strict=True):
            report["parameters"][name]["value"] = float(v)
        report["covariance"] = np.zeros((lay.size, lay.size)).tolist()

    report = check_config(_edited(identified, tmp_path, edit), samples=99)   # 100 points: all
    plain = _finding(report, "time-delay estimate").value
    assert _finding(report, "time-delay (identified)").value == pytest.approx(plain, rel=1e-9)


def test_a_wider_set_gives_a_larger_bound(identified, tmp_path):
    def edit(report):
        report["covariance"] = (100.0 * np.array(report["covariance"])).tolist()

    narrow = _finding(check_config(identified / "sim1.yaml"), "time-delay (identified)")
    wide = _finding(check_config(_edited(identified, tmp_path, edit)),
                    "time-delay (identified)")
    assert wide.value > 3 * narrow.value


def test_no_identification_file_no_confidence_line(identified, tmp_path):
    import shutil

    shutil.copytree(identified / "elbow_id", tmp_path / "elbow_id")
    (tmp_path / "elbow_id" / "identification.json").unlink()
    shutil.copy(identified / "sim1.yaml", tmp_path / "sim1.yaml")
    report = check(build(load_config(tmp_path / "sim1.yaml")))
    assert "time-delay (identified)" not in [f.name for f in report.findings]


def test_a_broken_identification_file_is_named(identified, tmp_path):
    from tdbs.errors import IdentificationError

    config = _edited(identified, tmp_path, lambda report: report.pop("covariance"))
    with pytest.raises(IdentificationError, match="has no 'covariance'") as info:
        check_config(config)
    assert "identification.json" in str(info.value)


@pytest.mark.slow
def test_simulation_1_with_the_identified_estimate(identified):
    from tdbs.experiment import run_experiment

    paper = run_experiment(load_config(ELBOW_CONFIG), identified / "paper")
    ours = run_experiment(load_config(identified / "sim1.yaml"), identified / "ours")
    assert ours.summary["status"] == "ok"
    # within the paper's figure (< 0.1 mm after the transient) like the 0.9 estimate
    assert ours.summary["max_error_after_transient_m"] < 1e-4
    assert paper.summary["status"] == "ok"
