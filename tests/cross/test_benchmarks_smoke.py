"""The benchmarks still run: each script with ``--quick`` (tiny sizes) writes its JSON.

No timing is asserted here (timings belong to docs/performance.md, measured on a quiet
machine); only that each benchmark runs to the end and reports what it measured.
"""

import json
import subprocess
import sys

import pytest
from conftest import REPO

BENCHMARKS = {
    "bench_actuators.py": ("actuators", []),
    "bench_controller.py": ("controller", ["--robots", "elbow", "panda"]),
    "bench_simulation.py": ("simulation", []),
    "bench_controller_loops.py": ("controller_loops", ["--controllers", "joint_pid"]),
    "bench_sweep.py": ("sweep", []),
    "bench_studies.py": ("studies", []),
    "bench_memory.py": ("memory", []),
    "bench_identify.py": ("identify", []),
    "bench_loaded_tests.py": ("loaded_tests", []),
    "bench_realtime.py": ("realtime", []),
    "bench_report_page.py": ("report_page", []),
}


# a benchmark, even --quick, runs whole studies in subprocesses (4-10 s each): CI's slow
# stage runs them ('python -m pytest -m slow'), the real-time one alone with the others
@pytest.mark.parametrize("script", [pytest.param(s, marks=pytest.mark.realtime)
                                    if s == "bench_realtime.py" else
                                    pytest.param(s, marks=pytest.mark.slow)
                                    for s in sorted(BENCHMARKS)])
def test_benchmark_runs_quick_and_writes_its_results(script, tmp_path):
    name, extra = BENCHMARKS[script]
    proc = subprocess.run([sys.executable, str(REPO / "benchmarks" / script), "--quick",
                           "--out", str(tmp_path), *extra], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "machine:" in proc.stdout and "cores" in proc.stdout
    data = json.loads((tmp_path / f"{name}.json").read_text())
    assert data["machine"]["cores"] >= 1 and data["machine"]["date"]
    if name == "controller":
        assert {c["robot"] for c in data["cases"]} == {"elbow", "panda"}
        assert all(c["step"]["median_us"] > 0 and c["floor"]["median_us"] > 0
                   for c in data["cases"])
    elif name == "simulation":
        assert all(c["status"] == "ok" and c["real_time_factor"] > 0 for c in data["configs"])
        assert data["command"]["wall_s"] > 0
    elif name == "controller_loops":
        from tdbs import kernel

        assert [c["backend"] for c in data["cases"]] == (["python", "compiled"]
                                                         if kernel.available() else ["python"])
        assert all(c["periods"] > 0 and c["cpu_us_per_period"] > 0 for c in data["cases"])
    elif name == "actuators":          # each drive the same run all in Python and on auto
        by_drive = {}
        for c in data["cases"]:
            by_drive.setdefault(c["drive"], []).append(c["max_error_m"])
        assert len(by_drive) == 9 and all(len(e) == 2 for e in by_drive.values())
        for errors in by_drive.values():
            assert errors[1] == pytest.approx(errors[0], rel=1e-9)
    elif name == "realtime":
        rt = data["scenarios"][0]["realtime"]
        assert rt["periods"] == 51 and 0 <= rt["missed"] <= rt["periods"]
    elif name == "sweep":
        assert data["parallel_efficiency"] > 0
    elif name == "studies":
        mc, tune = data["montecarlo"], data["tune"]
        assert [r["samples"] for r in mc] == [8, 24] and all(r["exit"] == 0 for r in mc)
        assert all(r["wall_per_loop"] > 0 and r["parent_peak_mib"] > 0 for r in mc)
        assert tune["exit"] == 0 and tune["trials"] == 31 and tune["loops_s"] > 0
    elif name == "identify":
        assert data["wall_s"] > 0 and data["figures"]["kinv_d_error"] < 0.5
    elif name == "loaded_tests":
        run = data["runs"][0]
        assert data["passed_in_a_row"] == 1 and run["exit_code"] == 0 and run["passed"] > 0
    elif name == "report_page":
        assert data["runs"] and all(r["frames"] > 0 and r["bytes"] > 0 and r["peak_rss"] > 0
                                    for r in data["runs"])
    else:
        assert data["runs"]["long"]["steps"] > data["runs"]["short"]["steps"]
