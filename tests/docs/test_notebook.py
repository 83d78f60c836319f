"""docs/examples/notebook.ipynb runs top to bottom in a Jupyter kernel (nbclient), its cells'
own asserts included, and shows its figures and replay inline (issue #14). Needs the notebook
extra (pip install ".[notebook]"); skipped without it unless TDBS_REQUIRE_NOTEBOOK=1 (CI)."""

import os

import pytest
from conftest import REPO

NOTEBOOK = REPO / "docs" / "examples" / "notebook.ipynb"


def test_the_example_notebook_runs_and_shows_its_outputs(tmp_path):
    try:
        import ipykernel  # noqa: F401
        import nbformat
        from nbclient import NotebookClient
    except ImportError:
        if os.environ.get("TDBS_REQUIRE_NOTEBOOK"):
            raise
        pytest.skip('the notebook extra is not installed (pip install ".[notebook]")')
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(notebook, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for cell in notebook.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    shown = [o.get("data", {}) for o in outputs if o.output_type == "execute_result"]
    assert any("image/png" in d for d in shown)               # a Figure, displayed inline
    assert any("<iframe srcdoc=" in d.get("text/html", "") for d in shown)    # the replay
    assert any(d.get("text/plain", "").startswith("Result('elbow', status 'ok'") for d in shown)
    assert list(tmp_path.iterdir()) == []   # the notebook wrote no file
