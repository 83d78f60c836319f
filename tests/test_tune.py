"""`tdbs tune` (tdbs/tune.py, issue #15): seeded, so the same seed gives the same trials and
gains; resumable, a second run reading the trials back; the best trial keeps the constraints
and beats the config's own gains on the objective; its outputs are ready to use."""

import csv

import pytest
import yaml
from conftest import CONFIGS

from tdbs import load_config
from tdbs.cli import main
from tdbs.errors import ConfigError
from tdbs.tune import tune

SHORT = [("simulation.duration", 1.5)]   # [s]: past the 1-s transient the objective skips


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    out = tmp_path_factory.mktemp("tune") / "a"
    return out, tune(CONFIGS / "elbow.yaml", out, trials=30, seed=3, fixed=SHORT, jobs=2)


def test_the_best_trial_keeps_the_constraints_and_beats_the_configs_gains(tuned):
    _, report = tuned
    best, base = report["best_row"], report["baseline"]
    assert (base["mu"], base["sigma"], base["rho"]) == (10.0, 0.1, 5.0)
    assert best["feasible"] and best["saturation_fraction"] == 0.0
    assert best["max_error_after_transient_m"] < base["max_error_after_transient_m"]
    assert len(report["trials"]) == 31           # the config's gains, then 2 × 15
    # what the trials cost: their generations' wall time and their closed loops' in them
    timing = report["timing"]
    assert timing["runs"] == 31 and timing["resumed"] == 0 and timing["workers"] == 2
    assert timing["loops_s"] > 0 and timing["trials_s"] > 0 and timing["wall_s"] > 0


def test_the_same_seed_gives_the_same_trials_and_a_second_run_resumes(tuned, tmp_path):
    out, report = tuned
    again = tune(CONFIGS / "elbow.yaml", tmp_path / "b", trials=30, seed=3, fixed=SHORT,
                 jobs=1)
    assert again["best"] == report["best"]
    assert [r["objective"] for r in again["trials"]] == [r["objective"] for r in
                                                         report["trials"]]
    ran = []
    resumed = tune(CONFIGS / "elbow.yaml", out, trials=30, seed=3, fixed=SHORT, jobs=2,
                   progress=ran.append)
    assert ran == [] and resumed["best"] == report["best"]     # nothing run again
    assert resumed["timing"]["resumed"] == 31 and resumed["timing"]["loops_s"] == 0.0


def test_force_runs_every_trial_again_and_journals_them_all(tuned, tmp_path):
    """--force runs each generation afresh into the journal, and the next run resumes them
    all (each generation's --force deleted the lines of those before it)."""
    import json
    import shutil

    out, report = tuned
    shutil.copytree(out, tmp_path / "f")
    forced = tune(CONFIGS / "elbow.yaml", tmp_path / "f", trials=30, seed=3, fixed=SHORT,
                  jobs=2, force=True)
    assert forced["timing"]["resumed"] == 0 and forced["best"] == report["best"]
    lines = (tmp_path / "f" / "cases.jsonl").read_text().splitlines()
    assert sorted(json.loads(line)["case"] for line in lines) == [
        f"trial_{i:05d}" for i in range(31)]
    ran = []
    tune(CONFIGS / "elbow.yaml", tmp_path / "f", trials=30, seed=3, fixed=SHORT, jobs=2,
         progress=ran.append)
    assert ran == []


def test_the_outputs_are_ready_to_use(tuned, tmp_path, capsys):
    out, report = tuned
    fragment = yaml.safe_load((out / "tuned.yaml").read_text())
    assert fragment == {"controller": {g: pytest.approx(report["best"][g], rel=1e-5)
                                       for g in ("mu", "sigma", "rho")}}
    with open(out / "trials.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 31 and rows[0]["trial"] == "0"
    assert (out / "pareto.png").read_bytes()[:4] == b"\x89PNG"
    sets = [f"controller.{g}={report['best'][g]!r}" for g in ("mu", "sigma", "rho")]
    argv = ["run", "elbow", "--out", str(tmp_path / "run"), "--no-plots",
            "--set", "simulation.duration=2.0"]
    for item in sets:
        argv += ["--set", item]
    assert main(argv) == 0
    assert "status ok" in capsys.readouterr().out


def test_a_divergent_estimate_cannot_be_tuned(tmp_path, capsys):
    code = main(["tune", "elbow", "--out", str(tmp_path / "t"), "--trials", "15", "--set",
                 "uncertainty.Km=0.4"])
    assert code == 3
    assert "no gains can help" in capsys.readouterr().err


# about 8 s (each trial over Monte Carlo samples); the plain tuning's tests run by default
@pytest.mark.slow
def test_a_robust_tuning_scores_each_trial_by_its_worst_sample(tmp_path):
    report = tune(CONFIGS / "elbow_montecarlo.yaml", tmp_path / "r", trials=15, seed=0,
                  fixed=[("simulation.duration", 1.0)], robust=1, jobs=2, keep_runs=True)
    from tdbs.results import Result

    for row in report["trials"][:5]:
        runs = [Result.load(tmp_path / "r" / f"trial_{row['trial']:05d}{suffix}")
                for suffix in ("", "_s001")]
        worst = max(r.summary["max_error_after_transient_m"] for r in runs)
        assert row["max_error_after_transient_m"] == worst


# about 8 s, as above
@pytest.mark.slow
def test_a_robust_tuning_over_given_samples_runs_each_trial_on_each_of_them(tmp_path):
    """The samples a benchmark hands over (tdbs.benchmark.tune_gains): the config needs no
    montecarlo section, each trial runs once nominal and once per sample, as given."""
    given = [(("uncertainty.mass", 0.7),), (("uncertainty.mass", 1.1),)]
    report = tune(CONFIGS / "elbow.yaml", tmp_path / "r", trials=15, seed=0,
                  fixed=[("simulation.duration", 1.0)], robust=given, jobs=2, keep_runs=True)
    from tdbs.results import Result

    assert report["robust_samples"] == 2
    row = report["trials"][1]
    runs = [Result.load(tmp_path / "r" / f"trial_{row['trial']:05d}{suffix}")
            for suffix in ("", "_s001", "_s002")]
    assert [r.summary["config"]["uncertainty"]["mass"] for r in runs] == [0.9, 0.7, 1.1]
    assert row["max_error_after_transient_m"] == max(
        r.summary["max_error_after_transient_m"] for r in runs)


@pytest.mark.parametrize("kind,gains", [("tdc_backstepping", ("mu", "sigma", "rho")),
                                        ("computed_torque", ("kp", "kd")),
                                        ("jacobian_transpose_pd", ("kp", "kd")),
                                        ("joint_pid", ("kp", "ki", "kd")),
                                        ("tdc", ("kp", "kd")),
                                        ("adrc", ("omega_c", "omega_o")),
                                        ("adaptive", ("surface_gain", "k_s", "adaptation"))])
def test_tune_searches_the_gains_each_controller_section_names(kind, gains):
    from tdbs.tune import tuned_gains

    config = load_config(CONFIGS / "elbow.yaml", [("controller", {"type": kind})])
    assert tuple(tuned_gains(config)) == gains


def test_tune_refuses_a_controller_without_gains_to_search(monkeypatch):
    from tdbs.controller_config import JointPIDConfig
    from tdbs.tune import tuned_gains

    monkeypatch.setattr(JointPIDConfig, "tuned", {})       # a section that names none
    config = load_config(CONFIGS / "elbow.yaml", [("controller", {"type": "joint_pid"})])
    with pytest.raises(ConfigError, match="controller.type"):
        tuned_gains(config)


def test_every_sections_tuned_gains_are_its_keys_with_valid_ranges():
    from tdbs.controller_config import CONTROLLER_CONFIGS

    for kind, section in CONTROLLER_CONFIGS.items():
        for gain, (lo, hi) in section.tuned.items():
            assert gain in section.model_fields, (kind, gain)
            assert 0 < lo < hi, (kind, gain)


@pytest.mark.slow
def test_tune_chooses_a_baselines_gains_from_its_matched_ones(tmp_path):
    """The benchmark's fair gains: computed torque's k_p, k_d by the same search, on the
    same objective, starting from the matched gains of docs/comparison.md (trial 0)."""
    from tdbs.controller_config import ComputedTorqueConfig

    fixed = [("controller", {"type": "computed_torque"}), ("simulation.duration", 0.3),
             ("simulation.transient", 0.1)]
    report = tune(CONFIGS / "elbow.yaml", tmp_path, trials=20, fixed=fixed, jobs=1)
    assert set(report["best"]) == {"kp", "kd"}
    assert (report["baseline"]["kp"], report["baseline"]["kd"]) == (500.0, 60.0)
    assert len(report["trials"]) == 21                     # 2 generations of 5 × 2, + trial 0
    for gain, (lo, hi) in ComputedTorqueConfig.tuned.items():
        assert lo <= report["best"][gain] <= hi
    assert report["best_row"]["objective"] <= report["baseline"]["objective"]


@pytest.mark.slow
def test_tune_tunes_a_competitors_gains_over_the_ranges_given(tmp_path):
    # tdc's k_p, k_d (its section's tuned), k_p's range from --range: 21 trials of 1 s
    out = tmp_path / "tdc"
    code = main(["tune", str(CONFIGS / "elbow.yaml"), "--set", "controller={type: tdc}",
                 "--set", "simulation.duration=1.0", "--trials", "20", "--jobs", "2",
                 "--range", "kp=100,2000", "--out", str(out)])
    assert code == 0
    rows = list(csv.DictReader((out / "trials.csv").open()))
    assert list(rows[0])[:3] == ["trial", "kp", "kd"] and len(rows) == 21
    assert all(100 <= float(r["kp"]) <= 2000 for r in rows[1:])
    assert (float(rows[0]["kp"]), float(rows[0]["kd"])) == (500.0, 60.0)   # the config's
    tuned = yaml.safe_load((out / "tuned.yaml").read_text())["controller"]
    assert set(tuned) == {"kp", "kd"}


def test_a_bad_range_names_its_flag(capsys):
    code = main(["tune", str(CONFIGS / "elbow.yaml"), "--set", "controller={type: tdc}",
                 "--range", "kp=1"])
    assert code != 0
    assert "--range kp '1' is not LOW,HIGH" in capsys.readouterr().err
