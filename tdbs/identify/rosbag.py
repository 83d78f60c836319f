r"""A ROS 2 bag as an identification log: encoder positions and applied voltages from two topics.

What is read (docs/identification.md, "From a ROS 2 bag"), with the pure-Python ``rosbags``
library (the optional extra ``tdbs[ros]``; no ROS installation):

- a bag folder (``metadata.yaml`` with ``.db3`` or ``.mcap`` storage), or one storage file
  (``.mcap``, ``.db3``) on its own; a ROS 1 ``.bag`` is not (``rosbags-convert`` makes a
  ROS 2 bag of it);
- positions: ``sensor_msgs/msg/JointState`` on :data:`POSITIONS_TOPIC`, ``position[i]`` the
  joint ``name[i]``'s encoder position [rad] (m for a prismatic joint);
- voltages: ``sensor_msgs/msg/JointState`` on :data:`VOLTAGES_TOPIC`, ``effort[i]`` the
  voltage [V] applied to joint ``name[i]``'s drive (a driver that commands voltages publishes
  what it applied, as ``joint_state_broadcaster`` publishes efforts); or a
  ``std_msgs/msg/Float64MultiArray`` whose ``data`` holds one voltage [V] per joint of the
  nominal robot, in its order (what ros2_control's ``forward_command_controller`` takes on
  ``/<controller>/commands``);
- time: each message's ``header.stamp`` [s]. When a topic has no stamps (every stamp zero, a
  publisher that leaves it unset, or a Float64MultiArray, which has no header), both topics
  take the bag's log time (when the recorder received each message) instead: one clock for
  both, said in :attr:`BagLog.clock` and :attr:`BagLog.note`.

Names are per message (any order; joints the nominal robot does not have, e.g. a gripper,
are ignored), mapped to the nominal's by ``joint_map`` (bag name → nominal name). A voltage
is a command, sampled and held: each position sample takes the last voltage published at or
before its time (zero-order hold), and position samples before the first voltage are dropped.
Times [s] count from the first sample kept. The checks every log gets
(:func:`tdbs.identify.logs.read_log`) follow.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import IdentificationError

__all__ = ["POSITIONS_TOPIC", "VOLTAGES_TOPIC", "JOINT_STATE", "ARRAY", "BagLog", "is_bag",
           "read_bag"]

#: the topics read by default (positions: a JointState; voltages: a JointState or an ARRAY)
POSITIONS_TOPIC = "/joint_states"
VOLTAGES_TOPIC = "/motor_voltages"
JOINT_STATE = "sensor_msgs/msg/JointState"
ARRAY = "std_msgs/msg/Float64MultiArray"
#: the storage files read on their own (without a bag folder's metadata.yaml)
STORAGE_SUFFIXES = (".mcap", ".db3")
INSTALL = 'pip install "tdbs[ros]"'


@dataclass(frozen=True)
class BagLog:
    """The two topics of one bag aligned on the position samples, in the nominal's joint order.

    Attributes:
        t: time [s] from the first sample kept, shape (N,).
        q: positions [rad], shape (N, n); u: the voltages held at t [V], shape (N, n).
        clock: ``"header.stamp"`` or ``"log time"`` (a topic had no stamps).
        dropped: position samples before the first voltage, left out.
        note: what of the two above a user should hear, or None.
    """

    t: np.ndarray
    q: np.ndarray
    u: np.ndarray
    clock: str
    dropped: int
    note: str | None = None


def is_bag(path: Path) -> bool:
    """A bag folder (with its ``metadata.yaml``) or a storage file read on its own."""
    path = Path(path)
    if path.is_dir():
        return (path / "metadata.yaml").exists()
    return path.suffix.lower() in STORAGE_SUFFIXES


def _fail(path, message, hint=None):
    raise IdentificationError(message, file=path, hint=hint)


def read_bag(path, joints, joint_map=None, positions_topic: str = POSITIONS_TOPIC,
             voltages_topic: str = VOLTAGES_TOPIC) -> BagLog:
    """Positions and voltages of the nominal's ``joints`` (names, in order) from the bag at
    ``path``, aligned by zero-order hold (the module docstring).

    Raises:
        IdentificationError: rosbags is not installed; the bag cannot be read; a topic is not
            in it (its topics are listed), is of another message type, is empty, lacks a joint
            or a value; the voltages' times do not increase; no position follows the first voltage.
    """
    try:
        from rosbags.highlevel import AnyReader, AnyReaderError
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        _fail(path, "reading a ROS 2 bag needs the rosbags library, which is not installed",
              hint=INSTALL)
    path = Path(path)
    joint_map = dict(joint_map or {})
    try:
        # bags recorded before ROS 2 Iron carry no message definitions: the standard ones
        with AnyReader([path], default_typestore=get_typestore(Stores.LATEST)) as reader:
            topics = {c.topic: c.msgtype for c in reader.connections}
            positions = _topic(reader, path, topics, positions_topic, "position", joints,
                               joint_map, (JOINT_STATE,))
            voltages = _topic(reader, path, topics, voltages_topic, "effort", joints,
                              joint_map, (JOINT_STATE, ARRAY))
    except (AnyReaderError, OSError) as exc:
        _fail(path, f"cannot read it as a ROS 2 bag: {exc}",
              hint="give a bag folder (metadata.yaml and its storage) or an .mcap / .db3 file")
    (tp, logp, q), (tv, logv, u) = positions, voltages
    clock, notes = "header.stamp", []
    unstamped = [f"'{name}' (" + ("a Float64MultiArray has none" if stamps is None
                                  else "all zero") + ")"
                 for name, stamps in ((positions_topic, tp), (voltages_topic, tv))
                 if stamps is None or not stamps.any()]
    if unstamped:
        clock, tp, tv = "log time", logp, logv
        notes.append(f"time from the bag's log time: no header stamps on "
                     f"{' and '.join(unstamped)}")
    steps = np.diff(tv)
    if steps.size and not np.all(steps > 0):
        k = int(np.argmax(steps <= 0)) + 1
        _fail(path, f"the times ({clock}) of topic '{voltages_topic}' do not increase at "
              f"message {k}", hint="record each voltage once, in order")
    held = np.searchsorted(tv, tp, side="right") - 1      # last voltage at or before
    keep = held >= 0
    if not keep.any():
        _fail(path, f"no message of '{positions_topic}' is at or after the first of "
              f"'{voltages_topic}' ({clock}): no voltage is known at any position sample",
              hint="record both topics over the same time")
    dropped = int((~keep).sum())
    if dropped:
        notes.append(f"{dropped} sample(s) of '{positions_topic}' before the first voltage "
                     "left out")
    tp = tp[keep]
    t = (tp - tp[0]).astype(float) * 1e-9
    return BagLog(t, q[keep], u[held[keep]], clock, dropped, "; ".join(notes) or None)


def _topic(reader, path, topics, topic, field, joints, joint_map, kinds):
    """(header stamps [ns] or None, log times [ns], values (N, n)) of one topic of a message
    type in ``kinds``: a JointState's ``field`` by name, or a Float64MultiArray's ``data``."""
    if topic not in topics:
        listed = ", ".join(f"{name} ({kind})" for name, kind in sorted(topics.items()))
        _fail(path, f"has no topic '{topic}'; its topics: {listed or 'none'}",
              hint="name the topic with --positions-topic / --voltages-topic")
    if topics[topic] not in kinds:
        _fail(path, f"topic '{topic}' is a {topics[topic]}, not a {' or a '.join(kinds)}",
              hint="docs/identification.md, 'From a ROS 2 bag', says what each topic holds")
    connections = [c for c in reader.connections if c.topic == topic]
    columns: dict[tuple, list[int]] = {}
    stamps, log_times, rows = [], [], []
    for k, (connection, log_time, raw) in enumerate(reader.messages(connections=connections)):
        msg = reader.deserialize(raw, connection.msgtype)
        log_times.append(log_time)
        if connection.msgtype == ARRAY:
            values = np.asarray(msg.data, dtype=float)
            if len(values) != len(joints):
                _fail(path, f"message {k} of topic '{topic}' holds {len(values)} values, not "
                      f"one voltage per joint of the nominal robot ({', '.join(joints)})",
                      hint="a Float64MultiArray of voltages lists the joints in the nominal's "
                           "order; a JointState names them")
            rows.append(values)
            continue
        names = tuple(msg.name)
        if names not in columns:
            columns[names] = _columns(path, topic, k, names, joints, joint_map)
        values = np.asarray(getattr(msg, field), dtype=float)
        if len(values) != len(names):
            _fail(path, f"message {k} of topic '{topic}' names {len(names)} joints but has "
                  f"{len(values)} {field} values",
                  hint=f"the {field} field must give one value per name")
        rows.append(values[columns[names]])
        stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
    if not rows:
        _fail(path, f"topic '{topic}' has no messages")
    return (np.array(stamps, dtype=np.int64) if stamps else None,
            np.array(log_times, dtype=np.int64), np.array(rows))


def _columns(path, topic, k, names, joints, joint_map) -> list[int]:
    mapped = [joint_map.get(name, name) for name in names]
    for joint in joints:
        if joint not in mapped:
            _fail(path, f"joint '{joint}' of the nominal robot is not in message {k} of topic "
                  f"'{topic}', which names {', '.join(names) or 'no joint'}",
                  hint="map the bag's names with --joint-map BAG_NAME=ROBOT_NAME (repeatable)")
    return [mapped.index(joint) for joint in joints]
