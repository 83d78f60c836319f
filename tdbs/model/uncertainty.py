"""The estimated model: what the controller believes, made from the true robot by factors.

Each factor is ``estimate / true``. The paper's case study (Section 7) estimates every link
parameter at 0.9 × its true value: ``Uncertainty(kinematics=0.9, mass=0.9, com=0.9,
inertia=0.9)``, with the actuators known.

- ``kinematics`` scales every joint placement translation and the offset of every frame
  from its joint (the task frame's included): the link lengths l₁, l₂ of Eqs. (48)–(49).
- ``tool`` scales, on top of that, only the task frame's offset (an uncertain tool length).
- ``mass``, ``com`` and ``inertia`` scale each body's mass, centre-of-mass lever and rotational
  inertia about the centre of mass (m, l_c, I of Eqs. 38–42).
- ``r``, ``Jm``, ``R``, ``Km``, ``Kb``, ``Bm`` scale the motor parameters, hence K̂ and B̂ and the
  reflected inertia in D̂ (Eqs. 46–47); ``Fd``, ``Fs`` the joint friction.
- ``disturbance`` scales T_d; its default 0 means the estimated model knows no disturbance.

The true robot is never mutated; :func:`estimate` returns a new :class:`Robot`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np
import pinocchio as pin

from ..errors import RobotModelError
from .drives import Disturbance, Drive, JointFriction
from .robot import Robot

__all__ = ["Uncertainty", "estimate", "MAY_BE_ZERO"]

#: the factors that may be 0 (a friction or damping left out of the estimate, no
#: disturbance); every other factor is > 0
MAY_BE_ZERO = ("Bm", "Fd", "Fs", "disturbance")


@dataclass(frozen=True)
class Uncertainty:
    """Estimate-to-true factors [-] for each group of parameters (1 = known exactly)."""

    kinematics: float = 1.0
    tool: float = 1.0
    mass: float = 1.0
    com: float = 1.0
    inertia: float = 1.0
    r: float = 1.0
    Jm: float = 1.0
    R: float = 1.0
    Km: float = 1.0
    Kb: float = 1.0
    Bm: float = 1.0
    Fd: float = 1.0
    Fs: float = 1.0
    disturbance: float = 0.0

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if not np.isfinite(value) or value < 0 or (value == 0 and f.name not in
                                                         MAY_BE_ZERO):
                raise RobotModelError(f"uncertainty factor must be finite and > 0, got {value}",
                                      key=f"uncertainty.{f.name}")

    @classmethod
    def links(cls, factor: float) -> Uncertainty:
        """Every link parameter (lengths, masses, centres of mass, inertias) times ``factor``."""
        return cls(kinematics=factor, mass=factor, com=factor, inertia=factor)


def estimate(robot: Robot, uncertainty: Uncertainty) -> Robot:
    """The estimated model of ``robot`` under ``uncertainty`` (a new Robot; ``robot`` unchanged)."""
    from .._arguments import of_type

    of_type(robot, "robot", Robot, "a Robot (tdbs.load_robot)")
    u = of_type(uncertainty, "uncertainty", Uncertainty, "an Uncertainty (tdbs.Uncertainty)")
    model = robot.model.copy()
    for i in range(1, model.njoints):
        placement = model.jointPlacements[i]
        model.jointPlacements[i] = pin.SE3(placement.rotation, placement.translation * u.kinematics)
        inertia = model.inertias[i]
        model.inertias[i] = pin.Inertia(inertia.mass * u.mass, inertia.lever * u.com,
                                        inertia.inertia * u.inertia)
    for fid in range(len(model.frames)):
        frame = model.frames[fid]
        if frame.parentJoint > 0:
            scale = u.kinematics * (u.tool if fid == robot.frame_id else 1.0)
            frame.placement = pin.SE3(frame.placement.rotation, frame.placement.translation * scale)
            model.frames[fid] = frame
    drives = [
        Drive(
            joint=d.joint,
            motor=replace(d.motor, r=d.motor.r * u.r, Jm=d.motor.Jm * u.Jm, R=d.motor.R * u.R,
                          Km=d.motor.Km * u.Km, Kb=d.motor.Kb * u.Kb, Bm=d.motor.Bm * u.Bm),
            friction=JointFriction(Fd=d.friction.Fd * u.Fd, Fs=d.friction.Fs * u.Fs),
            disturbance=Disturbance(d.disturbance.constant * u.disturbance,
                                    d.disturbance.amplitude * u.disturbance,
                                    d.disturbance.omega, d.disturbance.phase),
        )
        for d in robot.drives.drives
    ]
    return robot.with_model(model, robot.drives.replace(drives), name=f"{robot.name} (estimated)")

