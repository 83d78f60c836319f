"""Run folders: one writer at a time (a lock), one whole run or none (a manifest).

**The lock.** A writer (``tdbs run``, ``tdbs continue``, a sweep and each of its cases)
holds ``.tdbs.lock`` in the folder it writes, from before anything is simulated until the
run is saved: an exclusive ``fcntl.flock`` on a file holding the writer's pid, host, start
time and command. A second writer meets :class:`~tdbs.errors.FolderLocked` naming them. The
kernel drops a flock when its process dies, so a lock file left by a killed writer is free:
the next writer takes it over and says so in one line (:class:`RunFolderNotice`). One left
by a process of another host is not taken over (a shared file system may not pass flocks
between hosts): the error says which host holds it and how to remove it.

**The manifest.** A run is saved by :class:`RunWriter`: every file (arrays, summary, config,
checkpoint, plots) is staged in a hidden folder ``.tdbs-staging-<id>/`` inside the run
folder, then swapped in by :func:`tdbs.atomic.replace_files`, whole or not at all:

1. the earlier run (its manifest's files, and the files tdbs writes, by name: plots,
   ``replay.html``, exports, when a run is there) is kept whole in ``.tdbs-previous/``
   (hard links);
2. ``manifest.json`` is written (atomically) saying ``"complete": false``;
3. the files of the earlier run that the new one does not have are removed, the staged
   files renamed into place, one by one;
4. ``manifest.json`` is written again, ``"complete": true``, with each file's size and
   sha256 and the run id that ``summary.json`` and ``checkpoint.json`` also carry;
5. ``.tdbs-previous/`` is removed.

Only those files are touched: a file of the folder that tdbs did not write (``notes.txt``)
survives every save and every ``--force``, and a run never replaces one of that name
(:class:`~tdbs.errors.OutputExists`). A save killed at any point leaves the earlier run
readable: readers (:func:`verify`, called by :meth:`tdbs.Result.load` and so by ``tdbs
replay``, ``export``, ``continue`` and a resuming sweep) read ``.tdbs-previous/`` while it
holds a run (:func:`tdbs.atomic.readable`), and the next save in the folder completes the
replacement. Every reader of a run or case folder finds its files through one function,
:func:`run_files` (``tests/cross/test_structure.py`` checks that no other module joins a run
file's name to a folder). A reader that finds the manifest incomplete (a first save cut
short: no earlier run to read), a file of another size or hash, a run file missing or one
not listed raises :class:`~tdbs.errors.IncompleteRun` (exit 19): a folder is read as one run
or not at all, never as a mix of two. A run folder without ``manifest.json`` (written by an
older tdbs, before run manifests) is read as before, with a one-line note.

Files written into a run folder later (``tdbs run --html``, ``tdbs export``) are added to its
manifest by :func:`attach`, so the next run in the folder removes them with the rest.

**Output checks** (one home for every writing command): :func:`not_a_file`,
:func:`not_an_input` (never write among, or over, what a command reads), :func:`output_file`
(a single file), :func:`prepare_output` and :func:`writing` (a run folder).

One module over 500 lines: the lock, the manifest and the output checks are one folder's
rules, read together.

For tests, ``TDBS_TEST_HOLD_LOCK=FILE`` makes a writer hold each lock it takes until FILE
exists, ``TDBS_TEST_KILL=ops:K`` makes a process SIGKILL itself right after its K-th file
operation of a save (each staged file, the manifest, each removal and rename), and
``TDBS_TEST_KILL=saves:K`` after its K-th whole save: what a power cut or ``kill -9`` does.
"""

from __future__ import annotations

import datetime
import fcntl
import hashlib
import json
import os
import signal
import socket
import tempfile
import uuid
import warnings
from contextlib import contextmanager
from pathlib import Path

from .errors import FolderLocked, IncompleteRun, OutputError, OutputExists

__all__ = ["RunFolderNotice", "FolderLock", "lock", "RunWriter", "verify", "run_files",
           "attach",
           "prepare_output", "writing", "not_a_file", "not_an_input", "output_file",
           "model_files", "changed_model_files", "LOCK", "MANIFEST", "RUN_FILES",
           "RUN_MARKERS"]

LOCK = ".tdbs.lock"
MANIFEST = "manifest.json"
MANIFEST_FORMAT = 1
_STAGING = ".tdbs-staging-"
#: the files a reader of a run reads; each must be listed in the manifest
RUN_FILES = ("result.npz", "summary.json", "config.yaml", "checkpoint.json")
#: what tdbs writes into a run folder besides RUN_FILES (plots in each format, the replay,
#: exports): removed with an earlier run that an older tdbs wrote without a manifest
_DERIVED = tuple(f"{plot}.{fmt}" for plot in ("path", "voltages", "error")
                 for fmt in ("png", "svg", "pdf")) + ("replay.html", "result.mat", "result.csv")


class RunFolderNotice(UserWarning):
    """A one-line note about a run folder: a stale lock taken over, a run read without a
    manifest (the command line prints it as ``tdbs: note: ...``)."""


# --- the lock -----------------------------------------------------------------------------

#: folders this process holds locked: resolved path → [FolderLock, depth]
_HELD: dict[str, list] = {}


class FolderLock:
    """The exclusive lock of one folder (see the module docstring); ``what`` names the
    writer in the error a second one meets (``run``, ``study``)."""

    def __init__(self, folder, what: str = "run"):
        self.folder = Path(folder)
        self.path = self.folder / LOCK
        self.what = what
        self._fd = None

    def acquire(self) -> FolderLock:
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _holder_of_held(fd)
                os.close(fd)
                raise _locked_error(self.folder, holder) from None
            try:   # its holder may have removed the file between our open and our flock
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        previous = _read_holder(fd)
        if previous:
            if previous.get("host") not in (None, socket.gethostname()):
                os.close(fd)
                raise _locked_error(self.folder, previous, other_host=True)
            warnings.warn(RunFolderNotice(
                f"{self.folder}: took over the lock of {_who(previous)}, which is gone "
                "(killed before it finished: its run there may be incomplete)"), stacklevel=3)
        holder = {"pid": os.getpid(), "host": socket.gethostname(),
                  "started": datetime.datetime.now(datetime.timezone.utc).isoformat(
                      timespec="seconds"), "what": self.what,
                  "command": _command()}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(holder) + "\n").encode(), 0)
        self._fd = fd
        _hold_for_test()
        return self

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)   # while held: a waiting opener retries
        finally:
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()


class lock:  # noqa: N801 - used as a context manager, like open()
    """``with lock(folder):`` holds the folder's :class:`FolderLock`; nested in the same
    process (a sweep's study lock around ``run_cases``, a ``Result.save`` inside a run) it
    is taken once."""

    def __init__(self, folder, what: str = "run"):
        self.folder = Path(folder)
        self.what = what
        self.key = None

    def __enter__(self):
        self.key = f"{os.getpid()}:{self.folder.resolve()}"
        held = _HELD.get(self.key)
        if held is not None:
            held[1] += 1
            return self
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            _HELD[self.key] = [FolderLock(self.folder, self.what).acquire(), 1]
        except OSError as exc:
            raise OutputError(f"cannot lock the folder: {exc.strerror or exc}",
                              file=self.folder, hint="write elsewhere with --out") from None
        return self

    def __exit__(self, *exc):
        held = _HELD[self.key]
        held[1] -= 1
        if held[1] == 0:
            del _HELD[self.key]
            held[0].release()


def _hold_for_test() -> None:
    """With ``TDBS_TEST_HOLD_LOCK=FILE``, hold each lock taken until FILE exists (at most ten
    minutes, a limit for a test that died, not for a busy machine): a test's two writers
    then meet whatever the machine's speed."""
    import time

    release = os.environ.get("TDBS_TEST_HOLD_LOCK")
    deadline = time.monotonic() + 600.0
    while release and not os.path.exists(release) and time.monotonic() < deadline:
        time.sleep(0.01)


def _holder_of_held(fd, wait: float = 5.0) -> dict | None:
    """The record of a lock another process holds: it writes it just after taking the lock,
    so an empty file is waited for (a condition, not a duration: ``wait`` [s] only bounds a
    holder that died in between)."""
    import time

    deadline = time.monotonic() + wait
    holder = _read_holder(fd)
    while holder is None and time.monotonic() < deadline:
        time.sleep(0.01)
        holder = _read_holder(fd)
    return holder


def _read_holder(fd) -> dict | None:
    try:
        text = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip()
        if not text:
            return None
        value = json.loads(text)
    except (OSError, ValueError):
        value = None
    return value if isinstance(value, dict) else {"pid": "?"}


def _who(holder: dict | None) -> str:
    if not holder:
        return "another process (starting)"
    text = f"pid {holder.get('pid', '?')} on host {holder.get('host', '?')}"
    if holder.get("started"):
        text += f", since {holder['started']}"
    if holder.get("command"):
        text += f": {' '.join(map(str, holder['command']))[:120]}"
    return text


def _locked_error(folder: Path, holder, other_host: bool = False) -> FolderLocked:
    what = (holder or {}).get("what", "run")
    if other_host:
        return FolderLocked(
            f"its lock is held by {_who(holder)}, another host: tdbs cannot tell from here "
            "whether that process still runs", file=folder,
            hint=f"if it does not, delete {folder / LOCK} and run again")
    return FolderLocked(f"another tdbs is writing a {what} here ({_who(holder)})",
                        file=folder, hint="wait for it to finish, or write elsewhere with "
                                          "--out")


def _command():
    from .provenance import COMMAND_VARIABLE

    try:
        return json.loads(os.environ.get(COMMAND_VARIABLE, "null"))
    except ValueError:
        return None


# --- the manifest -------------------------------------------------------------------------

_ops = {"ops": 0, "saves": 0}


def _did(kind: str) -> None:
    """Count a file operation (``ops``) or a whole save (``saves``) for ``TDBS_TEST_KILL``."""
    _ops[kind] += 1
    spec = os.environ.get("TDBS_TEST_KILL", "")
    if spec.startswith(kind + ":") and _ops[kind] == int(spec.split(":")[1]):
        os.kill(os.getpid(), signal.SIGKILL)


class RunWriter:
    """Writes one run into ``folder`` as a whole (see the module docstring): :meth:`stage`
    each file (or write files into :attr:`staging`), then :meth:`commit`. Raises OSError
    as the file system does; the folder keeps the earlier run until the commit starts."""

    def __init__(self, folder, run_id: str | None = None):
        self.folder = Path(folder)
        self.run_id = run_id or uuid.uuid4().hex
        self.staging = self.folder / f"{_STAGING}{self.run_id}"

    def open(self) -> RunWriter:
        from .atomic import staging_folder

        self.staging = staging_folder(self.folder, self.run_id)
        return self

    def stage(self, name: str, write) -> None:
        """``write(file)`` into the staged ``name``, synced."""
        with open(self.staging / name, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        _did("ops")

    def discard(self) -> None:
        from .atomic import discard

        discard(self.staging)

    def commit(self) -> dict:
        """Put the staged files in place of the earlier run's, whole or not at all
        (:func:`tdbs.atomic.replace_files`); the manifest."""
        from .atomic import replace_files

        names = sorted(p.name for p in self.staging.iterdir() if p.is_file())
        for name in names:   # a file a derived writer (matplotlib) left unsynced
            _fsync(self.staging / name)
        files = {name: _entry(self.staging / name) for name in names}
        foreign = sorted(set(names) & _present(self.folder) - _listed(self.folder))
        if foreign:
            raise _foreign_error(self.folder, foreign)
        done = {}
        replace_files(self.folder, self.staging, _listed(self.folder), own=(MANIFEST,),
                      begin=lambda new: _write_manifest(self.folder, self.run_id, files,
                                                        complete=False),
                      finish=lambda: done.update(_write_manifest(
                          self.folder, self.run_id, files, complete=True)),
                      step=lambda: _did("ops"))
        self.discard()
        _did("saves")
        return done


def _present(folder: Path) -> set[str]:
    try:
        return {p.name for p in folder.iterdir() if p.is_file()}
    except OSError:
        return set()


def _foreign_error(folder: Path, names) -> OutputExists:
    return OutputExists(f"holds {', '.join(names)}, not written by tdbs for a run: a run "
                        "never replaces a file it did not write, even with --force",
                        file=folder, hint="move the file(s), or write elsewhere with --out")


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _entry(path: Path) -> dict:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return {"size": path.stat().st_size, "sha256": digest.hexdigest()}


def _listed(folder: Path) -> set[str]:
    """The files of the run now in ``folder``: its manifest's, and the files tdbs writes
    that are there (an older tdbs's, a replay written while the folder was locked)."""
    files = _manifest(folder).get("files")
    listed = {name for name in files if "/" not in name and name not in ("..", ".")} \
        if isinstance(files, dict) else set()
    if listed or any((folder / name).exists() for name in RUN_FILES):
        listed |= {name for name in (*RUN_FILES, *_DERIVED) if (folder / name).exists()}
    return listed


def _write_manifest(folder: Path, run_id: str, files: dict, complete: bool) -> dict:
    from .atomic import atomic_write_text

    manifest = {"format": MANIFEST_FORMAT, "run_id": run_id, "complete": complete,
                "files": files}
    atomic_write_text(folder / MANIFEST, json.dumps(manifest, indent=1) + "\n")
    _did("ops")
    return manifest


def _incomplete(folder: Path, why: str) -> IncompleteRun:
    return IncompleteRun(f"incomplete run: {why}; its save was cut short (or a file was "
                         "changed since)", file=folder, hint="re-run it")


def verify(folder) -> dict | None:
    """Check that ``folder`` holds one whole run (its earlier run while a replacement is under
    way or was cut short: :func:`tdbs.atomic.readable`): its manifest (None for a run an older
    tdbs wrote without one, read with a one-line note).

    Raises:
        IncompleteRun: the manifest says the save did not finish, or is not valid JSON, or a
            file differs from it in size or sha256, or a run file (result.npz, summary.json,
            config.yaml, checkpoint.json) is missing or not listed.
    """
    from .atomic import readable

    folder = readable(folder)
    path = folder / MANIFEST
    if not path.exists():
        if any((folder / name).exists() for name in RUN_FILES):
            warnings.warn(RunFolderNotice(
                f"{folder}: no {MANIFEST} (written by an older tdbs, before run manifests): "
                "read without the check that its files are of one run"), stacklevel=3)
        return None
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
        files = manifest["files"]
        complete = manifest["complete"] is True
        if not isinstance(files, dict):
            raise TypeError
    except (OSError, ValueError, KeyError, TypeError):
        raise _incomplete(folder, f"{MANIFEST} cannot be read") from None
    if not complete:
        raise _incomplete(folder, f"{MANIFEST} says its files were still being written")
    for name in RUN_FILES:
        if (folder / name).exists() and name not in files:
            raise _incomplete(folder, f"{name} is not of the run {MANIFEST} lists")
    for name, entry in files.items():
        if "/" in name or "\\" in name or name in ("", ".", ".."):
            raise _incomplete(folder, f"{MANIFEST} lists a file outside the folder: {name!r}")
        file = folder / name
        if not file.is_file():
            if name in RUN_FILES:
                raise _incomplete(folder, f"{name} is missing")
            continue                            # a plot deleted by hand: the run is whole
        if not isinstance(entry, dict) or _entry(file) != {k: entry.get(k) for k in
                                                           ("size", "sha256")}:
            raise _incomplete(folder, f"{name} is not the file {MANIFEST} lists (another "
                                      "size or sha256)")
    return manifest


def run_files(folder, *, check: bool = True) -> Path | None:
    """Where the files of the run in ``folder`` are read: the one path of every reader of a
    run or case folder (:meth:`tdbs.Result.load`, ``tdbs replay``, ``report`` of a run, of a
    study and of a benchmark, ``compare``, a sweep's resume and overlay, ``continue``,
    ``identify``'s log). That is the folder, or its earlier run kept whole in
    ``.tdbs-previous/`` while a replacement runs or after one was killed
    (:func:`tdbs.atomic.readable`). None when no run is there (no ``result.npz`` and no
    manifest). With ``check``, the run is checked whole first (:func:`verify`: an
    :class:`~tdbs.errors.IncompleteRun` otherwise), so a reader never reads a mix of two runs.
    """
    from .atomic import readable

    where = readable(folder)
    if not ((where / RUN_FILES[0]).is_file() or (where / MANIFEST).exists()):
        return None
    if check:
        verify(where)
    return where


def attach(path, source) -> None:
    """Add ``path``, a file just written into a run folder (a replay, an export), to the
    folder's manifest when it was made from the run there: ``source`` is that
    :class:`~tdbs.Result` or its folder, of the same run id. Nothing otherwise."""
    path = Path(path)
    folder = path.parent
    if isinstance(source, (str, Path)):
        run_id = _manifest(Path(source)).get("run_id")
    else:
        run_id = (getattr(source, "summary", None) or {}).get("run_id")
    manifest = _manifest(folder)
    if not run_id or manifest.get("run_id") != run_id or manifest.get("complete") is not True:
        return
    with lock(folder):
        manifest = _manifest(folder)
        if manifest.get("run_id") == run_id and isinstance(manifest.get("files"), dict):
            files = {**manifest["files"], path.name: _entry(path)}
            _write_manifest(folder, run_id, files, complete=True)


def _manifest(folder: Path) -> dict:
    """The manifest of ``folder`` as written ({} if none can be read)."""
    try:
        value = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return value if isinstance(value, dict) else {}


# --- the folder a command writes into ---------------------------------------------------

def not_a_file(folder, what: str = "the run") -> Path:
    """``folder``, refused when it is a file (:class:`~tdbs.errors.OutputError`, exit 14):
    the one check of "a file, not a folder" every writing command makes."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"is a file, not a folder for {what}", file=folder,
                          hint="give --out a folder (new or empty)")
    return folder


def not_an_input(out, reads=(), what: str = "the run") -> Path:
    """``out``, refused when it is a folder the command reads from, or holds one
    (:class:`~tdbs.errors.OutputIsInput`, exit 14): ``reads`` are the files and folders it
    reads (the config, the robot folder and its files, logs, a run), so that writing never
    lands among, or replaces, its own inputs (``identify --out`` the nominal's folder, or
    ``robots/`` that holds it)."""
    from .errors import OutputIsInput

    out = Path(out)
    target = out.resolve()
    for source in reads:
        path = Path(source).resolve()
        folder = path if path.is_dir() else path.parent
        if folder == target or target in folder.parents:
            inside = "is" if folder == target else "holds"
            raise OutputIsInput(
                f"{inside} {'the folder of ' if folder != path else ''}{source}, which "
                f"{what} reads: tdbs never writes among its own inputs", file=out,
                hint="give --out a folder of its own (e.g. beside it)")
    return out


def prepare_output(folder, force: bool = False, reads=()) -> Path:
    """Create the run folder, before anything runs; refuse an earlier run's folder unless
    ``force``, and at once a path that cannot hold a run (a file, a read-only folder), a
    folder the run reads from (``reads``: :func:`not_an_input`) and one holding a file of a
    run's name that tdbs did not write there (replaced by no ``--force``)."""
    folder = not_an_input(not_a_file(folder), reads)
    if any((folder / name).exists() for name in ("summary.json", "result.npz", MANIFEST)):
        if not force:
            raise OutputExists("an earlier run is in this folder", file=folder,
                               hint="pass --force to overwrite it, or --out another folder")
    if folder.is_dir():
        foreign = sorted({name for name in (*RUN_FILES, *_DERIVED) if (folder / name).exists()}
                         - _listed(folder))
        if foreign:
            raise _foreign_error(folder, foreign)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=folder, prefix=".tdbs-write-test-")
        probe.close()
    except OSError as exc:
        raise OutputError(f"cannot write here: {exc.strerror or exc}", file=folder,
                          hint="choose a folder you can write to with --out") from None
    return folder


@contextmanager
def writing(folder, force: bool, reads=()):
    """:func:`prepare_output` under the folder's lock (:class:`lock`), held until
    the block ends: a second writer meets :class:`~tdbs.errors.FolderLocked`, and a run
    that ended in the folder meanwhile is not overwritten without ``force``."""
    folder = Path(folder)
    if not folder.is_dir():
        prepare_output(folder, force, reads)   # a file, an unwritable parent: refused here
    with lock(folder):
        yield prepare_output(folder, force, reads)


#: the files that make a folder a run folder
RUN_MARKERS = ("result.npz", "summary.json", MANIFEST)


def output_file(path, force: bool = False, *, replaceable=(".html",), reads=()) -> Path:
    """Check a file a command is asked to write, and make its folder: it is not a
    file of a run folder (``result.npz``, ``summary.json``, a plot, ...) unless ``force``;
    files ending in ``replaceable`` (an earlier export of the same kind) may be replaced.
    Never, whatever ``force``: a file the command reads (``reads``: files or folders) or
    one that makes a run (its arrays, summary, config, checkpoint, manifest, lock).

    Raises:
        OutputExists: it would replace a file of a run folder (exit 6).
        OutputIsInput: it is a file the command reads, or a run's own file (exit 14).
        OutputError: the path is a folder, its folder is a file or cannot be made (read-only,
            permissions) (exit 14).
    """
    from .errors import OutputIsInput

    path = Path(path)
    if path.is_dir():
        raise OutputError("is a folder, not a file to write", file=path,
                          hint="name a file, e.g. replay.html inside it")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"cannot be written: {parent} is a file, not a folder",
                                  file=path, hint="choose a path in a folder")
            break
    target = path.resolve()
    for source in reads:
        source = Path(source).resolve()
        if target == source or source in target.parents:
            raise OutputIsInput("is a file the command reads: tdbs never writes over its "
                                "own inputs", file=path, hint="write it elsewhere")
    run_folder = any((path.parent / marker).exists() for marker in RUN_MARKERS)
    if path.exists() and run_folder and path.name in (*RUN_FILES, MANIFEST, LOCK):
        if not force:
            raise OutputExists("would replace a file of a run folder", file=path,
                               hint="write it elsewhere: no --force replaces a run's own file")
        raise OutputIsInput("is a file of the run in this folder: no command replaces it "
                            "but a run, whatever --force", file=path, hint="write it elsewhere")
    if path.exists() and run_folder and not force and path.suffix not in replaceable:
        raise OutputExists("would replace a file of a run folder", file=path,
                           hint="write it elsewhere, or pass --force to replace it")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot make its folder: {exc.strerror or exc}", file=path) from None
    return path


# --- the model a run was made with --------------------------------------------------------

def model_files(robot_path, config_source=None) -> dict[str, str]:
    """``{absolute path: sha256}`` of the files a run's model comes from: robot.yaml, the
    URDF or MJCF and the actuator file it names, and the run's config file (if any)."""
    import yaml

    robot_path = Path(robot_path)
    robot_yaml = robot_path / "robot.yaml" if robot_path.is_dir() else robot_path
    paths = [robot_yaml]
    try:
        spec = yaml.safe_load(robot_yaml.read_text(encoding="utf-8")) or {}
    except (OSError, ValueError, yaml.YAMLError):
        spec = {}
    if isinstance(spec, dict):
        for key in ("urdf", "mjcf", "actuators"):
            value = spec.get(key, "actuators.yaml" if key == "actuators" else None)
            if isinstance(value, str):
                paths.append(robot_yaml.parent / value)
    if config_source:
        paths.append(Path(config_source))
    out = {}
    for path in paths:
        if path.is_file():
            out[str(path.resolve())] = _entry(path)["sha256"]
    return out


def changed_model_files(recorded: dict) -> list[str]:
    """The files of ``recorded`` (:func:`model_files` of a run) changed or gone since."""
    changed = []
    for name, digest in recorded.items():
        path = Path(name)
        if not path.is_file() or _entry(path)["sha256"] != digest:
            changed.append(name)
    return changed
