"""tdbs report: the run page and the study pages, read as files (the browser tests render them).

- A run page of Simulation 1 (a 2 s run) holds no outside address and links nothing, stays in
  its size budget, and carries every plot the issue asks for with the joints' names and units.
- The decimation keeps every peak (spikes of known times and heights in a long run) and the
  shaded saturated periods are those of a hand-made voltage record.
- An incomplete or truncated run folder gets one line, exit code 7, and no page.
- Study pages of a real sweep and Monte Carlo (and a tune, slow) open each case's run page;
  the error envelope and the Pareto front against hand-computed truths.
"""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest
from conftest import CONFIGS, REPO, elbow_run_folder
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("meshcat")

#: the XML namespace names inside meshcat's three.js and plotly.js: identifiers, never fetched
NAMESPACES = {"http://www.w3.org/1999/xhtml", "http://www.w3.org/2000/svg",
              "http://www.w3.org/1999/xlink", "http://www.w3.org/2000/xmlns/",
              "http://www.w3.org/XML/1998/namespace"}


@pytest.fixture(scope="module")
def elbow_run(tmp_path_factory):
    return elbow_run_folder(tmp_path_factory, "report", 2.0)


@pytest.fixture(scope="module")
def elbow_page(elbow_run):
    from tdbs.report import write_report

    return write_report(elbow_run)


def page_data(html: str) -> dict:
    return json.loads(re.search(r"var TDBS_DATA = (\{.*?\});\n", html, re.S).group(1))


def assert_self_contained(html: str) -> None:
    """No src/href but data: or #, nothing imported or framed, no request made by our
    scripts, and no absolute URL but XML namespace names."""
    markup = re.sub(r"<script>.*?</script>", "", html, flags=re.S)
    links = re.findall(r"""\b(?:src|href)\s*=\s*["']?([^"'\s>]+)""", markup, re.I)
    assert all(link.startswith(("data:", "#")) for link in links), links
    for construct in ("<link", "<iframe", "@import", "url(http"):
        assert construct not in markup.lower()
    ours = "".join((REPO / "tdbs" / "report" / f).read_text() for f in
                   ("run.js", "study.js", "common.js"))
    for call in ("fetch(", "XMLHttpRequest", "WebSocket", "import(", ".src ="):
        assert call not in ours
    urls = set(re.findall(r"https?://[^\s\"'<>)\\]+", html))
    assert urls <= NAMESPACES, urls - NAMESPACES


def test_the_check_sees_an_outside_address():
    """The self-containment check above can fail: a page with a script from a CDN, or a link
    to a web page, is caught."""
    for bad in ('<script src="https://cdn.example.org/x.js"></script>',
                '<a href="https://example.org/">x</a>', "<p>see https://example.org</p>"):
        with pytest.raises(AssertionError):
            assert_self_contained(f"<html><body>{bad}</body></html>")


def test_run_page_is_self_contained_and_within_budget(elbow_page):
    html = elbow_page.read_text(encoding="utf-8")
    assert_self_contained(html)
    assert elbow_page.name == "report.html"
    # meshcat's viewer 0.85 MB + plotly.js 1.2 MB + a 2 s scene; Simulation 1's budget: 5 MB
    assert 2.0e6 < elbow_page.stat().st_size < 5e6


def test_the_arm_is_shown_by_the_replays_time_control(elbow_page, elbow_run):
    """One way in the code base to show the arm at a run time: the run page carries the
    replay page's script (tdbs.replay.html.seek_script) and a clock spanning the run, and
    run.js sets no animation itself."""
    from tdbs.replay import load_run
    from tdbs.replay.html import seek_script
    from tdbs.report.assets import page_script

    html = elbow_page.read_text(encoding="utf-8")
    assert seek_script() in html
    t = load_run(elbow_run).arrays["t"]
    assert page_data(html)["clock"] == {"start": pytest.approx(t[0], abs=1e-9),
                                        "end": pytest.approx(t[-1], abs=1e-9), "speed": 1.0}
    ours = page_script("run.js")
    assert "tdbsInstallSeek(" in ours and "window.tdbs.seek(" in ours
    for own in ("animator.actions", "mixer.update", "replaceState", "location.hash"):
        assert own not in ours, own


def test_run_page_has_every_plot_with_names_and_units(elbow_page, elbow_run):
    from tdbs.results import Result

    html = elbow_page.read_text(encoding="utf-8")
    data = page_data(html)
    plots = {p["id"]: p for p in data["plots"]}
    assert list(plots) == ["path", "error", "error_log", "voltages", "h_hat", "q", "dq"]
    assert plots["error_log"]["layout"]["yaxis"]["type"] == "log"
    assert plots["voltages"]["u_max"] == [150.0]         # the elbow's drives: 150 V
    names = [tr["name"] for tr in plots["q"]["traces"]]
    assert names == ["joint1 [rad]", "joint2 [rad]"]
    assert [tr["name"] for tr in plots["dq"]["traces"]] == ["joint1 [rad/s]", "joint2 [rad/s]"]
    assert [tr["name"] for tr in plots["voltages"]["traces"]] == ["joint1 [V]", "joint2 [V]"]
    assert plots["path"]["kind"] == "xy"
    assert plots["path"]["layout"]["xaxis"]["title"]["text"] == "x [m]"
    # the curves are the run's own values (a 2 s run is short: no decimation)
    run = Result.load(elbow_run)
    err = plots["error"]["traces"][0]
    assert len(err["y"]) == run.t.size
    assert np.allclose(err["y"], 1e3 * run.error_norm, rtol=1e-5, atol=1e-12)
    assert data["t0"] == 0.0 and data["t1"] == pytest.approx(2.0)
    # the time printed on the page, the slider, play/pause, the check verdict, provenance
    assert 'id="t-now">t = 0.000 s<' in html
    assert 'id="slider"' in html and 'id="play"' in html
    assert re.search(r"class='verdict-ok'>check: ok \(smallest margin", html)
    assert "Provenance" in html and "config.yaml (makes the same run again)" in html


def _spiky_run(n=300_001, spikes=((0.7, 9.0), (12.345, -7.0), (29.999, 5.5))):
    from tdbs.results import Result

    t = np.linspace(0.0, 30.0, n)
    e = 1e-4 * (1 + 0.5 * np.sin(3 * t))
    q = np.column_stack([np.sin(t), np.cos(t)])
    u = np.column_stack([10 * np.sin(t), np.zeros(n)])
    for when, height in spikes:
        k = int(round(when / 30.0 * (n - 1)))
        e[k] = abs(height) * 1e-3
        u[k, 1] = height
    arrays = {"t": t, "x": q, "x_des": q, "u": u, "error_norm": e, "q": q, "dq": q}
    summary = {"joints": ["a", "b"], "joint_units": ["rad", "rad"],
               "task": {"frame": "tip", "kind": "position", "axes": ["x", "y"]}}
    return Result(arrays, summary), spikes


def test_a_long_runs_curves_are_decimated_keeping_every_peak():
    from tdbs.report.signals import LIMIT, run_plots

    run, spikes = _spiky_run()
    plots = {p["id"]: p for p in run_plots(run, u_max=150.0)["plots"]}
    err = plots["error"]["traces"][0]
    volts = plots["voltages"]["traces"][1]
    assert len(err["x"]) <= 1.1 * LIMIT            # 300 001 samples down to a few thousand
    for when, height in spikes:                  # each one-sample spike is in, at its time
        k = int(np.argmin(np.abs(np.array(err["x"]) - when)))
        assert err["x"][k] == pytest.approx(when, abs=1e-4)
        assert err["y"][k] == pytest.approx(abs(height), rel=1e-5)
        j = volts["x"].index(err["x"][k])
        assert volts["y"][j] == pytest.approx(height, rel=1e-5)
    assert err["x"][0] == 0.0 and err["x"][-1] == 30.0


def test_saturated_spans_are_the_periods_at_the_limit():
    from tdbs.report.signals import saturated_spans

    t = np.arange(11) * 0.1                           # u[k] holds from t[k] to t[k+1]
    u = np.zeros((11, 2))
    u[2:4, 0] = 24.0                                  # joint 0 at +24 V over [0.2, 0.4)
    u[7, 1] = -12.0                                   # joint 1 at -12 V over [0.7, 0.8)
    u[9, 1] = -11.9                                   # under its limit: not shaded
    spans = saturated_spans(t, u, [24.0, 12.0])
    assert spans == [[pytest.approx(0.2), pytest.approx(0.4)],
                     [pytest.approx(0.7), pytest.approx(0.8)]]
    assert saturated_spans(t, np.zeros((11, 2)), [24.0, 12.0]) == []
    many = np.zeros((11, 1))
    many[::2] = 1.0                                   # 6 spans, merged across the gaps to 2
    merged = saturated_spans(t, many, 1.0, limit=2)
    assert len(merged) == 2 and merged[0][0] == 0.0 and merged[-1][1] == pytest.approx(1.0)


def test_a_diverged_run_gets_its_page_with_the_curves_ending_where_it_did(elbow_run, tmp_path):
    from tdbs.report import write_report
    from tdbs.results import Result

    run = Result.load(elbow_run)
    for name, values in run.arrays.items():
        if name != "t":
            values[1500:] = np.nan                 # as a run that diverged at t = 1.5 s
    run.summary = run.summary.replace(status="diverged")   # a frozen RunSummary
    run.save(tmp_path / "diverged")
    html = write_report(tmp_path / "diverged", check=False).read_text(encoding="utf-8")
    err = next(p for p in page_data(html)["plots"] if p["id"] == "error")["traces"][0]
    assert all(v is not None for v in err["y"][:1500])
    assert all(v is None for v in err["y"][1500:])      # gaps, not zeros, after it


# --- incomplete and truncated run folders --------------------------------------------------
def _damage(folder, how):
    if how == "no summary.json":
        (folder / "summary.json").unlink()
    elif how == "no result.npz":
        (folder / "result.npz").unlink()
    elif how == "truncated result.npz":
        data = (folder / "result.npz").read_bytes()
        (folder / "result.npz").write_bytes(data[:len(data) // 3])
    elif how == "truncated summary.json":
        text = (folder / "summary.json").read_text()
        (folder / "summary.json").write_text(text[:len(text) // 2])


@pytest.mark.parametrize("how", ["no summary.json", "no result.npz", "truncated result.npz",
                                 "truncated summary.json"])
def test_an_incomplete_run_folder_gets_one_line_and_no_page(elbow_run, tmp_path, capsys, how):
    from tdbs.cli import main

    folder = tmp_path / "run"
    shutil.copytree(elbow_run, folder, ignore=shutil.ignore_patterns("report.html"))
    _damage(folder, how)
    from tdbs.errors import IncompleteRun, ReplayError

    # a file missing: not a run to show; a file changed since its save: the run folder's
    # manifest says the run is incomplete (tdbs/run_folder.py)
    expected = IncompleteRun if how.startswith("truncated") else ReplayError
    assert main(["report", str(folder)]) == expected.exit_code
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("tdbs: error:"), err
    assert ("summary.json" in err) if "summary" in how else ("result.npz" in err)
    assert not (folder / "report.html").exists()


def test_not_a_folder_and_not_a_run(tmp_path, capsys):
    from tdbs.cli import main

    assert main(["report", str(tmp_path / "nowhere")]) == 7
    assert "no such folder" in capsys.readouterr().err
    assert main(["report", str(tmp_path)]) == 7
    assert "no result.npz" in capsys.readouterr().err


def test_the_command_writes_the_page_where_asked(elbow_run, tmp_path, capsys):
    from tdbs.cli import main

    target = tmp_path / "pages" / "elbow.html"
    assert main(["report", str(elbow_run), "--html", str(target), "--no-check",
                 "--fps", "10"]) == 0
    assert target.is_file() and "open it in a web browser" in capsys.readouterr().out
    assert "class='verdict-" not in target.read_text(encoding="utf-8")


def test_inline_shows_the_page_in_an_iframe(elbow_run):
    import tdbs.report

    shown = tdbs.report.inline(elbow_run, check=False)._repr_html_()
    assert shown.startswith("<iframe srcdoc=") and "TDBS_DATA" in shown


# --- study pages -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sweep_folder(tmp_path_factory):
    from tdbs.sweep import make_cases, run_sweep

    out = tmp_path_factory.mktemp("sweep")
    cases = make_cases([str(CONFIGS / "elbow.yaml")], ["controller.rho=2,10"],
                       ["simulation.duration=0.5"])
    run_sweep(cases, out, jobs=1)
    return out


def _targets(html):
    return page_data(html)["targets"]


def test_sweep_page_overlays_the_cases_and_opens_their_run_pages(sweep_folder):
    from tdbs.report import write_report

    page = write_report(sweep_folder, cases=1, check=False)
    html = page.read_text(encoding="utf-8")
    assert_self_contained(html)
    data = page_data(html)
    assert data["names"] == ["rho=2", "rho=10"]
    overlay = data["plots"][0]["traces"]
    assert [tr["name"] for tr in overlay] == ["rho=2", "rho=10"]
    # one run page written (the worst case); the other case opens the figures it kept
    worst = max(data["names"], key=lambda n: json.loads(
        (sweep_folder / n / "summary.json").read_text())["max_error_m"])
    other = next(n for n in data["names"] if n != worst)
    by_name = dict(zip(data["names"], data["targets"], strict=True))
    assert by_name[worst] == f"{worst.replace('=', '%3D')}/report.html"
    assert (sweep_folder / worst / "report.html").is_file()
    assert by_name[other] == f"{other.replace('=', '%3D')}/error.png"
    assert (sweep_folder / other / "error.png").is_file()
    assert page.stat().st_size < 2e6                 # plotly.js and the curves, no scene


def test_compare_page_overlays_each_controller_and_names_it(tmp_path):
    from tdbs.compare import run_compare
    from tdbs.report import write_report

    out = tmp_path / "compare"
    table = run_compare(CONFIGS / "elbow.yaml", ["law34", "law36"], out, jobs=1,
                        sets=["simulation.duration=0.3"])
    page = write_report(out, cases=0, check=False)
    html = page.read_text(encoding="utf-8")
    assert_self_contained(html)
    data = page_data(html)
    assert data["names"] == ["law34", "law36"]
    assert [tr["name"] for tr in data["plots"][0]["traces"]] == ["law34", "law36"]
    # each curve is that controller's own run: its peak is the table's max error [mm]
    for trace, row in zip(data["plots"][0]["traces"], table, strict=True):
        assert max(trace["y"]) == pytest.approx(1e3 * row["max_error_m"], rel=1e-3)
    assert ">law36<" in html                   # the table's first column is the controller


def test_montecarlo_page_has_the_envelope_influence_and_links(tmp_path):
    from tdbs.montecarlo import run_montecarlo
    from tdbs.report import write_report

    out = tmp_path / "mc"
    run_montecarlo(CONFIGS / "elbow_montecarlo.yaml", out, samples=4, seed=3, jobs=1,
                   fixed=[("simulation.duration", 0.5)], keep_runs=True)
    html = write_report(out, cases=0).read_text(encoding="utf-8")
    assert_self_contained(html)
    plots = {p["id"]: p for p in page_data(html)["plots"]}
    assert {"envelope", "max_error", "influence", "spearman"} <= set(plots)
    band = {tr["name"]: tr for tr in plots["envelope"]["traces"]}
    assert set(band) == {"5 %", "5–95 %", "median", "worst"}
    assert np.all(np.array(band["5 %"]["y"]) <= np.array(band["median"]["y"]) + 1e-12)
    assert np.all(np.array(band["median"]["y"]) <= np.array(band["5–95 %"]["y"]) + 1e-12)
    # the worst envelope's peak is the largest sample's max error
    table = json.loads((out / "montecarlo.json").read_text())["statistics"]["max_error_m"]
    assert max(band["worst"]["y"]) == pytest.approx(1e3 * table["max"], rel=1e-5)
    assert page_data(html)["targets"][0] == "sample_00000/"   # no page, no figures kept


def test_a_montecarlo_without_its_runs_shows_each_samples_figures_and_command(tmp_path):
    from tdbs.montecarlo import run_montecarlo
    from tdbs.report import write_report

    out = tmp_path / "mc"
    run_montecarlo(CONFIGS / "elbow_montecarlo.yaml", out, samples=3, seed=3, jobs=1,
                   fixed=[("simulation.duration", 0.5)])
    assert not (out / "sample_00000").exists()         # only the tables and cases.jsonl
    html = write_report(out).read_text(encoding="utf-8")
    assert_self_contained(html)
    data = page_data(html)
    assert "envelope" not in {p["id"] for p in data["plots"]}
    assert "no error envelope" in html and "influence" in {p["id"] for p in data["plots"]}
    assert data["targets"] == [None] * 3
    journal = [json.loads(line) for line in (out / "cases.jsonl").read_text().splitlines()]
    first = next(r for r in journal if r["case"] == "sample_00001")
    info = data["info"][1]
    assert info["name"] == "sample_00001"
    assert f"max error {1e3 * first['max_error_m']:.4g} mm" in info["figures"]
    command = info["command"]
    assert command.startswith(f"tdbs run {CONFIGS / 'elbow_montecarlo.yaml'} --set ")
    assert all(f"--set {o}" in command for o in first["overrides"])
    assert command.endswith("--out runs/sample_00001 && tdbs report runs/sample_00001")


def test_error_envelope_against_hand_computed_percentiles():
    from tdbs.report.study import error_envelope

    t = np.linspace(0.0, 1.0, 1001)
    curves = [(t, np.full_like(t, level)) for level in (1.0, 2.0, 3.0, 4.0, 5.0)]
    spike = np.full_like(t, 3.0)
    spike[500] = 100.0                                  # one sample: kept by the bucket max
    env = error_envelope(curves + [(t, spike)], buckets=10)
    assert env["count"] == 6
    hit = 5                       # t = 0.5 s opens bucket 5 of 10 over [0, 1] s: the spike's
    for k in range(10):
        values = [1, 2, 3, 100 if k == hit else 3, 4, 5]
        for p in (5, 50, 95):
            assert env[f"p{p}"][k] == pytest.approx(np.percentile(values, p))
    assert env["max"][hit] == 100.0 and np.sum(env["max"] == 100.0) == 1


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 100), st.floats(0, 100)), min_size=1, max_size=30))
def test_pareto_front_is_what_no_other_point_beats(points):
    from tdbs.report.study import pareto_front

    front = set(pareto_front(points))

    def beaten(i):
        a, b = points[i]
        return any((c <= a and d <= b) and (c < a or d < b) for c, d in points)

    for i in range(len(points)):
        if beaten(i):
            assert i not in front
    undominated = {points[i] for i in range(len(points)) if not beaten(i)}
    assert {points[i] for i in front} == undominated


@pytest.mark.slow
def test_tune_page_has_the_pareto_front_and_opens_the_best_trial(tmp_path):
    from tdbs.report import write_report
    from tdbs.tune import tune

    out = tmp_path / "tune"
    report = tune(CONFIGS / "elbow.yaml", out, trials=30, seed=1, jobs=1,
                  fixed=[("simulation.duration", 1.2)], keep_runs=True)
    html = write_report(out, cases=3, check=False).read_text(encoding="utf-8")
    assert_self_contained(html)
    data = page_data(html)
    traces = {tr["name"]: tr for tr in data["plots"][0]["traces"]}
    assert {"feasible", "Pareto front", "best", "config's gains"} <= set(traces)
    best = traces["best"]["customdata"][0]
    assert best == report["best_row"]["trial"]
    front = traces["Pareto front"]
    assert front["x"] == sorted(front["x"])          # by peak voltage, error falling
    assert all(a >= b for a, b in zip(front["y"], front["y"][1:], strict=False))
    assert data["targets"][0] == "trial_00000/report.html"   # the config's gains: a page


def test_the_command_is_a_plug_in():
    from tdbs.commands import BUILTIN, commands

    assert BUILTIN["report"] == "report"
    assert commands()["report"].docs == "docs/report.md"
    assert (REPO / "docs" / "report.md").is_file()


@pytest.mark.slow
def test_the_z1_page_with_simplified_meshes_is_within_its_budget(tmp_path):
    """The Unitree Z1 (example-robot-data, 21 MB of Collada meshes) with --max-faces 5000:
    its page is under 10 MB."""
    pytest.importorskip("example_robot_data")
    import yaml

    from tdbs.model import load_robot
    from tdbs.report import write_report
    from tdbs.results import Result

    robot_dir = tmp_path / "z1"
    robot_dir.mkdir()
    drive = {"r": 0.01, "Jm": 1e-5, "R": 1.0, "Km": 0.05, "Kb": 0.05, "Bm": 1e-4, "u_max": 48}
    for name, content in (("robot.yaml", {"example_robot_data": "z1",
                                          "task": {"frame": "gripperStator"},
                                          "locked_joints": {"jointGripper": 0.0}}),
                          ("actuators.yaml", {"defaults": drive, "joints": {
                              f"joint{i}": {} for i in range(1, 7)}})):
        (robot_dir / name).write_text(yaml.safe_dump(content))
    robot = load_robot(robot_dir)
    t = np.arange(0.0, 5.0 + 1e-9, 0.001)
    q = np.outer(np.sin(np.pi * t / 5.0), [0.8, 1.0, -1.0, 0.3, 0.4, 0.5])
    x = np.array([robot.task_position(qk) for qk in q[::10]]).repeat(10, axis=0)[:t.size]
    u = np.outer(np.cos(t), np.full(6, 20.0))
    arrays = {"t": t, "q": q, "dq": np.gradient(q, t, axis=0), "x": x, "x_des": x + 1e-4,
              "u": u, "error_norm": np.full(t.size, 1.7e-4), "h_hat": u}
    summary = {"status": "ok", "duration_s": 5.0, "joints": list(robot.joint_names),
               "joint_units": ["rad"] * 6, "robot_path": str(robot_dir),
               "task": {"frame": "gripperStator", "kind": "position", "axes": ["x", "y", "z"]}}
    run = tmp_path / "run"
    Result(arrays, summary).save(run)
    page = write_report(run, max_faces=5000, check=False)
    assert_self_contained(page.read_text(encoding="utf-8"))
    assert page.stat().st_size < 10e6


def test_run_writes_its_report_with_the_run(tmp_path, capsys):
    from conftest import CONFIGS

    from tdbs.cli import main

    out = tmp_path / "run"
    assert main(["run", str(CONFIGS / "elbow.yaml"), "--out", str(out), "--no-plots",
                 "--set", "simulation.duration=0.3", "--report"]) == 0
    assert f"report: {out / 'report.html'}" in capsys.readouterr().out
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "tdbsReport" in page and page.count("<html") == 1
