"""tdbs.project: a study copied from a shipped one keeps its files' comments."""

from pathlib import Path

import pytest
import yaml

from tdbs.errors import ConfigError, OutputError
from tdbs.project import first_comment, init_project, rewrite_yaml, shipped_configs


def _comments(path: Path) -> list[str]:
    return [line.partition("#")[2].strip() for line in path.read_text().splitlines()
            if "#" in line]


def test_init_points_the_config_at_the_copy_and_keeps_every_comment(tmp_path):
    config, robot = init_project(tmp_path / "study", "elbow")
    source = shipped_configs()["elbow"]
    assert yaml.safe_load(config.read_text())["robot"] == "robots/elbow"
    assert _comments(config) == _comments(source)
    before = {k: v for k, v in yaml.safe_load(source.read_text()).items() if k != "robot"}
    after = {k: v for k, v in yaml.safe_load(config.read_text()).items() if k != "robot"}
    assert after == before
    assert (robot / "robot.yaml").is_file()


def test_init_brings_in_files_named_outside_the_robot_folder(tmp_path):
    # panda_pose's robot.yaml names ../panda/actuators.yaml
    _, robot = init_project(tmp_path / "study", "panda_pose")
    spec = yaml.safe_load((robot / "robot.yaml").read_text())
    assert spec["actuators"] == "actuators.yaml" and (robot / "actuators.yaml").is_file()


def test_init_refuses_an_unknown_source_and_an_existing_copy(tmp_path):
    with pytest.raises(ConfigError, match="not a config tdbs ships"):
        init_project(tmp_path, "no_such_config")
    init_project(tmp_path, "elbow")
    with pytest.raises(OutputError, match="exists already"):
        init_project(tmp_path, "elbow")
    init_project(tmp_path, "elbow", force=True)


def test_rewrite_yaml_changes_one_key_and_keeps_the_rest_as_written(tmp_path):
    path = tmp_path / "a.yaml"
    text = "# head\na: 1   # the a\nb: 'quoted'\nc: [1, 2]\n"
    path.write_text(text)
    rewrite_yaml(path, {"a": 2})
    assert path.read_text() == text.replace("a: 1", "a: 2")


def test_first_comment_is_the_first_sentence_of_the_leading_comment(tmp_path):
    path = tmp_path / "a.yaml"
    path.write_text("# The first one. The second.\n# more\nkey: 1\n")
    assert first_comment(path) == "The first one"
    assert first_comment(path, width=6) == "The f…"
    assert first_comment(tmp_path / "missing.yaml") == ""
