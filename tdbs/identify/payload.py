r"""A known payload on the last link: the run that fixes the scale K₁.

From voltages and positions alone the dynamics are known only up to one common factor: the
regressor (:mod:`tdbs.identify.regressor`) is written over K₁. A run with a payload of known
mass, centre of mass and inertia attached to the last link adds its rigid-body torque

.. math::  \tau_p(q,\dot q,\ddot q) = Y_n(q,\dot q,\ddot q)\,\pi_p

(Y_n the last body's 10 columns of Pinocchio's joint-torque regressor, π_p the payload's 10
standard parameters about the last joint's origin, in its frame) to that run's rows:

.. math::  \kappa_i u_i = Y_i \pi' + I'_{a,i}\ddot q_i + B'_{v,i}\dot q_i
           + F'_{s,i} s(\dot q_i) + c'_i + \lambda\, \tau_{p,i}, \qquad \lambda = 1/K_1

τ_p is known (a torque [N·m]); its coefficient λ [V/(N·m)] is one more column, non-zero in
the payload runs' rows only, so a joint fit of the runs with and without the payload
identifies K₁ = 1/λ (the runs without it must see the last body's parameters π_p excites,
or λ is confounded with them). :mod:`tdbs.identify.fit` fits it, ``tdbs identify --payload``
reads the runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..errors import IdentificationError

__all__ = ["Payload"]


@dataclass(frozen=True)
class Payload:
    """A rigid payload attached to the last link.

    Attributes:
        mass: [kg], > 0.
        com: its centre of mass in the last link's frame (the URDF child link of the last
            joint) [m], shape (3,).
        inertia: its rotational inertia about its centre of mass, in that frame [kg·m²]:
            a (3, 3) matrix, or (Ixx, Iyy, Izz), or (Ixx, Iyy, Izz, Ixy, Ixz, Iyz); zeros (a
            point mass) by default.
    """

    mass: float
    com: tuple = (0.0, 0.0, 0.0)
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))

    def __post_init__(self):
        com = np.asarray(self.com, dtype=float)
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.shape == (3,):                            # Ixx, Iyy, Izz
            inertia = np.diag(inertia)
        elif inertia.shape == (6,):                          # Ixx, Iyy, Izz, Ixy, Ixz, Iyz
            xx, yy, zz, xy, xz, yz = inertia
            inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        if self.mass is None:
            raise IdentificationError("the payload's mass is not given", key="payload.mass",
                                      hint="--payload-mass KG")
        if not (np.isfinite(self.mass) and self.mass > 0):
            raise IdentificationError(f"the payload's mass must be > 0 kg, got {self.mass}",
                                      key="payload.mass", hint="--payload-mass KG")
        if com.shape != (3,) or not np.all(np.isfinite(com)):
            raise IdentificationError(f"the payload's centre of mass must be 3 finite numbers "
                                      f"[m], got {self.com}", key="payload.com",
                                      hint="--payload-com X Y Z")
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)) \
                or not np.allclose(inertia, inertia.T):
            raise IdentificationError("the payload's inertia must be 3 (Ixx Iyy Izz) or 6 "
                                      "(and Ixy Ixz Iyz) finite numbers [kg·m²]",
                                      key="payload.inertia", hint="--payload-inertia")
        eig = np.linalg.eigvalsh(inertia)
        tol = 1e-9 * max(1.0, abs(eig).max())
        if eig[0] < -tol or eig[0] + eig[1] < eig[2] - tol:
            raise IdentificationError(f"the payload's inertia is not a body's (principal "
                                      f"moments {', '.join(f'{e:.4g}' for e in eig)} kg·m²: "
                                      "each must be >= 0 and at most the sum of the other "
                                      "two)", key="payload.inertia")
        object.__setattr__(self, "mass", float(self.mass))
        object.__setattr__(self, "com", com)
        object.__setattr__(self, "inertia", inertia)

    def spatial_inertia(self, model: pin.Model, link: str) -> pin.Inertia:
        """The payload as a spatial inertia about the origin of ``link``'s joint, in its frame
        (the link frame's placement on its joint applied)."""
        frame = model.frames[model.getFrameId(link)]
        return frame.placement.act(pin.Inertia(self.mass, self.com, self.inertia))

    def torque(self, model: pin.Model, link: str, q, dq, ddq) -> np.ndarray:
        """τ_p [N·m] of the module docstring at each sample, shape (N, n): the last joint's
        body columns of the joint-torque regressor times π_p (gravity included)."""
        pi = self.spatial_inertia(model, link).toDynamicParameters()
        q, dq, ddq = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, dq, ddq))
        data = model.createData()
        last = slice(10 * (model.nv - 1), 10 * model.nv)
        return np.array([pin.computeJointTorqueRegressor(model, data, *x)[:, last] @ pi
                         for x in zip(q, dq, ddq, strict=True)])

    def on(self, robot, link: str):
        """``robot`` (a :class:`~tdbs.model.robot.Robot`) carrying the payload on its last
        joint's body."""
        model = robot.model.copy()
        model.inertias[model.njoints - 1] += self.spatial_inertia(model, link)
        return robot.with_model(model, name=f"{robot.name}+payload")

    def text(self) -> str:
        """For the report: mass, centre of mass and inertia."""
        return (f"{self.mass:g} kg at ({', '.join(f'{c:g}' for c in self.com)}) m, inertia "
                f"about it diag({', '.join(f'{v:g}' for v in np.diag(self.inertia))}) kg·m²")
