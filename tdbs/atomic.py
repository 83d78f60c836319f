"""Atomic writes, the one home of every replacing write in tdbs.

**A file** (:func:`atomic_write`): written beside its place, synced, then renamed onto it, so
a reader sees the old file or the new one, never a part of one.

**A set of files in a folder** (:func:`replace_files`: a run's files, an identified robot
folder's): the new files are built beside the old ones (a staging folder inside the folder)
and swapped in whole or not at all, the folder's other files untouched:

1. the earlier set is kept whole in ``.tdbs-previous/``: a hard link of each of its files (a
   copy where the file system has no hard links) and ``.replacing.json`` naming the files
   being written, in a hidden folder renamed to ``.tdbs-previous`` when complete (that rename
   starts the replacement);
2. the earlier files the new set does not have are removed, the new ones renamed into place
   (one by one, in the caller's order: the file that makes the set readable last);
3. the caller's ``finish`` (a run's complete manifest), the journal marked ``done`` (the new
   set is whole in place), then ``.tdbs-previous`` renamed away and removed.

A replacement killed at any point leaves ``.tdbs-previous/``: the last whole set, which
readers read (:func:`readable`) until a later replacement, under the folder's lock
(:mod:`tdbs.run_folder`), completes. One killed after its journal said ``done`` (between the
last two steps) leaves ``.tdbs-previous/`` beside a whole new set: readers ignore it and read
the folder, and the next replacement removes it before it keeps the set it replaces.
Only the files of the two sets (the earlier one and the one written) are ever removed or
replaced; the caller says which they are.

Nothing else in tdbs renames or removes files of an output folder (``tests/cross/
test_structure.py`` checks it).
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import uuid
from collections.abc import Callable, Iterable
from pathlib import Path

__all__ = ["atomic_write", "atomic_write_bytes", "atomic_write_text", "replace_files",
           "readable", "staging_folder", "discard", "remove_if_empty", "PREVIOUS"]

#: the earlier set of files, whole, while a replacement runs (or after one was cut short)
PREVIOUS = ".tdbs-previous"
_JOURNAL = ".replacing.json"
_BUILDING = ".tdbs-previous-building-"
_DROPPED = ".tdbs-previous-done-"


def atomic_write(path: Path, write) -> None:
    """Call ``write(file)`` on a temporary file beside ``path``, then rename it to ``path``."""
    os.replace(_stage(path, write), path)


def _stage(path: Path, write) -> str:
    """``write(file)`` into a temporary file beside ``path``, synced; its name."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    # mkstemp makes the file private (0600); give it the mode an ordinary open() would
    umask = os.umask(0)
    os.umask(umask)
    os.fchmod(fd, 0o666 & ~umask)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return tmp


def atomic_write_bytes(path, data: bytes) -> None:
    atomic_write(path, lambda f: f.write(data))


def atomic_write_text(path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


# --- a set of files in a folder -----------------------------------------------------------

def readable(folder) -> Path:
    """Where the files of ``folder``'s set are to be read: ``folder/.tdbs-previous`` while a
    replacement runs or after one was cut short (the last whole set, when it holds one),
    else ``folder``."""
    folder = Path(folder)
    previous = folder / PREVIOUS
    try:
        if any(p.name != _JOURNAL for p in previous.iterdir()) and not _done(previous):
            return previous
    except OSError:                       # none (the usual case), or not a folder
        pass
    return folder


def _done(previous: Path) -> bool:
    """Whether the replacement that kept ``previous`` had put its whole new set in place."""
    return _journal(previous).get("done") is True


def staging_folder(folder, tag: str) -> Path:
    """A new hidden folder inside ``folder`` to build a set of files in (the leftovers of
    earlier ones killed before their swap removed first)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for left in (*folder.glob(".tdbs-staging-*"), *folder.glob(_DROPPED + "*"),
                 *folder.glob(_BUILDING + "*")):
        shutil.rmtree(left, ignore_errors=True)
    staging = folder / f".tdbs-staging-{tag}"
    staging.mkdir()
    return staging


def discard(staging) -> None:
    """Remove a staging folder (after its swap, or when the new set is given up)."""
    shutil.rmtree(staging, ignore_errors=True)


def remove_if_empty(folder) -> bool:
    """Remove ``folder`` if it holds nothing (one made for a command that was then refused);
    a folder with anything in it is left as it is. Whether it was removed."""
    try:
        Path(folder).rmdir()
    except OSError:
        return False
    return True


def replace_files(folder, staging, earlier: Iterable[str], *, order: Iterable[str] = (),
                  own: Iterable[str] = (), begin: Callable[[list[str]], None] | None = None,
                  finish: Callable[[], None] | None = None,
                  step: Callable[[], None] | None = None) -> list[str]:
    """Swap the files of ``staging`` into ``folder`` in place of the ``earlier`` set, whole
    or not at all (module docstring).

    Args:
        earlier: the names of the files of the earlier set (those this writer wrote before;
            a name not there is skipped). The names a replacement cut short was writing are
            added from its journal.
        order: names renamed into place last, in this order (the file that makes the set
            readable: a robot's ``robot.yaml``); the others first, sorted.
        own: files of the set that the caller writes itself, atomically, in ``begin`` and
            ``finish`` (a run's ``manifest.json``): kept with the earlier set, never removed.
        begin: called with the new names once the earlier set is kept, before any file of
            the folder changes (a run writes its manifest saying "incomplete" there).
        finish: called once every new file is in place, before the replacement ends (a run
            writes its complete manifest there).
        step: called after each file operation (the tests' kill hook).

    Returns:
        the names swapped in.
    """
    folder, staging = Path(folder), Path(staging)
    step = step or (lambda: None)
    last = [n for n in order if (staging / n).is_file()]
    new = sorted(p.name for p in staging.iterdir() if p.is_file() and p.name not in last) + last
    previous = folder / PREVIOUS
    own = set(own)
    earlier = {n for n in earlier if _plain(n)}
    if previous.is_dir() and _done(previous):   # killed once its new set was whole: drop it
        _drop(folder, previous)
    if previous.is_dir():                 # a replacement cut short: its earlier set stays
        earlier |= {p.name for p in previous.iterdir() if p.name != _JOURNAL}
        earlier |= set(_journal(previous).get("writing", []))
        _write_journal(previous, new)
    else:
        _keep(folder, sorted(n for n in earlier | own if (folder / n).is_file()), new)
    step()
    if begin is not None:
        begin(new)
    for name in sorted(earlier - set(new) - own):
        (folder / name).unlink(missing_ok=True)
        step()
    for name in new:
        os.replace(staging / name, folder / name)
        step()
    if finish is not None:
        finish()
    _fsync_folder(folder)
    _write_journal(previous, new, done=True)    # the replacement is over: readers read the
    step()                                      # folder, whether or not the drop completes
    _drop(folder, previous)
    step()
    return new


def _drop(folder: Path, previous: Path) -> None:
    """Remove ``previous`` (renamed away first, so that it is gone or whole)."""
    dropped = folder / f"{_DROPPED}{uuid.uuid4().hex}"
    os.replace(previous, dropped)
    shutil.rmtree(dropped, ignore_errors=True)


def _plain(name: str) -> bool:
    return bool(name) and "/" not in name and "\\" not in name and name not in (".", "..")


def _keep(folder: Path, names: list[str], writing: list[str]) -> None:
    """Step 1: the earlier files, whole, in ``folder/.tdbs-previous``."""
    building = Path(tempfile.mkdtemp(prefix=_BUILDING, dir=folder))
    for name in names:
        try:
            os.link(folder / name, building / name)
        except OSError:                   # no hard links here (FAT, some network mounts)
            shutil.copy2(folder / name, building / name)
    _write_journal(building, writing)
    _fsync_folder(building)
    os.replace(building, folder / PREVIOUS)
    _fsync_folder(folder)


def _write_journal(previous: Path, writing: list[str], done: bool = False) -> None:
    atomic_write_text(previous / _JOURNAL, json.dumps({"writing": list(writing),
                                                       "done": done}) + "\n")


def _journal(previous: Path) -> dict:
    try:
        value = json.loads((previous / _JOURNAL).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return value if isinstance(value, dict) else {}


def _fsync_folder(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
