"""Monte Carlo: the sampling laws, the same table for the same seed, resume, spec errors."""

import json

import numpy as np
import pytest
from conftest import CONFIGS
from scipy import stats

from tdbs.cli import main
from tdbs.config import MonteCarloConfig
from tdbs.errors import ConfigError
from tdbs.montecarlo import make_samples, run_montecarlo, sample_values, statistics

CONFIG = CONFIGS / "elbow_montecarlo.yaml"
SHORT = [("simulation.duration", 0.3)]

SPEC = MonteCarloConfig(parameters={
    "uncertainty.kinematics": {"distribution": "uniform", "low": 0.85, "high": 1.05},
    "uncertainty.mass": {"distribution": "normal", "mean": 0.9, "std": 0.1, "low": 0.75,
                         "high": 1.2},
})


def test_sampling_laws_match_their_distributions():
    draws = np.array([list(sample_values(SPEC, 7, i).values()) for i in range(4000)])
    uniform, normal = draws.T
    assert uniform.min() >= 0.85 and uniform.max() <= 1.05
    assert normal.min() >= 0.75 and normal.max() <= 1.2
    assert stats.kstest(uniform, stats.uniform(0.85, 0.2).cdf).pvalue > 0.01
    truncated = stats.truncnorm((0.75 - 0.9) / 0.1, (1.2 - 0.9) / 0.1, loc=0.9, scale=0.1)
    assert stats.kstest(normal, truncated.cdf).pvalue > 0.01
    # independent draws: no correlation between the two parameters
    assert abs(np.corrcoef(uniform, normal)[0, 1]) < 0.06


def test_a_sample_depends_on_seed_and_index_only():
    assert sample_values(SPEC, 3, 5) == sample_values(SPEC, 3, 5)
    assert sample_values(SPEC, 3, 5) != sample_values(SPEC, 4, 5)
    _, few, _ = make_samples(CONFIG, 3, 11, SHORT)
    _, many, _ = make_samples(CONFIG, 6, 11, SHORT)
    assert many[:3] == few


def test_same_seed_same_table_value_for_value(tmp_path):
    a = run_montecarlo(CONFIG, tmp_path / "a", samples=4, seed=2, fixed=SHORT, jobs=2,
                       keep_runs=True)
    b = run_montecarlo(CONFIG, tmp_path / "b", samples=4, seed=2, fixed=SHORT, jobs=1)
    text = (tmp_path / "a" / "montecarlo.csv").read_text()
    # the same table with run folders or without (journal only), on two workers or one
    assert text == (tmp_path / "b" / "montecarlo.csv").read_text()
    assert a["table"] == b["table"]
    assert not list((tmp_path / "b").glob("sample_*")) and (tmp_path / "b" / "cases.jsonl"
                                                             ).is_file()
    assert len(text.splitlines()) == 5 and all(r["status"] == "ok" for r in a["table"])
    # the sampled values went into each run's config
    summary = json.loads((tmp_path / "a" / "sample_00001" / "summary.json").read_text())
    assert summary["config"]["payload"]["mass"] == a["table"][1]["payload.mass"]
    assert summary["config"]["plant"]["disturbance"] == a["table"][1]["plant.disturbance"]
    c = run_montecarlo(CONFIG, tmp_path / "c", samples=4, seed=3, fixed=SHORT, jobs=2)
    assert c["table"][0]["uncertainty.kinematics"] != a["table"][0]["uncertainty.kinematics"]
    assert not (tmp_path / "a" / "sample_00000" / "error.png").exists()  # per-sample plots off
    for png in ("max_error.png", "influence.png"):
        assert (tmp_path / "a" / png).stat().st_size > 10_000


def test_resume_extends_and_reruns_interrupted_samples(tmp_path):
    out = tmp_path / "mc"
    first = run_montecarlo(CONFIG, out, samples=2, seed=5, fixed=SHORT, jobs=1)
    journal = out / "cases.jsonl"
    rows = [json.loads(line) for line in journal.read_text().splitlines()]
    assert [r["case"] for r in rows] == ["sample_00000", "sample_00001"]
    with journal.open("a") as f:   # the last line of a case wins; a line cut short is ignored
        f.write(json.dumps({**rows[1], "status": "interrupted"}) + "\n" + '{"case": "sam')
    done = []
    second = run_montecarlo(CONFIG, out, samples=3, seed=5, fixed=SHORT, jobs=1,
                            progress=done.append)
    assert done == ["sample_00001", "sample_00002"]
    assert second["table"][:2] == first["table"]
    meta = json.loads((out / "montecarlo.json").read_text())
    assert meta["timing"]["resumed"] == 1 and meta["samples"] == 3
    with pytest.raises(Exception, match="seed 5"):
        run_montecarlo(CONFIG, out, samples=3, seed=6, fixed=SHORT, jobs=1)


def test_statistics_count_failures_and_rank_the_parameters():
    rng = np.random.default_rng(0)
    table = []
    for i in range(50):
        a, b = rng.random(), rng.random()
        err = 1e-3 * (1 + 4 * a) + 1e-5 * b
        table.append({"sample": i, "status": "diverged" if i < 5 else "ok", "a": a, "b": b,
                      "failed": i < 5 or err > 4e-3, "max_error_m": err,
                      "max_error_after_transient_m": err, "rms_error_m": err / 2})
    s = statistics(table, ["a", "b"], tolerance=4e-3)
    assert s["failed"] == sum(r["failed"] for r in table) and s["statuses"]["diverged"] == 5
    assert s["failure_rate"] == pytest.approx(s["failed"] / 50)
    assert s["most_influential"] == "a" and s["spearman"]["a"] > 0.95
    errs = [r["max_error_m"] for r in table]
    assert s["max_error_m"]["p95"] == pytest.approx(np.percentile(errs, 95))


@pytest.mark.parametrize("spec,fragment", [
    ({"uncertainty.lenghts": {"distribution": "uniform", "low": 0.9, "high": 1.0}},
     "montecarlo.parameters.uncertainty.lenghts"),
    ({"uncertainty.kinematics": {"distribution": "uniform", "low": 0.0, "high": 1.0}},
     "the bound 0.0 is not a valid value"),
    ({"simulation.initial": {"distribution": "uniform", "low": 0.0, "high": 1.0}},
     "is not a number"),
    ({"payload.mass": {"distribution": "normal", "low": 0.0, "high": 1.0}},
     "needs 'mean' and 'std'"),
    ({"payload.mass": {"distribution": "uniform", "low": 2.0, "high": 1.0}}, "low <= high"),
])
def test_bad_specs_name_the_parameter(spec, fragment):
    with pytest.raises(ConfigError) as info:
        make_samples(CONFIG, 2, 0, [("montecarlo.parameters", spec)])
    assert fragment in str(info.value)


def test_command_line(tmp_path, capsys):
    out = tmp_path / "mc"
    args = ["montecarlo", str(CONFIG), "--samples", "2", "--seed", "1", "--out", str(out),
            "--set", "simulation.duration=0.2", "--jobs", "1"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "failure rate 0.0 %" in text and "95th percentile" in text
    assert main(["montecarlo", str(CONFIGS / "elbow.yaml"), "--samples", "2",
                 "--out", str(tmp_path / "none")]) == 3
    assert "no 'montecarlo' section" in capsys.readouterr().err
    assert main([*args[:5], "-1", *args[6:]]) == 3


@pytest.mark.slow  # about 13 s (resuming alone runs by default)
def test_ctrl_c_keeps_the_samples_done_and_resume_finishes(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "mc"
    args = [sys.executable, "-m", "tdbs.cli", "montecarlo", str(CONFIG), "--samples", "400",
            "--seed", "9", "--out", str(out), "--jobs", "2"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    deadline = time.monotonic() + 600    # only a hang takes this long, not a busy machine
    journal = out / "cases.jsonl"

    def finished():
        lines = journal.read_text().splitlines() if journal.exists() else []
        return {r["case"]: r["status"] for r in map(json.loads, lines)}

    while len(finished()) < 4:              # four samples done, however slow the machine
        assert proc.poll() is None, proc.communicate()[1]
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail("no four samples done in 600 s: the Monte Carlo hangs")
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)  # as Ctrl-C in a terminal: the whole process group
    _, stderr = proc.communicate(timeout=600)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    statuses = finished()
    assert 4 <= len(statuses) < 400 and set(statuses.values()) <= {"ok", "interrupted"}
    # the table of what finished is written; the rest say they were not run (issue #13)
    rows = (out / "montecarlo.csv").read_text().splitlines()[1:]
    assert len(rows) == 400
    assert sum(",interrupted," in r for r in rows) == 400 - sum(
        s == "ok" for s in statuses.values())
    first8_done = sum(statuses.get(f"sample_{i:05d}") == "ok" for i in range(8))
    args[args.index("--samples") + 1] = "8"
    resumed = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    meta = json.loads((out / "montecarlo.json").read_text())
    assert meta["timing"]["resumed"] == first8_done > 0
    assert meta["statistics"]["samples"] == 8 and meta["statistics"]["statuses"] == {"ok": 8}


def test_the_table_is_the_same_on_the_python_and_the_compiled_backend(tmp_path, monkeypatch):
    """The same Monte Carlo with the compiled backend (whole loop compiled) and with the
    Python code (TDBS_KERNEL=0): the same statuses and each figure equal to 1e-12 of it."""
    from tdbs import kernel

    if not kernel.available():
        pytest.skip("the compiled backend is not built ('tdbs kernel build')")
    compiled = run_montecarlo(CONFIG, tmp_path / "c", samples=4, seed=3, fixed=SHORT, jobs=1)
    monkeypatch.setenv("TDBS_KERNEL", "0")
    python = run_montecarlo(CONFIG, tmp_path / "p", samples=4, seed=3, fixed=SHORT, jobs=1)
    for a, b in zip(compiled["table"], python["table"], strict=True):
        assert a["status"] == b["status"]
        for key, value in a.items():
            if isinstance(value, float):
                assert b[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key


def test_the_statistics_and_rows_kept_as_columns_agree_with_the_table_read_back(tmp_path):
    """The parent keeps a Monte Carlo's rows as columns (tdbs.montecarlo.Columns): its rows
    are the table file's, and its statistics are numpy's percentiles and scipy's rank
    correlations of the file's columns, samples that stopped early ranked worst."""
    import csv
    import math

    first = run_montecarlo(CONFIG, tmp_path / "free", samples=8, seed=1, fixed=SHORT, jobs=1)
    # a bound on the error at the median of those samples' maxima: about half diverge
    bound = float(np.median([r["max_error_m"] for r in first["table"]]))
    fixed = [*SHORT, ("simulation.transient", 0.1), ("simulation.max_error", bound)]
    report = run_montecarlo(CONFIG, tmp_path / "mc", samples=8, seed=1, fixed=fixed, jobs=2)
    s = report["statistics"]
    with open(tmp_path / "mc" / "montecarlo.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    keys = list(make_samples(CONFIG, 1, 1, fixed)[2][0])
    numbers = [*keys, "max_error_m", "max_error_after_transient_m", "rms_error_m",
               "final_error_m", "saturation_fraction"]
    parsed = [{**r, "sample": int(r["sample"]), "failed": r["failed"] == "True",
               **{k: None if r[k] == "" else float(r[k]) for k in numbers}} for r in rows]
    assert list(report["table"]) == parsed and report["table"][2:4] == parsed[2:4]
    assert {"ok", "diverged"} <= set(s["statuses"])
    assert s["failed"] == sum(r["failed"] for r in parsed)
    for metric in ("max_error_m", "max_error_after_transient_m", "rms_error_m"):
        v = np.array([r[metric] for r in parsed if r[metric] is not None])
        assert s[metric]["count"] == v.size
        assert s[metric]["p95"] == pytest.approx(np.percentile(v, 95), rel=1e-12)
        assert s[metric]["mean"] == pytest.approx(v.mean(), rel=1e-12)
    target = s["influence_on"]
    ranked = [r for r in parsed if r[target] is not None or r["status"] == "diverged"]
    y = [math.inf if r[target] is None else r[target] for r in ranked]
    for key in keys:
        rho = stats.spearmanr([r[key] for r in ranked], y).statistic
        assert s["spearman"][key] == pytest.approx(rho, rel=1e-12, abs=1e-15)
