"""Checking a URDF before Pinocchio reads it, so that what is wrong is said by tdbs, in one
line naming the file, the line and the link or joint.

Pinocchio (through urdfdom) reports most broken files as "cannot build the model", with the
cause on stderr, and some not at all: it drops an infinite mass, and a chain a few thousand
links deep overflows its stack. So the file is read three times, each catching a class:

1. as XML (lxml): well-formed, root ``<robot>``;
2. as a tree (:func:`_check_structure`): unique names, every joint's parent and child exist,
   one root, no loop, at most :data:`MAX_DEPTH` links deep; every number of an ``<origin>``,
   ``<axis>``, ``<limit>``, ``<mass>`` and ``<inertia>`` finite; a movable joint with a
   non-zero axis and, unless continuous, a ``<limit>`` with lower ≤ upper;
3. as a robot (yourdfpy): masses and inertias physical, mesh files present.

What depends on robot.yaml (a ``<mimic>`` or an empty joint range is fine on a locked joint) is
returned as :class:`UrdfFacts` and judged by the loader. A file that passed is remembered by its
content in the user's cache folder (:func:`check_urdf`). See docs/models.md.
"""

from __future__ import annotations

import hashlib
import importlib.util
import io
import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import RobotModelError

__all__ = ["check_urdf", "read_xml", "resolve_uri", "UrdfFacts", "MAX_DEPTH"]

#: the deepest kinematic chain accepted, in links (Pinocchio's URDF reader recurses per link
#: and overflows an 8 MiB stack between 3000 and 4000; arms have tens)
MAX_DEPTH = 1000

_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
_LIMITED = ("revolute", "prismatic")  # urdfdom requires a <limit> of these


@dataclass(frozen=True)
class UrdfFacts:
    """What the check learned that the loader judges with robot.yaml.

    Attributes:
        mimic: joint → the joint it mimics (``<mimic joint=...>``).
        empty_range: revolute or prismatic joints whose limits have lower = upper.
        meshes: (link, mesh URI) pairs, in link order.
    """

    mimic: dict = field(default_factory=dict)
    empty_range: tuple = ()
    meshes: tuple = ()

    def to_json(self) -> dict:
        return {"mimic": self.mimic, "empty_range": list(self.empty_range),
                "meshes": [list(m) for m in self.meshes]}

    @classmethod
    def from_json(cls, data: dict) -> UrdfFacts:
        return cls(mimic={str(k): str(v) for k, v in data["mimic"].items()},
                   empty_range=tuple(str(j) for j in data["empty_range"]),
                   meshes=tuple((str(link), str(uri)) for link, uri in data["meshes"]))


def check_urdf(path: Path, package_dirs=(), check_meshes: bool = True) -> UrdfFacts:
    """Check a URDF (see the module's docstring) and return its :class:`UrdfFacts`.

    Raises:
        RobotModelError: the first problem, naming the file, line and link or joint.

    A file that passed is remembered by the SHA-256 of its bytes (see :func:`_check_cache`):
    the same bytes again skip the reading (and yourdfpy's import of trimesh, half a second),
    and only the existence of its mesh files is checked again. Any change is a new check.
    """
    path = Path(path)
    data = path.read_bytes()  # checked and remembered from the same bytes
    cache = _check_cache()
    key = _check_key(data) if cache is not None else None
    if key is not None:
        facts = _cached_facts(cache, key)
        if facts is not None and (not check_meshes or all(
                _mesh_found(uri, path, package_dirs) for _, uri in facts.meshes)):
            return facts
    facts = _check_urdf(path, data, package_dirs, check_meshes)
    if key is not None:
        _remember(cache, key, facts)
    return facts


def _check_urdf(path: Path, data: bytes, package_dirs, check_meshes: bool) -> UrdfFacts:
    """The check itself, in the three readings of the module's docstring."""
    import yourdfpy

    # strict XML first: yourdfpy and urdfdom recover from some errors, or print them
    root = read_xml(path, data, "URDF", "robot")
    mimic, empty_range = _check_structure(path, root)
    try:
        urdf = yourdfpy.URDF.load(io.BytesIO(data), build_scene_graph=False,
                                  load_meshes=False, load_collision_meshes=False)
    except Exception as exc:  # yourdfpy raises lxml, ValueError, KeyError... for bad files
        what = (f"a required attribute {exc} is missing" if isinstance(exc, KeyError)
                else str(exc))
        raise RobotModelError(f"URDF does not parse: {what}", file=path,
                              hint="check that the file is a valid URDF (XML) robot") from None
    meshes = []
    for link in urdf.robot.links:
        _check_inertial(path, link)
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
    return UrdfFacts(mimic, tuple(empty_range), tuple(meshes))


def read_xml(path: Path, data: bytes, kind: str, root_tag: str):
    """The root element of a robot file (URDF, MJCF), strictly parsed; a RobotModelError
    naming the file and line if it is not well-formed XML or its root is not ``root_tag``."""
    from lxml import etree

    try:
        root = etree.parse(io.BytesIO(data), base_url=str(path)).getroot()
    except etree.XMLSyntaxError as exc:
        line = f"line {exc.lineno}: " if exc.lineno else ""
        raise RobotModelError(f"{kind} does not parse: {line}{exc.msg}", file=path,
                              hint="fix the XML at that line") from None
    if root.tag != root_tag:
        raise RobotModelError(f"{kind} root element is <{root.tag}>, not <{root_tag}>",
                              file=path)
    return root


def _check_inertial(path: Path, link) -> None:
    """Mass > 0 (or a massless dummy: mass 0, zero inertia); a physical inertia tensor."""
    inertial = link.inertial
    if inertial is None:
        return
    mass = inertial.mass or 0.0
    inertia = np.asarray(inertial.inertia if inertial.inertia is not None
                         else np.zeros((3, 3)), dtype=float)
    where = dict(file=path, key=f"link '{link.name}' inertial")
    if mass < 0 or (mass == 0 and np.any(inertia != 0)):
        raise RobotModelError(f"link mass must be > 0 kg, got {mass}", **where,
                              hint="a moving link needs a positive mass")
    if mass > 0:
        # a point mass (zero tensor) or a thin rod (one zero moment) is a body's limit case,
        # common in URDFs, and fine for the dynamics; negative moments and a broken triangle
        # inequality (each moment <= the sum of the others) are not, beyond rounding
        eig = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
        slack = 1e-6 * max(float(np.abs(eig).max()), 1e-12)
        if eig[0] < -slack or 2 * eig.max() > eig.sum() + 2 * slack:
            raise RobotModelError(
                f"inertia is not physical (principal moments {np.round(eig, 9)} kg·m²)",
                **where, hint="moments must be >= 0 and satisfy the triangle inequality")


# --- the tree -------------------------------------------------------------------------------
def _check_structure(path: Path, root) -> tuple[dict, list]:
    """Names, the tree and the numbers (reading 2 of the module's docstring).

    Returns:
        (mimic, empty_range) of :class:`UrdfFacts`.
    """
    materials: dict[str, object] = {}
    for material in root.iterchildren("material"):
        _named_once(path, material, materials)
        _check_material(path, material, materials, top=True)
    # urdfdom also keeps a material a visual defines with its colour, for later references
    for material in root.iter("material"):
        if material.get("name") and (material.find("color") is not None
                                     or material.find("texture") is not None):
            materials.setdefault(material.get("name"), material)
    links: dict[str, object] = {}
    for link in root.iterchildren("link"):
        name = _named_once(path, link, links)
        _check_numbers(path, link, f"link '{name}'")
        _check_shapes(path, link, name, materials)
    if not links:
        raise RobotModelError("the URDF has no <link>", file=path, hint="see docs/models.md")
    joints: dict[str, object] = {}
    parent_of: dict[str, str] = {}   # child link → joint
    children: dict[str, list] = {name: [] for name in links}
    mimic, empty_range = {}, []
    for joint in root.iterchildren("joint"):
        name = _named_once(path, joint, joints)
        kind = joint.get("type")
        if kind not in _JOINT_TYPES:
            raise _error(path, joint, f"joint '{name}' has type '{kind}'",
                         "the URDF joint types are " + ", ".join(_JOINT_TYPES))
        ends = {}
        for end in ("parent", "child"):
            element = joint.find(end)
            link = element.get("link") if element is not None else None
            if link is None:
                raise _error(path, joint, f"joint '{name}' has no <{end} link=\"...\"/>",
                             "every joint names its parent and child link")
            if link not in links:
                raise _error(path, element, f"joint '{name}': {end} link '{link}' is not "
                             "defined", "add the <link>, or fix the name")
            ends[end] = link
        parent, child = ends["parent"], ends["child"]
        if child in parent_of:
            raise _error(path, joint, f"link '{child}' is the child of joints "
                         f"'{parent_of[child]}' and '{name}': a closed loop",
                         "a URDF is a tree, each link the child of one joint; "
                         "cut the loop (tdbs models serial and tree arms)")
        parent_of[child] = name
        children[parent].append(child)
        _check_numbers(path, joint, f"joint '{name}'")
        _check_joint(path, joint, name, kind, mimic, empty_range)
    roots = [name for name in links if name not in parent_of]
    if len(roots) > 1:
        raise RobotModelError(
            f"the URDF has {len(roots)} root links ({', '.join(map(repr, roots[:4]))}"
            + (", ..." if len(roots) > 4 else "") + "): links not attached to the tree",
            file=path, hint=f"attach '{roots[1]}' with a joint (type fixed if rigid), "
            "or remove it")
    reached, depth = _walk(roots[0] if roots else None, children)
    if len(reached) < len(links):
        loop = sorted(set(links) - reached)
        raise RobotModelError(f"joints form a closed loop through link '{loop[0]}'",
                              file=path, hint="a URDF is a tree: cut the loop")
    if depth > MAX_DEPTH:
        raise RobotModelError(f"the kinematic tree is {depth} links deep, more than the "
                              f"{MAX_DEPTH} tdbs reads", file=path,
                              hint="merge rigidly attached links")
    return mimic, empty_range


def _walk(root, children) -> tuple[set, int]:
    """The links reached from ``root`` and the depth of the deepest, without recursion."""
    if root is None:
        return set(), 0
    reached, depth, level = {root}, 1, [root]
    while level:
        level = [c for link in level for c in children[link] if c not in reached]
        reached.update(level)
        depth += bool(level)
    return reached, depth


def _check_joint(path, joint, name, kind, mimic, empty_range) -> None:
    """Axis, limits and mimic of one joint."""
    if kind in ("fixed", "floating"):
        return
    axis = joint.find("axis")
    if axis is not None:  # urdfdom's default axis is (1, 0, 0)
        xyz = _vector(path, axis, "xyz", f"joint '{name}' <axis>")
        if xyz is not None and not any(xyz):
            raise _error(path, axis, f"joint '{name}' has the zero axis",
                         "give the axis it moves along, e.g. xyz=\"0 0 1\"")
    limit = joint.find("limit")
    if limit is None:
        if kind in _LIMITED:
            raise _error(path, joint, f"{kind} joint '{name}' has no <limit>",
                         "add <limit lower=... upper=... effort=... velocity=.../> "
                         "[rad or m, N·m or N, rad/s or m/s]")
    else:
        values = {}
        for attribute in ("lower", "upper", "effort", "velocity"):
            value = limit.get(attribute)
            if value is None:
                if attribute in ("effort", "velocity") and kind in _LIMITED:
                    raise _error(path, limit, f"joint '{name}' <limit> has no '{attribute}'",
                                 "urdfdom requires effort and velocity")
                continue
            values[attribute] = _number(path, limit, attribute, value, f"joint '{name}' "
                                        "<limit>")
        lower, upper = values.get("lower", 0.0), values.get("upper", 0.0)
        if kind in _LIMITED and lower > upper:
            raise _error(path, limit, f"joint '{name}' has lower limit {lower} > upper "
                         f"limit {upper}", "swap them")
        if kind in _LIMITED and lower == upper:
            empty_range.append(name)
    element = joint.find("mimic")
    if element is not None:
        mimic[name] = element.get("joint", "?")


#: URDF geometries and their required attributes: name → (attribute, count of numbers)
_SHAPES = {"box": (("size", 3),), "cylinder": (("radius", 1), ("length", 1)),
           "sphere": (("radius", 1),), "mesh": (("filename", 0),)}


def _check_shapes(path, link, name, materials) -> None:
    """Each <visual> and <collision> has one <geometry> of one known shape with its
    attributes, and its <material> is defined (here, or at the top of the file)."""
    for item in link.iterchildren("visual", "collision"):
        what = f"link '{name}' <{item.tag}>"
        geometries = list(item.iterchildren("geometry"))
        if len(geometries) != 1:
            raise _error(path, item, f"{what} has {len(geometries)} <geometry> elements, not 1",
                         "give it one <geometry> with a box, cylinder, sphere or mesh")
        shapes = [e for e in geometries[0] if isinstance(e.tag, str)]
        if len(shapes) != 1 or shapes[0].tag not in _SHAPES:
            found = ", ".join(f"<{e.tag}>" for e in shapes) or "nothing"
            raise _error(path, geometries[0], f"{what} <geometry> holds {found}",
                         "one of <box>, <cylinder>, <sphere>, <mesh>")
        shape = shapes[0]
        for attribute, count in _SHAPES[shape.tag]:
            value = shape.get(attribute)
            if value is None or not value.strip():
                raise _error(path, shape, f"{what} <{shape.tag}> has no '{attribute}'")
            if count == 1:
                _number(path, shape, attribute, value, f"{what} <{shape.tag}>")
            elif count == 3:
                _vector(path, shape, attribute, f"{what} <{shape.tag}>")
        if shape.tag == "mesh" and shape.get("scale") is not None:
            _vector(path, shape, "scale", f"{what} <mesh>")
        if item.tag == "visual":
            for material in item.iterchildren("material"):
                _check_material(path, material, materials, top=False)


def _check_material(path, material, materials, top: bool) -> None:
    """A material has a colour (rgba: 4 numbers in [0, 1]) or a texture, or, inside a
    visual, the name of a material defined at the top of the file."""
    color = material.find("color")
    if color is not None:
        rgba = (color.get("rgba") or "").split()
        try:
            values = [float(v) for v in rgba]
        except ValueError:
            values = []
        if len(values) != 4 or not all(0.0 <= v <= 1.0 for v in values):
            raise _error(path, color, f"material '{material.get('name', '')}' color "
                         f"rgba=\"{color.get('rgba', '')}\" is not 4 numbers in [0, 1]")
    elif material.find("texture") is None and (top or material.get("name") not in materials):
        raise _error(path, material, f"material '{material.get('name', '')}' has no color and "
                     "is not defined in the file",
                     "give it <color rgba=\"r g b a\"/>, or define it under <robot>")


def _check_numbers(path, element, what) -> None:
    """Every number of the element's origins, mass and inertia is finite."""
    for origin in element.iter("origin"):
        for attribute in ("xyz", "rpy"):
            _vector(path, origin, attribute, f"{what} <origin>")
    for mass in element.iter("mass"):
        if mass.get("value") is not None:
            _number(path, mass, "value", mass.get("value"), f"{what} <mass>")
    for inertia in element.iter("inertia"):
        for attribute, value in inertia.attrib.items():
            _number(path, inertia, attribute, value, f"{what} <inertia>")


def _vector(path, element, attribute, what):
    text = element.get(attribute)
    if text is None:
        return None
    parts = text.split()
    if len(parts) != 3:
        raise _error(path, element, f"{what} {attribute}=\"{text}\" needs 3 numbers")
    try:
        return [_number(path, element, attribute, p, what) for p in parts]
    except RobotModelError:  # name the whole vector, not the one number
        raise _error(path, element, f"{what} {attribute}=\"{text}\" is not 3 finite "
                     "numbers", "URDF values are finite numbers in SI units") from None


def _number(path, element, attribute, text, what) -> float:
    try:
        value = float(text)
    except ValueError:
        value = None
    if value is None or not math.isfinite(value):
        raise _error(path, element, f"{what} {attribute}=\"{text}\" is not a finite number",
                     "URDF values are finite numbers in SI units")
    return value


def _named_once(path, element, seen: dict) -> str:
    """The element's name, entered in ``seen`` (name → element); a missing or repeated name
    is an error."""
    tag, name = element.tag, element.get("name")
    if not name:
        raise _error(path, element, f"a <{tag}> has no name", f"give every <{tag}> a name")
    if name in seen:
        raise _error(path, element, f"{tag} '{name}' is defined twice (first at line "
                     f"{seen[name].sourceline})", f"give every {tag} its own name")
    seen[name] = element
    return name


def _error(path, element, message, hint=None) -> RobotModelError:
    line = getattr(element, "sourceline", None)
    return RobotModelError((f"line {line}: " if line else "") + message, file=path, hint=hint)


# --- mesh files -----------------------------------------------------------------------------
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


def _mesh_found(uri: str, urdf: Path, package_dirs) -> bool:
    found = resolve_uri(uri, urdf.parent, package_dirs)
    return found is not None and found.exists()


# --- the cache of passed URDF checks --------------------------------------------------------
#: bump when check_urdf checks more, so that files passed by an older check are checked again
_CHECK_VERSION = 3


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


def _cached_facts(cache: Path, key: str) -> UrdfFacts | None:
    """The facts of a remembered file, or None when it was not checked (or unreadable)."""
    try:
        entry = json.loads((cache / f"{key}.json").read_text(encoding="utf-8"))
        if entry["key"] != key:
            return None
        return UrdfFacts.from_json(entry["facts"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def _remember(cache: Path, key: str, facts: UrdfFacts) -> None:
    """Record a passed check (atomically; a cache that cannot be written is skipped)."""
    text = json.dumps({"key": key, "facts": facts.to_json()})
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
