"""The optional compiled backend: the TDC-backstepping step and the RK4 plant in C++.

tdbs's Python code is the reference; this backend is a plug-in, not a twin
(docs/architecture.md):

- it is built only when asked, by ``tdbs kernel build`` (:mod:`tdbs.kernel.build`), into a
  cache keyed by the hash of its sources, and found there by :func:`load`;
- it declares what it supports (:data:`FEATURES`); :func:`unsupported_controller` and
  :func:`unsupported_robot` say, in one line, why a controller or plant must run in Python;
- it reads only public, immutable parameters (``controller.params``, the robot's Pinocchio
  model and drives) and owns its own memory (``state()`` / ``restore()``);
- inputs reach it already checked by :class:`~tdbs.control.Controller`.

``TDBS_KERNEL=0`` in the environment turns it off (``auto`` then means Python).
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import os
from pathlib import Path

import numpy as np

__all__ = ["FEATURES", "JOINTS", "available", "load", "status", "unsupported_controller",
           "unsupported_robot", "arm_description", "tdc", "plant", "module_path"]

#: joint types the backend rebuilds (Pinocchio short names); other arms run in Python
JOINTS = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
          "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")

#: what the compiled backend supports; anything else runs in Python, with one notice
FEATURES = {
    "controllers": ("TDCBackstepping",),
    "strategies": ("inverse", "transpose", "pinv", "dls"),
    "task kinds": ("position", "pose"),
    "inertia": ("estimated", "diagonal"),
    "tde filter orders": (1, 2),
    "static friction": ("sign", "tanh", "constant"),
    "joints": JOINTS,
}

_loaded = None          # the module, once loaded (False: looked for, not there)


def module_path() -> Path:
    """Where the backend built from this tdbs's sources lives (built or not)."""
    from .build import module_path as path

    return path()


def load():
    """The compiled module for this tdbs's sources, or None when it was not built (or is
    turned off by ``TDBS_KERNEL=0``)."""
    global _loaded
    if os.environ.get("TDBS_KERNEL", "1") == "0":
        return None
    if _loaded is None:
        path = module_path()
        _loaded = False
        if path.exists():
            loader = importlib.machinery.ExtensionFileLoader("_tdbs_kernel", str(path))
            spec = importlib.util.spec_from_file_location("_tdbs_kernel", path, loader=loader)
            module = importlib.util.module_from_spec(spec)
            loader.exec_module(module)
            _loaded = module
    return _loaded or None


def _forget() -> None:
    """Look for the module again at the next :func:`load` (after a build)."""
    global _loaded
    if _loaded is False:
        _loaded = None


def available() -> bool:
    """True if the compiled backend is built for these sources and not turned off."""
    return load() is not None


def status(robot=None) -> str:
    """Whether runs (of ``robot``) use the compiled backend, and if not, why (one line)."""
    if os.environ.get("TDBS_KERNEL", "1") == "0":
        return "turned off by TDBS_KERNEL=0: the Python code runs"
    if load() is None:
        return "not built (optional: 'tdbs kernel build'): the Python code runs"
    if robot is not None:
        reason = unsupported_robot(robot)
        if reason:
            return f"built, but it {reason}: the Python code runs"
    return f"built ({module_path()}): the controller step and the RK4 plant run compiled"


def _not_loaded() -> str | None:
    """Why the backend is not there (one phrase), or None when it is loaded."""
    if load() is not None:
        return None
    return ("is turned off (TDBS_KERNEL=0)" if os.environ.get("TDBS_KERNEL", "1") == "0"
            else "is not built")


def unsupported_plant(robot) -> str | None:
    """Why the backend cannot run the RK4 plant of ``robot`` (one phrase), or None."""
    return _not_loaded() or unsupported_robot(robot)


def unsupported_robot(robot) -> str | None:
    """Why the backend cannot hold ``robot``'s model (one phrase), or None."""
    model = robot.model
    kinds = sorted({model.joints[j].shortname() for j in range(1, model.njoints)} - set(JOINTS))
    if kinds:
        return f"lacks the joint type {', '.join(kinds)}"
    if model.nq != model.nv:
        return "lacks joints whose configuration is not their angle (nq != nv)"
    return None


def unsupported_controller(controller) -> str | None:
    """Why the backend cannot run ``controller`` (one phrase: "lacks ..."), or None."""
    from ..control.jacobian import STRATEGIES

    if load() is None:
        return _not_loaded()
    # the law of TDCBackstepping, not a subclass's own step (read off the controller's class:
    # importing tdc_backstepping here would close an import cycle, as it imports this module)
    law = getattr(type(controller), "_python_step", None)
    if law is None or type(controller)._step is not law:
        return f"lacks the step of the subclass {type(controller).__name__}"
    strategy = controller.strategy
    if (strategy.name not in FEATURES["strategies"]
            or type(strategy) is not STRATEGIES.get(strategy.name)):
        return f"lacks the Jacobian strategy {type(strategy).__name__} ('{strategy.name}')"
    return unsupported_robot(controller.model)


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


def tdc(controller):
    """The compiled step of a :class:`~tdbs.control.TDCBackstepping`, from its public
    parameters only (call :func:`unsupported_controller` first)."""
    from ..control.filters import butterworth

    p, strategy = controller.params, controller.strategy
    options = strategy.options
    filter_input = 0 if p.tde_filter_cutoff is None else {"estimate": 1, "acceleration": 2}[
        p.tde_filter_input]
    b, a = ((np.zeros(0), np.zeros(0)) if filter_input == 0 else
            butterworth(p.tde_filter_cutoff, p.period, p.tde_filter_order))
    n = controller.n
    posture_damping = controller.posture_damping_resolved
    settings = {
        "mu": p.mu, "sigma": p.sigma, "rho": p.rho, "period": p.period,
        "strategy": strategy.name, "rcond": float(options.get("rcond", 0.0)),
        "damping": float(options.get("damping", 0.0)),
        "w0": options.get("manipulability_threshold"),
        "measured": p.velocity == "measured", "diagonal": p.inertia == "diagonal",
        "inertia_diagonal": None if p.inertia_diagonal is None else np.array(p.inertia_diagonal),
        "posture": n > controller.m and (p.posture_gain > 0 or posture_damping > 0),
        "K": np.array(controller.K), "u_max": np.array(controller.u_max),
        "kp": np.full(n, p.posture_gain), "kd": np.full(n, posture_damping),
        "q_rest": controller.q_rest_resolved, "filter_input": filter_input,
        "filter_b": b, "filter_a": a}
    return load().TDC(arm_description(controller.model), settings)


def plant(robot):
    """The compiled RK4 of a :class:`~tdbs.sim.Plant` on the true ``robot``, from its public
    drive parameters (call :func:`unsupported_robot` first)."""
    d = robot.drives
    settings = {"K": d.K, "damping": d.damping, "Fs": d.Fs,
                "static_friction": d.static_friction,
                "static_friction_velocity": float(d.static_friction_velocity),
                "Td_constant": d.Td_constant, "Td_amplitude": d.Td_amplitude,
                "Td_omega": d.Td_omega, "Td_phase": d.Td_phase}
    return load().Plant(arm_description(robot), settings)
