"""Command-line and config values that cannot make a run get one clear error, in the layer
that reads them (argparse types, the config schema), never an internal error (issue #13)."""

import pytest
from conftest import CONFIGS

from tdbs.cli import main

ELBOW = str(CONFIGS / "elbow.yaml")


@pytest.mark.parametrize("argv, text", [
    (["sweep", ELBOW, "--jobs", "0"], "--jobs: needs at least 1, got 0"),
    (["montecarlo", ELBOW, "--jobs", "-1"], "--jobs: needs at least 1, got -1"),
    (["montecarlo", ELBOW, "--samples", "0"], "--samples: needs at least 1"),
    (["replay", "runs/x", "--port", "99999"], "a TCP port is 1 to 65535, got 99999"),
    (["continue", "runs/x", "--until", "nan"], "needs a finite time >= 0 [s], got nan"),
    (["continue", "runs/x", "--until", "inf"], "needs a finite time >= 0 [s], got inf"),
])
def test_usage_errors_exit_2_naming_the_option(argv, text, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    assert text in capsys.readouterr().err


@pytest.mark.parametrize("sets, text", [
    (["name="], "key 'name': is empty"),
    (["name=''"], "a run name is one folder name"),
    (["name=/tmp/elsewhere"], "a run name is one folder name"),
    (["name=.."], "a run name is one folder name"),
    (["simulation.duration=1e12"], "more than the 5e+07 a run holds"),
    (["simulation.duration=0.0001"], "is longer than simulation.duration"),
    (["simulation.voltage_limit=0"], "Input should be a valid boolean (got 0)"),
    (["plant.saturation=1"], "Input should be a valid boolean (got 1)"),
    (["sensors.seed=-1"], "key 'sensors.seed'"),
])
def test_config_values_that_cannot_run_are_config_errors(tmp_path, capsys, sets, text):
    argv = ["run", ELBOW, "--out", str(tmp_path / "out")]
    for item in sets:
        argv += ["--set", item]
    assert main(argv) == 3
    err = capsys.readouterr().err
    assert text in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out" / "result.npz").exists()


def test_info_at_a_configuration_that_is_not_finite(capsys):
    assert main(["info", str(CONFIGS.parent / "robots" / "elbow"), "--at", "nan,nan"]) == 3
    assert "is not finite" in capsys.readouterr().err


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    from tdbs import load_config, run_experiment

    folder = tmp_path_factory.mktemp("inputs") / "run"
    run_experiment(load_config(CONFIGS / "elbow.yaml", [("simulation.duration", 0.2)]),
                   folder, plots=False)
    return folder


def test_replay_never_replaces_a_file_of_a_run_folder(short_run, capsys):
    """The writer refuses: summary.json stays as it was (issue #13)."""
    before = (short_run / "summary.json").read_bytes()
    assert main(["replay", str(short_run), "--html", str(short_run / "summary.json")]) == 6
    assert "would replace a file of a run folder" in capsys.readouterr().err
    assert (short_run / "summary.json").read_bytes() == before
    under_a_file = short_run / "summary.json" / "replay.html"
    assert main(["replay", str(short_run), "--html", str(under_a_file)]) == 6
    assert "is a file, not a folder" in capsys.readouterr().err
    assert main(["replay", str(short_run), "--html", str(short_run)]) == 6
    assert "is a folder, not a file to write" in capsys.readouterr().err
    # an HTML replay there may be written, and written again
    for _ in range(2):
        assert main(["replay", str(short_run), "--html", str(short_run / "replay.html")]) == 0


def _copy_run(short_run, tmp_path):
    import shutil

    folder = tmp_path / "copy"
    shutil.copytree(short_run, folder)
    return folder


@pytest.mark.parametrize("damage, text", [
    (lambda f: (f / "result.npz").write_bytes((f / "result.npz").read_bytes()[:500]),
     "result.npz cannot be read (truncated"),
    (lambda f: (f / "checkpoint.json").write_text("[1, 2]"),
     "checkpoint.json holds a list, not the dict tdbs writes"),
    (lambda f: (f / "checkpoint.json").write_text('{"format": 2}'), "checkpoint.json lacks"),
    (lambda f: (f / "checkpoint.json").write_text(
        (f / "checkpoint.json").read_text().replace('"state": [', '"state": [NaN, ', 1)),
     "'state' holds a value that is not finite"),
    (lambda f: (f / "summary.json").write_text("{ not json"), "summary.json is not valid JSON"),
])
def test_a_damaged_run_folder_is_refused_by_continue_in_one_line(short_run, tmp_path, capsys,
                                                                damage, text):
    folder = _copy_run(short_run, tmp_path)
    damage(folder)
    assert main(["continue", str(folder), "--until", "0.4"]) == 8
    err = capsys.readouterr().err
    assert text in err and len(err.strip().splitlines()) == 1, err
