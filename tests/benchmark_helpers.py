"""The tiny suite of the benchmark's tests (tests/benchmark/,
tests/commands/test_benchmark_command.py, tests/report/test_report_benchmark.py): 2 controllers
× 2 scenarios × 3 samples of 0.3 s runs; and one benchmark of it, run once a session for the
tests that read its folder (fixtures a test module imports)."""

import shutil
from pathlib import Path

import pytest

TINY = """\
controllers: [law34, computed_torque]
samples: 3
seed: 2
uncertainty:
  uncertainty.mass: {distribution: uniform, low: 0.8, high: 1.0}
  uncertainty.inertia: {distribution: uniform, low: 0.8, high: 1.0}
scenarios:
  circle:
    config: elbow
    set: {simulation.duration: 0.3, simulation.transient: 0.1}
  singular:
    config: elbow_singular
    set: {simulation.duration: 0.3, simulation.transient: 0.1}
"""


def write_suite(folder: Path, text: str = TINY) -> Path:
    path = Path(folder) / "tiny.yaml"
    path.write_text(text, encoding="utf-8")
    return path

@pytest.fixture(scope="session")
def tiny_benchmark(tmp_path_factory):
    """A finished benchmark of the tiny suite (jobs 1) and its suite file; copy it to change
    it."""
    from tdbs.benchmark import run_benchmark

    root = tmp_path_factory.mktemp("benchmark")
    suite = write_suite(root)
    run_benchmark(suite, root / "out", jobs=1)
    return suite, root / "out"


@pytest.fixture
def tiny_copy(tiny_benchmark, tmp_path):
    suite, out = tiny_benchmark
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    return suite, copy
