"""The optional compiled backend: the controllers' steps, the RK4 plant and the loop in C++.

tdbs's Python code is the reference; this backend is a plug-in, not a twin
(docs/architecture.md):

- it is built only when asked, by ``tdbs kernel build`` (:mod:`tdbs.kernel.build`), into a
  cache keyed by the hash of its sources, and found there by :func:`load`;
- it declares what it supports (:data:`FEATURES`), and that alone decides:
  :func:`unsupported_law` and :func:`unsupported_plant` check each capability against the
  resolved law or plant and say, in one line, why it must run in Python;
- its two backends (:mod:`tdbs.kernel.backends`) implement the interfaces of
  :class:`tdbs.control.law.LawBackend` and :mod:`tdbs.sim.rk4`, read only the resolved law or
  plant (public, immutable values) and own their memory (``state()`` / ``restore()``);
- a built module is checked before any process loads it (:mod:`tdbs.kernel.check`);
- inputs reach it already checked by :class:`~tdbs.control.Controller`;
- nothing here imports :mod:`tdbs.control` or :mod:`tdbs.sim` (no import cycle).

``TDBS_KERNEL=0`` in the environment turns it off (``auto`` then means Python).
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import os
import warnings
from pathlib import Path

import numpy as np

from ..errors import BackendNotice

__all__ = ["FEATURES", "JOINTS", "KernelNotice", "available", "load", "status", "damage",
           "unsupported_law", "unsupported_plant", "unsupported_robot", "lacking_law",
           "lacking_plant", "arm_description", "module_path"]

#: joint types the backend rebuilds (Pinocchio short names); other arms run in Python
JOINTS = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
          "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")

#: what the compiled backend supports; anything else runs in Python, with one notice
FEATURES = {
    # the laws: TDC-backstepping (34)/(36), the task-space competitors and baselines of
    # tdbs/control/task_law.py by class name
    "controllers": ("TDCBackstepping", "TimeDelayControl", "TDEAdaptiveSlidingMode",
                    "ActiveDisturbanceRejection", "SuperTwistingSlidingMode",
                    "SlotineLiAdaptive", "ComputedTorque", "JacobianTransposePD", "JointPID"),
    # what a task law's settings may need beyond numbers (ResolvedTaskLaw.needs): none (the
    # joint PID's joint-space reference, a Python callable, runs in Python)
    "law needs": (),
    "strategies": ("inverse", "transpose", "pinv", "dls"),
    "task kinds": ("position", "pose"),
    "inertia": ("estimated", "diagonal"),
    "tde filter orders": (1, 2),
    "static friction": ("sign", "tanh", "constant"),
    "joints": JOINTS,
    # the plant's states beyond (q̇, q) (issue 31): the armature current ("current":
    # inductance, current_limit) and the compliant gear's "rotor" (stiffness)
    "plant states": ("current", "rotor"),
    # what may change in the plant during a run: a payload picked up (payload.pickup_time:
    # the task frame's body's inertia set at the pick-up)
    "plant changes": ("payload pickup",),
    # the plant states the whole loop carries and logs
    "loop plant states": ("current", "rotor"),
    # the whole closed loop (tdbs.kernel.loop): the path types (a pose around one of the
    # others) and task kinds it runs
    "loop references": ("circle", "line", "min_jerk", "pose"),
    "loop task kinds": ("position", "pose"),
    # the measurement models of tdbs.sim.sensors it reads (tdbs.kernel.loop_sensors: every one)
    "loop sensors": ("encoder", "velocity difference", "velocity register", "vision",
                     "task from the encoders", "motor-side encoder on a compliant gear"),
    # the plant's changes during a run it carries
    "loop plant changes": ("payload pickup",),
    # the amplifier the loop applies: the clip to ±u_max, the PWM quantisation and the delay
    "loop amplifier": ("clip", "pwm", "delay"),
}

_loaded = None          # the module, once loaded (False: looked for, not there or damaged)
_damage: str | None = None      # why the module there is not loaded, once checked
_reported: set = set()          # the damaged modules already reported in this process


class KernelNotice(BackendNotice):
    """The compiled backend is there but cannot be used (damaged): the Python code runs.
    One line per process, never an error."""


def module_path() -> Path:
    """Where the backend built from this tdbs's sources lives (built or not)."""
    from .build import module_path as path

    return path()


def _exists(path: Path) -> bool:
    try:
        return path.is_file()
    except OSError:             # an unreachable cache folder: nothing built there
        return False


def load():
    """The compiled module for this tdbs's sources, or None when it was not built, is turned
    off by ``TDBS_KERNEL=0``, or is damaged (reported once per process, as a
    :class:`KernelNotice`; :func:`status` says why). The module is checked before it is
    loaded (:func:`tdbs.kernel.check.check`: its record, its hash, a trial in a child
    process), so a broken build never takes the process down."""
    global _loaded, _damage
    if os.environ.get("TDBS_KERNEL", "1") == "0":
        return None
    if _loaded is None:
        from .build import build_key
        from .check import check

        path = module_path()
        _loaded, _damage = False, None
        if _exists(path):
            _damage = check(path, build_key())
            if _damage is None:
                try:
                    loader = importlib.machinery.ExtensionFileLoader("_tdbs_kernel", str(path))
                    spec = importlib.util.spec_from_file_location("_tdbs_kernel", path,
                                                                  loader=loader)
                    module = importlib.util.module_from_spec(spec)
                    loader.exec_module(module)
                    _loaded = module
                except (ImportError, OSError) as exc:
                    _damage = f"it does not load: {' '.join(str(exc).split())[:200]}"
            if _damage is not None and str(path) not in _reported:
                _reported.add(str(path))
                warnings.warn(KernelNotice(damage_notice(path, _damage)), stacklevel=2)
    return _loaded or None


def damage_notice(path: Path, reason: str) -> str:
    """The one line that says a built module is damaged, why, and how to mend it."""
    return (f"the compiled backend in {path.parent} is damaged ({reason}): the Python code "
            "runs; rebuild with 'tdbs kernel build --force'")


def damage() -> str | None:
    """Why the built module is not used (one phrase), or None (not built, or loaded)."""
    load()
    return _damage


def _forget() -> None:
    """Look for the module again at the next :func:`load` (after a build)."""
    global _loaded, _damage
    if _loaded is False:
        _loaded, _damage = None, None
        _reported.clear()


def available() -> bool:
    """True if the compiled backend is built for these sources, whole, and not turned off."""
    return load() is not None


def status(robot=None) -> str:
    """Whether runs (of ``robot``) use the compiled backend, and if not, why (one line)."""
    if os.environ.get("TDBS_KERNEL", "1") == "0":
        return "turned off by TDBS_KERNEL=0: the Python code runs"
    with warnings.catch_warnings():         # status says it itself
        warnings.simplefilter("ignore", KernelNotice)
        module = load()
    if module is None:
        if _damage is not None:
            return (f"damaged ({_damage}): the Python code runs; rebuild with "
                    "'tdbs kernel build --force'")
        return "not built (optional: 'tdbs kernel build'): the Python code runs"
    if robot is not None:
        reason = unsupported_robot(robot)
        if reason:
            return f"built, but it {reason}: the Python code runs"
    return (f"built ({module_path()}): the controller step, the RK4 plant and, where the run "
            "allows, the whole loop run compiled")


def _not_loaded() -> str | None:
    """Why the backend is not there (one phrase), or None when it is loaded."""
    if load() is not None:
        return None
    if os.environ.get("TDBS_KERNEL", "1") == "0":
        return "is turned off (TDBS_KERNEL=0)"
    return "is damaged (see 'tdbs kernel status')" if _damage is not None else "is not built"


def unsupported_plant(plant) -> str | None:
    """Why the backend cannot run the RK4 of ``plant`` (a :class:`~tdbs.sim.rk4.ResolvedPlant`),
    one phrase, or None."""
    return _not_loaded() or lacking_plant(plant)


def lacking_plant(plant) -> str | None:
    """The capability of :data:`FEATURES` the RK4 of ``plant`` needs and the backend lacks
    (one phrase), or None; whether the module is there is not asked."""
    if getattr(plant, "pickup", False) and "payload pickup" not in FEATURES["plant changes"]:
        return "cannot change a body's inertia during the run (payload.pickup_time)"
    friction = plant.static_friction
    if friction is not None and friction not in FEATURES["static friction"]:
        return f"lacks the static friction '{friction}'"
    lacking = [s for s in plant.states if s not in FEATURES["plant states"]]
    if lacking:
        what = {"current": "the armature current (inductance, current_limit)",
                "rotor": "the compliant gear's rotor (stiffness)"}
        return "lacks " + " and ".join(what.get(s, s) for s in lacking)
    return unsupported_robot(plant.robot)


def unsupported_robot(robot) -> str | None:
    """Why the backend cannot hold ``robot``'s model (one phrase), or None."""
    model = robot.model
    kinds = sorted({model.joints[j].shortname() for j in range(1, model.njoints)}
                   - set(FEATURES["joints"]))
    if kinds:
        return f"lacks the joint type {', '.join(kinds)}"
    if model.nq != model.nv:
        return "lacks joints whose configuration is not their angle (nq != nv)"
    return None


def unsupported_law(law) -> str | None:
    """Why the backend cannot run ``law`` (a :class:`~tdbs.control.law.ResolvedLaw`), one
    phrase ("is not built", "lacks ..."), or None."""
    return _not_loaded() or lacking_law(law)


def lacking_law(law) -> str | None:
    """The capability of :data:`FEATURES` ``law`` needs and the backend lacks (one phrase),
    or None; whether the module is there is not asked. Each capability is read from the
    resolved law (a TDC-backstepping :class:`~tdbs.control.law.ResolvedLaw` or a task law's
    :class:`~tdbs.control.task_law.ResolvedTaskLaw`: the inertia model and the filter are
    the former's only), and only here."""
    if law.controller not in FEATURES["controllers"]:
        return f"lacks the controller {law.controller}"
    lacking = [need for need in getattr(law, "needs", ()) if need not in FEATURES["law needs"]]
    if lacking:
        return "lacks " + " and ".join(lacking)
    strategy = law.strategy
    if strategy.name not in FEATURES["strategies"] or not law.strategy_builtin:
        return f"lacks the Jacobian strategy {type(strategy).__name__} ('{strategy.name}')"
    if law.task_kind not in FEATURES["task kinds"]:
        return f"lacks the task kind '{law.task_kind}'"
    inertia = getattr(law, "inertia", None)
    if inertia is not None and inertia not in FEATURES["inertia"]:
        return f"lacks the inertia model '{inertia}'"
    if (getattr(law, "filter_input", None) is not None
            and law.filter_order not in FEATURES["tde filter orders"]):
        return f"lacks the time-delay filter of order {law.filter_order}"
    return unsupported_robot(law.model)


def arm_description(robot) -> dict:
    """The public parts of ``robot``'s Pinocchio model the backend rebuilds it from."""
    model = robot.model
    joints = []
    for j in range(1, model.njoints):
        joint, inertia = model.joints[j], model.inertias[j]
        axis = np.asarray(getattr(joint, "axis", np.zeros(3)), dtype=float)
        joints.append((joint.shortname(), axis, int(model.parents[j]),
                       model.jointPlacements[j].homogeneous, float(inertia.mass),
                       np.array(inertia.lever), np.array(inertia.inertia)))
    frame = model.frames[robot.frame_id]
    return {"joints": joints, "armature": np.array(model.armature), "gravity": robot.gravity,
            "frame_parent": int(frame.parentJoint), "frame_placement": frame.placement.homogeneous,
            "rows": [int(r) for r in robot.rows], "pose": robot.task.kind == "pose"}
