"""Loading a robot: a folder with ``robot.yaml``, a URDF (or an example-robot-data name) and an
actuator YAML, checked and turned into a :class:`Robot`.

The URDF is first read by yourdfpy, which reports what is wrong with it (syntax, missing mesh
files, non-physical inertia) before Pinocchio builds the dynamics from it; a file that passed is
remembered by its content in the user's cache folder, so that loading it again skips yourdfpy
(see :func:`check_urdf`). The file formats are described in ``docs/models.md``.
"""

from __future__ import annotations

import difflib
import hashlib
import importlib.util
import io
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Literal

import numpy as np
import pinocchio as pin
from pydantic import Field, field_validator

from .._yaml import Strict, read_yaml, validate
from ..errors import RobotModelError
from .drives import DCMotor, Disturbance, Drive, Drives, JointFriction
from .robot import Robot, TaskSpace

__all__ = ["load_robot", "load_actuators", "robot_from_spec", "example_robot_data_names",
           "ROBOT_FILE"]

ROBOT_FILE = "robot.yaml"
_MOTOR_KEYS = ("r", "Jm", "R", "Km", "Kb", "Bm", "u_max")


# --- file schemas ---------------------------------------------------------------------------
class TaskFile(Strict):
    frame: str
    kind: Literal["position", "pose"] = "position"
    axes: list[Literal["x", "y", "z"]] = ["x", "y", "z"]

    @field_validator("axes")
    @classmethod
    def _distinct(cls, v):
        if not v or len(set(v)) != len(v):
            raise ValueError("axes must be a non-empty list of distinct names among x, y, z")
        return v


class RobotFile(Strict):
    name: str | None = None
    urdf: str | None = None
    example_robot_data: str | None = None
    package_dirs: list[str] = []
    actuators: str = "actuators.yaml"
    task: TaskFile
    gravity: list[float] = Field(default=[0.0, 0.0, -9.81], min_length=3, max_length=3)
    locked_joints: dict[str, float] = {}


class DisturbanceFile(Strict):
    constant: float = 0.0   # [N·m]
    amplitude: float = 0.0  # [N·m]
    omega: float = 1.0      # [rad/s]
    phase: float = 0.0      # [rad]


class DriveFile(Strict):
    r: float | None = None
    Jm: float | None = None
    R: float | None = None
    Km: float | None = None
    Kb: float | None = None
    Bm: float | None = None
    u_max: float | None = None
    Fd: float | None = None
    Fs: float | None = None
    Td: DisturbanceFile | None = None


class ActuatorFile(Strict):
    static_friction: Literal["sign", "tanh", "constant"] = "tanh"
    static_friction_velocity: float = Field(default=0.01, gt=0)
    defaults: DriveFile = DriveFile()
    joints: dict[str, DriveFile | None]


# --- actuators ------------------------------------------------------------------------------
_LIMITS = {  # key: (strictly positive?, description)
    "r": (True, "gear ratio"), "R": (True, "armature resistance"),
    "Km": (True, "torque constant"), "u_max": (True, "voltage limit"),
    "Jm": (False, "rotor inertia"), "Kb": (False, "back-EMF constant"),
    "Bm": (False, "motor friction"), "Fd": (False, "viscous friction"),
    "Fs": (False, "static friction"),
}


def load_actuators(path, joint_names, locked=()) -> Drives:
    """Read an actuator YAML and return the drives of ``joint_names``, in that order.

    ``locked``: joints robot.yaml holds fixed (``locked_joints``), which need no drive; naming
    one here is an error that says so. An unknown joint is reported before a missing one, with
    the closest driven joint's name (a typo such as ``Joint6`` for ``joint6``).

    Raises:
        RobotModelError: naming the file, key and joint, for a missing or extra joint, a
            missing parameter or a non-physical value (r, R, Km, u_max ≤ 0; others < 0).
    """
    path = Path(path)
    data, lines = read_yaml(path, RobotModelError)
    spec = validate(ActuatorFile, data, file=path, lines=lines, error=RobotModelError)
    named = set(spec.joints)
    missing = [j for j in joint_names if j not in named]
    extra = sorted(named - set(joint_names))
    if extra:
        name = extra[0]
        if name in locked:
            raise RobotModelError("is locked (robot.yaml locked_joints) and needs no drive",
                                  file=path, key=f"joints.{name}", joint=name,
                                  hint="remove it from the actuator file, or from "
                                       "locked_joints to drive it")
        close = ([j for j in joint_names if j.lower() == name.lower()]
                 or difflib.get_close_matches(name, joint_names, n=1, cutoff=0.6))
        guess = f"did you mean '{close[0]}'? " if close else ""
        raise RobotModelError("is not a driven joint of the URDF", file=path,
                              key=f"joints.{name}", joint=name,
                              hint=guess + "driven joints: " + ", ".join(joint_names))
    if missing:
        block = "; ".join(f"{j}: {{}}" for j in missing)
        raise RobotModelError(f"no drive for joint '{missing[0]}'", file=path, key="joints",
                              joint=missing[0], hint="add under 'joints:' (an empty entry "
                              f"takes the defaults): {block}; driven joints: "
                              + ", ".join(joint_names))
    drives = []
    for name in joint_names:
        entry = spec.defaults.model_dump(exclude_none=True)
        own = (spec.joints[name] or DriveFile()).model_dump(exclude_none=True)
        entry.update(own)
        for key in _MOTOR_KEYS:
            if key not in entry:
                raise RobotModelError(f"parameter '{key}' is not set", file=path,
                                      key=f"joints.{name}.{key}", joint=name,
                                      hint=f"set it under 'defaults:' or the joint; "
                                      f"{_LIMITS.get(key, ('', key))[1]}, see docs/models.md")
        for key, (strict, what) in _LIMITS.items():
            value = entry.get(key, 0.0)
            if not math.isfinite(value) or value < 0 or (strict and value == 0):
                bound = "> 0" if strict else ">= 0"
                raise RobotModelError(f"{what} '{key}' must be {bound}, got {value}", file=path,
                                      key=_origin(key, name, own), joint=name,
                                      hint="a non-physical value; see docs/models.md for units")
        drives.append(Drive(
            joint=name,
            motor=DCMotor(**{k: float(entry[k]) for k in _MOTOR_KEYS}),
            friction=JointFriction(Fd=entry.get("Fd", 0.0), Fs=entry.get("Fs", 0.0)),
            disturbance=Disturbance(**entry.get("Td", {})),
        ))
    return Drives(drives, spec.static_friction, spec.static_friction_velocity)


def _origin(key: str, joint: str, own: dict) -> str:
    """The key path a drive parameter came from: the joint's own entry or the defaults."""
    return f"joints.{joint}.{key}" if key in own else f"defaults.{key}"


# --- URDF checks ----------------------------------------------------------------------------
def resolve_uri(uri: str, base: Path, package_dirs) -> Path | None:
    """Resolve a mesh URI: ``package://pkg/rel`` only inside ``package_dirs``; others from ``base``.

    Returns None when a ``package://`` URI would leave every package folder.
    """
    if uri.startswith("package://"):
        rest = uri[len("package://"):]
        for folder in list(package_dirs) + _ancestor_package_dirs(rest, base):
            folder = Path(folder).resolve()
            candidate = (folder / rest).resolve()
            if candidate.is_relative_to(folder) and candidate.exists():
                return candidate
        return None
    if uri.startswith("file://"):
        uri = uri[len("file://"):]
    return (base / uri).resolve()


def _ancestor_package_dirs(rest: str, base: Path) -> list[Path]:
    """Parents of the folders named like the package above ``base`` (ROS's own layout:
    ``package://NAME/...`` in a URDF that lives inside the folder NAME)."""
    name = rest.split("/", 1)[0]
    base = Path(base).resolve()
    return [a.parent for a in (base, *base.parents) if a.name == name]


def check_urdf(path: Path, package_dirs=(), check_meshes: bool = True) -> None:
    """Read a URDF with yourdfpy and report the first problem as a RobotModelError.

    Checks: the XML parses as a URDF; each mesh file exists; each link with an ``<inertial>``
    has mass > 0 (or mass 0 with zero inertia: a massless dummy) and a positive-definite
    inertia that satisfies the triangle inequality.

    A file that passed is remembered by the SHA-256 of its bytes (see :func:`_check_cache`):
    the same bytes again skip yourdfpy (and its import of trimesh, half a second), and only
    the existence of its mesh files is checked again. Any change to the file is a new check.
    """
    path = Path(path)
    data = path.read_bytes()  # checked and remembered from the same bytes
    cache = _check_cache()
    key = _check_key(data) if cache is not None else None
    if key is not None:
        meshes = _cached_meshes(cache, key)
        if meshes is not None and (not check_meshes or all(
                _mesh_found(uri, path, package_dirs) for _, uri in meshes)):
            return
    meshes = _check_urdf(path, data, package_dirs, check_meshes)
    if key is not None:
        _remember(cache, key, meshes)


def _check_urdf(path: Path, data: bytes, package_dirs, check_meshes: bool) -> list:
    """The check itself; returns the (link, mesh URI) pairs of the file, in link order."""
    import yourdfpy
    from lxml import etree

    try:  # strict XML first: yourdfpy and urdfdom recover from some errors, or print them
        root = etree.parse(io.BytesIO(data), base_url=str(path)).getroot()
    except etree.XMLSyntaxError as exc:
        line = f"line {exc.lineno}: " if exc.lineno else ""
        raise RobotModelError(f"URDF does not parse: {line}{exc.msg}", file=path,
                              hint="fix the XML at that line") from None
    if root.tag != "robot":
        raise RobotModelError(f"URDF root element is <{root.tag}>, not <robot>", file=path)
    try:
        urdf = yourdfpy.URDF.load(io.BytesIO(data), build_scene_graph=False,
                                  load_meshes=False, load_collision_meshes=False)
    except Exception as exc:  # yourdfpy raises lxml, ValueError, KeyError... for bad files
        what = (f"a required attribute {exc} is missing" if isinstance(exc, KeyError)
                else str(exc))
        raise RobotModelError(f"URDF does not parse: {what}", file=path,
                              hint="check that the file is a valid URDF (XML) robot") from None
    robot = urdf.robot
    meshes = []
    for link in robot.links:
        inertial = link.inertial
        if inertial is not None:
            mass = inertial.mass or 0.0
            inertia = np.asarray(inertial.inertia if inertial.inertia is not None
                                 else np.zeros((3, 3)), dtype=float)
            where = dict(file=path, key=f"link '{link.name}' inertial")
            if mass < 0 or (mass == 0 and np.any(inertia != 0)):
                raise RobotModelError(f"link mass must be > 0 kg, got {mass}", **where,
                                      hint="a moving link needs a positive mass")
            if mass > 0:
                eig = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
                if eig[0] <= 0 or 2 * eig.max() > eig.sum() * (1 + 1e-9):
                    raise RobotModelError(
                        f"inertia is not physical (principal moments {np.round(eig, 9)} kg·m²)",
                        **where, hint="moments must be > 0 and satisfy the triangle inequality")
        for item in list(link.visuals or []) + list(link.collisions or []):
            mesh = getattr(item.geometry, "mesh", None)
            if mesh is None:
                continue
            meshes.append((link.name, mesh.filename))
            if check_meshes and not _mesh_found(mesh.filename, path, package_dirs):
                package = (mesh.filename[len("package://"):].split("/", 1)[0]
                           if mesh.filename.startswith("package://") else None)
                hint = (f"give the folder that holds the folder '{package}' in robot.yaml "
                        "'package_dirs'" if package else "fix the path (relative to the "
                        "URDF's folder)")
                raise RobotModelError(f"mesh file not found: {mesh.filename}", file=path,
                                      key=f"link '{link.name}'", hint=hint)
    return meshes


def _mesh_found(uri: str, urdf: Path, package_dirs) -> bool:
    found = resolve_uri(uri, urdf.parent, package_dirs)
    return found is not None and found.exists()


# --- the cache of passed URDF checks --------------------------------------------------------
#: bump when check_urdf checks more, so that files passed by an older check are checked again
_CHECK_VERSION = 1


def _check_cache() -> Path | None:
    """The folder of remembered URDF checks, ``urdf-check`` in :func:`tdbs._cache.cache_dir`.
    ``TDBS_NO_CACHE=1``: none (always check)."""
    if os.environ.get("TDBS_NO_CACHE", "").strip() not in ("", "0"):
        return None
    from .._cache import cache_dir

    return cache_dir() / "urdf-check"


def _check_key(data: bytes) -> str | None:
    """SHA-256 of the URDF's bytes, of this check's version and of the installed yourdfpy's
    parser (size and time of its source, found without importing it). None: no yourdfpy."""
    spec = importlib.util.find_spec("yourdfpy")
    if spec is None or not spec.origin:
        return None
    try:
        parser = os.stat(Path(spec.origin).with_name("urdf.py"))
    except OSError:
        parser = os.stat(spec.origin)
    salt = f"tdbs urdf check {_CHECK_VERSION}; yourdfpy {parser.st_size} {parser.st_mtime_ns}\n"
    return hashlib.sha256(salt.encode() + data).hexdigest()


def _cached_meshes(cache: Path, key: str) -> list | None:
    """The mesh URIs of a remembered file, or None when it was not checked (or unreadable)."""
    try:
        entry = json.loads((cache / f"{key}.json").read_text(encoding="utf-8"))
        if entry["key"] != key:
            return None
        return [(str(link), str(uri)) for link, uri in entry["meshes"]]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _remember(cache: Path, key: str, meshes) -> None:
    """Record a passed check (atomically; a cache that cannot be written is skipped)."""
    text = json.dumps({"key": key, "meshes": [list(m) for m in meshes]})
    tmp = None
    try:
        cache.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{key[:16]}.", suffix=".tmp", dir=cache)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, cache / f"{key}.json")
    except OSError:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)


# --- robot ----------------------------------------------------------------------------------
def example_robot_data_names() -> list[str]:
    """Names that example-robot-data can load (``example_robot_data.ROBOTS``)."""
    import example_robot_data

    return sorted(example_robot_data.ROBOTS)


def _example_robot_data_urdf(name: str, where) -> tuple[Path, list[Path]]:
    import example_robot_data

    loaders = example_robot_data.ROBOTS
    if name not in loaders:
        raise RobotModelError(f"example-robot-data has no robot '{name}'", **where,
                              hint="names: " + ", ".join(sorted(loaders)))
    urdf, model_path, free_flyer = _loader_paths(loaders[name])
    if free_flyer:
        raise RobotModelError(f"'{name}' is a floating-base robot; tdbs drives fixed-base arms",
                              **where)
    # URIs read package://example-robot-data/robots/...: the package folder is share/.
    return urdf, [model_path.parent.parent]


def _loader_paths(loader) -> tuple[Path, Path, bool]:
    """The URDF, model folder and floating base of an example-robot-data loader.

    A loader with the library's own constructor and a URDF has them as class attributes,
    located as its constructor locates them (without building the robot and loading its
    meshes, half a second for the Panda); any other loader is instantiated.
    """
    from example_robot_data.utils import RobotLoader, getModelPath

    if (isinstance(loader, type) and issubclass(loader, RobotLoader)
            and loader.__init__ is RobotLoader.__init__ and loader.urdf_filename
            and not loader.sdf_filename):
        relative = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
        model_path = loader.model_path or getModelPath(relative)
        return Path(model_path, relative), Path(model_path), bool(loader.free_flyer)
    built = loader()
    return Path(built.df_path), Path(built.model_path), bool(built.free_flyer)


def load_robot(source, *, check_meshes: bool = True) -> Robot:
    """Load a robot from a folder (or its ``robot.yaml``).

    Args:
        source: a folder holding ``robot.yaml``, or the path of such a YAML file.
        check_meshes: report missing mesh files (needed by the viewer, not by the dynamics).

    Returns:
        The true-plant :class:`Robot`, with drives from the actuator YAML.
    """
    source = Path(source)
    path = source / ROBOT_FILE if source.is_dir() else source
    if not path.exists():
        hint = ("a robot folder holds robot.yaml, a URDF and an actuator YAML; "
                "'tdbs robots' lists those tdbs ships")
        raise RobotModelError("robot description not found", file=path, hint=hint)
    data, lines = read_yaml(path, RobotModelError)
    spec = validate(RobotFile, data, file=path, lines=lines, error=RobotModelError)
    folder = path.parent
    package_dirs = [(folder / p).resolve() for p in spec.package_dirs]
    if (spec.urdf is None) == (spec.example_robot_data is None):
        raise RobotModelError("give exactly one of 'urdf' and 'example_robot_data'", file=path,
                              key="urdf")
    if spec.urdf is not None:
        urdf = (folder / spec.urdf).resolve()
        if not urdf.is_file():
            raise RobotModelError("URDF file not found", file=urdf, key="urdf",
                                  hint=f"the path is relative to {path.name}'s folder")
        package_dirs = package_dirs or [urdf.parent]
    else:
        urdf, package_dirs = _example_robot_data_urdf(
            spec.example_robot_data, dict(file=path, key="example_robot_data"))
    return robot_from_spec(spec, urdf, (folder / spec.actuators).resolve(), package_dirs,
                           name=spec.name or folder.name, source=path,
                           check_meshes=check_meshes)


def robot_from_spec(spec: RobotFile, urdf: Path, actuators: Path, package_dirs, *, name: str,
                    source: Path, check_meshes: bool = True) -> Robot:
    """Check the URDF, build the Pinocchio model, read the drives and make the Robot.

    Shared by :func:`load_robot` (a folder) and :func:`~tdbs.model.arm.load_arm` (Python).
    ``source`` is the file that errors about the description name.
    """
    check_urdf(urdf, package_dirs, check_meshes)
    model = _build_model(urdf, spec, source)
    joint_names = [model.names[j] for j in range(1, model.njoints)]
    drives = load_actuators(actuators, joint_names, tuple(spec.locked_joints))
    task = TaskSpace(spec.task.frame, tuple(spec.task.axes), spec.task.kind)
    if task.kind == "pose" and model.nv < 6:
        raise RobotModelError(f"a 6-D pose task needs at least 6 joints, this arm has "
                              f"{model.nv}", file=source, key="task.kind",
                              hint="use kind: position with the axes you need")
    try:
        return Robot(model, drives, task, name=name, urdf=urdf, package_dirs=package_dirs)
    except RobotModelError as exc:
        exc.file = exc.file or str(source)
        raise


def _build_model(urdf: Path, spec: RobotFile, path: Path) -> pin.Model:
    try:
        model = pin.buildModelFromUrdf(str(urdf))
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with its own text
        raise RobotModelError(f"Pinocchio cannot build the model: {exc}", file=urdf) from None
    if spec.locked_joints:
        q_ref = pin.neutral(model)
        ids = []
        for name, value in spec.locked_joints.items():
            if not model.existJointName(name):
                raise RobotModelError(f"locked joint '{name}' is not in the URDF", file=path,
                                      key=f"locked_joints.{name}", joint=name)
            jid = model.getJointId(name)
            q_ref[model.joints[jid].idx_q] = value
            ids.append(jid)
        model = pin.buildReducedModel(model, ids, q_ref)
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nq != 1 or joint.nv != 1:
            raise RobotModelError(
                f"joint type {joint.shortname()} cannot be driven by tdbs", file=urdf,
                joint=model.names[j], hint="tdbs drives 1-DOF revolute and prismatic joints; "
                "give a continuous joint limits (type 'revolute') or lock it in robot.yaml")
    model.gravity = pin.Motion(np.asarray(spec.gravity, dtype=float), np.zeros(3))
    return model

