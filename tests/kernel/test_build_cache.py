"""A broken compiled backend never takes a run down (issue 20).

The cache of built modules is faked here (no real build): a truncated shared library (which
kills the process that loads it with SIGBUS), a file that is no shared library, a compiler
that writes garbage or nothing, a cache folder that is a file or read-only. Each time the run
goes on in Python with one notice, ``tdbs kernel status`` says "damaged", and ``tdbs kernel
build`` rebuilds or fails with the right exit code, naming the reason or the folder.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import CONFIGS, REPO

from tdbs import kernel
from tdbs.cli import main
from tdbs.errors import BackendNotice, KernelError
from tdbs.kernel import check as check_module
from tdbs.kernel.build import build_key, module_path


def _a_real_extension() -> Path:
    """The smallest compiled extension numpy ships: a real ELF shared library."""
    root = Path(np.__file__).parent
    found = sorted(root.rglob("*.so"), key=lambda p: p.stat().st_size)
    if not found:
        pytest.skip("numpy has no compiled extension file here (not Linux?)")
    return found[len(found) // 2]


@pytest.fixture
def fake_cache(tmp_path, monkeypatch):
    """A private, empty kernel folder; the backend looked for again there."""
    monkeypatch.setenv("TDBS_KERNEL_DIR", str(tmp_path / "kernel"))
    monkeypatch.delenv("TDBS_KERNEL", raising=False)
    monkeypatch.setattr(kernel, "_loaded", None)
    monkeypatch.setattr(kernel, "_damage", None)
    monkeypatch.setattr(kernel, "_reported", set())
    return tmp_path / "kernel"


def _plant_module(content: bytes, *, record: str = "matching") -> Path:
    """Put ``content`` where the module is looked for, with a record that matches it, that
    describes another (longer) file, or none."""
    path = module_path()
    path.parent.mkdir(parents=True)
    path.write_bytes(content)
    if record == "matching":
        check_module.write_record(path, build_key())
    elif record == "longer":
        check_module.write_record(path, build_key())
        data = json.loads(check_module.record_path(path).read_text())
        data["size"] += 1000
        check_module.record_path(path).write_text(json.dumps(data))
    return path


def _truncated() -> bytes:
    data = _a_real_extension().read_bytes()
    return data[: len(data) // 2]


def _one_notice(caught) -> str:
    notices = [str(w.message) for w in caught if issubclass(w.category, BackendNotice)]
    assert len(notices) == 1, notices
    return notices[0]


@pytest.mark.parametrize("content, record, why", [
    (_truncated, "matching", "crashed a trial process"),
    (_truncated, "longer", "truncated or changed"),
    (lambda: b"not a shared library\n" * 100, "matching", "a trial load failed"),
    (lambda: b"\x7fELF" + os.urandom(4000), "matching", "a trial load failed"),
    (lambda: b"\x7fELF" + os.urandom(4000), "none", "no valid build record"),
], ids=["truncated", "truncated-after-the-record", "not-ELF", "garbage-ELF", "no-record"])
def test_a_damaged_module_is_reported_once_and_python_runs(fake_cache, elbow_estimated,
                                                           content, record, why, recwarn):
    from tdbs import TDCBackstepping

    data = content()
    path = _plant_module(data, record=record)
    if why == "crashed a trial process":
        # the file really kills a process that loads it (SIGBUS or SIGSEGV): tried in a child
        done = subprocess.run([sys.executable, "-m", "tdbs.kernel.probe", str(path)],
                              capture_output=True)
        assert done.returncode != 0
        if done.returncode > 0:
            why = "a trial load failed"          # this loader refused it without a crash
    assert not kernel.available()
    notice = _one_notice(recwarn.list)
    assert why in notice and str(path.parent) in notice
    assert "the Python code runs; rebuild with 'tdbs kernel build --force'" in notice
    # once per process: more controllers, no more notices
    recwarn.clear()
    for _ in range(2):
        controller = TDCBackstepping.law34(elbow_estimated)
        assert controller.backend == "python"
        assert controller.backend_note == "is damaged (see 'tdbs kernel status')"
    assert [w for w in recwarn.list if issubclass(w.category, BackendNotice)] == []
    status = kernel.status()
    assert status.startswith("damaged (") and why in status
    with pytest.raises(KernelError, match="damaged"):
        TDCBackstepping.law34(elbow_estimated, backend="compiled")


def test_the_trial_runs_once_per_file(fake_cache, monkeypatch):
    path = _plant_module(b"not a shared library\n", record="matching")
    sha = check_module.file_sha256(path)
    calls = []
    real = check_module.probe
    monkeypatch.setattr(check_module, "probe", lambda *a: calls.append(a) or real(*a))
    first = check_module.check(path, build_key())
    assert first.startswith("a trial load failed") and len(calls) == 1
    assert json.loads(check_module.verdict_path(path, sha).read_text())["ok"] is False
    assert check_module.check(path, build_key()) == first and len(calls) == 1   # cached
    path.write_bytes(b"another file\n")                 # changed: the record no longer fits
    check_module.write_record(path, build_key())
    assert check_module.check(path, build_key()).startswith("a trial load failed")
    assert len(calls) == 2


def test_a_run_with_a_truncated_module_goes_on_in_python(fake_cache, tmp_path):
    """The whole command, in its own process: before the check, this was SIGBUS (exit 135)."""
    path = _plant_module(_truncated(), record="matching")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(REPO), *filter(None, [os.environ.get("PYTHONPATH")])])}
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "tdbs", "run", str(CONFIGS / "elbow.yaml"),
                           "--set", "simulation.duration=0.2", "--no-plots", "--out", str(out)],
                          capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    notes = [ln for ln in done.stderr.splitlines() if "is damaged" in ln]
    assert len(notes) == 1 and notes[0].startswith("tdbs: note: the compiled backend in "
                                                   f"{path.parent} is damaged (")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["backend"]["controller"] == "python"
    status = subprocess.run([sys.executable, "-m", "tdbs", "kernel", "status"],
                            capture_output=True, text=True, env=env)
    assert status.returncode == 0 and "compiled backend: damaged (" in status.stdout


def _fake_compiler(folder: Path, body: str) -> str:
    script = folder / "fake-cxx"
    script.write_text("#!/bin/sh\n" + body)
    script.chmod(0o755)
    return str(script)


#: a compiler that exits 0 and writes random bytes where it was told to write
GARBAGE = ('out=""\nwhile [ $# -gt 0 ]; do [ "$1" = "-o" ] && out="$2"; shift; done\n'
           'head -c 5000 /dev/urandom > "$out"\n')


@pytest.fixture
def headers():
    pytest.importorskip("pybind11", reason='the build extra is not installed: pip install '
                                           '".[kernel]"')


@pytest.mark.parametrize("compiler, message", [
    ("/bin/true", "exited 0 but wrote no object file for"),
    ("garbage", "the module the compiler wrote fails its trial: a trial load failed"),
])
def test_a_compiler_that_writes_no_module_is_a_kernel_error(fake_cache, tmp_path, monkeypatch,
                                                            capsys, headers, compiler,
                                                            message):
    if compiler == "garbage":
        compiler = _fake_compiler(tmp_path, GARBAGE)
    elif not Path(compiler).exists():
        pytest.skip(f"{compiler} is not on this machine")
    monkeypatch.setenv("CXX", compiler)
    assert main(["kernel", "build"]) == 13
    err = capsys.readouterr().err
    assert err.startswith("tdbs: error: ") and message in err
    assert not module_path().exists()                   # nothing bad left where runs look
    assert kernel.status().startswith("not built")


def test_build_rebuilds_a_damaged_module_instead_of_saying_already_built(fake_cache, capsys,
                                                                        monkeypatch, headers):
    _plant_module(b"not a shared library\n", record="matching")
    monkeypatch.setenv("CXX", "/bin/true")      # the rebuild is tried (and fails at once)
    assert main(["kernel", "build"]) == 13
    out, err = capsys.readouterr()
    assert "already built" not in out and "is damaged (a trial load failed" in out
    assert "wrote no object file" in err


def test_a_cache_folder_that_is_a_file(tmp_path, monkeypatch, capsys, elbow_estimated,
                                       fake_cache):
    from tdbs import TDCBackstepping

    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file\n")
    monkeypatch.setenv("TDBS_KERNEL_DIR", str(blocker / "kernel"))
    assert kernel.status().startswith("not built")
    assert TDCBackstepping.law34(elbow_estimated).backend == "python"
    assert main(["kernel", "status"]) == 0
    capsys.readouterr()
    monkeypatch.setenv("CXX", "/bin/true")
    assert main(["kernel", "build"]) == 14
    err = capsys.readouterr().err
    assert f"cache folder {module_path().parent} cannot be written" in err


def test_a_read_only_cache_folder(tmp_path, monkeypatch, capsys, fake_cache):
    folder = tmp_path / "read-only"
    folder.mkdir()
    monkeypatch.setenv("TDBS_KERNEL_DIR", str(folder))
    folder.chmod(0o555)
    immutable = False
    try:
        if os.access(folder, os.W_OK):          # root ignores the mode: make it immutable
            immutable = subprocess.run(["chattr", "+i", str(folder)],
                                       capture_output=True).returncode == 0
            if not immutable or os.access(folder / ".", os.W_OK) and _writable(folder):
                pytest.skip("cannot make a read-only folder here (root without chattr)")
        monkeypatch.setenv("CXX", "/bin/true")
        assert main(["kernel", "build"]) == 14
        err = capsys.readouterr().err
        assert "cannot be written" in err and str(folder) in err
        assert kernel.status().startswith("not built")
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(folder)])
        folder.chmod(0o755)


def _writable(folder: Path) -> bool:
    try:
        (folder / ".probe").write_text("x")
    except OSError:
        return False
    (folder / ".probe").unlink()
    return True


def test_a_read_only_cache_still_checks_a_module(fake_cache, monkeypatch):
    """No verdict can be written beside the module: the check still says what it is."""
    path = _plant_module(b"not a shared library\n", record="matching")
    monkeypatch.setattr(check_module, "_write_json",
                        lambda *a: (_ for _ in ()).throw(PermissionError(13, "read-only")))
    assert check_module.check(path, build_key()).startswith("a trial load failed")


def test_a_signal_in_the_trial_is_named(monkeypatch, tmp_path):
    """The child's death by a signal is said by name (the truncated module's SIGBUS)."""
    monkeypatch.setattr(check_module.subprocess, "run",
                        lambda *a, **k: subprocess.CompletedProcess(a, -7, "", ""))
    assert check_module.probe(tmp_path / "m.so") == "loading it crashed a trial process (SIGBUS)"
