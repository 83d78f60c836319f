"""docs/comparison.md's benchmark tables are the benchmark's own output: each block that a
``<!-- benchmark-output: ARGS -->`` line heads is the ranking ``tdbs benchmark ARGS`` prints
(the per-scenario lines, verdicts and ties), and each table that a
``<!-- benchmark-table: ARGS SCENARIO -->`` line heads is that scenario's rows of the
``leaderboard.csv`` it writes, as :func:`table` lays them out. The slow test runs the
commands (minutes: CI's slow stage); the fast one checks that the blocks are there and well
formed. A ``<!-- benchmark-side-by-side: A B -->`` table sets two committed leaderboards of
``benchmarks/results/`` beside each other (:func:`side_by_side`), rebuilt from them here."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import re
import shlex

import pytest
from conftest import REPO

DOC = REPO / "docs" / "comparison.md"
OUTPUT = re.compile(r"<!-- benchmark-output: (.+?) -->\n```text\n(.*?)```", re.S)
TABLE = re.compile(r"<!-- benchmark-table: (.+?) (\S+) -->\n((?:\|.*\n)+)")
SIDE = re.compile(r"<!-- benchmark-side-by-side: (\S+) (\S+) -->\n((?:\|.*\n)+)")
RESULTS = REPO / "benchmarks" / "results"


def ranking(printed: str) -> str:
    """The ranking part of ``tdbs benchmark``'s output: from the first scenario's line to
    the line before the leaderboard's paths."""
    lines = printed.splitlines()
    first = next(i for i, line in enumerate(lines) if re.match(r"  \S+ \(\d+ samples\)", line))
    last = next(i for i, line in enumerate(lines) if line.startswith("  leaderboard: "))
    return "\n".join(lines[first:last]).strip("\n") + "\n"


def _mm(value: str) -> str:
    return "stopped" if value == "" else f"{1e3 * float(value):.3f}"


def _number(value: str, form: str) -> str:
    return "–" if value == "" else format(float(value), form)


def table(rows: list[dict], scenario: str) -> str:
    """The markdown table of ``scenario``'s rows of a leaderboard.csv (errors in mm, peak
    voltage in V, time at the limit in s, energy in kJ)."""
    out = ["| rank | controller | median [95 % interval] mm | 5–95 % mm | failures | "
           "peak \\|u\\| V | at the limit s | chattering | energy kJ |",
           "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        if r["scenario"] != scenario:
            continue
        if r["rank"].startswith("not run"):
            out.append(f"| – | {r['controller']} | {r['rank']} | | | | | | |")
            continue
        energy = "–" if r["electrical_energy_median_J"] == "" else \
            f"{float(r['electrical_energy_median_J']) / 1e3:.1f}"
        out.append(
            f"| {r['rank']} | {r['controller']} | "
            f"{_mm(r['max_error_after_transient_median_m'])} [{_mm(r['ci_low_m'])}, "
            f"{_mm(r['ci_high_m'])}] | {_mm(r['p5_m'])}–{_mm(r['p95_m'])} | "
            f"{100 * float(r['failure_rate']):.0f} % | {_number(r['peak_u_median_V'], '.1f')} | "
            f"{_number(r['time_at_limit_median_s'], '.3f')} | "
            f"{_number(r['chattering_median'], '.2e')} | {energy} |")
    return "\n".join(out) + "\n"


def _cell(row: dict) -> str:
    """'rank. median' in mm to three digits (' (failures %)' where any), or 'stopped'."""
    value = row["max_error_after_transient_median_m"]
    text = "stopped" if value in ("", "nan") else f"{1e3 * float(value):.3g}"
    failures = 100 * float(row["failure_rate"])
    return f"{row['rank']}. {text}" + (f" ({failures:.0f} %)" if failures > 0 else "")


def side_by_side(before: list[dict], after: list[dict], spec: dict) -> str:
    """Controllers × scenarios in the suite's order (``spec``, benchmark.json's), each cell
    'before → after' (two leaderboard.csv's rows)."""
    a = {(r["scenario"], r["controller"]): r for r in before}
    b = {(r["scenario"], r["controller"]): r for r in after}
    scenarios, controllers = list(spec["scenarios"]), spec["controllers"]
    lines = ["| controller | " + " | ".join(scenarios) + " |",
             "| --- |" + " ---: |" * len(scenarios)]
    lines += [f"| {c} | " + " | ".join(f"{_cell(a[s, c])} → {_cell(b[s, c])}"
                                       for s in scenarios) + " |" for c in controllers]
    return "\n".join(lines) + "\n"


def _leaderboard(folder: str) -> list[dict]:
    with open(RESULTS / folder / "leaderboard.csv", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _blocks():
    text = DOC.read_text(encoding="utf-8")
    return OUTPUT.findall(text), TABLE.findall(text)


def test_the_doc_has_the_benchmark_s_blocks_and_names_their_commands():
    outputs, tables = _blocks()
    assert {shlex.split(args)[0] for args, _ in outputs} == {"paper", "beyond"}
    for args, block in outputs:
        words = shlex.split(args)
        assert "--samples" in words, args          # the sample count is the command's
        assert re.search(r"  \S+ \(\d+ samples\)", block), args
    assert {args for args, _, _ in tables} <= {args for args, _ in outputs}
    for _, _, block in tables:
        assert block.startswith("| rank | controller |")


def test_a_side_by_side_table_is_its_two_committed_leaderboards():
    text = DOC.read_text(encoding="utf-8")
    found = SIDE.findall(text)
    assert found
    for before, after, doc_table in found:
        spec = json.loads((RESULTS / before / "benchmark.json").read_text())["spec"]
        built = side_by_side(_leaderboard(before), _leaderboard(after), spec)
        assert doc_table == built, (before, after)


def test_the_beyond_tables_are_the_committed_leaderboard_s_rows():
    """The pasted beyond tables and benchmarks/results/benchmark_beyond_100/ are one run."""
    rows = _leaderboard("benchmark_beyond_100")
    _, tables = _blocks()
    beyond = [(scenario, block) for args, scenario, block in tables
              if args == "beyond --samples 100 --jobs 2"]
    assert beyond
    for scenario, block in beyond:
        assert table(rows, scenario) == block, scenario


def _scenario_block(block: str, scenario: str) -> str:
    """The lines of ``scenario`` in a printed ranking: its heading to the next heading."""
    out, inside = [], False
    for line in block.splitlines():
        heading = re.match(r"  (\S+) \(\d+ samples\)", line)
        if heading:
            inside = heading.group(1) == scenario
        if inside:
            out.append(line)
    return "\n".join(out).rstrip("\n") + "\n"      # without the blank line before the next


@pytest.mark.slow
def test_the_doc_s_tables_are_the_benchmark_s_output(tmp_path, monkeypatch):
    """The first scenario of each block, rerun alone (a suite of that one scenario): sample i
    of a scenario draws from rng([seed, i]) and its paired tests are its own, so its lines
    and its table are the whole suite's, on both cores (the tables do not depend on --jobs)
    and on the backend the doc's command names."""
    import yaml

    from tdbs.benchmark.suite import suite_path
    from tdbs.cli import main

    outputs, tables = _blocks()
    text = DOC.read_text(encoding="utf-8")
    for n, (args, block) in enumerate(outputs):
        words = shlex.split(args)
        # as the doc's command ran: 'TDBS_KERNEL=0 tdbs benchmark ARGS' in Python, else on the
        # compiled backend where it is built (equal to 1e-12 a period, tests/kernel)
        python = f"TDBS_KERNEL=0 tdbs benchmark {args}\n" in text
        assert python or f"\ntdbs benchmark {args}\n" in text, args
        monkeypatch.setenv("TDBS_KERNEL", "0" if python else "1")
        scenario = re.search(r"  (\S+) \(\d+ samples\)", block).group(1)
        suite = yaml.safe_load(suite_path(words[0]).read_text(encoding="utf-8"))
        suite["scenarios"] = {scenario: suite["scenarios"][scenario]}
        alone = tmp_path / f"{words[0]}.yaml"
        alone.write_text(yaml.safe_dump(suite, sort_keys=False), encoding="utf-8")
        out = tmp_path / f"b{n}"
        printed = io.StringIO()
        with contextlib.redirect_stdout(printed):
            assert main(["benchmark", str(alone), *words[1:], "--jobs", "2", "--no-worst",
                         "--out", str(out)]) == 0, args
        assert ranking(printed.getvalue()) == _scenario_block(block, scenario), args
        rows = list(csv.DictReader(open(out / "leaderboard.csv", encoding="utf-8")))
        for same_args, table_scenario, doc_table in tables:
            if same_args == args and table_scenario == scenario:
                assert table(rows, scenario) == doc_table, (args, scenario)
