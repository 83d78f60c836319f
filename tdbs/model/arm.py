"""A new arm from Python: a URDF you bring plus an actuator YAML, without a robot folder.

:func:`load_arm` does what :func:`~tdbs.model.loading.load_robot` does for a folder's
``robot.yaml`` (the same checks, the same errors), with the task and options as arguments::

    robot = load_arm("my_arm.urdf", "my_actuators.yaml", frame="tool0", kind="pose")

:func:`write_robot_folder` saves the same description as a robot folder (``robot.yaml`` next
to the actuator file), which ``tdbs run``, ``tdbs info`` and ``tdbs replay`` read.
The formats are described in ``docs/models.md``; a worked example is ``docs/new-arm.md``.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import yaml

from .._yaml import validate
from ..errors import RobotModelError
from .loading import ROBOT_FILE, RobotFile, robot_from_spec
from .robot import Robot

__all__ = ["load_arm", "write_robot_folder"]


def _spec(urdf, actuators, frame, kind, axes, locked_joints, gravity, package_dirs, name):
    data = {"name": name, "urdf": str(urdf), "actuators": str(actuators),
            "task": {"frame": frame, "kind": kind, "axes": list(axes)},
            "gravity": [float(g) for g in gravity],
            "locked_joints": {str(k): float(v) for k, v in (locked_joints or {}).items()},
            "package_dirs": [str(p) for p in package_dirs]}
    return validate(RobotFile, data, error=RobotModelError)


def load_arm(urdf, actuators, *, frame: str, kind: str = "position", axes=("x", "y", "z"),
             locked_joints=None, gravity=(0.0, 0.0, -9.81), package_dirs=(), name=None,
             check_meshes: bool = True) -> Robot:
    """The true-plant :class:`Robot` of a URDF with the drives of an actuator YAML.

    Args:
        urdf: path of the URDF file.
        actuators: path of the actuator YAML, one entry per driven joint (``docs/models.md``).
        frame: the task frame, a link or joint name of the URDF.
        kind: ``position`` (X = the frame origin's ``axes`` [m]) or ``pose`` (6-D).
        axes: world axes of a position task, e.g. ``("x", "y")`` for a planar arm.
        locked_joints: ``{joint name: value [rad or m]}`` of joints held fixed (grippers).
        gravity: gravity in the world frame [m/s²].
        package_dirs: folders in which ``package://NAME/...`` mesh URIs resolve: a folder
            that holds the folder ``NAME``; default the URDF's folder.
        name: a label (default the URDF's file stem).
        check_meshes: report missing mesh files (the viewer needs them, the dynamics not).

    Raises:
        RobotModelError: the URDF does not parse or is not physical, a drive is missing,
            a 6-D task is asked of fewer than 6 joints.
        FrameNotFound: ``frame`` is not in the model (the message lists the frames that are).
    """
    urdf = Path(urdf).resolve()
    actuators = Path(actuators).resolve()
    if not urdf.is_file():
        raise RobotModelError("URDF file not found", file=urdf, key="urdf")
    spec = _spec(urdf, actuators, frame, kind, axes, locked_joints, gravity, package_dirs,
                 name)
    dirs = [Path(p).resolve() for p in spec.package_dirs] or [urdf.parent]
    arm = {"urdf": str(urdf), "actuators": str(actuators), "frame": frame, "kind": kind,
           "axes": list(axes), "locked_joints": dict(spec.locked_joints),
           "gravity": list(spec.gravity), "package_dirs": [str(p) for p in dirs],
           "name": name}
    return robot_from_spec(spec, urdf, actuators, dirs, name=name or urdf.stem, source=urdf,
                           check_meshes=check_meshes, origin={"arm": arm})


def write_robot_folder(folder, urdf, actuators, *, frame: str, kind: str = "position",
                       axes=("x", "y", "z"), locked_joints=None, gravity=(0.0, 0.0, -9.81),
                       package_dirs=(), name=None, copy_actuators: bool = True) -> Path:
    """Write ``folder/robot.yaml`` describing the arm :func:`load_arm` would load.

    The actuator file is copied into the folder (``copy_actuators``) or referred to. Other
    files are referred to by a path relative to the folder when that path climbs at most two
    folders (the folder then moves with the files beside it), else by their absolute path.
    Arguments as :func:`load_arm`.

    Returns:
        The folder, ready for :func:`~tdbs.model.loading.load_robot` and ``tdbs run``.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    actuators = Path(actuators).resolve()
    if copy_actuators:
        target = folder / actuators.name
        if target.resolve() != actuators:
            shutil.copyfile(actuators, target)
        actuators = target.resolve()
    spec = _spec(Path(urdf).resolve(), actuators, frame, kind, axes, locked_joints, gravity,
                 package_dirs, name)
    here = folder.resolve()

    def relative(path) -> str:
        path = Path(path).resolve()
        rel = Path(os.path.relpath(path, here))
        return rel.as_posix() if rel.parts[:3].count("..") < 3 else path.as_posix()

    data = {"name": spec.name or folder.name, "urdf": relative(spec.urdf),
            "actuators": relative(spec.actuators),
            "task": {"frame": spec.task.frame, "kind": spec.task.kind}}
    if spec.task.kind == "position":
        data["task"]["axes"] = list(spec.task.axes)
    if spec.package_dirs:
        data["package_dirs"] = [relative(p) for p in spec.package_dirs]
    if spec.locked_joints:
        data["locked_joints"] = dict(spec.locked_joints)
    data["gravity"] = list(spec.gravity)
    text = ("# Written by tdbs.model.arm.write_robot_folder; paths relative to this folder.\n"
            + yaml.safe_dump(data, sort_keys=False))
    (folder / ROBOT_FILE).write_text(text, encoding="utf-8")
    return folder
