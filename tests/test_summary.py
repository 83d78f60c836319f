"""tdbs.summary: the run summary is frozen and typed, saved and loaded as the same
summary.json, read as a mapping too (its JSON view), merged for a continued run."""

import json

import numpy as np
import pytest
from conftest import CONFIGS

from tdbs import build, load_config
from tdbs.results import Result
from tdbs.summary import RunSummary


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    result = build(load_config(CONFIGS / "elbow.yaml", [("simulation.duration", 0.2)]),
                   backend="python").simulate()
    result.save(out)
    return result, out


def test_a_run_gives_a_typed_summary_whose_json_view_is_summary_json(run):
    result, out = run
    s = result.summary
    assert isinstance(s, RunSummary) and s.status == "ok" and s.steps == 201
    assert s.max_error_m == pytest.approx(float(result.arrays["error_norm"].max()))
    assert s.max_abs_u_V == tuple(np.abs(result.arrays["u"]).max(axis=0))
    on_disk = json.loads((out / "summary.json").read_text())
    assert list(on_disk) == list(s) and on_disk["status"] == s["status"] == s.status
    loaded = Result.load(out).summary
    assert isinstance(loaded, RunSummary) and loaded == on_disk
    assert loaded.max_error_m == s.max_error_m and loaded.backend == s.backend


def test_the_summary_is_frozen_and_replace_makes_a_copy(run):
    s = run[0].summary
    with pytest.raises(TypeError):
        s["status"] = "diverged"
    with pytest.raises(AttributeError):
        s.status = "diverged"
    other = s.replace(status="diverged", label="x")
    assert (other.status, other["label"], other.label) == ("diverged", "x", "x")
    assert s.status == "ok" and "label" not in s
    with pytest.raises(AttributeError, match="no 'nothing'"):
        _ = s.nothing


def test_merge_of_a_continued_run():
    earlier = {"status": "interrupted", "message": "stopped", "overrides": ["a=1"],
               "label": "run a=1", "wall_time_s": 2.0, "backend": {"controller": "python",
                                                                  "plant": "python"}}
    piece = {"status": "ok", "message": "", "wall_time_s": 3.0, "tolerance_m": 0.01,
             "backend": {"controller": "compiled", "plant": "compiled"}, "config": {"k": 1}}
    figures = {"max_error_m": 0.004, "duration_s": 10.0, "steps": 10001}
    s = RunSummary.merge(earlier, piece, figures, status="ok", message="",
                         times=(np.array([0.0, 4.0]), np.array([4.001, 10.0])))
    assert (s.status, s.max_error_m, s.steps, s.tolerance_m) == ("ok", 0.004, 10001, 0.01)
    assert s.wall_time_s == 5.0 and s.real_time_factor == 2.0        # 10 s in 2 + 3 s
    assert s["overrides"] == ["a=1"] and s.label == "run a=1"         # the earlier run's
    assert s.backend["controller"] == "compiled" and s.config == {"k": 1}   # the last piece's
    assert [(p["t_start_s"], p["t_end_s"], p["status"]) for p in s.pieces] == [
        (0.0, 4.0, "interrupted"), (4.001, 10.0, "ok")]
    again = RunSummary.merge(s, piece, figures, status="ok", message="",
                             times=(np.array([0.0, 10.0]), np.array([10.001, 12.0])))
    assert len(again.pieces) == 3 and again.wall_time_s == 8.0
