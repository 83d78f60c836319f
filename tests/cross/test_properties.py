"""Property tests: any mutation of a config or an actuator file either loads or raises a
TdbsError that names the file and the key, joint or line, in one line with a documented exit
code; nothing else escapes."""

import shutil
from pathlib import Path

import yaml
from conftest import CONFIGS, ELBOW
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from tdbs import TdbsError, build, load_config, load_robot
from tdbs.errors import EXIT_CODES

VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-5, 5),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -1.0, 1e-9, 1e9, 0.001, 2.5]),
    st.text(max_size=6),
    st.lists(st.floats(-3, 3, allow_nan=False), max_size=4),
    st.dictionaries(st.sampled_from(["a", "type", "rho", "x"]), st.integers(), max_size=2),
)


def _paths(data, prefix=()):
    """Every key path in a nested mapping, plus a made-up key under each mapping."""
    yield prefix + ("made_up",)
    if isinstance(data, dict):
        for key, value in data.items():
            yield prefix + (key,)
            yield from _paths(value, prefix + (key,))


def _named(exc: TdbsError, *files) -> None:
    """The error says where: one of ``files``, and a key, joint or line in it."""
    text = str(exc)
    assert "\n" not in text and len(text) < 600, text
    assert exc.exit_code in EXIT_CODES and exc.exit_code not in (0, 1), text
    assert exc.file in {str(f) for f in files}, text
    assert exc.key or exc.joint or "line " in exc.message, text
    event(f"refused: {type(exc).__name__}")


def _mutate(data, path, value, delete):
    node = data
    for part in path[:-1]:
        if not isinstance(node.get(part), dict):
            node[part] = {}
        node = node[part]
    if delete:
        node.pop(path[-1], None)
    else:
        node[path[-1]] = value


def _robot_files(data) -> list:
    """The files of the robot a mutated config names (its errors name those)."""
    robot = data.get("robot")
    if not isinstance(robot, str):
        return []
    return [Path(robot), Path(robot) / "robot.yaml", Path(robot) / "actuators.yaml"]


BASE_CONFIG = yaml.safe_load((CONFIGS / "elbow.yaml").read_text())
# optional keys the shipped config does not set
OPTIONAL = [("trajectory", "axes"), ("trajectory", "orientation"), ("controller", "q_rest"),
            ("controller", "inertia_diagonal"), ("controller", "posture_gain"),
            ("simulation", "initial", "q0"), ("payload", "mass"), ("payload", "offset"),
            ("controller", "manipulability_threshold"), ("trajectory", "start")]
CONFIG_PATHS = sorted(set(_paths(BASE_CONFIG)) | set(OPTIONAL))
SENSORS_CONFIG = yaml.safe_load((CONFIGS / "elbow_sensors.yaml").read_text())
SENSOR_PATHS = sorted(p for p in set(_paths(SENSORS_CONFIG))
                      if p[0] in ("sensors", "controller"))
BASE_ACTUATORS = yaml.safe_load((ELBOW / "actuators.yaml").read_text())
ACTUATOR_PATHS = sorted(set(_paths(BASE_ACTUATORS)))


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(mutations=st.lists(st.tuples(st.sampled_from(CONFIG_PATHS), VALUES, st.booleans()),
                          min_size=1, max_size=3))
def test_mutated_configs_load_or_raise_tdbs_errors(tmp_path_factory, mutations):
    folder = tmp_path_factory.mktemp("cfg")
    data = yaml.safe_load(yaml.safe_dump(BASE_CONFIG))
    for path, value, delete in mutations:
        _mutate(data, path, value, delete)
    data["robot"] = str(ELBOW) if data.get("robot") == "../robots/elbow" else data.get("robot")
    path = folder / "mutated.yaml"
    path.write_text(yaml.safe_dump(data))
    try:
        build(load_config(path, [("simulation.check_workspace", False)]))
        event("loaded")
    except TdbsError as exc:
        _named(exc, path, *_robot_files(data))


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(mutations=st.lists(st.tuples(st.sampled_from(SENSOR_PATHS), VALUES, st.booleans()),
                          min_size=1, max_size=3))
def test_mutated_sensor_settings_load_or_raise_tdbs_errors(tmp_path_factory, mutations):
    """configs/elbow_sensors.yaml: its sensors and filter keys mutated; a build that loads
    also runs 20 periods, whatever the period (the sensors and the filter act only then)."""
    folder = tmp_path_factory.mktemp("cfg")
    data = yaml.safe_load(yaml.safe_dump(SENSORS_CONFIG))
    for path, value, delete in mutations:
        _mutate(data, path, value, delete)
    data["robot"] = str(ELBOW)
    path = folder / "mutated.yaml"
    path.write_text(yaml.safe_dump(data))
    try:
        config = load_config(path, [("simulation.check_workspace", False)])
        twenty = config.simulation.model_copy(update={"duration": 20 * config.controller.period})
        experiment = build(config.model_copy(update={"simulation": twenty}))
    except TdbsError as exc:
        _named(exc, path, *_robot_files(data))
        return
    event("loaded")
    experiment.simulate()


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(mutations=st.lists(st.tuples(st.sampled_from(ACTUATOR_PATHS), VALUES, st.booleans()),
                          min_size=1, max_size=3))
def test_mutated_actuator_files_load_or_raise_tdbs_errors(tmp_path_factory, mutations):
    folder = tmp_path_factory.mktemp("robot") / "elbow"
    shutil.copytree(ELBOW, folder)
    data = yaml.safe_load(yaml.safe_dump(BASE_ACTUATORS))
    for path, value, delete in mutations:
        _mutate(data, path, value, delete)
    (folder / "actuators.yaml").write_text(yaml.safe_dump(data))
    try:
        robot = load_robot(folder)
    except TdbsError as exc:
        _named(exc, folder / "actuators.yaml")
        return
    event("loaded")
    assert robot.n == 2 and (robot.K > 0).all()
