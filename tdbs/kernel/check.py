"""Is a built module whole and loadable? Checked before a process loads it, never by loading it.

A compiled module that is truncated, not a shared library, or built wrong would crash the
process that loads it (SIGBUS, with no output) or raise inside a run. So:

- the build writes, beside the module, its **record** (``build.json``: the module's sha256 and
  size, and the key of the sources it was built from, :func:`tdbs.kernel.build.build_key`);
- before a process loads the module, :func:`check` compares the file with its record (size,
  then sha256: a few milliseconds);
- the first load of a given file (by its hash) is tried in a **child process**
  (``python -m tdbs.kernel.probe``: it loads the module and runs one small plant and controller
  step); its verdict is cached beside the module (``verdict-<sha256>.json``), so the trial costs
  once per build, not per run;
- a bad module gets a reason (one phrase); :func:`tdbs.kernel.load` reports it once per process
  and the run goes on in Python.

Nothing here imports :mod:`tdbs.control`.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

__all__ = ["RECORD", "check", "probe", "write_record", "record_path", "verdict_path",
           "file_sha256"]

#: the record's file name, beside the module
RECORD = "build.json"
#: how long the child that tries the module may take [s] (a load and two small steps)
PROBE_TIMEOUT_S = 300.0


def record_path(module: Path) -> Path:
    return module.with_name(RECORD)


def verdict_path(module: Path, sha256: str) -> Path:
    return module.with_name(f"verdict-{sha256[:16]}.json")


def file_sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_record(module: Path, key: str, sha256: str | None = None) -> dict:
    """Write the record of ``module`` (built from the sources hashed as ``key``) beside it,
    atomically; return it. Raises OSError when the folder cannot be written."""
    sha256 = sha256 or file_sha256(module)
    record = {"sha256": sha256, "size": module.stat().st_size, "sources": key}
    _write_json(record_path(module), record)
    return record


def _write_json(path: Path, value: dict) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".json")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(value, f)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _read_json(path: Path) -> dict | None:
    try:
        value = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


def check(module: Path, key: str) -> str | None:
    """Why the module at ``module`` (which exists) must not be loaded (one phrase), or None
    when it is whole and a child process loaded it and ran a step.

    ``key``: the sources' key the module must have been built from."""
    record = _read_json(record_path(module))
    if record is None:
        return f"it has no valid build record ({RECORD})"
    if record.get("sources") != key:
        return "its build record is for other sources"
    try:
        size = module.stat().st_size
        if size != record.get("size"):
            return f"{size} bytes where the build wrote {record.get('size')}: truncated or changed"
        sha256 = file_sha256(module)
    except OSError as exc:
        return f"it cannot be read: {exc.strerror or exc}"
    if sha256 != record.get("sha256"):
        return "its sha256 is not the one the build recorded: changed since the build"
    verdict = _read_json(verdict_path(module, sha256))
    if verdict is None or verdict.get("sha256") != sha256:
        reason = probe(module, key)
        verdict = {"sha256": sha256, "ok": reason is None, "reason": reason}
        try:
            _write_json(verdict_path(module, sha256), verdict)
        except OSError:              # a read-only cache: the trial is run again next time
            pass
    return None if verdict.get("ok") else str(verdict.get("reason") or "it failed its trial")


def probe(module: Path, key: str | None = None) -> str | None:
    """Load ``module`` in a child process and run one plant and controller step in it: None
    if that worked, else why not (one phrase: the child's signal, or its last line)."""
    command = [sys.executable, "-m", "tdbs.kernel.probe", str(module), key or ""]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (str(Path(__file__).resolve().parents[2]), os.environ.get("PYTHONPATH"))
        if p)}
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=PROBE_TIMEOUT_S,
                              env=env, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        return f"loading it took more than {PROBE_TIMEOUT_S:.0f} s in a trial process"
    except OSError as exc:
        return f"no trial process could start ({exc.strerror or exc})"
    if done.returncode == 0:
        return None
    if done.returncode < 0:
        try:
            name = signal.Signals(-done.returncode).name
        except ValueError:
            name = f"signal {-done.returncode}"
        return f"loading it crashed a trial process ({name})"
    lines = [ln.strip() for ln in (done.stderr or done.stdout or "").splitlines() if ln.strip()]
    last = lines[-1] if lines else f"exit {done.returncode}"
    return f"a trial load failed: {last[:200]}"
