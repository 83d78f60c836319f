"""Markdown tables of the benchmark results (benchmarks/results/*.json), for docs/performance.md.

    python benchmarks/report.py [--results DIR]

Each ``<name>.json`` (the compiled backend) is paired with ``<name>_before.json`` when that
exists (the same benchmark run on the code before the performance work) and with
``<name>_python.json`` (the same code with ``TDBS_KERNEL=0``: the Python code).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import RESULTS  # noqa: E402


def _load(folder: Path, name: str):
    path = folder / f"{name}.json"
    return json.loads(path.read_text()) if path.exists() else None


def machine_line(data) -> str:
    m = data["machine"]
    load = m.get("load_average_1min")
    kernel = {True: "; compiled backend", False: "; Python"}.get(m.get("kernel"), "")
    return (f"{m['cpu']}, {m['cores']} cores; Python {m['python']}, numpy {m['numpy']}, scipy "
            f"{m['scipy']}, Pinocchio {m['pinocchio']}; {m['date']}"
            + (f"; load average {load:.2f}" if load is not None else "") + kernel)


def controller_table(after, before, python) -> str:
    def by_case(data):
        return {(c["robot"], c["task"], c["strategy"]): c for c in (data or {}).get("cases", [])}

    old, py = by_case(before), by_case(python)
    lines = ["| robot | task | strategy | before | Python | ratio | compiled: checked step | "
             "p99 | law | floor | step / floor | law / floor |",
             "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for c in after["cases"]:
        key = (c["robot"], c["task"], c["strategy"])
        b, p = old.get(key), py.get(key)
        lines.append(f"| {c['robot']} | {c['task']} | {c['strategy']} | "
                     + (f"{b['step']['median_us']:.1f}" if b else "–") + " | "
                     + (f"{p['step']['median_us']:.1f} | {p['ratio_step_to_floor']:.1f}"
                        if p else "– | –") +
                     f" | **{c['step']['median_us']:.2f}** | {c['step']['p99_us']:.1f} | "
                     + (f"{c['law']['median_us']:.2f}" if "law" in c else "–") +
                     f" | {c['floor']['median_us']:.2f} | **{c['ratio_step_to_floor']:.1f}** | "
                     + (f"{c['law']['median_us'] / c['floor']['median_us']:.1f}"
                        if "law" in c else "–") + " |")
    return "\n".join(lines)


def simulation_table(after, before, python) -> str:
    old = {c["config"]: c for c in (before or {}).get("configs", [])}
    py = {c["config"]: c for c in (python or {}).get("configs", [])}
    lines = ["| config | n | strategy | before: µs/step | RTF | Python: µs/step | RTF | "
             "compiled: µs/step | RTF | RTF (CPU time) |",
             "| --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for c in after["configs"]:
        b, p = old.get(c["config"]), py.get(c["config"])
        label = c["jacobian"] + (" + posture" if c["posture"] else "")
        lines.append(f"| `{c['config']}` | {c['n']} | {label} | "
                     + (f"{b['us_per_step']:.1f} | {b['real_time_factor']:.1f}" if b else "– | –")
                     + " | "
                     + (f"{p['us_per_step']:.1f} | {p['real_time_factor']:.1f}" if p else "– | –")
                     + f" | {c['us_per_step']:.1f} | **{c['real_time_factor']:.1f}** | "
                     f"{c['cpu_real_time_factor']:.1f} |")
    return "\n".join(lines)


def _duration(seconds: float) -> str:
    minutes, rest = divmod(seconds, 60)
    return f"{int(minutes)} min {rest:.0f} s" if minutes else f"{rest:.1f} s"


def studies_table(data, before=None) -> str:
    """The Monte Carlo rows of bench_studies.py (those of ``before`` first), then its
    tuning's."""
    lines = ["| code | study | command | running the cases | closed loops (sum) | wall × "
             "workers / loops | parent peak RSS | workers' peak RSS |",
             "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for label, d in (("before", before), ("now", data)):
        if d is None:
            continue
        for r in d["montecarlo"]:
            lines.append(f"| {label} | Monte Carlo, {r['samples']:,} samples | "
                         f"{_duration(r['command_s'])} | {r['running_s']:.1f} s | "
                         f"{r['loops_s']:.1f} s | **{r['wall_per_loop']:.3f}** | "
                         f"{r['parent_peak_mib']:.0f} MiB | {r['workers_peak_mib']:.0f} MiB |")
        t = d.get("tune")
        if t:
            running = "—" if t["running_s"] is None else f"{t['running_s']:.1f} s"
            lines.append(f"| {label} | tune, {t['trials']} trials | {_duration(t['command_s'])} "
                         f"| {running} | {t['loops_s']:.1f} s | **{t['wall_per_loop']:.3f}** "
                         f"(floor {t['floor_per_loop']:.3f}) | {t['parent_peak_mib']:.0f} MiB "
                         f"| {t['workers_peak_mib']:.0f} MiB |")
    growth = data.get("parent_growth_bytes_per_sample")
    if growth is not None:
        lines.append(f"\nThe parent's peak grows by {growth:.0f} B a sample.")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--results", type=Path, default=RESULTS)
    args = p.parse_args(argv)
    for name, table in (("controller", controller_table), ("simulation", simulation_table)):
        after = _load(args.results, name)
        if after is None:
            continue
        before = _load(args.results, f"{name}_before")
        python = _load(args.results, f"{name}_python")
        print(f"### {name}\n\ncompiled: {machine_line(after)}")
        if python:
            print(f"Python loop: {machine_line(python)}")
        if before:
            print(f"before: {machine_line(before)}")
        print()
        print(table(after, before, python))
        if name == "simulation":
            cmd = after["command"]
            old = (before or {}).get("command")
            pyc = (python or {}).get("command")
            print(f"\nwhole command `{cmd['command'].strip()}`: "
                  + (f"before {old['wall_s']:.2f} s, " if old else "")
                  + (f"Python loop {pyc['wall_s']:.2f} s, " if pyc else "")
                  + f"compiled {cmd['wall_s']:.2f} s")
        print()
    studies = _load(args.results, "studies")
    if studies is not None:
        before = _load(args.results, "studies_before")
        print(f"### studies: {machine_line(studies)}\n")
        if before:
            print(f"before: {machine_line(before)}\n")
        print(studies_table(studies, before) + "\n")
    for name in ("sweep", "memory"):
        for suffix in ("_before", ""):
            data = _load(args.results, name + suffix)
            if data is None:
                continue
            print(f"### {name}{suffix}: {machine_line(data)}\n")
            if name == "sweep":
                jobs = data["jobs"]
                print(f"{data['cases']} cases: 1 process {data['wall_s_1']:.2f} s, {jobs} "
                      f"processes {data[f'wall_s_{jobs}']:.2f} s: speed-up "
                      f"{data['speedup']:.2f}, parallel efficiency "
                      f"{100 * data['parallel_efficiency']:.0f} % (the machine gave "
                      f"{data.get('machine_speedup', float('nan')):.2f}× to {jobs} spin loops)\n")
            else:
                long = data["runs"]["long"]
                per = data["bytes_per_step"]
                print(f"{long['steps']} steps: peak RSS "
                      + ", ".join(f"{k} {long[k] / 2**20:.0f} MiB" for k in
                                  ("built", "simulated", "saved", "plotted") if k in long)
                      + "; growth per step " + ", ".join(f"{k} {v:.0f} B" for k, v in
                                                       per.items())
                      + f"; logged {data['logged_bytes_per_step']:.0f} B/step\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
