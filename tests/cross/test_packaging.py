"""The wheel holds what the checkout has: every subpackage of tdbs/ and every file of the
shipped robots/ and configs/ (pyproject.toml lists them; a new folder or file type would
otherwise be left out of installs, silently)."""

import fnmatch

import pytest
from conftest import REPO

tomllib = pytest.importorskip("tomllib")  # Python 3.11+

PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
SETUPTOOLS = PYPROJECT["tool"]["setuptools"]


def test_every_subpackage_is_listed():
    found = {".".join(p.parent.relative_to(REPO).parts) for p in (REPO / "tdbs").rglob(
        "__init__.py")}
    assert found <= set(SETUPTOOLS["packages"]), sorted(found - set(SETUPTOOLS["packages"]))


def test_every_shipped_file_is_package_data():
    for package, folder in SETUPTOOLS["package-dir"].items():
        patterns = SETUPTOOLS["package-data"][package]
        files = [p.relative_to(REPO / folder).as_posix() for p in (REPO / folder).rglob("*")
                 if p.is_file() and "__pycache__" not in p.parts]
        assert files, folder
        left_out = [f for f in files if not any(
            fnmatch.fnmatch(f, pattern) or fnmatch.fnmatch(f, pattern.replace("**/", ""))
            for pattern in patterns)]
        assert left_out == [], f"{folder}: {left_out} would not be installed"
