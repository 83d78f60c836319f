"""`tdbs export`: the .mat file loads with scipy.io and the CSV with the csv module, each
column named with its unit and holding the run's values exactly (issue #14)."""

import csv

import numpy as np
import pytest
import scipy.io

from tdbs.cli import main
from tdbs.results import Result


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("export") / "planar3"
    assert main(["run", "planar3", "--out", str(folder), "--no-plots", "--set",
                 "simulation.duration=0.2"]) == 0
    return folder


def test_mat_holds_every_array_with_its_column_names(run):
    assert main(["export", str(run)]) == 0
    mat = scipy.io.loadmat(run / "result.mat")
    result = Result.load(run)
    for name, value in result.arrays.items():
        stored = mat[name]
        assert np.array_equal(stored.reshape(value.shape), value), name
    joints = [str(j[0]) for j in mat["joints"].ravel()]
    assert joints == ["joint1", "joint2", "joint3"]
    q = [str(c[0]) for c in mat["columns"]["q"][0, 0].ravel()]
    assert q == ["joint1 [rad]", "joint2 [rad]", "joint3 [rad]"]
    u = [str(c[0]) for c in mat["columns"]["u"][0, 0].ravel()]
    assert u == ["joint1 [V]", "joint2 [V]", "joint3 [V]"]
    assert str(mat["summary"]["status"][0, 0][0]) == "ok"


def test_csv_has_a_header_of_names_and_units_and_exact_values(run):
    assert main(["export", str(run), "--format", "csv"]) == 0
    with open(run / "result.csv", newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    result = Result.load(run)
    assert header[0] == "t [s]" and "q.joint2 [rad]" in header and "x.y [m]" in header
    assert "u.joint3 [V]" in header and "dx.vx [m/s]" in header
    assert len(body) == len(result.t)
    column = header.index("q.joint2 [rad]")
    assert [float(r[column]) for r in body] == result.q[:, 1].tolist()   # exact round trip
    assert [float(r[0]) for r in body] == result.t.tolist()


def test_export_never_replaces_a_file_unasked(run, capsys):
    assert main(["export", str(run), "--format", "csv"]) in (0, 6)
    assert main(["export", str(run), "--format", "csv"]) == 6
    assert "pass --force" in capsys.readouterr().err
    assert main(["export", str(run), "--format", "csv", "--force"]) == 0
    assert main(["export", str(run), "--out", str(run / "summary.json")]) == 6
    assert Result.load(run).summary["status"] == "ok"     # the run's own files untouched
