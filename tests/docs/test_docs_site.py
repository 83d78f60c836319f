"""The docs site (mkdocs.yml) builds with --strict: every page of docs/ in the navigation, no
broken link or anchor, the API reference generated from the docstrings. Needs the docs extra
(pip install ".[docs]"); skipped without it unless TDBS_REQUIRE_DOCS=1 (CI sets it)."""

import os
import subprocess
import sys

import pytest
from conftest import REPO


def test_the_docs_site_builds_strict(tmp_path):
    try:
        import material  # noqa: F401
        import mkdocstrings  # noqa: F401
    except ImportError:
        if os.environ.get("TDBS_REQUIRE_DOCS"):
            raise
        pytest.skip('the docs extra is not installed (pip install ".[docs]")')
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir",
                           str(tmp_path / "site")], cwd=REPO, capture_output=True, text=True,
                          timeout=300, env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert done.returncode == 0, done.stderr[-3000:]
    api = (tmp_path / "site" / "api" / "index.html").read_text(encoding="utf-8")
    for name in ("tdbs.control.tdc_backstepping.TDCBackstepping", "tdbs.sim.simulate.simulate",
                 "tdbs.model.loading.load_robot", "tdbs.results.Result"):
        assert f'id="{name}"' in api, name
    pages = {p.stem for p in (REPO / "docs").glob("*.md")}
    built = {p.parent.name for p in (tmp_path / "site").glob("*/index.html")}
    assert pages - {"index"} <= built, sorted(pages - built)
