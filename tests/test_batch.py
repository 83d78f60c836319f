"""The worker side of studies (tdbs/batch.py, experiment.BuildCache): what a worker reuses
between cases changes no run, and an edited robot is loaded again."""

import shutil

import numpy as np
import pytest
from conftest import CONFIGS, ELBOW

from tdbs.batch import batch_size, batches
from tdbs.config import load_config
from tdbs.experiment import BuildCache, build
from tdbs.journal import Journal

SHORT = [("simulation.duration", 0.3)]


def test_a_cached_build_runs_the_same_as_a_fresh_one():
    cache = BuildCache()
    for factor in (0.9, 0.8, 0.9):      # the second 0.9 reuses the robot and the reachability
        config = load_config(CONFIGS / "elbow.yaml",
                             [*SHORT, ("uncertainty.kinematics", factor)])
        fresh, cached = build(config).simulate(), build(config, cache=cache).simulate()
        for key, value in fresh.arrays.items():
            np.testing.assert_array_equal(value, cached.arrays[key], err_msg=key)
        for key in ("status", "tolerance_m", "max_error_after_transient_m"):
            assert cached.summary[key] == fresh.summary[key], key
    assert len(cache._robots) == 1 and len(cache._reachable) == 1


def test_an_edited_robot_file_is_loaded_again(tmp_path):
    robot = tmp_path / "elbow"
    shutil.copytree(ELBOW, robot)
    cache = BuildCache()
    first = cache.robot(robot)
    assert cache.robot(robot) is first
    urdf = robot / "elbow.urdf"
    urdf.write_text(urdf.read_text().replace('<mass value="6"/>', '<mass value="7"/>'))
    second = cache.robot(robot)
    assert second is not first
    assert second.model.inertias[2].mass == 7.0 and first.model.inertias[2].mass == 6.0


def test_batches_keep_the_order_and_balance_the_workers():
    cases = list(range(103))
    for workers in (1, 2, 8):
        parts = batches(cases, workers)
        assert [c for part in parts for c in part] == cases
        assert max(map(len, parts)) <= 4 and len(parts) >= min(len(cases), 4 * workers) // 4


def test_the_journal_ignores_a_line_cut_short_and_the_last_line_of_a_case_wins(tmp_path):
    journal = Journal(tmp_path)
    journal.append({"case": "a", "status": "ok", "max_error_m": 1e-3})
    journal.append({"case": "b", "status": "ok", "max_error_m": np.float64(2e-3)})
    journal.append({"case": "a", "status": "interrupted"})
    journal.close()
    with (tmp_path / "cases.jsonl").open("a") as f:
        f.write('{"case": "c", "sta')            # a study killed while writing
    rows = Journal(tmp_path).rows()
    assert set(rows) == {"a", "b"}
    assert rows["a"]["status"] == "interrupted" and rows["b"]["max_error_m"] == 2e-3


def test_a_study_streams_its_rows_with_few_cases_in_flight(tmp_path, monkeypatch):
    """run_cases with a sink: each case's row given once, the same figures as the rows it
    returns without one, the cases made on demand, at most IN_FLIGHT batches a worker sent
    ahead, and one set of worker processes serving two calls (tdbs.workers.LocalRunner)."""
    from tdbs import sweep, workers
    from tdbs.montecarlo import make_samples

    monkeypatch.setattr(workers, "IN_FLIGHT", 1)
    _, cases, _ = make_samples(CONFIGS / "elbow_montecarlo.yaml", 24, 0, SHORT)
    got, sent, peaks, pools = {}, [0], [], []

    class Counting(workers.LocalRunner):
        def pool(self, jobs):
            pool = super().pool(jobs)
            pools.append(pool)

            class Sending:
                def submit(self, fn, batch, *args):
                    sent[0] += len(batch)
                    peaks.append(sent[0] - len(got))
                    return pool.submit(fn, batch, *args)
            return Sending()

    def sink(index, row):
        assert index not in got
        got[index] = row

    with Counting(2) as kept:
        assert sweep.run_cases(cases, tmp_path / "a", jobs=2, keep_runs=False, sink=sink,
                               runner=kept) is None
        again = sweep.run_cases(cases[:4], tmp_path / "b", jobs=2, keep_runs=False,
                                runner=kept)
    rows = sweep.run_cases(list(cases), tmp_path / "c", jobs=1, keep_runs=False)
    assert sorted(got) == list(range(24))
    for i, row in enumerate(rows):
        assert (got[i]["case"], got[i]["status"], got[i]["max_error_m"]) == (
            row["case"], row["status"], row["max_error_m"])
    assert [r["max_error_m"] for r in again] == [r["max_error_m"] for r in rows[:4]]
    assert max(peaks) <= 2 * batch_size(24, 2)     # IN_FLIGHT (1) batch a worker, no more
    assert len(pools) == 2 and pools[0] is pools[1]     # the same processes, twice
    resumed = {}
    sweep.run_cases(cases, tmp_path / "a", jobs=2, keep_runs=False,
                    sink=lambda i, row: resumed.__setitem__(i, row))
    assert len(resumed) == 24 and all(r.get("resumed") for r in resumed.values())


def test_a_worker_batch_sends_its_notices_back_once_and_shows_none(monkeypatch):
    """The class: a notice given in a worker process (a Dask worker's log, a pool process's
    stderr) reached nobody, or reached the terminal once per worker. run_batch_noting keeps
    tdbs's notices (once each, printed nowhere) for the runner to say."""
    import warnings

    from tdbs import batch
    from tdbs.batch import run_batch_noting
    from tdbs.errors import RunNotice
    from tdbs.sweep import Case

    odd = (("simulation.duration", 0.0503),)   # 50.3 periods: a RunNotice in each case
    cases = [Case(str(CONFIGS / "elbow.yaml"), odd, f"c{i}") for i in range(2)]
    with warnings.catch_warnings(record=True) as shown:
        warnings.simplefilter("always")        # each case warns: the batch keeps one
        rows, notices = run_batch_noting(cases, None)
        warnings.warn("not a notice", UserWarning, stacklevel=2)   # shown as before
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert len(notices) == 1 and isinstance(notices[0], RunNotice)
    assert "50.3 control periods" in str(notices[0])
    assert [str(w.message) for w in shown] == ["not a notice"]

    # while a batch collects, a warning that is not a notice is shown as it was
    def warning_batch(cases, out, plots=None):
        warnings.warn(RunNotice("a notice"), stacklevel=2)
        warnings.warn("numpy's, say", RuntimeWarning, stacklevel=2)
        return [{"case": "c", "status": "ok"}]

    monkeypatch.setattr(batch, "run_batch", warning_batch)
    with warnings.catch_warnings(record=True) as shown:
        warnings.simplefilter("always")
        assert batch.run_batch_noting([], None)[1][0].args == ("a notice",)
    assert [(w.category, str(w.message)) for w in shown] == [(RuntimeWarning, "numpy's, say")]


@pytest.mark.slow          # two worker processes started: 3-9 s
def test_a_study_on_two_workers_says_each_notice_once(tmp_path):
    import warnings

    from tdbs.errors import RunNotice
    from tdbs.montecarlo import run_montecarlo

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_montecarlo(CONFIGS / "elbow_montecarlo.yaml", tmp_path, samples=4, seed=0,
                       fixed=[("simulation.duration", 0.0503)], jobs=2)
    said = [w for w in caught if issubclass(w.category, RunNotice)]
    assert len(said) == 1, [str(w.message) for w in said]
