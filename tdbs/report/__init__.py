"""One self-contained HTML page per run and per study (``tdbs report``, docs/report.md).

- A **run page** (:func:`run_page`, :mod:`tdbs.report.page`): the meshcat 3-D replay and, on one
  time cursor with a slider and play/pause, the task path, the error (linear and log), the
  voltages against ±u_max with the saturated periods shaded, ĥ, the joint positions and
  speeds; the summary, the ``tdbs check`` verdict and the provenance. ``#t=1.38`` in the
  address opens it at that time.
- A **benchmark page** (:mod:`tdbs.report.benchmark`) of a ``tdbs benchmark`` folder: the
  matrix of controllers × scenarios coloured by rank, each scenario's error envelopes and
  paired verdicts; a click on a cell opens its worst sample's run page.
- A **study page** (:func:`study_page`, :mod:`tdbs.report.study`) of a sweep, compare,
  Monte Carlo or tune folder: the error envelopes or overlays, the influence plot or the
  Pareto front, and the table; a click on a case, sample or trial opens its run page.

:func:`write_report` writes either, by what the folder holds; ``tdbs run --report`` calls it
on the new run folder. :func:`inline` shows a page in a notebook cell. The plots are drawn by
plotly.js' basic bundle, vendored (``tdbs/report/vendor``); no page loads or links anything
outside itself.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import ReplayError
from .page import check_verdict, load_complete_run, run_page

__all__ = ["write_report", "run_page", "study_page", "study_kind", "inline", "InlineReport",
           "load_complete_run", "check_verdict", "REPORT", "ReplayError"]

#: the page's file name inside the folder it reports on (``tdbs report FOLDER``)
REPORT = "report.html"


def study_kind(folder) -> str | None:
    """``sweep``, ``montecarlo`` or ``tune`` by the table the folder holds; None otherwise."""
    from .study import study_kind as kind

    return kind(folder)


def study_page(folder, **options) -> str:
    """The study page of a sweep, compare, Monte Carlo or tune folder (see
    :mod:`tdbs.report.study`)."""
    from .study import study_page as page

    return page(folder, **options)


def write_report(folder, html=None, *, force: bool = False, fps: float = 30.0,
                 geometry: str = "visual", max_faces: int | None = None, check: bool = True,
                 cases: bool = True, log=None) -> Path:
    """Write the page of a run folder or of a study folder; returns its path.

    Args:
        folder: a run folder (``result.npz`` + ``summary.json``) or a sweep, compare, Monte
            Carlo or tune folder.
        html: the file to write; default ``FOLDER/report.html``. An earlier HTML file there
            is replaced (:func:`tdbs.results.output_file`).
        force: replace another file of a run folder.
        fps, geometry, max_faces: the 3-D replay's (see :func:`tdbs.replay.export_html`).
        check: put the ``tdbs check`` verdict of the run's config on a run page.
        cases: for a study, write each kept case's run page too (``CASE/report.html``), which
            the study page opens on a click.
        log: callable(str) told of each page written (a study's cases), or None.

    Raises:
        ReplayError: the folder is neither a complete run nor a study (one line naming the
            missing or unreadable file; exit code 7); nothing is written.
    """
    from ..atomic import atomic_write_text
    from ..run_folder import output_file

    folder = Path(folder)
    if not folder.is_dir():
        raise ReplayError("no such folder", file=folder,
                          hint="give a run folder or a sweep, Monte Carlo or tune folder")
    target = folder / REPORT if html is None else Path(html)
    from ..benchmark.run import is_benchmark

    if is_benchmark(folder):
        from .benchmark import benchmark_page

        page = benchmark_page(folder, fps=fps, geometry=geometry, max_faces=max_faces,
                              check=check, cases=cases, log=log, page=target)
    elif study_kind(folder) is not None:
        page = study_page(folder, fps=fps, geometry=geometry, max_faces=max_faces,
                          check=check, cases=cases, log=log, page=target)
    else:
        page = run_page(folder, fps=fps, geometry=geometry, max_faces=max_faces, check=check)
    path = output_file(target, force)
    atomic_write_text(path, page)
    return path


class InlineReport:
    """A report page in a notebook cell: the page in an iframe (``srcdoc``: nothing served,
    nothing fetched). ``.html`` is the page itself."""

    def __init__(self, html: str, height: int = 720):
        self.html = html
        self.height = int(height)

    def _repr_html_(self) -> str:
        from ..replay import InlineReplay

        return InlineReplay(self.html, self.height)._repr_html_()

    def __repr__(self) -> str:
        return f"InlineReport({len(self.html) / 1e6:.1f} MB page; shown in Jupyter)"


def inline(run_dir_or_result, robot=None, *, height: int = 720, fps: float = 30.0,
           max_faces: int | None = 5000, check: bool = True) -> InlineReport:
    """The run page for a notebook cell: ``tdbs.report.inline(result)`` as a cell's last
    expression shows it. Meshes are simplified to ``max_faces`` triangles by default (a
    notebook keeps its outputs); a Result (not a folder) has no check verdict."""
    return InlineReport(run_page(run_dir_or_result, robot, fps=fps, max_faces=max_faces,
                                 check=check), height)
