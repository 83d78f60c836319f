"""What tdbs checks in an MJCF file before Pinocchio's MJCF parser builds the dynamics.

tdbs runs one arm on two engines: Pinocchio's model (the controller's estimate and the
``pinocchio`` plant) and MuJoCo's (the ``mujoco`` plant, built from the same file). An MJCF
element that MuJoCo honours and Pinocchio's model cannot represent would make the two engines
run different arms, silently: the Pinocchio plant without it, the MuJoCo plant off track. Such
elements are refused with the element and its line (docs/models.md lists them):

- ``<tendon>``: tendons couple joints and pull on them;
- ``<equality>`` (``<joint>``, ``<weld>``, ``<connect>``, ``<tendon>``, ``<flex>``): constraints
  that tie joints or bodies together;
- ``<actuator>``: tdbs drives each joint with the DC motor of the actuator file;
- ``<include>``: tdbs checks and Pinocchio reads one file;
- a joint spring (``<joint stiffness>``, with its ``springref``) and a body's gravity
  compensation (``<body gravcomp>``): passive forces only MuJoCo applies;
- deformable bodies (``<flexcomp>``, ``<composite>``, ``<deformable>``).

A joint's ``damping``, ``armature`` and ``frictionloss`` are not refused: on both engines the
drives of the actuator file take their place (B, F_d, Jm/r² and F_s of Eqs. 44-47).
"""

from __future__ import annotations

from pathlib import Path

from ..errors import RobotModelError

__all__ = ["check_mjcf", "REFUSED_ELEMENTS"]

#: MJCF elements refused, with why (element → reason)
REFUSED_ELEMENTS = {
    "tendon": "a tendon couples joints and pulls on them",
    "equality": "an equality constraint ties joints or bodies together",
    "actuator": "tdbs drives each joint with the DC motor of the actuator file; the MJCF's "
                "own actuators would act beside it on the MuJoCo plant only",
    "include": "tdbs reads one MJCF file; an included one is neither checked nor read by "
               "Pinocchio",
    "flexcomp": "a deformable body",
    "composite": "a deformable body",
    "deformable": "deformable bodies",
}
#: (element, attribute) pairs refused when not zero, with why
REFUSED_ATTRIBUTES = {
    ("joint", "stiffness"): "a joint spring (stiffness, pulling to springref)",
    ("body", "gravcomp"): "MuJoCo's gravity compensation of a body",
}
_ENGINES = ("; Pinocchio's model (the controller's estimate and the pinocchio plant) has no "
            "such term, so the two engines would run different arms")


def check_mjcf(path: Path):
    """An MJCF file is XML with a ``<mujoco>`` root, holding nothing Pinocchio's model cannot
    represent (the module's docstring); the rest is Pinocchio's MJCF parser's to check (its
    errors are quoted). Mesh files are not checked here (the viewer reports them).

    Raises:
        RobotModelError: naming the file, the element and its line.
    """
    from .urdf import UrdfFacts, read_xml

    path = Path(path)
    data = path.read_bytes()
    root = read_xml(path, data, "MJCF", "mujoco")
    lines = data.decode("utf-8", "replace").splitlines()
    for element in root.iter():
        tag = element.tag
        if not isinstance(tag, str):        # a comment or processing instruction
            continue
        if tag in REFUSED_ELEMENTS:
            inner = next((c.tag for c in element if isinstance(c.tag, str)), None)
            what = f"<{tag}>" + (f" (<{inner}>)" if inner and tag == "equality" else "")
            why = REFUSED_ELEMENTS[tag] + ("" if tag in ("actuator", "include") else _ENGINES)
            _refuse(path, lines, element, f"{what}: {why}",
                    f"remove the <{tag}> element" + (
                        ", and put the included file's content in its place"
                        if tag == "include" else ""))
        for (owner, attribute), why in REFUSED_ATTRIBUTES.items():
            if tag == owner and _nonzero(element.get(attribute)):
                _refuse(path, lines, element, f"<{tag} {attribute}=\"{element.get(attribute)}\">: "
                        f"{why}{_ENGINES}", f"remove the {attribute} attribute (or set it to 0)")
    return UrdfFacts()


def _nonzero(text) -> bool:
    """An attribute that sets a non-zero number (unreadable text is the parser's to report)."""
    if text is None:
        return False
    try:
        return any(float(v) != 0.0 for v in text.split())
    except ValueError:
        return False


def _refuse(path: Path, lines, element, what: str, hint: str):
    raise RobotModelError(f"line {_start_line(lines, element)}: {what}", file=path,
                          hint=hint)


def _start_line(lines, element) -> int:
    """The line where the element's start tag begins (libxml2 gives the line where it ends,
    for a tag over several lines)."""
    line = element.sourceline or 1
    for k in range(min(line, len(lines)), 0, -1):
        if f"<{element.tag}" in lines[k - 1]:
            return k
    return line
