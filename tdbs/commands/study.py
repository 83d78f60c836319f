"""What the studies (sweep, montecarlo, compare, tune) share when they run: SIGTERM as
Ctrl-C, and the exit code and line of an interrupted study."""

from __future__ import annotations

import signal
import sys
from pathlib import Path

from ..errors import EXIT_FAILED_CASES, EXIT_INTERRUPTED, EXIT_OK

__all__ = ["interrupt_on_sigterm", "study_exit", "out_folder", "config_name"]


def interrupt_on_sigterm() -> None:
    """SIGTERM stops a sweep as Ctrl-C does: the workers are stopped, the table written."""
    def handler(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


def study_exit(table, out, failed: int) -> int:
    """The exit code of a study whose ``table`` is written in ``out``: 130 and one line when
    it was interrupted; else 12 when ``failed`` cases could not run; else 0."""
    from ..sweep import interrupted

    missing = interrupted(table)
    if not missing:
        return EXIT_FAILED_CASES if failed else EXIT_OK
    print(f"tdbs: interrupted: {len(table) - missing} of {len(table)} cases finished; the "
          f"table of those is in {out}/ (run the same command to finish the rest)",
          file=sys.stderr)
    return EXIT_INTERRUPTED


def out_folder(out: str | None, study: str, name: str) -> Path:
    """``--out``, else ``runs/<study>-<name>/`` (``name``: the config's)."""
    return Path(out) if out else Path("runs") / f"{study}-{name}"


def config_name(config: str) -> str:
    """The name of a config given on the command line: its file name without the suffix."""
    return Path(config).stem
