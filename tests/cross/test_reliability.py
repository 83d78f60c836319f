"""Nothing is lost: interrupted and diverging runs keep their data, writes are atomic,
unreachable paths are refused before the run, configs cannot run code."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import CONFIGS, REPO

from tdbs import TaskError, build, load_config
from tdbs.cli import main
from tdbs.errors import ConfigError
from tdbs.model.urdf import resolve_uri
from tdbs.results import Result, atomic_write


def _start_long_run(out):
    # a periodic save every 10 ms of wall time (at most one per 256 control periods): its
    # checkpoint tells the test that the loop is running and has simulated > 100 steps
    return subprocess.Popen(
        [sys.executable, "-m", "tdbs.cli", "run", str(CONFIGS / "elbow.yaml"), "--out",
         str(out), "--no-plots", "--set", "simulation.duration=600",
         "--set", "output.checkpoint_every=0.01"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)


def _wait_for(path_glob_root, pattern, count, proc, hang=600.0):
    """Wait until ``pattern`` matches ``count`` files under ``path_glob_root``, however slow
    the machine; ``hang`` [s] only catches a process that never gets there."""
    deadline = time.monotonic() + hang
    while len(list(path_glob_root.glob(pattern))) < count:
        if proc.poll() is not None:
            raise AssertionError(f"the process ended first: {proc.communicate()[1]}")
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError(f"{pattern} did not appear {count} times in {hang} s")
        time.sleep(0.1)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_stops_the_run_and_saves_results(tmp_path, sig):
    out = tmp_path / "run"
    proc = _start_long_run(out)
    _wait_for(out, "checkpoint.json", 1, proc)   # 256 steps run, the handlers installed
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=600)      # only a hang takes this long
    assert proc.returncode == 130, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    result = Result.load(out)
    # some simulated time was kept, consistent with the summary
    assert result.t.size == summary["steps"] > 100
    assert np.all(np.isfinite(result.q))
    assert "Traceback" not in stderr
    # the interrupted run goes on from where it stopped (tests/test_continuation.py: bit for bit)
    until = result.t[-1] + 0.2
    assert main(["continue", str(out), "--until", str(until), "--no-plots"]) == 0
    continued = Result.load(out)
    assert continued.t[-1] == pytest.approx(until)
    assert np.allclose(np.diff(continued.t), 1e-3) and continued.t.size == result.t.size + 200
    assert np.array_equal(continued.q[:result.t.size], result.q)


def test_divergence_stops_with_status_and_keeps_data(tmp_path):
    out = tmp_path / "run"
    # a 0.5 mm bound is crossed in the start-up transient (max 2 mm, docs/reproduction.md)
    code = main(["run", str(CONFIGS / "elbow.yaml"), "--out", str(out), "--no-plots",
                 "--set", "simulation.max_error=0.0005"])
    assert code == 11
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "diverged" and "exceeds the bound" in summary["message"]
    result = Result.load(out)
    assert 0 < result.t.size < 10001 and result.error_norm.max() <= 0.0005


def test_atomic_write_leaves_nothing_behind_on_failure(tmp_path):
    target = tmp_path / "result.npz"
    target.write_bytes(b"previous complete file")

    def write_half_then_fail(f):
        f.write(b"half")
        raise OSError("disk full")

    with pytest.raises(OSError):
        atomic_write(target, write_half_then_fail)
    assert target.read_bytes() == b"previous complete file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.npz"]


def test_unreachable_path_is_refused_before_the_run():
    # a line leaving the 2 m reach of the elbow at x = 2 m, i.e. at t = 5 s
    sets = [("trajectory", {"type": "line", "start": [1.5, 0.0], "velocity": [0.1, 0.0]}),
            ("simulation.initial.q_guess", [0.5, -1.0])]
    with pytest.raises(TaskError) as info:
        build(load_config(CONFIGS / "elbow.yaml", sets))
    err = info.value
    assert 5.0 <= err.time <= 5.1 and "reachable workspace" in str(err)
    assert "elbow.yaml" in str(err)


def test_yaml_cannot_run_code(tmp_path):
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.yaml"
    path.write_text(f"robot: !!python/object/apply:os.system ['touch {marker}']\n")
    with pytest.raises(ConfigError):
        load_config(path)
    assert not marker.exists()


def test_package_uris_stay_inside_the_package_folders(tmp_path):
    pkg = tmp_path / "pkgs"
    (pkg / "arm" / "meshes").mkdir(parents=True)
    (pkg / "arm" / "meshes" / "link.stl").write_text("solid x\nendsolid x\n")
    (tmp_path / "secret.stl").write_text("outside")
    assert resolve_uri("package://arm/meshes/link.stl", tmp_path, [pkg]) == \
        (pkg / "arm" / "meshes" / "link.stl").resolve()
    assert resolve_uri("package://arm/../../secret.stl", tmp_path, [pkg]) is None
    assert resolve_uri("package://arm/missing.stl", tmp_path, [pkg]) is None


@pytest.mark.slow
def test_a_long_sweep_leaks_no_processes_or_files(tmp_path):
    psutil = pytest.importorskip("psutil")
    me = psutil.Process()
    common = ["--set", "simulation.duration=0.05", "--set", "output.plots=false", "--jobs", "2"]
    # a small sweep first, so that what stays open by design (matplotlib's font cache) is open
    assert main(["sweep", str(CONFIGS / "elbow.yaml"), "--set", "controller.rho=5,6",
                 "--out", str(tmp_path / "warm"), *common]) == 0
    children_before = len(me.children(recursive=True))
    files_before = len(me.open_files())
    fds_before = len(os.listdir("/proc/self/fd")) if Path("/proc/self/fd").exists() else None
    values = ",".join(f"{5 + 0.1 * i:.1f}" for i in range(200))
    code = main(["sweep", str(CONFIGS / "elbow.yaml"), "--set", f"controller.rho={values}",
                 "--out", str(tmp_path / "sweep"), *common])
    assert code == 0
    table = json.loads((tmp_path / "sweep" / "sweep.json").read_text())
    assert len(table) == 200 and all(row["status"] == "ok" for row in table)
    deadline = time.monotonic() + 300      # the workers exit as they are reaped; a limit
    while len(me.children(recursive=True)) > children_before \
            and time.monotonic() < deadline:    # only for one that stays
        time.sleep(0.1)
    assert len(me.children(recursive=True)) == children_before
    assert len(me.open_files()) == files_before
    if fds_before is not None:
        assert len(os.listdir("/proc/self/fd")) <= fds_before


def test_outputs_are_readable_like_ordinary_files(tmp_path):
    old = os.umask(0o022)
    try:
        atomic_write(tmp_path / "summary.json", lambda f: f.write(b"{}"))
    finally:
        os.umask(old)
    assert (tmp_path / "summary.json").stat().st_mode & 0o777 == 0o644


@pytest.mark.parametrize("command", ["sweep", "montecarlo"])
def test_sigterm_stops_a_parallel_study_its_workers_and_writes_the_table(tmp_path, command):
    """SIGTERM to `tdbs sweep` / `tdbs montecarlo` with 2 workers while both simulate: exit
    130, the table of the cases is written, and the workers are killed, not waited for: none
    outlives the parent to finish its case (issue #13)."""
    psutil = pytest.importorskip("psutil")
    out = tmp_path / "study"
    if command == "sweep":
        argv = ["sweep", str(CONFIGS / "elbow.yaml"), "--set", "controller.rho=5,6,7,8",
                "--set", "output.plots=false"]
    else:
        argv = ["montecarlo", str(CONFIGS / "elbow_montecarlo.yaml"), "--samples", "6",
                "--seed", "1", "--keep-runs"]
    # each case saves itself every 10 ms of wall time (at most once per 256 control
    # periods) into its folder: two checkpoints say that both workers are simulating
    proc = subprocess.Popen([sys.executable, "-m", "tdbs.cli", *argv, "--out", str(out),
                             "--jobs", "2", "--set", "simulation.duration=120",
                             "--set", "output.checkpoint_every=0.01"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    parent = psutil.Process(proc.pid)
    _wait_for(out, "*/checkpoint.json", 2, proc)
    workers = [p for p in parent.children(recursive=True)
               if "resource_tracker" not in " ".join(p.cmdline())]
    assert len(workers) >= 2, "the study did not start its workers"
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=600)              # only a hang takes this long
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    deadline = time.monotonic() + 600                           # only a hang takes this long
    while any(_running(p, psutil) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    alive = [p for p in workers if _running(p, psutil)]
    assert alive == [], f"workers outlived the parent: {alive}"
    # ... and none went on to finish its case (120 s simulated) after the parent had gone
    assert {json.loads(f.read_text())["status"] for f in out.glob("*/summary.json")} \
        == {"interrupted"}
    table = out / ("sweep.csv" if command == "sweep" else "montecarlo.csv")
    assert table.exists()
    rows = table.read_text().splitlines()[1:]
    assert len(rows) == (4 if command == "sweep" else 6)
    assert all(",interrupted," in row for row in rows)      # none could finish its 120 s


def _running(process, psutil) -> bool:
    """Whether ``process`` still runs (an exited one not yet reaped, a zombie, does not)."""
    try:
        return process.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def test_a_failed_save_leaves_the_earlier_run_whole(tmp_path):
    """A `--force` re-run whose save hits a file-size limit (EFBIG, as a full disk gives
    ENOSPC): exit 14, one line, and the earlier run's files, checkpoint included, unchanged
    (issue #13: the checkpoint used to be deleted first)."""
    import resource

    out = tmp_path / "run"
    assert main(["run", str(CONFIGS / "elbow.yaml"), "--out", str(out), "--no-plots",
                 "--set", "simulation.duration=0.2"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert "checkpoint.json" in before

    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, 100_000))   # bytes per file

    done = subprocess.run(
        [sys.executable, "-m", "tdbs.cli", "run", str(CONFIGS / "elbow.yaml"), "--out",
         str(out), "--no-plots", "--force", "--set", "simulation.duration=20",
         "--set", "output.checkpoint_every=0"],   # one save, at the end, however slow the run
        capture_output=True, text=True, cwd=REPO, preexec_fn=limit, timeout=120)
    assert done.returncode == 14, done.stderr
    assert "cannot write the results" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    after = {p.name: p.read_bytes() for p in out.iterdir()}
    assert after == before                      # no temporary file left either


@pytest.mark.parametrize("where", ["a file", "/dev/null"])
def test_an_output_that_cannot_hold_a_run_is_refused_before_it_runs(tmp_path, capsys, where):
    out = Path("/dev/null") if where == "/dev/null" else tmp_path / "file"
    if where == "a file":
        out.write_text("x")
    assert main(["run", str(CONFIGS / "elbow.yaml"), "--out", str(out)]) == 14
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "is a file, not a folder" in err
    if where == "a file":
        assert out.read_text() == "x"


def test_a_read_only_folder_is_refused_before_it_runs(tmp_path, capsys):
    """`--out` under a folder that cannot be written: exit 14 at once, one line, nothing
    made. Root writes through permissions, so as root (CI) the folder is a read-only tmpfs."""
    import os

    locked = tmp_path / "locked"
    locked.mkdir()
    mounted = False
    if os.geteuid() == 0:
        mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs",
                                  str(locked)], capture_output=True).returncode == 0
        if not mounted:
            pytest.skip("running as root without the right to mount a read-only tmpfs")
    else:
        locked.chmod(0o555)
    try:
        code = main(["run", str(CONFIGS / "elbow.yaml"), "--out", str(locked / "run"),
                     "--no-plots"])
        err = capsys.readouterr().err
        assert code == 14, err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "cannot write here:" in lines[0], lines
        assert ("Read-only file system" if mounted else "Permission denied") in lines[0]
        assert str(locked / "run") in lines[0]
        assert list(locked.iterdir()) == []
    finally:
        if mounted:
            subprocess.run(["umount", str(locked)], check=True)
        else:
            locked.chmod(0o755)
