"""Every command block of the docs, run as a user copies it: from a pip install, in an empty
folder, page by page (slow: CI's 'python -m pytest -m slow').

A wheel is built from this checkout and installed into a new virtual environment (its
dependencies those of the environment running the tests, through a path file: the checkout
itself nowhere on sys.path, the test asserts that ``tdbs`` is imported from the new one).
Each page of docs/*.md then gets an empty folder, and its ```bash blocks
(tests/docs/blocks.py) run there in order, each as one bash script, with the environment's
``tdbs`` first on PATH. Each command must exit 0, or the code its comment promises
(``# exit 10``). Blocks marked
``<!-- docs-test: skip WHY -->`` are not run: test_commands.py lists each as a skipped test
with its reason.
"""

from __future__ import annotations

import os
import re
import shlex
import site
import subprocess
import sys
import venv
from pathlib import Path

import pytest
from blocks import PAGES, REPO, blocks

pytestmark = pytest.mark.slow

#: [s] for one block; the longest (docs/comparison.md's seven comparisons) takes minutes
BLOCK_TIMEOUT = 1800
_EXIT = re.compile(r"#\s*exit\s+(\d+)")


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """The bin/ folder of a new environment with tdbs installed from a wheel of the checkout."""
    root = tmp_path_factory.mktemp("pip-install")
    # as 'pip install .' builds it: in an isolated environment with pyproject.toml's
    # build requirements
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet",
                    "--wheel-dir", str(root / "wheel"), str(REPO)], check=True, cwd=root)
    (wheel,) = (root / "wheel").glob("tdbs-*.whl")
    venv.create(root / "env", with_pip=False)
    python = root / "env" / "bin" / "python"
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install",
                    "--no-deps", "--no-index", "--quiet", str(wheel)], check=True, cwd=root)
    # after the install: pip would take the tdbs of this session's environment, seen through
    # the path file, for the wheel already installed
    purelib = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig."
                              "get_paths()['purelib'])"], check=True, capture_output=True,
                             text=True).stdout.strip()
    (Path(purelib) / "_test_dependencies.pth").write_text(_dependencies(), encoding="utf-8")
    where = subprocess.run([str(python), "-c", "import tdbs; print(tdbs.__file__)"],
                           check=True, capture_output=True, text=True, cwd=root).stdout
    assert Path(where.strip()).is_relative_to(root / "env"), where   # not the checkout
    return root / "env" / "bin"


def _dependencies() -> str:
    """A path file giving a new environment the dependencies where this session has them (its
    venv: the base interpreter's site-packages hold none on a clean machine): each folder,
    appended to sys.path after the environment's own so the wheel's tdbs comes first, then
    the lines of that folder's own path files (pin's ``cmeel.pth`` puts pinocchio on the
    path), but for tdbs's (an editable install's finder would import the checkout)."""
    lines = list(site.getsitepackages())
    for folder in site.getsitepackages():
        for pth in sorted(Path(folder).glob("*.pth")):
            if "tdbs" not in pth.name:
                lines += pth.read_text(encoding="utf-8").splitlines()
    return "\n".join(lines) + "\n"


def _script(text: str) -> str:
    """The block as a bash script that stops at the first command whose exit code is not
    the one promised (0 unless a ``# exit N`` comment says otherwise) and ends the jobs it
    started in the background."""
    lines, buffer = ["set -u"], ""
    for line in text.splitlines():
        buffer += line + "\n"
        if line.rstrip().endswith("\\"):
            continue
        try:
            shlex.split(buffer, comments=True)
        except ValueError:        # a quote still open
            continue
        if buffer.strip():
            expected = int(m.group(1)) if (m := _EXIT.search(buffer)) else 0
            shown = shlex.quote(" ".join(buffer.split())[:160])
            lines += [buffer.rstrip("\n"),
                      f"rc=$?; if [ $rc -ne {expected} ]; then echo \"docs-test: exit $rc, "
                      f"not {expected}: \"{shown} >&2; kill $(jobs -p) 2>/dev/null; exit 99; fi"]
        buffer = ""
    lines.append("kill $(jobs -p) 2>/dev/null; wait; exit 0")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_the_pages_commands_run_from_a_pip_install(page, installed, tmp_path):
    every = blocks(page)
    to_run = [b for b in every if not b.skip]
    if not to_run:
        pytest.skip(f"docs/{page.name} has no command block to run ({len(every)} marked not "
                    "to run: test_commands.py lists them)")
    env = dict(os.environ, PATH=f"{installed}{os.pathsep}{os.environ['PATH']}",
               PYTHONPATH="", MPLBACKEND="Agg")
    for block in to_run:
        done = subprocess.run(["bash", "-c", _script(block.text)], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=BLOCK_TIMEOUT)
        assert done.returncode == 0, (f"{block.where}: the block failed:\n"
                                      f"{done.stderr[-3000:]}\n{done.stdout[-2000:]}")
