"""Running a suite: the leaderboard, resume after a kill, jobs 1 and 2, the fair gains
(tdbs/benchmark/run.py)."""

import csv
import json

import pytest
from benchmark_helpers import tiny_benchmark, tiny_copy  # noqa: F401  (fixtures)

from tdbs.benchmark import run_benchmark
from tdbs.study_files import JOURNAL


def test_the_leaderboard_has_every_cell_with_its_interval(tiny_benchmark):  # noqa: F811
    _, out = tiny_benchmark
    board = json.loads((out / "leaderboard.json").read_text())
    assert set(board["scenarios"]) == {"circle", "singular"}
    for scenario in board["scenarios"].values():
        assert set(scenario["cells"]) == {"law34", "computed_torque"}
        for cell in scenario["cells"].values():
            e = cell["error"]
            assert cell["samples"] == 3 and cell["statuses"].get("error", 0) == 0
            assert e["ci_low"] <= e["median"] <= e["ci_high"]
            assert e["p5"] <= e["median"] <= e["p95"]
            assert cell["peak_u_V"] > 0 and cell["electrical_energy_J"] > 0
            assert 0 <= cell["chattering"] < 1
            assert (out / cell["worst_run"] / "summary.json").is_file()
        # three samples cannot separate two controllers at 5 %: a tie, said as one
        assert scenario["verdicts"][0]["winner"] is None
    rows = list(csv.DictReader(open(out / "leaderboard.csv")))
    assert len(rows) == 4 and rows[0]["rank"] == "1"
    envelopes = json.loads((out / "envelopes.json").read_text())
    assert envelopes["circle"]["law34"]["count"] == 3


def test_resume_after_a_kill_gives_the_same_leaderboard_byte_for_byte(tiny_copy):  # noqa: F811
    suite, out = tiny_copy
    before = {name: (out / name).read_bytes() for name in ("leaderboard.json",
                                                           "leaderboard.csv")}
    # what a kill leaves: the journal's first lines, the last one cut short, no tables
    lines = (out / JOURNAL).read_text().splitlines(keepends=True)
    (out / JOURNAL).write_text("".join(lines[:5]) + lines[5][:40])
    for name in ("leaderboard.json", "leaderboard.csv", "envelopes.json", "benchmark.json"):
        (out / name).unlink()
    run_benchmark(suite, out, jobs=1)
    lines = (out / JOURNAL).read_text().splitlines()
    assert len(lines) == 13                      # 5, the cut one, the 7 run again
    assert all(json.loads(line)["case"] for line in lines[6:])   # none glued to the cut one
    for name, data in before.items():
        assert (out / name).read_bytes() == data


def test_jobs_1_and_2_give_the_same_tables(tiny_benchmark, tmp_path):  # noqa: F811
    suite, out = tiny_benchmark
    run_benchmark(suite, tmp_path / "two", jobs=2, keep_worst=False)
    for name in ("leaderboard.csv", "envelopes.json"):
        assert (tmp_path / "two" / name).read_bytes() == (out / name).read_bytes()


def test_a_folder_of_another_suite_is_refused(tiny_copy, tmp_path):  # noqa: F811
    from tdbs.errors import OutputExists

    suite, out = tiny_copy
    other = tmp_path / "other.yaml"
    other.write_text(suite.read_text().replace("seed: 2", "seed: 3"))
    with pytest.raises(OutputExists):
        run_benchmark(other, out, jobs=1)
    with pytest.raises(OutputExists, match="--tune-trials 0, not 20"):
        run_benchmark(suite, out, jobs=1, tune_trials=20)    # other gains: other runs


def test_the_tuned_gains_are_frozen_in_gains_json_and_reused(tmp_path, monkeypatch):
    from benchmark_helpers import write_suite

    from tdbs.benchmark import _studies

    suite = write_suite(tmp_path)
    calls = []

    def fake_tune(config, out, **kw):   # the budget and nominal case it is given, a result
        calls.append((kw["trials"], kw["objective"], dict(kw["fixed"])["controller"]["type"]))
        kind = dict(kw["fixed"])["controller"]["type"]
        best = {"mu": 12.0, "sigma": 0.2, "rho": 6.0} if kind == "tdc_backstepping" else {
            "kp": 700.0, "kd": 50.0}
        row = {"objective": 1e-3, "feasible": True}
        return {"best": best, "best_row": row, "baseline": {**row, "objective": 2e-3},
                "trials": [row] * 21}

    monkeypatch.setattr(_studies, "tune", fake_tune)
    board = run_benchmark(suite, tmp_path / "out", jobs=1, tune_trials=20, keep_worst=False)
    assert calls == [(20, "late", "tdc_backstepping"), (20, "late", "computed_torque")]
    assert board["gains"]["computed_torque"]["tuned"] == {"kp": 700.0, "kd": 50.0}
    journal = [json.loads(line) for line in (tmp_path / "out" / JOURNAL).read_text()
               .splitlines()]
    ct = next(r for r in journal if r["case"] == "circle.computed_torque.00000")
    assert "controller.kp=700.0" in ct["overrides"]
    calls.clear()
    run_benchmark(suite, tmp_path / "out", jobs=1, tune_trials=20, keep_worst=False)
    assert calls == []                                    # read back from gains.json


def test_a_robust_tuning_scores_over_samples_none_of_which_the_benchmark_runs(tmp_path,
                                                                              monkeypatch):
    from benchmark_helpers import write_suite

    from tdbs.benchmark import _studies
    from tdbs.errors import OutputExists

    suite = write_suite(tmp_path)
    given = []

    def fake_tune(config, out, **kw):   # the samples each trial is scored over, a result
        given.append(kw["robust"])
        kind = dict(kw["fixed"])["controller"]["type"]
        best = {"mu": 12.0, "sigma": 0.2, "rho": 6.0} if kind == "tdc_backstepping" else {
            "kp": 700.0, "kd": 50.0}
        row = {"objective": 1e-3, "feasible": True}
        return {"best": best, "best_row": row, "baseline": row, "trials": [row] * 21}

    monkeypatch.setattr(_studies, "tune", fake_tune)
    out = tmp_path / "out"
    board = run_benchmark(suite, out, jobs=1, tune_trials=20, tune_robust=4, keep_worst=False)
    assert len(given) == 2 and given[0] == given[1] and len(given[0]) == 4  # one set for all
    drawn = {tuple(sorted(dict(sample))) for sample in given[0]}
    assert drawn == {("uncertainty.inertia", "uncertainty.mass")}   # the scenario's keys
    journal = [json.loads(line) for line in (out / JOURNAL).read_text().splitlines()]
    run = {tuple(sorted(o for o in r["overrides"] if o.startswith("uncertainty.")))
           for r in journal}
    tuned_on = {tuple(sorted(f"{k}={json.dumps(v)}" for k, v in sample)) for sample in given[0]}
    assert len(run) == 3 and not run & tuned_on   # the 3 samples both scenarios run: none tuned on
    assert board["gains"]["law34"]["budget"]["robust"] == 4
    with pytest.raises(OutputExists, match="tune.robust 4, not 0"):
        run_benchmark(suite, out, jobs=1, tune_trials=20, keep_worst=False)


@pytest.mark.slow
def test_a_dask_cluster_gives_the_same_tables(tiny_benchmark, tmp_path):  # noqa: F811
    distributed = pytest.importorskip("distributed")
    suite, out = tiny_benchmark
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        run_benchmark(suite, tmp_path / "dask", scheduler=cluster.scheduler_address)
    for name in ("leaderboard.csv", "envelopes.json"):
        assert (tmp_path / "dask" / name).read_bytes() == (out / name).read_bytes()
    # the worst samples' run folders came back from the workers
    board = json.loads((tmp_path / "dask" / "leaderboard.json").read_text())
    for cell in board["scenarios"]["circle"]["cells"].values():
        assert (tmp_path / "dask" / cell["worst_run"] / "result.npz").is_file()


@pytest.mark.slow
def test_a_killed_benchmark_resumed_gives_the_same_leaderboard(tmp_path):
    """A real SIGKILL of the command while it runs (waiting for 4 of its 24 runs to be
    journaled, not for a time), then the same command: the leaderboard of a run never
    stopped."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from benchmark_helpers import TINY, write_suite

    suite = write_suite(tmp_path, TINY.replace("samples: 3", "samples: 6")
                        .replace("duration: 0.3", "duration: 1.0"))
    out = tmp_path / "whole"
    run_benchmark(suite, out, jobs=1, keep_worst=False)
    folder = tmp_path / "killed"
    command = [sys.executable, "-m", "tdbs", "benchmark", str(suite), "--out", str(folder),
               "--jobs", "1", "--no-worst"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               start_new_session=True)
    journal = folder / JOURNAL
    deadline = time.monotonic() + 300                  # a hang, not a budget
    while not (journal.exists() and len(journal.read_text().splitlines()) >= 4):
        assert process.poll() is None, "finished before it could be killed"
        assert time.monotonic() < deadline
        time.sleep(0.01)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    assert not (folder / "leaderboard.json").exists()
    assert subprocess.run(command, capture_output=True).returncode == 0
    for name in ("leaderboard.json", "leaderboard.csv"):
        assert (folder / name).read_bytes() == (out / name).read_bytes()


JOINT_PATH = """\
controllers: [law34, joint_pid]
samples: 2
scenarios:
  circle:
    config: elbow
    set: {simulation.duration: 0.2, simulation.transient: 0.1}
  excitation:
    description: a joint-space path, which only a joint controller follows
    config: elbow
    set:
      simulation.duration: 0.2
      simulation.transient: 0.1
      trajectory: {type: fourier, period: 1.0, start: [0.3, 0.8], sine: [[0.1], [0.1]],
                   cosine: [[0.0], [0.0]]}
"""


def test_a_controller_that_cannot_run_a_scenario_is_said_per_cell(tmp_path):
    suite = tmp_path / "joint.yaml"
    suite.write_text(JOINT_PATH, encoding="utf-8")
    board = run_benchmark(suite, tmp_path / "out", jobs=1, keep_worst=False)
    excitation = board["scenarios"]["excitation"]
    assert set(excitation["cells"]) == {"joint_pid"} and excitation["ranking"] == ["joint_pid"]
    assert "joint_pid" in excitation["not_run"]["law34"]        # the build's one line, why
    assert set(board["scenarios"]["circle"]["cells"]) == {"law34", "joint_pid"}
    rows = list(csv.DictReader(open(tmp_path / "out" / "leaderboard.csv")))
    said = [r for r in rows if r["scenario"] == "excitation" and r["controller"] == "law34"]
    assert len(said) == 1 and said[0]["rank"].startswith("not run: ")
