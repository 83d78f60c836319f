"""tdbs/plots.py's shared pieces: a legend that is never empty."""

import re
import warnings
from pathlib import Path

from tdbs import plots


def test_a_legend_of_nothing_says_so_instead_of_warning():
    # the class: a Monte Carlo whose every sample failed drew its histogram's legend over no
    # artist, and matplotlib's "No artists with labels found" warning reached the terminal
    fig, (empty, drawn) = plots.figure((6, 3), ncols=2)
    drawn.plot([0, 1], [0, 1], label="a curve")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        plots.legend(empty, loc="best")
        plots.legend(drawn, loc="best")
    assert empty.get_legend() is None
    assert [t.get_text() for t in empty.texts] == ["nothing to draw: no curve has data"]
    assert [t.get_text() for t in drawn.get_legend().get_texts()] == ["a curve"]


def test_every_legend_of_tdbs_is_drawn_by_plots_legend():
    calls = [f"{p.name}:{n}" for p in sorted(Path(plots.__file__).parent.rglob("*.py"))
             for n, line in enumerate(p.read_text().splitlines(), 1)
             if re.search(r"\w\.legend\(", line) and "ax.legend(**options)" not in line]
    assert not calls, "use tdbs.plots.legend(ax, ...): " + ", ".join(calls)
