"""A run folder holds one whole run or none: a save killed (SIGKILL) after any of its file
operations leaves the earlier run readable whole, or the new one whole (a first save cut short,
with no earlier run: a folder every reader refuses as incomplete, IncompleteRun, exit 19),
never a mix of two runs, and the next save completes."""

import json
import os
import shutil
import signal
import warnings

import numpy as np
import pytest
from conftest import CONFIGS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tdbs import Result, build, load_config
from tdbs.atomic import PREVIOUS, readable
from tdbs.cli import main
from tdbs.continuation import continue_run
from tdbs.errors import EXIT_CODES, IncompleteRun
from tdbs.replay import load_run
from tdbs.run_folder import LOCK, MANIFEST, RUN_FILES, RunFolderNotice, verify
from tdbs.sweep import Case, pending_cases


def _run(duration):
    result = build(load_config(CONFIGS / "elbow.yaml",
                               [("simulation.duration", duration)])).simulate()
    result.summary = result.summary.replace(overrides=[])   # as a sweep's case records them
    return result


def _plots(tag):
    """A derived writer standing for the plots: files that name the run they belong to."""
    def derived(staging):
        for name in ("path.png", "error.png"):
            (staging / name).write_text(tag)
    return derived


@pytest.fixture(scope="module")
def runs():
    return _run(0.1), _run(0.15)


def _visible(folder):
    return {p.name for p in folder.iterdir() if not p.name.startswith(".")} - {MANIFEST}


def _same(got, run) -> bool:
    """``got`` is ``run``: the same arrays, checkpoint and summary (but for the run id)."""
    if got.arrays.keys() != run.arrays.keys() or any(
            not np.array_equal(got.arrays[k], v, equal_nan=True) for k, v in run.arrays.items()):
        return False
    strip = lambda d: {k: v for k, v in (d or {}).items() if k != "run_id"}  # noqa: E731
    return (strip(got.checkpoint) == strip(run.checkpoint)
            and json.dumps(strip(got.summary), sort_keys=True, default=str)
            == json.dumps(strip(run.summary), sort_keys=True, default=str))


def _which(folder, old, new, old_files, new_files):
    """'old' or 'new' (the run each reader reads, whole), or 'incomplete' (each refuses)."""
    answers = set()
    for read in (Result.load, load_run):
        try:
            got = read(folder)
        except IncompleteRun as exc:
            assert str(exc).startswith(f"{folder}: incomplete run: ")
            answers.add("incomplete")
            continue
        matches = [name for name, run in (("old", old), ("new", new)) if _same(got, run)]
        assert len(matches) == 1, f"a mix of two runs was read in {folder}"
        where = readable(folder)                 # the folder, or its earlier run kept whole
        if (where / MANIFEST).exists():         # every file carries the manifest's run id
            run_id = json.loads((where / MANIFEST).read_text())["run_id"]
            assert got.summary["run_id"] == got.checkpoint["run_id"] == run_id
        answers.add(matches[0])
    assert len(answers) == 1, answers
    answer = answers.pop()
    if answer != "incomplete":               # no file of the other run is left beside it
        where = readable(folder)
        assert _visible(where) == (old_files if answer == "old" else new_files)
        for plot in ("path.png", "error.png"):
            if (where / plot).exists():
                assert (where / plot).read_text() == answer
    return answer


def _killed_save(result, folder, derived, k) -> bool:
    """Save ``result`` into ``folder`` in a child that SIGKILLs itself after its k-th file
    operation; True if it was killed (False: the save has fewer operations)."""
    pid = os.fork()
    if pid == 0:                                        # the child
        try:
            import tdbs.run_folder as rf

            rf._ops.update(ops=0, saves=0)
            os.environ["TDBS_TEST_KILL"] = f"ops:{k}"
            result.save(folder, derived)
        finally:
            os._exit(0)
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        assert os.WTERMSIG(status) == signal.SIGKILL
        return True
    assert os.WEXITSTATUS(status) == 0
    return False


@pytest.mark.parametrize("earlier", [
    "with its manifest and plots",
    # the same kills on a folder without a manifest: 4-8 s of forks, CI's slow stage
    pytest.param("of an older tdbs", marks=pytest.mark.slow)])
def test_a_save_killed_after_any_file_operation_is_never_read_as_a_mix(runs, tmp_path,
                                                                         earlier, capsys):
    old, new = (Result(dict(r.arrays), dict(r.summary), dict(r.checkpoint)) for r in runs)
    base = tmp_path / "base"
    old.save(base, _plots("old"))                   # a run with plots ...
    (base / "replay.html").write_text("old")
    old_files = _visible(base)
    if earlier == "of an older tdbs":
        (base / MANIFEST).unlink()
    else:
        from tdbs.run_folder import attach

        attach(base / "replay.html", base)          # ... and a replay written into it
    new_files = {"result.npz", "summary.json", "config.yaml", "checkpoint.json"}
    seen, k = [], 0
    while True:                                     # --force --no-plots over it, killed
        k += 1
        folder = tmp_path / f"k{k}"
        shutil.copytree(base, folder)
        killed = _killed_save(new, folder, None, k)
        answer = _which(folder, old, new, old_files, new_files)
        assert not (folder / LOCK).exists() or killed
        seen.append(answer)
        # the other readers agree: export, a resuming sweep, continue
        code = main(["export", str(folder), "--format", "csv", "--out",
                     str(tmp_path / f"k{k}.csv")])
        assert code == (19 if answer == "incomplete" else 0)
        if answer == "incomplete":
            assert "incomplete run" in capsys.readouterr().err
        todo, rows = pending_cases([Case(str(CONFIGS / "elbow.yaml"), (), folder.name)],
                                   tmp_path)
        assert (len(todo) == 1) == (answer == "incomplete")
        if answer != "incomplete":
            assert rows[folder.name]["steps"] == (old if answer == "old" else new).t.size
        if not killed:
            break
        with warnings.catch_warnings():                 # the killed save's lock taken over
            warnings.simplefilter("ignore", RunFolderNotice)
            again = Result(dict(new.arrays), dict(new.summary), dict(new.checkpoint))
            again.save(folder)                          # a later save completes
        assert _which(folder, old, new, old_files, new_files) == "new"
        assert not (folder / PREVIOUS).exists()
        assert not [p for p in folder.iterdir() if p.name.startswith(".tdbs-")]
    # until the new run is whole in place the earlier one is read, never "incomplete"
    assert seen[0] == "old" and seen[-1] == "new" and "incomplete" not in seen, seen
    assert seen == sorted(seen, key=["old", "new"].index), seen
    assert k >= 8                          # staged files, manifest, removals, renames


def test_continue_reads_a_first_save_cut_short_as_incomplete(runs, tmp_path):
    folder = tmp_path / "F"
    assert _killed_save(runs[1], folder, None, 9)      # result.npz renamed, no run before
    with pytest.raises(IncompleteRun):
        continue_run(folder, until=0.2, out=tmp_path / "G")
    assert not (tmp_path / "G" / "result.npz").exists()


def test_force_no_plots_leaves_no_plot_or_replay_of_the_earlier_run(tmp_path):
    out = tmp_path / "F"
    run = ["run", str(CONFIGS / "elbow.yaml"), "--out", str(out), "--set",
           "simulation.duration=0.2"]
    assert main([*run, "--html"]) == 0
    assert main(["export", str(out), "--format", "csv"]) == 0
    assert {"path.png", "error.png", "voltages.png", "result.csv", "replay.html"} <= set(
        verify(out)["files"])                       # the replay and export are listed
    assert main([*run, "--force", "--no-plots", "--set", "simulation.duration=0.3"]) == 0
    assert _visible(out) == {"result.npz", "summary.json", "config.yaml", "checkpoint.json"}
    assert verify(out)["files"].keys() == _visible(out)


def test_a_file_swapped_for_another_runs_is_refused_in_one_line(runs, tmp_path, capsys):
    one, two = tmp_path / "one", tmp_path / "two"
    runs[0].save(one)
    runs[1].save(two)
    shutil.copy(two / "summary.json", one / "summary.json")
    assert main(["export", str(one), "--format", "csv"]) == IncompleteRun.exit_code == 19
    assert 19 in EXIT_CODES
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == [f"tdbs: error: {one}: incomplete run: summary.json is not the file "
                     "manifest.json lists (another size or sha256); its save was cut short "
                     "(or a file was changed since) (re-run it)"]
    assert main(["replay", str(one), "--html", str(tmp_path / "r.html")]) == 19


def test_a_run_folder_of_an_older_tdbs_is_read_with_a_note(runs, tmp_path):
    folder = tmp_path / "F"
    runs[0].save(folder)
    (folder / MANIFEST).unlink()
    with pytest.warns(RunFolderNotice, match="no manifest.json"):
        result = Result.load(folder)
    assert np.array_equal(result.t, runs[0].t)


@pytest.mark.slow                   # three processes, a run killed twice: 4-11 s
def test_a_killed_long_run_keeps_its_periodic_checkpoint_and_continue_finishes_it(tmp_path):
    """The run saves itself every output.checkpoint_every [s]; killed right after its first
    such save (by the test hook, not by a timer), and its continuation killed in turn,
    'tdbs continue' gives the arrays of the run made in one piece, bit for bit."""
    import subprocess
    import sys

    from conftest import REPO

    out = tmp_path / "F"
    sets = [("simulation.duration", 1.0), ("output.checkpoint_every", 1e-9)]
    args = ["run", str(CONFIGS / "elbow.yaml"), "--out", str(out), "--no-plots"]
    for key, value in sets:
        args += ["--set", f"{key}={value}"]
    child = subprocess.run([sys.executable, "-m", "tdbs", *args], cwd=REPO,
                           env={**os.environ, "TDBS_TEST_KILL": "saves:1"},
                           capture_output=True, text=True, timeout=300)
    assert child.returncode == -signal.SIGKILL, child.stderr
    cut = Result.load(out)
    assert cut.status == "interrupted" and "checkpoint_every" in cut.summary["message"]
    assert cut.checkpoint["k"] == cut.t.size == 256      # the clock is read every 256 periods
    child = subprocess.run([sys.executable, "-m", "tdbs", "continue", str(out), "--no-plots"],
                           cwd=REPO, env={**os.environ, "TDBS_TEST_KILL": "saves:1"},
                           capture_output=True, text=True, timeout=300)
    assert child.returncode == -signal.SIGKILL, child.stderr   # a continue killed in turn
    assert Result.load(out).checkpoint["k"] == 512
    assert main(["continue", str(out), "--no-plots"]) == 0
    whole = build(load_config(CONFIGS / "elbow.yaml", sets)).simulate()
    joined = Result.load(out)
    assert joined.arrays.keys() == whole.arrays.keys() and joined.t.size == 1001
    for name, value in whole.arrays.items():
        assert np.array_equal(value, joined.arrays[name], equal_nan=True), name
    assert joined.status == "ok"


@pytest.fixture(scope="module")
def saved(runs, tmp_path_factory):
    folder = tmp_path_factory.mktemp("saved") / "run"
    runs[0].save(folder, _plots("old"))
    return folder


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(["result.npz", "summary.json", "config.yaml", "checkpoint.json",
                             "path.png"]),
       where=st.floats(0, 1), byte=st.integers(0, 255), cut=st.booleans())
def test_any_byte_changed_in_any_file_of_a_run_is_refused_as_incomplete(saved, tmp_path,
                                                                       name, where, byte,
                                                                       cut):
    folder = tmp_path / f"damaged-{name}"
    shutil.rmtree(folder, ignore_errors=True)
    shutil.copytree(saved, folder)
    data = bytearray((folder / name).read_bytes())
    i = int(where * (len(data) - 1))
    if cut:
        data = data[:i]
    elif data[i] == byte:
        return                                        # no change
    else:
        data[i] = byte
    (folder / name).write_bytes(bytes(data))
    with pytest.raises(IncompleteRun, match=f"incomplete run: {name} is not the file"):
        Result.load(folder)


@pytest.mark.parametrize("name", ["../summary.json", "/etc/hostname", ".."])
def test_a_manifest_naming_a_file_outside_its_folder_is_refused(saved, tmp_path, name):
    folder = tmp_path / "F"
    shutil.copytree(saved, folder)
    manifest = json.loads((folder / MANIFEST).read_text())
    manifest["files"][name] = {"size": 1, "sha256": "0" * 64}
    (folder / MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(IncompleteRun, match="lists a file outside the folder"):
        Result.load(folder)
    from tdbs.run_folder import _listed

    assert name not in _listed(folder)        # and a save there never removes it


def test_a_killed_replacement_leaves_every_reader_of_a_case_reading_the_earlier_run(
        runs, tmp_path):
    """The class of round 5: every reader of a run or case folder reads through
    tdbs.run_folder.run_files. A case of a compare study replaced by another run and killed
    after each file operation of its save: the study's page (its error curves), compare's
    resume (a row per case, from its folder) and continue read the earlier run whole until the new
    one is in place, never the new result.npz beside the earlier summary."""
    from tdbs.report.studies.common import error_curve
    from tdbs.report.study import study_view
    from tdbs.sweep import write_table

    old, new = runs
    base = tmp_path / "study"
    old.save(base / "law34")
    write_table([{"controller": "law34", "status": "ok", **{k: old.summary.get(k) for k in (
        "max_error_m", "rms_error_m")}}], base, ("controller", "status", "max_error_m",
                                                "rms_error_m"), "compare")
    old_npz = (base / "law34" / "result.npz").read_bytes()
    case = Case(str(CONFIGS / "elbow.yaml"), (), "law34")
    seen, mixed, k = [], False, 0
    while True:
        k += 1
        study = tmp_path / f"k{k}"
        shutil.copytree(base, study)
        folder = study / "law34"
        killed = _killed_save(new, folder, None, k)
        # the earlier run until the swap says its new set is whole (tdbs/atomic.py)
        swapping = (folder / PREVIOUS).exists() and not _done(folder)
        read = old if swapping or (folder / "result.npz").read_bytes() == old_npz else new
        t, e = error_curve(folder)                                  # the study's page
        assert np.array_equal(t, read.t) and np.array_equal(e, read.error_norm)
        trace = study_view(study).plots[0]["traces"][0]
        assert trace["x"][-1] == pytest.approx(read.t[-1])
        _, rows = pending_cases([case], study)                      # compare's resume
        assert rows["law34"]["steps"] == read.t.size
        seen.append("old" if read is old else "new")
        if killed and (folder / "result.npz").read_bytes() != old_npz and not mixed:
            mixed = True            # the new result.npz in place, the earlier summary kept
            assert (folder / PREVIOUS / "summary.json").is_file()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RunFolderNotice)    # the killed save's lock
                longer = continue_run(folder, until=float(old.t[-1]) + 0.002,
                                      out=tmp_path / "continued", plots=False)
            assert np.array_equal(longer.t[:old.t.size], old.t)      # continue: from old
            assert np.array_equal(longer.arrays["x"][:old.t.size], old.arrays["x"])
        if not killed:
            break
    assert mixed and seen == sorted(seen, key=["old", "new"].index), seen
    assert seen.count("old") >= 6, seen         # the journal, the manifest, each rename


def _done(folder) -> bool:
    """The swap into ``folder`` had put its whole new set in place (its journal says so)."""
    journal = folder / PREVIOUS / ".replacing.json"
    return journal.is_file() and json.loads(journal.read_text()).get("done") is True


def test_an_earlier_run_left_beside_a_whole_new_one_is_ignored_then_removed(runs, tmp_path):
    """A save killed between its last two steps (the new run whole in place, its journal
    saying so, .tdbs-previous/ not removed yet): every reader reads the new run, and the
    next save removes the earlier one before it keeps the run it replaces."""
    old, new = runs
    base = tmp_path / "base"
    old.save(base)
    k = 0
    while True:
        k += 1
        folder = tmp_path / f"k{k}"
        shutil.copytree(base, folder)
        assert _killed_save(new, folder, None, k), "the save ended before its last step"
        if _done(folder):
            break
    assert (folder / PREVIOUS / "result.npz").is_file()         # the earlier run, left
    assert readable(folder) == folder
    for read in (Result.load, load_run):
        assert np.array_equal(read(folder).t, new.t)
    assert np.array_equal(continue_run(folder, until=float(new.t[-1]) + 0.002,
                                       out=tmp_path / "on", plots=False).t[:new.t.size], new.t)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RunFolderNotice)        # the killed save's lock
        assert _killed_save(old, folder, None, 1 + len(RUN_FILES) + 1)   # kept, then killed
    assert (folder / PREVIOUS).is_dir() and not _done(folder)   # ... the new run kept
    assert np.array_equal(Result.load(folder).t, new.t)         # the run it replaced, not old
    old.save(folder)
    assert not (folder / PREVIOUS).exists() and np.array_equal(Result.load(folder).t, old.t)
