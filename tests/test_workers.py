"""Studies on a real Dask cluster one of whose workers does not share the client's disk: a
`dask scheduler` and two `dask worker`s started as processes on loopback, one of them in its
own mount namespace with the client's study folder and tdbs's shipped configs and robots
hidden under empty tmpfs mounts (what a worker on another machine sees of them: nothing).
The tables are byte-identical to --jobs 1 (Monte Carlo by path and by a shipped config's
name, sweep, tune, compare); each bundle of inputs is written once into the unseeing worker's
cache; kept runs come back naming the client's paths.

Slow (about a minute: the processes' start and a few dozen short runs): CI's slow stage. Needs
root and unshare(1) (CI runs as root); skipped, saying why, where the namespace cannot be
made.
"""

import csv
import io
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import CONFIGS, ELBOW

from tdbs import _shipped
from tdbs.montecarlo import run_montecarlo
from tdbs.sweep import make_cases, run_sweep

distributed = pytest.importorskip("distributed")

pytestmark = pytest.mark.slow

SHORT = [("simulation.duration", 0.3)]
#: a worker that has not joined by then never will (its start on a loaded 2-core machine)
JOIN_S = 180


def _namespace_possible() -> str | None:
    """Why a worker cannot have its own mount namespace here, or None."""
    if not sys.platform.startswith("linux"):
        return "mount namespaces are Linux's"
    if shutil.which("unshare") is None:
        return "unshare(1) is not installed (util-linux)"
    probe = subprocess.run(["unshare", "--mount", "--propagation", "private", "sh", "-c",
                            "mount -t tmpfs probe /mnt"], capture_output=True, text=True,
                           timeout=60)
    if probe.returncode:
        return f"unshare --mount is not allowed here: {probe.stderr.strip()[:200]}"
    return None


def _start(args, log: Path, env=None) -> subprocess.Popen:
    return subprocess.Popen(args, stdout=log.open("wb"), stderr=subprocess.STDOUT,
                            env=env, start_new_session=True)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """``(address, client folder, hidden worker's cache, run(fn, *args) on the hidden
    worker)``: a scheduler and two workers, one of which cannot see the client folder nor
    the shipped configs and robots (the other sees the same disk as the client)."""
    why = _namespace_possible()
    if why:
        pytest.skip(f"no worker in its own mount namespace: {why}")
    from tdbs.kernel.build import kernel_dir

    root = tmp_path_factory.mktemp("cluster")
    client, cache = root / "client", root / "hidden-cache"
    client.mkdir()
    scheduler_file = root / "scheduler.json"
    hidden = [str(client)] + [str(_shipped.folder(k)) for k in ("configs", "robots")]
    env = {**os.environ, "TDBS_KERNEL_DIR": str(kernel_dir()),
           "PYTHONPATH": os.pathsep.join(sys.path)}
    env.pop("TDBS_SCHEDULER", None)
    worker = [sys.executable, "-m", "distributed.cli.dask_worker", "--no-nanny",
              "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard"]
    processes = [_start([sys.executable, "-m", "distributed.cli.dask_scheduler",
                         "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                         "--scheduler-file", str(scheduler_file)], root / "scheduler.log")]
    try:
        deadline = time.monotonic() + JOIN_S
        while not scheduler_file.is_file() and time.monotonic() < deadline:
            assert processes[0].poll() is None, (root / "scheduler.log").read_text()[-2000:]
            time.sleep(0.2)
        address = json.loads(scheduler_file.read_text())["address"]
        mounts = "; ".join(f'mount -t tmpfs hidden "${i + 1}"' for i in range(len(hidden)))
        processes.append(_start(
            ["unshare", "--mount", "--propagation", "private", "sh", "-c",
             f"set -e; {mounts}; shift {len(hidden)}; exec \"$@\"", "sh", *hidden,
             *worker, address], root / "hidden-worker.log",
            {**env, "TDBS_CACHE_DIR": str(cache)}))
        with distributed.Client(address, set_as_default=False) as c:
            c.wait_for_workers(1, timeout=JOIN_S)
            unseeing = list(c.scheduler_info()["workers"])
            processes.append(_start([*worker, address], root / "worker.log",
                                    {**env, "TDBS_CACHE_DIR": str(root / "seeing-cache")}))
            c.wait_for_workers(2, timeout=JOIN_S)

            def on_worker(fn, *args):
                return c.submit(fn, *args, pure=False, workers=unseeing,
                                allow_other_workers=False).result(timeout=120)

            yield address, client, cache, on_worker
            c.shutdown()                      # the scheduler and its workers, cleanly
    finally:
        for process in processes:
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def _study_inputs(client: Path) -> dict[str, Path]:
    """In the client's folder: a Monte Carlo config with its robot by path beside it, and a
    sweep config naming a shipped robot (``robot: elbow``)."""
    shutil.copytree(ELBOW, client / "arm", dirs_exist_ok=True)
    montecarlo = (CONFIGS / "elbow_montecarlo.yaml").read_text()
    (client / "mc.yaml").write_text(montecarlo.replace("robot: ../robots/elbow",
                                                       "robot: arm"))
    (client / "named.yaml").write_text((CONFIGS / "elbow.yaml").read_text().replace(
        "robot: ../robots/elbow", "robot: elbow"))
    return {"mc": client / "mc.yaml", "named": client / "named.yaml"}


def _bundles(cache: Path) -> set[str]:
    folder = cache / "bundles"
    return {p.name for p in folder.iterdir()} if folder.is_dir() else set()


def test_the_worker_cannot_see_the_clients_files(cluster):
    address, client, cache, on_worker = cluster
    (client / "here.txt").write_text("the client's\n")
    assert on_worker(os.path.exists, str(client / "here.txt")) is False
    assert on_worker(os.listdir, str(_shipped.folder("configs"))) == []
    assert on_worker(os.path.exists, str(CONFIGS / "elbow.yaml")) is False
    assert on_worker(os.path.exists, str(Path(_shipped.__file__))) is True   # tdbs itself


def test_a_montecarlo_by_path_and_by_name_gives_the_local_table(cluster, tmp_path):
    address, client, cache, on_worker = cluster
    paths = _study_inputs(client)
    before = _bundles(cache)
    for config, keep in ((paths["mc"], False), ("elbow_montecarlo", True)):
        local = run_montecarlo(config, tmp_path / "local", samples=8, seed=4, fixed=SHORT,
                               jobs=1, force=True)
        remote = run_montecarlo(config, tmp_path / "dask", samples=8, seed=4, fixed=SHORT,
                                scheduler=address, force=True, keep_runs=keep)
        assert [r["status"] for r in remote["table"]] == ["ok"] * 8, list(remote["table"])
        assert (tmp_path / "dask" / "montecarlo.csv").read_bytes() == \
            (tmp_path / "local" / "montecarlo.csv").read_bytes()
        assert remote["statistics"] == local["statistics"]
    # each config's inputs are one bundle, unpacked once on the worker that cannot see them
    # (each study gave it samples: the first batches go to both idle workers)
    made = _bundles(cache) - before
    assert len(made) == 2, made
    run_montecarlo(paths["mc"], tmp_path / "again", samples=3, seed=5, fixed=SHORT,
                   scheduler=address)
    assert _bundles(cache) - before == made
    # the kept runs came back into the client's folder, naming the client's files
    for sample in (tmp_path / "dask").glob("sample_*"):
        summary = json.loads((sample / "summary.json").read_text())
        assert summary["robot_path"] == str((CONFIGS.parent / "robots" / "elbow").resolve())
        assert set(summary["model_files"]) == {str(CONFIGS / "elbow_montecarlo.yaml"), *(
            str(CONFIGS.parent / "robots" / "elbow" / f)
            for f in ("robot.yaml", "elbow.urdf", "actuators.yaml"))}
        texts = [*sample.glob("*.json"), *sample.glob("*.yaml")]
        assert {t.name for t in texts} >= {"summary.json", "manifest.json"}
        for text in texts:
            assert "bundles" not in text.read_text(), text


def test_a_sweep_of_two_configs_one_naming_a_shipped_robot(cluster, tmp_path):
    address, client, cache, on_worker = cluster
    paths = _study_inputs(client)
    cases = make_cases([str(paths["named"]), str(paths["mc"])], ["controller.rho=5,10"],
                       ["simulation.duration=0.3", "output.plots=false"])
    run_sweep(cases, tmp_path / "local", jobs=1)
    table = run_sweep(cases, tmp_path / "dask", scheduler=address)
    assert [r["status"] for r in table] == ["ok"] * 4, table

    def figures(folder):
        text = (folder / "sweep.csv").read_text()
        return [{k: v for k, v in row.items() if k not in ("wall_time_s", "real_time_factor")}
                for row in csv.DictReader(io.StringIO(text))]

    assert figures(tmp_path / "dask") == figures(tmp_path / "local")


def test_a_notice_given_on_a_worker_is_said_once_by_the_client(cluster, tmp_path):
    """The class: a notice given on a Dask worker went to the worker's log only (raw, with
    its source line); it comes back with the rows and the client says it once."""
    import warnings

    from tdbs.errors import RunNotice

    address, client, cache, on_worker = cluster
    paths = _study_inputs(client)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_montecarlo(paths["mc"], tmp_path / "dask", samples=6, seed=4,
                       fixed=[("simulation.duration", 0.0503)], scheduler=address)
    said = [str(w.message) for w in caught if issubclass(w.category, RunNotice)]
    assert len(said) == 1 and "50.3 control periods" in said[0], said


def test_a_tuning_and_a_comparison_give_the_local_tables(cluster, tmp_path):
    """A tuning's generations on one kept connection (and its bundle sent once), and a
    comparison of the paper's two laws: the local tables."""
    from tdbs.compare import run_compare
    from tdbs.tune import tune

    address, client, cache, on_worker = cluster
    paths = _study_inputs(client)
    for where, options in (("local", {"jobs": 1}), ("dask", {"scheduler": address})):
        tune(paths["named"], tmp_path / f"tune_{where}", trials=30, seed=2, fixed=SHORT,
             **options)
        run_compare(paths["mc"], ["law34", "law36"], tmp_path / f"compare_{where}",
                    sets=["simulation.duration=0.3"], **options)
    assert (tmp_path / "tune_dask" / "trials.csv").read_bytes() == \
        (tmp_path / "tune_local" / "trials.csv").read_bytes()
    assert (tmp_path / "tune_dask" / "tuned.yaml").read_bytes() == \
        (tmp_path / "tune_local" / "tuned.yaml").read_bytes()

    def figures(folder):
        text = (folder / "compare.csv").read_text()
        return [{k: v for k, v in row.items() if k != "wall_time_s"}
                for row in csv.DictReader(io.StringIO(text))]

    rows = figures(tmp_path / "compare_dask")
    assert [r["status"] for r in rows] == ["ok", "ok"], rows
    assert rows == figures(tmp_path / "compare_local")
