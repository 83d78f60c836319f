"""``tdbs benchmark``: every controller on every scenario over the uncertainty, with intervals
and paired tests (docs/benchmark.md).

- :mod:`~tdbs.benchmark.suite`: the suite file (controllers, scenarios, uncertainty, tuning
  budget), validated like a run configuration; shipped suites by name;
- :mod:`~tdbs.benchmark.cases`: each scenario's cases for each entry and sample;
- :mod:`~tdbs.benchmark.gains`: the fair gains, tuned under one budget and frozen;
- :mod:`~tdbs.benchmark.run`: running the cases, resumable, and the leaderboard;
- :mod:`~tdbs.benchmark.stats`: a cell's figures and intervals, a scenario's paired tests.

The page of a benchmark folder is :mod:`tdbs.report.benchmark` (``tdbs report DIR``).
"""

from __future__ import annotations

from .run import (
                  BENCHMARK,
                  ENVELOPES,
                  GAINS,
                  LEADERBOARD,
                  WORST,
                  is_benchmark,
                  make_cases,
                  run_benchmark,
                  tune_gains,
)
from .stats import Verdict, cell_figures, holm, paired_tests, ranks
from .suite import (
                  Scenario,
                  Suite,
                  TuneSettings,
                  load_suite,
                  shipped_suites,
                  suite_label,
                  suite_path,
)

__all__ = ["run_benchmark", "make_cases", "tune_gains", "is_benchmark", "load_suite",
           "suite_path", "suite_label", "shipped_suites", "Suite", "Scenario", "TuneSettings",
           "cell_figures", "paired_tests", "holm", "ranks", "Verdict", "BENCHMARK",
           "LEADERBOARD", "ENVELOPES", "GAINS", "WORST"]
