"""The compiled kernel (tdbs/_kernel.cpp): the controller step and the RK4 plant in C++.

:class:`~tdbs.control.TDCBackstepping` and :class:`~tdbs.sim.Plant` use it when it was built
(a C++17 compiler at install time) and the robot's joints are revolute or prismatic; otherwise
they run their Python code, which is the reference the kernel is tested against to 1e-12
(tests/test_kernel.py). ``TDBS_KERNEL=0`` in the environment turns it off.
"""

from __future__ import annotations

import hashlib
import os
import warnings
from pathlib import Path

import numpy as np

try:
    from . import _kernel
except ImportError:  # not built: no compiler at install time, or TDBS_NO_KERNEL was set
    _kernel = None


def _fresh(module) -> bool:
    """False if the kernel beside a source file was built from another version of it."""
    source = Path(__file__).with_name("_kernel.cpp")
    if not source.exists():      # an installed wheel: built from its own source
        return True
    return hashlib.sha256(source.read_bytes()).hexdigest() == module.SOURCE_SHA256


if _kernel is not None and not _fresh(_kernel):
    warnings.warn("tdbs._kernel was built from another tdbs/_kernel.cpp; running the Python "
                  "loop (rebuild it: pip install . or python setup.py build_ext --inplace)",
                  RuntimeWarning, stacklevel=1)
    _kernel = None

__all__ = ["available", "enabled", "status", "arm", "plant", "tdc"]

#: joint types the kernel rebuilds (Pinocchio short names); others run in Python
JOINTS = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
          "JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")


def available() -> bool:
    """True if the compiled kernel was built and imports."""
    return _kernel is not None


def enabled() -> bool:
    """True if the kernel is available and not turned off by ``TDBS_KERNEL=0``."""
    return _kernel is not None and os.environ.get("TDBS_KERNEL", "1") != "0"


def status(robot) -> str:
    """Whether runs of ``robot`` use the compiled kernel, and if not, why (one line)."""
    if _kernel is None:
        return "not built (no C++ compiler at install time?): the Python loop runs"
    if not enabled():
        return "turned off by TDBS_KERNEL=0: the Python loop runs"
    if arm(robot) is None:
        kinds = sorted({robot.model.joints[j].shortname() for j in range(1, robot.model.njoints)}
                       - set(JOINTS))
        return (f"not for this robot (joint types {', '.join(kinds) or 'with nq != nv'}): the "
                "Python loop runs")
    return "yes: the controller step and the RK4 plant run compiled"


def arm(robot):
    """The kernel's copy of ``robot``'s Pinocchio model, task frame and task rows, or None
    when the kernel is off or a joint is of a type it does not hold."""
    if not enabled():
        return None
    model = robot.model
    if model.nq != model.nv:
        return None
    joints = []
    for j in range(1, model.njoints):
        kind = model.joints[j].shortname()
        if kind not in JOINTS:
            return None
        axis = np.asarray(getattr(model.joints[j], "axis", np.zeros(3)), dtype=float)
        inertia = model.inertias[j]
        joints.append((kind, axis, int(model.parents[j]), model.jointPlacements[j].homogeneous,
                       float(inertia.mass), np.array(inertia.lever), np.array(inertia.inertia)))
    frame = model.frames[robot.frame_id]
    return _kernel.Arm(joints, np.array(model.armature), robot.gravity, int(frame.parentJoint),
                       frame.placement.homogeneous, [int(r) for r in robot.rows],
                       robot.task.kind == "pose")


def plant(plant):
    """A kernel Plant for a :class:`~tdbs.sim.Plant`, or None."""
    a = arm(plant.robot)
    if a is None:
        return None
    d = plant.robot.drives
    return _kernel.Plant(a, d.K, d.damping, d.Fs, d.static_friction,
                         float(d.static_friction_velocity), d.Td_constant, d.Td_amplitude,
                         d.Td_omega, d.Td_phase)


def tdc(controller):
    """A kernel TDC for a :class:`~tdbs.control.TDCBackstepping`, or None (a strategy
    instance of a class the kernel does not know, or no kernel)."""
    from .control.jacobian import STRATEGIES

    strategy = controller.strategy
    if type(strategy) is not STRATEGIES.get(strategy.name):
        return None
    a = arm(controller.model)
    if a is None:
        return None
    f = controller.tde_filter
    filter_input = 0 if f is None else {"estimate": 1, "acceleration": 2}[
        controller.tde_filter_input]
    empty = np.zeros(0)
    return _kernel.TDC(
        a, controller.mu, controller.sigma, controller.rho, controller.period, strategy.name,
        float(getattr(strategy, "rcond", 0.0)), float(getattr(strategy, "damping", 0.0)),
        getattr(strategy, "w0", None), controller.velocity == "measured", controller.K,
        controller.u_max, controller._posture, controller._kp, controller._kd,
        controller.q_rest, filter_input, empty if f is None else f.b,
        empty if f is None else f.a)
