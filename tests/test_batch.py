"""The worker side of studies (tdbs/batch.py, experiment.BuildCache): what a worker reuses
between cases changes no run, and an edited robot is loaded again."""

import shutil

import numpy as np
from conftest import CONFIGS, ELBOW

from tdbs.batch import Journal, batches
from tdbs.config import load_config
from tdbs.experiment import BuildCache, build

SHORT = [("simulation.duration", 0.3)]


def test_a_cached_build_runs_the_same_as_a_fresh_one():
    cache = BuildCache()
    for factor in (0.9, 0.8, 0.9):      # the second 0.9 reuses the robot and the reachability
        config = load_config(CONFIGS / "elbow.yaml",
                             [*SHORT, ("uncertainty.kinematics", factor)])
        fresh, cached = build(config).simulate(), build(config, cache=cache).simulate()
        for key, value in fresh.arrays.items():
            np.testing.assert_array_equal(value, cached.arrays[key], err_msg=key)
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
