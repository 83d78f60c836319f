"""A study's inputs by content (tdbs/bundle.py), without a cluster: a case packed on the
client runs on a "worker" (the function a Dask worker runs, in this process) after the
client's files are gone, from the worker's cache, and gives the client's row; the cache is
written once; the digest follows the content; a shipped robot's name is the client's."""

import os
import shutil

import pytest
from conftest import CONFIGS, ELBOW

from tdbs import _shipped, bundle
from tdbs.batch import run_batch
from tdbs.sweep import Case
from tdbs.workers import _run_batch_remote

SHORT = (("simulation.duration", 0.05), ("output.plots", False))
VOLATILE = ("wall_time_s", "real_time_factor")


def _client(tmp_path, robot: str = "arm"):
    """A config and (with ``robot='arm'``) its robot folder beside it, outside the checkout."""
    client = tmp_path / "client"
    client.mkdir()
    if robot == "arm":
        shutil.copytree(ELBOW, client / "arm")
    text = (CONFIGS / "elbow.yaml").read_text().replace("robot: ../robots/elbow",
                                                        f"robot: {robot}")
    assert f"robot: {robot}" in text
    (client / "study.yaml").write_text(text)
    return client


def _figures(row):
    return {k: v for k, v in row.items() if k not in VOLATILE}


def test_a_case_runs_from_its_bundle_when_the_client_files_are_gone(tmp_path, monkeypatch):
    monkeypatch.setenv("TDBS_CACHE_DIR", str(tmp_path / "worker-cache"))
    client = _client(tmp_path)
    case = Case(str(client / "study.yaml"), SHORT + (("controller.rho", 7.0),), "rho=7")
    local = run_batch([case], None, False)[0]
    assert local["status"] == "ok", local
    config, packed = bundle.for_case(case)
    names = {os.path.relpath(p, client) for p, _ in packed.files}
    assert names == {"study.yaml", "arm/robot.yaml", "arm/elbow.urdf", "arm/actuators.yaml"}
    shutil.rmtree(client)                       # the worker cannot see the client's folder
    assert not (client / "study.yaml").exists()
    remote, notices = _run_batch_remote([(Case(config, case.overrides, case.name),
                                          packed.digest)], {packed.digest: packed}, False, False)
    (row, files), = remote
    assert all(isinstance(n, Warning) for n in notices)
    assert files == {}
    assert _figures(row) == _figures(local)     # the same figures, bit for bit
    root = bundle.cache_root() / packed.digest
    assert root.is_dir()
    assert packed.local(client / "arm" / "elbow.urdf", root).read_bytes() == \
        (ELBOW / "elbow.urdf").read_bytes()


def test_the_worker_cache_is_written_once_and_named_by_the_content(tmp_path):
    client = _client(tmp_path)
    case = Case(str(client / "study.yaml"), SHORT, "a")
    _, first = bundle.for_case(case)
    cache = tmp_path / "cache"
    root = first.unpack(cache)
    index = next(p for p in root.iterdir() if p.name.startswith(".tdbs"))
    stamp = index.stat().st_mtime_ns
    assert first.unpack(cache) == root and index.stat().st_mtime_ns == stamp
    assert [p.name for p in cache.iterdir()] == [first.digest]     # no scratch left behind
    assert bundle.for_case(case)[1].digest == first.digest          # same files, same name
    urdf = client / "arm" / "elbow.urdf"
    urdf.write_text(urdf.read_text().replace('<mass value="6"/>', '<mass value="7"/>'))
    _, edited = bundle.for_case(case)
    assert edited.digest != first.digest
    assert edited.unpack(cache) != root and len(list(cache.iterdir())) == 2
    # a copy damaged since (by hand, a full disk): found out by the next process, made again
    copy = first.local(urdf, root)
    copy.write_text("damaged")
    bundle._CHECKED.clear()                                         # a new worker process
    assert first.unpack(cache) == root
    assert copy.read_bytes() == dict(first.files)[str(urdf)]


def test_an_input_that_cannot_be_read_is_named(tmp_path, monkeypatch):
    from pathlib import Path

    from tdbs.errors import ConfigError

    client = _client(tmp_path)
    urdf = client / "arm" / "elbow.urdf"
    read = Path.read_bytes

    def refused(self):
        if self == urdf:
            raise PermissionError(13, "Permission denied")
        return read(self)

    monkeypatch.setattr(Path, "read_bytes", refused)
    with pytest.raises(ConfigError, match="Permission denied") as caught:
        bundle.for_case(Case(str(client / "study.yaml"), SHORT, "a"))
    assert caught.value.file == str(urdf)


def test_a_shipped_robot_name_is_the_clients_robot(tmp_path, monkeypatch):
    """``robot: elbow`` (a shipped robot's name) on a worker whose own tdbs ships no such
    robot: the client's folder, from the bundle, serves the name."""
    from tdbs.config import load_config

    client = _client(tmp_path, robot="elbow")
    config, packed = bundle.for_case(Case(str(client / "study.yaml"), SHORT, "a"))
    shipped = _shipped.folder("robots").resolve()
    assert {os.path.relpath(p, shipped) for p, _ in packed.files
            if p.startswith(str(shipped))} == {"elbow/robot.yaml", "elbow/elbow.urdf",
                                                "elbow/actuators.yaml"}
    root = packed.unpack(tmp_path / "cache")
    monkeypatch.setattr(_shipped, "_PACKAGE", tmp_path / "no-tdbs-here" / "tdbs")
    assert _shipped.folder("robots") is None                       # this "worker" ships none
    with packed.serving(root):
        loaded = load_config(packed.local(config, root))
        assert loaded.robot_path == packed.local(shipped / "elbow", root)
    with pytest.raises(Exception, match="robot folder not found"):
        load_config(packed.local(config, root))                    # outside: not served


def test_paths_into_the_bundle_are_turned_back_into_the_clients(tmp_path):
    packed = bundle.Bundle((("/home/u/study.yaml", b"robot: arm\n"),))
    root = tmp_path / "cache" / packed.digest
    local = packed.local("/home/u/study.yaml", root)
    assert local == root / "home" / "u" / "study.yaml"
    row = {"message": f"robot folder not found: {root}/home/u/arm",
           "model_files": {f"{root}/home/u/arm/robot.yaml": "ab"}, "list": [str(local)]}
    assert packed.to_client(row, root) == {
        "message": "robot folder not found: /home/u/arm",
        "model_files": {"/home/u/arm/robot.yaml": "ab"}, "list": ["/home/u/study.yaml"]}
    assert packed.text_to_client(f'"{local}"'.encode(), root) == b'"/home/u/study.yaml"'


def test_a_studys_bundle_is_sent_once_for_all_its_cases(tmp_path):
    """A Dask runner makes and scatters one bundle for the 50 samples of a Monte Carlo (and
    for the later generations of a tuning, which reuse the runner), one more for a case
    whose robot is overridden."""
    from tdbs.montecarlo import make_samples
    from tdbs.workers import DaskRunner

    scattered = []

    class Client:                                   # what the runner asks of Dask's client
        def scatter(self, data, broadcast, hash):
            assert broadcast is True
            scattered.append(data)
            return f"future {len(scattered)}"

        def close(self):
            pass

    runner = DaskRunner("tcp://nowhere:8786")
    runner._client = Client()
    _, cases, _ = make_samples(CONFIGS / "elbow_montecarlo.yaml", 50, 0, SHORT)
    shipped = [runner._ship(case) for case in cases]
    assert len(scattered) == 1
    assert {digest for _, digest, _ in shipped} == {scattered[0].digest}
    assert all(c.config == str((CONFIGS / "elbow_montecarlo.yaml").resolve())
               for c, _, _ in shipped)
    assert [c.overrides for c, _, _ in shipped] == [c.overrides for c in cases]
    other = Case(cases[0].config, (*cases[0].overrides, ("robot", "planar3")), "p")
    assert runner._ship(other)[1] != scattered[0].digest and len(scattered) == 2
    runner.close()
