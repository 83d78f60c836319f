"""The folder tdbs keeps its caches in (remembered URDF checks, the compiled backend)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

__all__ = ["cache_dir"]


def cache_dir() -> Path:
    """``$TDBS_CACHE_DIR``, else the user's cache folder: ``$XDG_CACHE_HOME/tdbs`` or
    ``~/.cache/tdbs`` (``~/Library/Caches/tdbs`` on macOS, ``%LOCALAPPDATA%\\tdbs`` on
    Windows)."""
    root = os.environ.get("TDBS_CACHE_DIR", "").strip()
    if root:
        return Path(root).expanduser()
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local"
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Caches"
    else:
        base = os.environ.get("XDG_CACHE_HOME", "").strip() or Path.home() / ".cache"
    return Path(base) / "tdbs"
