"""What makes start-up and sweeps cheap keeps what it replaces: the remembered URDF check never
hides a changed or broken file, the plots are written as before (every sample of a normal run,
no lost peak of a long one), and the example-robot-data paths are those of the loaders.

No timing here (benchmarks/ measure speed); these check behaviour.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tdbs.errors import RobotModelError
from tdbs.model import load_robot, loading
from tdbs.model import urdf as urdf_check
from tdbs.plots import (
    MAX_POINTS,
    envelope,
    figure,
    plot_error_overlay,
    plot_run,
    save_png,
)
from tdbs.results import Result

REPO = Path(__file__).resolve().parents[2]
ELBOW = REPO / "robots" / "elbow"
SPHERE = '<geometry><sphere radius="0.03"/></geometry>'


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A private cache folder, and a counter of the full (yourdfpy) checks made."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("TDBS_CACHE_DIR", str(folder))
    monkeypatch.delenv("TDBS_NO_CACHE", raising=False)
    calls = []
    full = urdf_check._check_urdf

    def counted(*args, **kwargs):
        calls.append(args[0])
        return full(*args, **kwargs)

    monkeypatch.setattr(urdf_check, "_check_urdf", counted)
    return folder / "urdf-check", calls


def elbow_copy(tmp_path: Path) -> Path:
    folder = tmp_path / "elbow"
    shutil.copytree(ELBOW, folder)
    return folder


def test_a_passed_check_is_remembered(tmp_path, cache):
    entries, calls = cache
    folder = elbow_copy(tmp_path)
    load_robot(folder)
    assert len(calls) == 1 and len(list(entries.glob("*.json"))) == 1
    load_robot(folder)
    load_robot(folder, check_meshes=False)
    assert len(calls) == 1  # the same bytes: not checked again


def test_a_changed_urdf_is_checked_again(tmp_path, cache):
    _, calls = cache
    folder = elbow_copy(tmp_path)
    load_robot(folder)
    urdf = folder / "elbow.urdf"
    urdf.write_text(urdf.read_text().replace('izz="2"', 'izz="-2"'))
    with pytest.raises(RobotModelError, match="inertia is not physical"):
        load_robot(folder)
    assert len(calls) == 2
    urdf.write_text(urdf.read_text().replace('izz="-2"', 'izz="2"'))  # back: remembered
    load_robot(folder)
    assert len(calls) == 2


def test_a_failed_check_is_not_remembered(tmp_path, cache):
    entries, calls = cache
    folder = elbow_copy(tmp_path)
    urdf = folder / "elbow.urdf"
    urdf.write_text(urdf.read_text().replace('<mass value="6"/>', '<mass value="0"/>'))
    for _ in range(2):
        with pytest.raises(RobotModelError, match="mass must be > 0"):
            load_robot(folder)
    assert len(calls) == 2 and not list(entries.glob("*.json"))


def test_a_remembered_file_whose_mesh_went_missing_fails_as_before(tmp_path, cache):
    _, calls = cache
    folder = elbow_copy(tmp_path)
    urdf = folder / "elbow.urdf"
    urdf.write_text(urdf.read_text().replace(
        SPHERE, '<geometry><mesh filename="meshes/tip.stl"/></geometry>', 1))
    (folder / "meshes").mkdir()
    (folder / "meshes" / "tip.stl").write_text("solid tip\nendsolid tip\n")
    load_robot(folder)
    (folder / "meshes" / "tip.stl").unlink()
    load_robot(folder, check_meshes=False)  # the content is still fine
    assert len(calls) == 1
    with pytest.raises(RobotModelError) as info:
        load_robot(folder)
    assert "mesh file not found: meshes/tip.stl" in str(info.value)
    assert "link 'tip'" in str(info.value)


def test_a_remembered_file_elsewhere_checks_its_own_meshes(tmp_path, cache):
    # the cache is by content: the same URDF in another folder resolves its meshes there
    folder = elbow_copy(tmp_path)
    urdf = folder / "elbow.urdf"
    urdf.write_text(urdf.read_text().replace(
        SPHERE, '<geometry><mesh filename="meshes/tip.stl"/></geometry>', 1))
    (folder / "meshes").mkdir()
    (folder / "meshes" / "tip.stl").write_text("solid tip\nendsolid tip\n")
    load_robot(folder)
    other = tmp_path / "other"
    other.mkdir()
    shutil.copy(urdf, other / "elbow.urdf")
    with pytest.raises(RobotModelError, match="mesh file not found"):
        urdf_check.check_urdf(other / "elbow.urdf", [other])


def test_an_unreadable_entry_is_a_new_check(tmp_path, cache):
    entries, calls = cache
    folder = elbow_copy(tmp_path)
    load_robot(folder)
    (entry,) = entries.glob("*.json")
    entry.write_text("{not json")
    load_robot(folder)
    assert len(calls) == 2
    entry.write_text('{"key": "another", "facts": {}}')
    load_robot(folder)
    assert len(calls) == 3


def test_no_cache_when_switched_off_or_not_writable(tmp_path, cache, monkeypatch):
    entries, calls = cache
    folder = elbow_copy(tmp_path)
    monkeypatch.setenv("TDBS_NO_CACHE", "1")
    load_robot(folder)
    load_robot(folder)
    assert len(calls) == 2 and not entries.exists()
    monkeypatch.delenv("TDBS_NO_CACHE")
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("TDBS_CACHE_DIR", str(blocker))  # a file: no folder can be made there
    load_robot(folder)
    assert len(calls) == 3


def test_the_default_cache_follows_xdg(tmp_path, monkeypatch):
    monkeypatch.delenv("TDBS_CACHE_DIR", raising=False)
    monkeypatch.delenv("TDBS_NO_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    if sys.platform not in ("win32", "darwin"):
        assert urdf_check._check_cache() == tmp_path / "tdbs" / "urdf-check"


def test_a_remembered_check_imports_no_yourdfpy(tmp_path):
    # the point of the cache: a second process loads the arm without yourdfpy and trimesh
    folder = elbow_copy(tmp_path)
    env = {"TDBS_CACHE_DIR": str(tmp_path / "cache")}
    code = ("import sys; from tdbs.model import load_robot; load_robot(sys.argv[1]); "
            "print(sorted({'yourdfpy', 'trimesh'} & set(sys.modules)))")
    runs = [subprocess.run([sys.executable, "-c", code, str(folder)], capture_output=True,
                           text=True, timeout=120, env={**_environ(), **env}, check=True)
            for _ in range(2)]
    assert runs[0].stdout.strip() == "['trimesh', 'yourdfpy']"
    assert runs[1].stdout.strip() == "[]"


def _environ():
    import os

    return {k: v for k, v in os.environ.items() if k != "TDBS_NO_CACHE"}


@pytest.mark.parametrize("name", ["panda", "ur5"])
def test_example_robot_data_paths_are_the_loaders(name):
    import example_robot_data

    loader = example_robot_data.ROBOTS[name]
    built = loader()
    assert loading._loader_paths(loader) == (Path(built.df_path), Path(built.model_path),
                                             built.free_flyer)


# --- plots ----------------------------------------------------------------------------------
def synthetic(n: int, m: int = 2) -> Result:
    t = np.linspace(0.0, 10.0, n)
    x = np.stack([np.cos(t), np.sin(t)], axis=1)[:, :m]
    u = np.stack([50 * np.sin(3 * t + i) for i in range(2)], axis=1)
    err = 1e-3 * np.abs(np.sin(7 * t))
    err[n // 3] = 5e-2  # one sample's spike: it must be drawn
    return Result({"t": t, "x": x, "x_des": 1.01 * x, "u": u, "error_norm": err})


def test_envelope_keeps_every_sample_of_a_normal_run():
    assert envelope(MAX_POINTS, np.zeros(MAX_POINTS)) == slice(None)


@pytest.mark.parametrize("n", [MAX_POINTS + 1, 600_001, 123_457])
def test_envelope_keeps_first_last_and_every_extreme(n):
    rng = np.random.default_rng(n)
    a, b = rng.normal(size=n), np.cumsum(rng.normal(size=n))
    keep = envelope(n, a, b)
    assert keep[0] == 0 and keep[-1] == n - 1
    assert np.all(np.diff(keep) > 0)
    assert len(keep) <= MAX_POINTS + 6
    for curve in (a, b):
        assert curve[keep].max() == curve.max() and curve[keep].min() == curve.min()
        assert curve.argmax() in keep and curve.argmin() in keep


@pytest.mark.parametrize(("n", "m"), [(2_001, 2), (60_001, 2), (60_001, 3)])
def test_plots_are_written(tmp_path, n, m):
    result = synthetic(n, m)
    plot_run(result, tmp_path, u_max=[100.0, 100.0], title="t")
    plot_error_overlay({"a": result, "b": synthetic(n // 2 + 1, m)}, tmp_path / "o.png")
    for name in ("path.png", "voltages.png", "error.png", "o.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_long_run_draws_its_peak(tmp_path):
    result = synthetic(100_001)
    fig, ax = figure((7, 4))
    from tdbs.plots import _line

    (line,) = _line(ax, result.t, 1e3 * result.error_norm)
    assert len(line.get_ydata()) <= MAX_POINTS + 6
    assert line.get_ydata().max() == 50.0
    save_png(fig, tmp_path / "e.png")


def test_plots_return_their_figures_and_write_only_when_asked(tmp_path):
    result = synthetic(2_001)
    figures = plot_run(result, u_max=[100.0, 100.0])
    assert set(figures) == {"path", "voltages", "error"} and list(tmp_path.iterdir()) == []
    assert len(figures["error"].axes) == 2                  # linear and log views
    assert figures["error"].axes[1].get_yscale() == "log"
    plot_run(result, tmp_path, format="svg")
    assert (tmp_path / "error.svg").read_text().lstrip().startswith("<?xml")
