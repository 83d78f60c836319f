"""The one progress bar of tdbs: over a run's steps or over a study's cases (tqdm).

It is off when standard error is not a terminal (tqdm's ``disable=None``), so logs and tests
see no bar.
"""

from __future__ import annotations

import sys

__all__ = ["progress_bar"]


def progress_bar(total: int | None, desc: str, unit: str = "case"):
    """A tqdm bar, made at the first update.

    Args:
        total: the count it goes to; None when the first ``update(k, N)`` says it (a run).
        desc: the label before the bar (a config's or a study's name).
        unit: what is counted (``"step"``, ``"case"``, ``"sample"``, ``"run"``).

    Returns:
        ``(update, close)``. ``update(name)`` after each finished case (the name shown beside
        the bar), or ``update(k, N)``: ``k`` of ``N`` done (a run's steps, the bar left off the
        screen at the end); ``close()`` at the end.
    """
    bar = {}

    def make(total: int | None, leave: bool):
        from tqdm import tqdm

        bar["bar"] = tqdm(total=total, desc=desc, unit=unit, disable=None, file=sys.stderr,
                          dynamic_ncols=True, leave=leave)
        return bar["bar"]

    def update(done, of=None):
        if of is None:   # one more case done
            b = bar.get("bar") or make(total, True)
            b.set_postfix_str(str(done)[-40:], refresh=False)
            b.update(1)
            return
        b = bar.get("bar") or make(of, False)
        b.n = done
        b.refresh()

    if total is not None:   # a study's bar shows 0 of N from the start
        make(total, True)

    def close():
        if "bar" in bar:
            bar["bar"].close()

    return update, close
