"""tdbs identify from a ROS 2 bag: bags written by rosbags' own Writer (sqlite3 and MCAP
storage) from a simulated excitation run give what the run's CSV export gives; bad bags are
one line naming the file and the topic, exit 21, nothing written."""

import builtins
import json
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from identify_helpers import excitation_run, nominal_folder
from rosbags.rosbag2 import StoragePlugin, Writer  # the test extra has it (pyproject.toml)
from rosbags.typesys import Stores, get_typestore

import tdbs
from tdbs.cli import main
from tdbs.errors import IdentificationError
from tdbs.export import export_csv
from tdbs.identify import identify
from tdbs.identify.logs import read_log
from tdbs.identify.rosbag import ARRAY, JOINT_STATE
from tdbs.results import Result

STORE = get_typestore(Stores.LATEST)
JointState = STORE.types[JOINT_STATE]
Header = STORE.types["std_msgs/msg/Header"]
Time = STORE.types["builtin_interfaces/msg/Time"]
Float64MultiArray = STORE.types[ARRAY]
MultiArrayLayout = STORE.types["std_msgs/msg/MultiArrayLayout"]
String = STORE.types["std_msgs/msg/String"]
JOINTS = ("joint1", "joint2")
U_MAX = np.array([150.0, 150.0])
EPOCH = 1_750_000_000 * 10**9          # a bag's stamps are wall-clock times [ns]
STORAGES = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}


def _joint_state(stamp_ns, names, position=(), effort=()):
    stamp = Time(sec=int(stamp_ns // 10**9), nanosec=int(stamp_ns % 10**9))
    return JointState(header=Header(stamp=stamp, frame_id=""), name=list(names),
                      position=np.asarray(position, dtype=np.float64),
                      velocity=np.zeros(0, dtype=np.float64),
                      effort=np.asarray(effort, dtype=np.float64))


def _array(values):
    return Float64MultiArray(layout=MultiArrayLayout(dim=[], data_offset=0),
                             data=np.asarray(values, dtype=np.float64))


def write_bag(path, topics, storage="sqlite3"):
    """A ROS 2 bag at ``path``: ``topics`` maps a topic to (msgtype, [(log time [ns], msg)])."""
    with Writer(path, version=9, storage_plugin=STORAGES[storage]) as writer:
        for topic, (msgtype, messages) in topics.items():
            connection = writer.add_connection(topic, msgtype, typestore=STORE)
            for log_time, msg in messages:
                writer.write(connection, log_time, STORE.serialize_cdr(msg, msgtype))
    return path


def arm_topics(t, q, u, *, stamped=True, voltage_every=1, voltage_from=0, renamed=None):
    """/joint_states and /motor_voltages of samples t [s], q [rad], u [V] as a driver writes
    them: names in another order in every other message, a gripper the nominal does not have,
    voltages published at every ``voltage_every``-th sample from ``voltage_from`` on."""
    names = list(renamed or JOINTS)
    stamps = EPOCH + np.round(np.asarray(t) * 1e9).astype(np.int64)
    states, volts = [], []
    for k, stamp in enumerate(stamps):
        order = [1, 0] if k % 2 else [0, 1]
        msg_names = [names[i] for i in order] + ["gripper_finger"]
        header = int(stamp) if stamped else 0
        states.append((int(stamp), _joint_state(header, msg_names, [*q[k, order], 0.02])))
        if k >= voltage_from and (k - voltage_from) % voltage_every == 0:
            volts.append((int(stamp), _joint_state(header, msg_names[::-1],
                                                   [], [7.0, *u[k, order][::-1]])))
    return {"/joint_states": (JOINT_STATE, states), "/motor_voltages": (JOINT_STATE, volts)}


@pytest.fixture(scope="module")
def elbow_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("elbow_bag")
    nominal = nominal_folder("elbow", folder / "nominal")
    run = excitation_run("elbow", folder, 3.0)
    result = Result.load(run)
    csv = export_csv(result, folder / "log.csv")
    a = result.arrays
    return nominal, csv, (a["t"], a["q_meas"], a["u"])


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_a_bag_of_the_run_is_read_as_its_csv(elbow_run, tmp_path, storage):
    _, csv, (t, q, u) = elbow_run
    bag = write_bag(tmp_path / "bag", arm_topics(t, q, u), storage)
    from_bag = read_log(bag, JOINTS, U_MAX)
    from_csv = read_log(csv, JOINTS, U_MAX)
    assert from_bag.note is None
    assert np.allclose(from_bag.t, from_csv.t, rtol=0, atol=1e-9)     # ns stamps
    assert np.array_equal(from_bag.q, from_csv.q) and np.array_equal(from_bag.u, from_csv.u)


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_identifying_from_a_bag_gives_the_csvs_parameters(elbow_run, tmp_path, storage):
    nominal, csv, (t, q, u) = elbow_run
    bag = write_bag(tmp_path / "bag", arm_topics(t, q, u, renamed=("shoulder", "elbow")),
                    storage)
    from_bag = identify([bag], nominal, allow_unseen=True,
                        joint_map={"shoulder": "joint1", "elbow": "joint2"})
    from_csv = identify([csv], nominal, allow_unseen=True)
    assert_same_identification(from_bag, from_csv)


def assert_same_identification(a, b):
    """The same samples in (times within 10⁻¹⁴ s: ns stamps against the run's float times),
    so the same fit up to rounding: each seen parameter within 10⁻⁷ of its value plus 10⁻⁶ of
    its standard deviation (rounding moves a poorly seen one most), the inertia matrix and
    the drives within 10⁻⁸ (relative)."""
    pa, pb = a.parameters(), b.parameters()
    assert pa.keys() == pb.keys()
    for name, p in pb.items():
        if p["std"] is not None:
            assert abs(pa[name]["value"] - p["value"]) <= 1e-7 * abs(p["value"]) \
                + 1e-6 * p["std"], name
    for q in np.random.default_rng(5).uniform(-np.pi, np.pi, (10, 2)):
        assert np.allclose(a.robot.inertia(q), b.robot.inertia(q), rtol=1e-8, atol=0)
    for what in ("K", "damping", "Fs"):
        assert np.allclose(getattr(a.robot.drives, what), getattr(b.robot.drives, what),
                           rtol=1e-8, atol=0), what


@pytest.mark.parametrize("storage, suffix", [("mcap", "mcap"), ("sqlite3", "db3")])
def test_a_bare_storage_file_is_read(elbow_run, tmp_path, storage, suffix):
    _, csv, (t, q, u) = elbow_run
    bag = write_bag(tmp_path / "bag", arm_topics(t[:500], q[:500], u[:500]), storage)
    (file,) = bag.glob(f"*.{suffix}")
    (bag / "metadata.yaml").unlink()
    with pytest.raises(IdentificationError, match=f"holds {file.name} but no metadata.yaml"):
        read_log(bag, JOINTS, U_MAX)
    log = read_log(file, JOINTS, U_MAX)
    assert np.array_equal(log.q, q[:500]) and np.array_equal(log.u, u[:500])


def test_unstamped_messages_take_the_log_time_and_it_is_said(elbow_run, tmp_path):
    _, csv, (t, q, u) = elbow_run
    bag = write_bag(tmp_path / "bag", arm_topics(t[:500], q[:500], u[:500], stamped=False))
    log = read_log(bag, JOINTS, U_MAX)
    assert np.allclose(log.t, t[:500], rtol=0, atol=1e-9)
    assert "log time" in log.note and "/joint_states" in log.note


def test_voltages_as_a_float64_multi_array_in_the_nominals_order(elbow_run, tmp_path):
    # ros2_control's forward_command_controller: no header, so both topics on the log time
    _, csv, (t, q, u) = elbow_run
    topics = arm_topics(t[:500], q[:500], u[:500])
    topics["/arm_controller/commands"] = (ARRAY, [
        (log_time, _array(u[k])) for k, (log_time, _) in enumerate(topics.pop(
            "/motor_voltages")[1])])
    bag = write_bag(tmp_path / "bag", topics, "mcap")
    log = read_log(bag, JOINTS, U_MAX, voltages_topic="/arm_controller/commands")
    assert np.allclose(log.t, t[:500], rtol=0, atol=1e-9)
    assert np.array_equal(log.q, q[:500]) and np.array_equal(log.u, u[:500])
    assert "a Float64MultiArray has none" in log.note


def test_voltages_are_held_from_their_stamp_and_earlier_positions_dropped(tmp_path):
    # voltages at half the rate, from sample 10 on: sample k holds the voltage of sample
    # 10 + 2 ⌊(k − 10)/2⌋, and the 10 samples before the first voltage are left out
    t = np.arange(200) * 1e-3
    q = np.column_stack([np.sin(t), np.cos(t)])
    u = np.column_stack([np.arange(200.0), -np.arange(200.0)])
    bag = write_bag(tmp_path / "bag", arm_topics(t, q, u, voltage_every=2, voltage_from=10))
    log = read_log(bag, JOINTS, U_MAX * 100)
    k = np.arange(10, 200)
    assert np.allclose(log.t, t[k] - t[10], atol=1e-9)
    assert np.array_equal(log.q, q[k])
    assert np.array_equal(log.u, u[10 + 2 * ((k - 10) // 2)])
    assert "10 sample(s)" in log.note


@settings(max_examples=25, deadline=None)
@given(st.sets(st.integers(0, 400), min_size=1, max_size=40),
       st.sets(st.integers(0, 400), min_size=1, max_size=40))
def test_each_position_takes_the_last_voltage_at_or_before_it(position_ms, voltage_ms):
    # against a plain search over the stamps: the voltage of the latest stamp <= the sample's
    tp, tv = sorted(position_ms), sorted(voltage_ms)
    q = np.column_stack([np.arange(len(tp)), -np.arange(len(tp))]) * 1e-3
    states = [(EPOCH + k * 10**6, _joint_state(EPOCH + k * 10**6, JOINTS, q[i]))
              for i, k in enumerate(tp)]
    volts = [(EPOCH + k * 10**6, _joint_state(EPOCH + k * 10**6, JOINTS, [], [k, -k]))
             for k in tv]
    with tempfile.TemporaryDirectory() as folder:
        bag = write_bag(Path(folder) / "bag", {"/joint_states": (JOINT_STATE, states),
                                               "/motor_voltages": (JOINT_STATE, volts)}, "mcap")
        if tp[-1] < tv[0]:
            with pytest.raises(IdentificationError, match="no message of '/joint_states'"):
                read_log(bag, JOINTS, U_MAX * 10)
            return
        log = read_log(bag, JOINTS, U_MAX * 10)
    kept = [(i, k) for i, k in enumerate(tp) if k >= tv[0]]
    held = [max(v for v in tv if v <= k) for _, k in kept]
    assert np.allclose(log.t, [(k - kept[0][1]) * 1e-3 for _, k in kept], rtol=0, atol=1e-12)
    assert np.array_equal(log.q, q[[i for i, _ in kept]])
    assert np.array_equal(log.u, np.column_stack([held, [-v for v in held]]).astype(float))


def _short(**kwargs):
    t = np.arange(50) * 1e-3
    q = np.column_stack([np.sin(t), np.cos(t)])
    u = np.column_stack([np.sin(3 * t), np.cos(3 * t)]) * 10.0
    return arm_topics(t, q, u, **kwargs)


def _bad_bag(case, path, storage):
    topics = _short()
    if case == "no topic":
        topics["/motor_commands"] = topics.pop("/motor_voltages")
    elif case == "wrong type":
        topics["/joint_states"] = (ARRAY, [(EPOCH, _array([1.0, 2.0]))])
    elif case == "wrong voltage type":
        topics["/motor_voltages"] = ("std_msgs/msg/String", [(EPOCH, String(data="12 V"))])
    elif case == "array length":
        topics["/motor_voltages"] = (ARRAY, [(EPOCH, _array([1.0, 2.0, 3.0]))])
    elif case == "missing joint":
        topics["/joint_states"] = (JOINT_STATE, [
            (s, _joint_state(s, ["joint1"], [0.1])) for s, _ in topics["/joint_states"][1]])
    elif case == "empty":
        topics["/motor_voltages"] = (JOINT_STATE, [])
    elif case == "nan":
        msg = topics["/joint_states"][1][7][1]
        msg.position[0] = np.nan
    elif case == "millivolts":
        for _, msg in topics["/motor_voltages"][1]:
            msg.effort[:] *= 1000.0 * 100
    elif case == "no effort":
        for _, msg in topics["/motor_voltages"][1]:
            msg.effort = np.zeros(0)
    elif case == "late voltages":
        topics["/motor_voltages"] = (JOINT_STATE, [
            (s + 10**9, m) for s, m in topics["/motor_voltages"][1]])
        for _, m in topics["/motor_voltages"][1]:
            m.header.stamp.sec += 1
    elif case == "stamps back":
        msg = topics["/joint_states"][1][20][1]
        msg.header.stamp.nanosec -= 5_000_000
    elif case == "voltage stamps back":
        msg = topics["/motor_voltages"][1][5][1]
        msg.header.stamp.nanosec -= 1_000_000
    return write_bag(path, topics, storage)


@pytest.mark.parametrize("case, expected", [
    ("no topic", "has no topic '/motor_voltages'; its topics: /joint_states "
                 "(sensor_msgs/msg/JointState), /motor_commands (sensor_msgs/msg/JointState)"),
    ("wrong type", "topic '/joint_states' is a std_msgs/msg/Float64MultiArray, not a "
                   "sensor_msgs/msg/JointState"),
    ("wrong voltage type", "topic '/motor_voltages' is a std_msgs/msg/String, not a "
                           "sensor_msgs/msg/JointState or a std_msgs/msg/Float64MultiArray"),
    ("array length", "message 0 of topic '/motor_voltages' holds 3 values, not one voltage "
                     "per joint of the nominal robot (joint1, joint2)"),
    ("missing joint", "joint 'joint2' of the nominal robot is not in message 0 of topic "
                      "'/joint_states', which names joint1"),
    ("empty", "topic '/motor_voltages' has no messages"),
    ("nan", "a position of '/joint_states' is not a number (NaN or infinite) at sample 7"),
    ("millivolts", "u.joint1 (a voltage of '/motor_voltages') reaches"),
    ("no effort", "message 0 of topic '/motor_voltages' names 3 joints but has 0 effort"),
    ("late voltages", "no message of '/joint_states' is at or after the first of "
                      "'/motor_voltages'"),
    ("stamps back", "the time (header.stamp) of '/joint_states' does not increase at "
                    "sample 20"),
    ("voltage stamps back", "the times (header.stamp) of topic '/motor_voltages' do not "
                            "increase at message 5")])
@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_bad_bags_are_named_with_the_topic_and_what_is_wrong(tmp_path, case, expected, storage):
    bag = _bad_bag(case, tmp_path / "bag", storage)
    with pytest.raises(IdentificationError) as info:
        read_log(bag, JOINTS, U_MAX)
    assert str(bag) in str(info.value)
    assert expected in str(info.value)


def test_the_command_reads_a_bag_with_its_topics_and_refuses_a_bad_one(elbow_run, tmp_path,
                                                                       capsys):
    nominal, _, (t, q, u) = elbow_run
    topics = arm_topics(t, q, u, stamped=False)
    topics["/arm/encoders"] = topics.pop("/joint_states")
    bag = write_bag(tmp_path / "bag", topics, "mcap")
    code = main(["identify", str(bag), "--robot", str(nominal), "--out", str(tmp_path / "id"),
                 "--allow-unseen", "--positions-topic", "/arm/encoders"])
    out = capsys.readouterr().out
    assert code == 0 and "time from the bag's log time" in out
    assert tdbs.load_robot(tmp_path / "id").n == 2
    report = json.loads((tmp_path / "id" / "identification.json").read_text())
    assert "log time" in report["settings"]["log_notes"][str(bag)]
    code = main(["identify", str(bag), "--robot", str(nominal), "--out", str(tmp_path / "no"),
                 "--positions-topic", "/arm/encoders", "--voltages-topic", "/volts"])
    err = capsys.readouterr().err
    assert code == IdentificationError.exit_code == 21
    assert "has no topic '/volts'; its topics: /arm/encoders" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "no").exists()


def test_what_is_not_a_readable_bag_says_so(tmp_path):
    garbage = tmp_path / "log.mcap"
    garbage.write_bytes(b"not an mcap file at all")
    ros1 = tmp_path / "log.bag"
    ros1.write_bytes(b"#ROSBAG V2.0\n")
    for path, expected in ((garbage, "cannot read it as a ROS 2 bag"),
                           (ros1, "a ROS 1 bag is not read.*rosbags-convert --src")):
        with pytest.raises(IdentificationError, match=expected) as info:
            read_log(path, JOINTS, U_MAX)
        assert str(path) in str(info.value)


def test_without_rosbags_the_error_says_how_to_install_it(tmp_path, monkeypatch):
    bag = write_bag(tmp_path / "bag", _short())
    real = builtins.__import__

    def no_rosbags(name, *args, **kwargs):
        if name.startswith("rosbags"):
            raise ImportError(f"No module named '{name}'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_rosbags)
    with pytest.raises(IdentificationError, match=r'pip install "tdbs\[ros\]"'):
        read_log(bag, JOINTS, U_MAX)


def test_the_commands_topic_defaults_are_the_readers():
    import argparse

    from tdbs.commands.identify import arguments
    from tdbs.identify.rosbag import POSITIONS_TOPIC, VOLTAGES_TOPIC

    parser = argparse.ArgumentParser()
    arguments(parser)
    helps = {a.dest: a.help for a in parser._actions}
    assert f"(default {POSITIONS_TOPIC})" in helps["positions_topic"]
    assert f"(default {VOLTAGES_TOPIC})" in helps["voltages_topic"]
