"""What a replay page may carry: the robot's own meshes and textures, checked, and nothing else.

A replay page (``tdbs replay --html``, ``tdbs run --html``, a notebook's inline replay, the live
viewer) embeds mesh and texture files byte for byte. Every file a robot description points at
goes through one gate, :class:`Confinement`, before anything is read for the page:

1. **Where.** A reference (a URDF ``<mesh filename>`` or ``<texture filename>``, an MJCF
   ``<mesh file>`` or ``<texture file>``, a Collada ``<init_from>`` image, an OBJ ``mtllib``
   and the ``map_*`` images of its material file, the buffers and images of a glTF mesh, which
   assimp follows) is resolved as the readers resolve it (``package://NAME/...`` in the package
   folders, ``file://``, relative to the referring file, absolute), symbolic links followed to
   the end, and must lie in one of the robot's **roots**: the robot's folder (the one holding
   robot.yaml), the URDF's or MJCF's own folder, and the folder ``D/NAME`` of each package
   ``package://NAME`` is found in (``D`` one of ``package_dirs``; for example-robot-data arms
   that is example-robot-data's package folder). A root that is ``/``, the home folder or a
   folder above it is not one (a robot.yaml cannot open the whole disk). Pinocchio's reading of
   the model is checked the same way afterwards: the files it found (``meshPath``, which may
   come from ``ROS_PACKAGE_PATH``) must lie in the roots too.
2. **What.** A file embedded must be what its name says: an STL is binary (84 + 50 n bytes, a
   count of fewer than 2^24 triangles, finite numbers) or ASCII (``solid``/``facet``/...
   lines); a Collada file is XML with a ``<COLLADA>`` root and no DOCTYPE; an OBJ and an MTL
   are text of their keywords; a texture is a PNG, JPEG, GIF, WebP or BMP by its first bytes.
3. **Only those bytes.** The page is built from the bytes checked (:class:`Asset`): meshcat is
   handed them (Pinocchio's viewer is told not to read any file, :func:`confined_visualizer`),
   so a file changed between the check and the reading cannot slip in, and a Collada texture
   reaches the page only as a ``data:`` URI made here.

A refused file is one :class:`~tdbs.errors.ReplayError` (exit 7) naming the description file,
the element (link, or MJCF asset, with its line) and the reference as written.
"""

from __future__ import annotations

import base64
import json
import os
import re
import struct
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote

from ..errors import ReplayError

__all__ = ["Asset", "Confinement", "check_robot_files", "confined_visualizer", "image_type",
           "check_mesh_bytes"]

_COLLADA_NS = "{http://www.collada.org/2005/11/COLLADASchema}"
_MESH_KINDS = (".stl", ".dae", ".obj")  # what meshcat (through Pinocchio's viewer) embeds
_KIND_NAMES = {"stl": "an STL", "dae": "a Collada", "obj": "an OBJ"}
_MAX_STL_TRIANGLES = 1 << 24
_OBJ_KEYWORDS = frozenset(
    "v vt vn vp f l p o g s usemtl mtllib cstype deg bmat step curv curv2 surf parm trim hole "
    "scrv sp end con mg lod bevel c_interp d_interp shadow_obj trace_obj ctech stech maplib "
    "usemap".split())
_MTL_KEYWORDS = frozenset(
    "newmtl ka kd ks ke kt ns ni d tr tf illum sharpness map_ka map_kd map_ks map_ke map_ns "
    "map_d map_tr map_bump bump disp decal refl norm map_pr map_pm map_ps map_ke pr pm ps pc "
    "pcr aniso anisor".split())
_STL_KEYWORDS = frozenset("solid facet outer vertex endloop endfacet endsolid".split())
_IMAGES = ((b"\x89PNG\r\n\x1a\n", "image/png"), (b"\xff\xd8\xff", "image/jpeg"),
           (b"GIF87a", "image/gif"), (b"GIF89a", "image/gif"), (b"BM", "image/bmp"))


@dataclass(frozen=True)
class Asset:
    """A mesh checked for the page: its kind (``stl``, ``dae``, ``obj``), the bytes checked,
    and for Collada the textures it names (the name as written → a ``data:`` URI)."""

    kind: str
    data: bytes
    resources: dict = field(default_factory=dict)


class Confinement:
    """The roots of one robot's files and the checks of :mod:`tdbs.replay.assets`.

    Args:
        robot: the :class:`~tdbs.model.Robot` drawn (its ``urdf``, ``package_dirs`` and the
            robot folder recorded in ``origin['robot_path']``).
    """

    def __init__(self, robot):
        self.model_file = Path(robot.urdf).absolute()
        self.is_mjcf = bool(getattr(robot, "is_mjcf", False))
        self.package_dirs = [Path(p).absolute() for p in (robot.package_dirs or ())]
        folders = [self.model_file.parent]
        robot_path = (getattr(robot, "origin", None) or {}).get("robot_path")
        if robot_path:
            folders.insert(0, Path(robot_path))
        self.roots: list[Path] = []
        self._checked: dict[Path, Asset] = {}  # meshes read and checked, by resolved path
        self._gltf: set[Path] = set()  # glTF files whose references were checked
        for folder in folders:
            self._add_root(folder)

    # --- roots ------------------------------------------------------------------------------
    def _add_root(self, folder: Path) -> Path | None:
        folder = Path(folder).resolve()
        if _too_wide(folder):
            return None
        if folder not in self.roots:
            self.roots.append(folder)
        return folder

    def _package_folders(self, name: str) -> list[Path]:
        """The folders of package ``name``: ``D/name`` for each package folder D holding it,
        and a folder ``name`` above the model file (ROS's own layout)."""
        if name in ("", ".", ".."):  # package://../x, package:///x: not a package's name
            return []
        found = [d / name for d in self.package_dirs if (d / name).is_dir()]
        found += [a for a in self.model_file.parents if a.name == name]
        return [f for f in (self._add_root(f) for f in found) if f is not None]

    def roots_text(self) -> str:
        return ", ".join(str(r) for r in self.roots) or "none"

    # --- resolving --------------------------------------------------------------------------
    def resolve(self, reference: str, base: Path, *, what: str, element: str,
                file: Path) -> Path:
        """The file ``reference`` names (relative to the folder ``base``), symbolic links
        resolved; a ReplayError naming ``element`` of ``file`` when it lies outside every
        root."""
        text = reference.strip()
        if text.startswith("package://"):
            name, _, rest = text[len("package://"):].partition("/")
            candidates = [(folder, (folder / rest).resolve())
                          for folder in self._package_folders(name)]
            inside = [c for folder, c in candidates if c.is_relative_to(folder)]
            existing = [c for c in inside if c.exists()]
            if existing:
                return existing[0]
            if inside:
                return inside[0]
            if not candidates:
                raise ReplayError(f"{element}: {what} '{reference}': package '{name}' is in "
                                  "none of the robot's package folders", file=file,
                                  hint="give the folder that holds the folder "
                                  f"'{name}' in robot.yaml 'package_dirs'")
            raise self._outside(what, reference, element, file, candidates[0][1])
        if text.startswith("file://"):
            text = unquote(text[len("file://"):])
        path = (Path(base) / text).resolve()
        if not self.inside(path):
            raise self._outside(what, reference, element, file, path)
        return path

    def inside(self, path: Path) -> bool:
        path = Path(path).resolve()
        return any(path.is_relative_to(root) for root in self.roots)

    def _outside(self, what, reference, element, file, path) -> ReplayError:
        where = f" (it resolves to {path})" if path is not None and str(path) != reference \
            else ""
        return ReplayError(
            f"{element}: {what} '{reference}' is outside the robot's folders{where}",
            file=file, hint="a replay page holds only files inside the robot's folder or its "
            f"package folders ({self.roots_text()}); copy the file into the robot's folder "
            "and refer to it relatively")

    # --- the description's own references ---------------------------------------------------
    def check_description(self, geometry: str = "visual") -> None:
        """Resolve every mesh and texture reference of the URDF or MJCF before any reader
        follows it, and read and check the meshes meshcat would embed; ``geometry``: the URDF
        elements drawn (``visual``/``collision``)."""
        from lxml import etree

        try:
            root = etree.parse(str(self.model_file), etree.XMLParser(
                resolve_entities=False, no_network=True, load_dtd=False)).getroot()
        except (OSError, etree.XMLSyntaxError) as exc:
            raise ReplayError(f"cannot read the robot's description: {exc}",
                              file=self.model_file) from None
        if self.is_mjcf:
            self._check_mjcf(root)
            return
        for link in root.iter("link"):
            for mesh in link.findall(f"{geometry}/geometry/mesh"):
                uri = mesh.get("filename") or ""
                element = (f"line {mesh.sourceline}: link '{link.get('name')}' <{geometry}> "
                           "<mesh filename>")
                self._check_file(self.resolve(uri, self.model_file.parent, what="mesh",
                                              element=element, file=self.model_file), element)
        for texture in root.iter("texture"):  # not drawn by meshcat, but never outside
            material = texture.getparent()
            name = material.get("name") if material is not None else None
            self.resolve(texture.get("filename") or "", self.model_file.parent,
                         what="texture", element=f"line {texture.sourceline}: <material "
                         f"name='{name}'> <texture filename>", file=self.model_file)

    def _check_file(self, path: Path, element: str) -> None:
        """Read and check a mesh meshcat would embed, once (before Pinocchio reads it); of a
        glTF file (whose triangles Pinocchio loads through assimp and meshcat embeds), the
        buffers and images it names."""
        suffix = path.suffix.lower()
        if not path.is_file() or path in self._checked or path in self._gltf:
            return
        if suffix in _MESH_KINDS:
            self._checked[path] = self.read_mesh(path, element)
        elif suffix in (".gltf", ".glb"):
            self._check_gltf(path, element)
            self._gltf.add(path)

    def _check_gltf(self, path: Path, element: str) -> None:
        data = _read(path, element, self.model_file)
        try:
            if data[:4] == b"glTF":  # binary glTF: header, then the JSON chunk
                (length,) = struct.unpack_from("<I", data, 12)
                data = data[20:20 + length]
            document = json.loads(data.decode("utf-8"))
            entries = list(document.get("buffers") or []) + list(document.get("images") or [])
        except (ValueError, struct.error, AttributeError, TypeError) as exc:
            raise ReplayError(f"{element}: mesh '{path}' is not a glTF file ({exc})",
                              file=self.model_file) from None
        for number, entry in enumerate(entries):
            uri = entry.get("uri") if isinstance(entry, dict) else None
            if isinstance(uri, str) and not uri.startswith("data:"):
                self.resolve(unquote(uri), path.parent, what="glTF buffer or image",
                             element=f"{element}, {path.name} uri #{number}",
                             file=self.model_file)

    def _check_mjcf(self, root) -> None:
        compiler = root.find("compiler")
        folder = self.model_file.parent
        assetdir = (compiler.get("assetdir") if compiler is not None else None) or ""
        dirs = {"mesh": "meshdir", "hfield": "meshdir", "skin": "meshdir",
                "texture": "texturedir"}
        for element in root.iter("mesh", "hfield", "skin", "texture"):
            sub = (compiler.get(dirs[element.tag]) if compiler is not None else None) \
                or assetdir
            for attribute, value in element.attrib.items():
                if attribute == "file" or attribute.startswith("file"):
                    name = element.get("name") or Path(value).stem
                    where = f"line {element.sourceline}: <{element.tag} name='{name}' " \
                            f"{attribute}>"
                    path = self.resolve(value, folder / sub, what=element.tag, element=where,
                                        file=self.model_file)
                    if element.tag == "mesh":
                        self._check_file(path, where)

    # --- the files Pinocchio found ----------------------------------------------------------
    def assets(self, robot, geometry_model) -> dict[str, Asset]:
        """The checked :class:`Asset` of each mesh of ``geometry_model`` meshcat would embed,
        by geometry name. Raises ReplayError for a file outside the roots or not what its
        name says."""
        from pinocchio.visualize.meshcat_visualizer import WITH_COAL

        shapes = ()
        if WITH_COAL:
            from pinocchio.visualize.meshcat_visualizer import coal

            shapes = (coal.ShapeBase,)  # drawn as primitives: no file read
        out = {}
        for obj in geometry_model.geometryObjects:
            if not obj.meshPath or isinstance(obj.geometry, shapes):
                continue
            path = Path(obj.meshPath)
            frame = robot.model.frames[obj.parentFrame].name \
                if obj.parentFrame < len(robot.model.frames) else obj.name
            element = f"link '{frame}' (geometry '{obj.name}')"
            if not self.inside(path):
                raise self._outside("mesh", str(path), element, self.model_file,
                                    path.resolve())
            resolved = path.resolve()
            self._check_file(resolved, element)
            if resolved in self._checked:
                out[obj.name] = self._checked[resolved]
        return out

    def read_mesh(self, path: Path, element: str) -> Asset:
        """Read and check one mesh file inside the roots, with what it refers to."""
        data = _read(path, element, self.model_file)
        kind = path.suffix.lower().lstrip(".")
        fault = check_mesh_bytes(kind, data)
        if fault:
            raise ReplayError(f"{element}: mesh '{path}' is not {_KIND_NAMES[kind]} file "
                              f"({fault})", file=self.model_file,
                              hint="give the link a mesh file of its type (STL, Collada .dae "
                              "or OBJ)")
        if kind == "dae":
            return Asset(kind, data, self._collada_textures(path, data, element))
        if kind == "obj":
            self._check_obj_materials(path, data, element)
        return Asset(kind, data)

    def _collada_textures(self, path: Path, data: bytes, element: str) -> dict:
        from lxml import etree

        root = etree.fromstring(data, etree.XMLParser(resolve_entities=False, no_network=True,
                                                      load_dtd=False, huge_tree=True))
        resources = {}
        for images in root.iter(f"{_COLLADA_NS}library_images", "library_images"):
            for init in images.iter(f"{_COLLADA_NS}init_from", "init_from",
                                    f"{_COLLADA_NS}ref", "ref"):
                name = (init.text or "").strip()
                if not name or name in resources:
                    continue
                where = f"{element}, {path.name} line {init.sourceline} <init_from>"
                image = self.resolve(name, path.parent, what="texture", element=where,
                                     file=self.model_file)
                resources[name] = self._image_uri(image, where, name)
        return resources

    def _check_obj_materials(self, path: Path, data: bytes, element: str) -> None:
        for number, line in _keyword_lines(data.decode("utf-8")):
            if line[0].lower() != "mtllib":
                continue
            for name in line[1:]:
                where = f"{element}, {path.name} line {number} mtllib"
                mtl = self.resolve(name, path.parent, what="material file", element=where,
                                   file=self.model_file)
                if not mtl.is_file():
                    continue  # meshcat never reads it: nothing of it reaches the page
                text = _read(mtl, where, self.model_file)
                fault = _text_of(text, _MTL_KEYWORDS, "MTL")
                if fault:
                    raise ReplayError(f"{where}: '{name}' is not an MTL file ({fault})",
                                      file=self.model_file)
                for n, words in _keyword_lines(text.decode("utf-8")):
                    if words[0].lower().startswith("map_") or words[0].lower() in (
                            "bump", "disp", "decal", "refl", "norm"):
                        image_where = f"{where}, {mtl.name} line {n} {words[0]}"
                        image = self.resolve(words[-1], mtl.parent, what="texture",
                                             element=image_where, file=self.model_file)
                        if image.is_file():
                            self._image_uri(image, image_where, words[-1])

    def _image_uri(self, image: Path, where: str, name: str) -> str:
        if not image.is_file():
            raise ReplayError(f"{where}: texture '{name}' not found ({image})",
                              file=self.model_file,
                              hint="put the image beside the mesh, or remove the reference")
        data = _read(image, where, self.model_file)
        kind = image_type(data)
        if kind is None:
            raise ReplayError(f"{where}: texture '{name}' is not an image (a PNG, JPEG, GIF, "
                              "WebP or BMP file by its first bytes)", file=self.model_file,
                              hint="give the texture an image file")
        return f"data:{kind};base64,{base64.b64encode(data).decode('ascii')}"


def check_robot_files(robot, geometry: str = "visual") -> None:
    """Raise the :class:`~tdbs.errors.ReplayError` a replay of ``robot`` would meet over its
    files (outside its folders, or not what they claim), without drawing anything: for a
    command that will replay after a long run (``tdbs run --html``) to say so first."""
    Confinement(robot).check_description(geometry)


def confined_visualizer(model, visual_model, data, visual_data, assets):
    """Pinocchio's ``MeshcatVisualizer`` that draws meshes from ``assets`` (geometry name →
    :class:`Asset`) and reads no file: a mesh without an asset is left out."""
    import meshcat.geometry as mg
    from pinocchio.visualize import MeshcatVisualizer
    from pinocchio.visualize.meshcat_visualizer import DaeMeshGeometry

    class CheckedCollada(DaeMeshGeometry):
        def __init__(self, asset: Asset):  # DaeMeshGeometry's attributes, not its reading
            mg.ReferenceSceneElement.__init__(self)
            self.path = None
            self.material = None
            self.intrinsic_transform = mg.tf.identity_matrix()
            self.dae_raw = _collada_text(asset.data)
            self.img_resources = dict(asset.resources)

    class Confined(MeshcatVisualizer):
        def loadMeshFromFile(self, geometry_object):
            asset = assets.get(geometry_object.name)
            if asset is None:
                return None
            if asset.kind == "dae":
                return CheckedCollada(asset)
            if asset.kind == "obj":  # as meshcat's from_file, from the bytes checked
                return mg.MeshGeometry(_universal_newlines(asset.data.decode("utf-8")), "obj")
            _, extcode = mg.threejs_type(np.uint8)
            return mg.MeshGeometry(umsgpack.Ext(extcode, bytes(asset.data)), "stl")

    import numpy as np
    import umsgpack

    return Confined(model, None, visual_model, data=data, visual_data=visual_data)


# --- content checks -------------------------------------------------------------------------
def check_mesh_bytes(kind: str, data: bytes) -> str | None:
    """None if ``data`` is a mesh file of ``kind`` (``stl``, ``dae``, ``obj``), else why not."""
    if kind == "stl":
        return _stl_fault(data)
    if kind == "obj":
        return _text_of(data, _OBJ_KEYWORDS, "OBJ")
    if kind == "dae":
        return _collada_fault(data)
    return f"tdbs embeds STL, Collada and OBJ meshes, not '.{kind}'"


def image_type(data: bytes) -> str | None:
    """The MIME type of an image by its first bytes (PNG, JPEG, GIF, WebP, BMP), else None."""
    for magic, kind in _IMAGES:
        if data.startswith(magic) and (kind != "image/png" or data[12:16] == b"IHDR"):
            return kind
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "image/webp"
    return None


def _stl_fault(data: bytes) -> str | None:
    if len(data) >= 84:
        (count,) = struct.unpack_from("<I", data, 80)
        if len(data) == 84 + 50 * count and count < _MAX_STL_TRIANGLES:
            import numpy as np

            rows = np.frombuffer(data, dtype=np.uint8, offset=84).reshape(count, 50)
            numbers = rows[:, :48].copy().view("<f4")
            if not np.all(np.isfinite(numbers)):
                return "a binary STL with non-finite coordinates"
            return None
    fault = _text_of(data, _STL_KEYWORDS, "ASCII STL")
    if fault:
        return "neither a binary STL (84 + 50 n bytes) nor an ASCII one: " + fault
    first = next(iter(_keyword_lines(data.decode("utf-8"))), (0, [""]))[1][0].lower()
    return None if first == "solid" else "an ASCII STL starts with 'solid'"


def _collada_fault(data: bytes) -> str | None:
    from lxml import etree

    head = data[:4096].lstrip()
    if b"<!DOCTYPE" in data[:65536] or b"<!ENTITY" in data[:65536]:
        return "a Collada file has no DOCTYPE or entities"
    if not head.startswith((b"<?xml", b"<COLLADA", b"<!--", b"\xef\xbb\xbf")):
        return "not XML"
    try:
        root = etree.fromstring(data, etree.XMLParser(resolve_entities=False, no_network=True,
                                                      load_dtd=False, huge_tree=True))
    except etree.XMLSyntaxError as exc:
        return f"not well-formed XML: {exc}"
    if etree.QName(root).localname != "COLLADA":
        return f"its root element is <{etree.QName(root).localname}>, not <COLLADA>"
    return None


def _text_of(data: bytes, keywords, kind: str) -> str | None:
    """None if ``data`` is UTF-8 text whose every line starts with one of ``keywords`` (or is
    blank or a # comment), else the first line that does not."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return "not UTF-8 text"
    if "\x00" in text:
        return "not text"
    for number, words in _keyword_lines(text):
        if words[0].lower() not in keywords:
            return f"line {number} does not start with an {kind} keyword"
    return None


def _keyword_lines(text: str):
    """(line number, words) of each line that is not blank or a comment."""
    for number, line in enumerate(text.splitlines(), start=1):
        words = line.split("#", 1)[0].split()
        if words:
            yield number, words


def _collada_text(data: bytes) -> str:
    """A Collada file as the text meshcat sends (Pinocchio read it in text mode: universal
    newlines)."""
    match = re.match(rb'\s*<\?xml[^>]*encoding=["\']([A-Za-z0-9._-]+)', data)
    text = data.decode(match.group(1).decode() if match else "utf-8", errors="replace")
    return _universal_newlines(text).lstrip("\ufeff")


def _universal_newlines(text: str) -> str:
    return text.replace("\r\n", "\n").replace("\r", "\n")


def _read(path: Path, element: str, file: Path) -> bytes:
    try:
        return Path(path).read_bytes()
    except OSError as exc:
        raise ReplayError(f"{element}: cannot read '{path}': {exc.strerror}", file=file) \
            from None


def _too_wide(folder: Path) -> bool:
    """A folder too wide to be a root: the file system's root, the home folder or above."""
    if folder == Path(folder.anchor):
        return True
    try:
        home = Path(os.path.expanduser("~")).resolve()
    except (OSError, RuntimeError):
        return False
    return home != Path(home.anchor) and home.is_relative_to(folder)

