r"""The robot model: rigid-body dynamics from Pinocchio plus the drives, in the paper's terms.

Eq. (3) of the paper, :math:`D(q)\ddot q + h(q,\dot q,t) = K u`, with

- ``D(q)``: joint-space inertia including the reflected rotor inertia ``Jm/r²`` (Eq. 38–40),
  Pinocchio's CRBA with ``model.armature``;
- ``h``: Eq. (2), :math:`V_m(q,\dot q)\dot q + G(q) + B\dot q + F_d\dot q + F_s(\dot q) + T_d(t)`,
  the first two from Pinocchio's RNEA at zero acceleration, the rest from :class:`Drives`;
- ``X(q)``: the selected world coordinates of the task frame's origin (Eq. 49 for the elbow),
  ``J(q) = ∂X/∂q`` (Eq. 48) and the drift :math:`\dot J(q,\dot q)\dot q` (Eq. 13), from the
  frame Jacobian and classical acceleration in Pinocchio's ``LOCAL_WORLD_ALIGNED`` frame.

A :class:`Robot` owns its Pinocchio model: it is copied in, never shared, so estimating or
loading a payload never changes an object a caller holds.

Hot-loop entry points (docs/performance.md): :meth:`Robot.jacobian_and_drift` gives Ĵ and
dĴ/dt·q̇ from one forward-kinematics pass, and :meth:`Robot.measure` gives X and Ẋ likewise;
they compute the same quantities as :meth:`~Robot.jacobian`, :meth:`~Robot.jacobian_drift`,
:meth:`~Robot.task_position` and :meth:`~Robot.task_velocity`, with fewer Pinocchio calls.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import FrameNotFound, RobotModelError
from .drives import Drives

__all__ = ["Robot", "TaskSpace", "AXES"]

AXES = {"x": 0, "y": 1, "z": 2}
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_fk, _joint_jacobians = pin.forwardKinematics, pin.computeJointJacobians
_frame_jacobian, _classical_acceleration = pin.getFrameJacobian, pin.getFrameClassicalAcceleration
_frame_placement, _frame_velocity = pin.updateFramePlacement, pin.getFrameVelocity


TASK_KINDS = ("position", "pose")


@dataclass(frozen=True)
class TaskSpace:
    """Where the task is measured: a frame of the model, and what of it.

    Attributes:
        frame: name of a Pinocchio frame (a URDF link or joint).
        axes: for a ``position`` task, the world axes of the frame origin that make ``X``
            (``("x", "y")`` for the planar elbow).
        kind: ``position`` (X [m], m = len(axes)) or ``pose`` (position and orientation:
            X = (p [m], quaternion x, y, z, w), m = 6).

    Pose tasks use twists in the world-aligned frame at the task frame's origin (Pinocchio's
    ``LOCAL_WORLD_ALIGNED``): Ẋ = (v [m/s], ω [rad/s]), and the error
    e = (p − p_d, log₃(R R_dᵀ)) [m, rad], whose rate is (v − v_d, ω − ω_d) to first order.
    """

    frame: str
    axes: tuple[str, ...] = ("x", "y", "z")
    kind: str = "position"

    def __post_init__(self):
        if self.kind not in TASK_KINDS:
            raise RobotModelError(f"task kind must be one of {TASK_KINDS}, got {self.kind!r}",
                                  key="task.kind")

    @property
    def rows(self) -> np.ndarray:
        if self.kind == "pose":
            return np.arange(6)
        return np.array([AXES[a] for a in self.axes], dtype=int)

    @property
    def m(self) -> int:
        """Task-space dimension (of Ẋ and of the error)."""
        return 6 if self.kind == "pose" else len(self.axes)

    @property
    def size(self) -> int:
        """Length of X itself: m for position tasks, 7 (p, quaternion) for pose tasks."""
        return 7 if self.kind == "pose" else len(self.axes)

    def error(self, x, x_des, out=None) -> np.ndarray:
        """e = X − X_d for position tasks; (p − p_d, log₃(R R_dᵀ)) for pose tasks.

        The rotation part is computed on quaternions: R R_dᵀ is the rotation of q ⊗ q̄_d, and
        Pinocchio's quaternion ``log3`` returns the angle in [0, π] whatever the signs of q and
        q_d, as the matrix ``log3`` does. ``out``: an array of shape (m,) to write e into.
        """
        if self.kind == "position":
            return np.subtract(x, x_des, out=out)
        if out is None:
            out = np.empty(6)
        np.subtract(x[:3], x_des[:3], out=out[:3])
        out[3:] = pin.log3(_quaternion_times_conjugate(x[3:7], x_des[3:7]))
        return out


def _quaternion_times_conjugate(a, b) -> np.ndarray:
    """The quaternion a ⊗ b̄ as (x, y, z, w), for a and b given as (x, y, z, w)."""
    ax, ay, az, aw = a.tolist() if hasattr(a, "tolist") else a
    bx, by, bz, bw = b.tolist() if hasattr(b, "tolist") else b
    # Hamilton product of (ax, ay, az, aw) with (−bx, −by, −bz, bw)
    return np.array((bw * ax - aw * bx - (ay * bz - az * by),
                     bw * ay - aw * by - (az * bx - ax * bz),
                     bw * az - aw * bz - (ax * by - ay * bx),
                     aw * bw + ax * bx + ay * by + az * bz))


def _selection(rows: np.ndarray):
    """A basic slice equal to the index array ``rows`` when there is one (a view, no copy)."""
    if rows.size == 1:
        return slice(int(rows[0]), int(rows[0]) + 1)
    steps = np.diff(rows)
    if np.all(steps == steps[0]) and steps[0] != 0:
        stop = int(rows[-1] + steps[0])
        return slice(int(rows[0]), None if stop < 0 else stop, int(steps[0]))
    return rows


#: whether Pinocchio's crba and aba return views of their Data (see Robot.__init__)
_RETURNS_VIEWS: tuple[bool, bool] | None = None


class Robot:
    """An n-DOF serial arm with DC-motor drives and a task space.

    Args:
        model: a Pinocchio model whose velocity coordinates are all driven (it is copied).
        drives: one drive per velocity coordinate, in model order.
        task: the task frame and axes.
        name: a label for reports.
        urdf: path of the URDF (or MJCF, ``.xml``) the model came from (for the viewer), if
            any.
        package_dirs: folders that ``package://`` URIs of that URDF resolve in.
        origin: how to load this robot again, recorded in each run's summary (so that
            ``tdbs replay`` finds it): ``{"robot_path": folder}`` for
            :func:`~tdbs.model.load_robot`, ``{"arm": {...}}`` (the keyword arguments) for
            :func:`~tdbs.model.load_arm`; None for a robot built from a model in Python.
        locked_joints: the URDF's joints the model holds fixed, name → value [rad or m]
            (robot.yaml ``locked_joints``; what another engine must hold fixed too).
    """

    def __init__(self, model: pin.Model, drives: Drives, task: TaskSpace, *, name="robot",
                 urdf=None, package_dirs=(), origin: dict | None = None, locked_joints=None):
        if len(drives) != model.nv:
            raise RobotModelError(f"{len(drives)} drives for a model with {model.nv} joints")
        names = tuple(model.names[j] for j in range(1, model.njoints))
        if len(names) == len(drives) and tuple(drives.joint_names) != names:
            raise RobotModelError("the drives are not in the model's joint order",
                                  hint="model joints: " + ", ".join(names))
        if task.kind == "pose" and model.nv < 6:
            raise RobotModelError(f"a 6-D pose task needs at least 6 joints, this arm has "
                                  f"{model.nv}", key="task.kind",
                                  hint="use kind: position with the axes you need")
        self.model = model.copy()
        self.model.armature[:] = drives.armature
        self.data = self.model.createData()
        self.drives = drives
        self.task = task
        self.name = name
        self.urdf = urdf
        self.package_dirs = tuple(package_dirs)
        self.origin = origin
        self.locked_joints = dict(locked_joints or {})
        if not self.model.existFrame(task.frame):
            frames = sorted({f.name for f in self.model.frames} - {"universe"})
            raise FrameNotFound(f"task frame '{task.frame}' is not in the model",
                                key="task.frame", hint="frames that exist: " + ", ".join(frames))
        self.frame_id = _frame_id(self.model, task.frame)
        self.rows = task.rows
        self._zero = np.zeros(self.model.nv)
        self._select = _selection(self.rows)
        self._pose = task.kind == "pose"
        self._xyz = not self._pose and list(self.rows) == [0, 1, 2]   # all of the linear part
        # Pinocchio's bindings return fresh arrays (crba, aba, rnea, frame Jacobians); copy
        # only where a version returns a view of its Data instead (a property of the
        # bindings, not of the model: probed on the first robot of the process)
        global _RETURNS_VIEWS
        if _RETURNS_VIEWS is None:
            q = pin.neutral(self.model)
            _RETURNS_VIEWS = (
                np.shares_memory(pin.crba(self.model, self.data, q),
                                 pin.crba(self.model, self.data, q)),
                np.shares_memory(pin.aba(self.model, self.data, q, self._zero, self._zero),
                                 pin.aba(self.model, self.data, q, self._zero, self._zero)))
        self._copy_crba, self._copy_aba = _RETURNS_VIEWS

    # --- sizes and names -------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of driven joints (velocity coordinates)."""
        return self.model.nv

    @property
    def m(self) -> int:
        """Task-space dimension."""
        return self.task.m

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.drives.joint_names

    @property
    def is_mjcf(self) -> bool:
        """Whether the model came from an MJCF file (``.xml``/``.mjcf``) rather than a URDF."""
        return self.urdf is not None and Path(self.urdf).suffix.lower() in (".xml", ".mjcf")

    @property
    def joint_units(self) -> tuple[str, ...]:
        """The unit of each joint's position: ``rad`` (revolute) or ``m`` (prismatic)."""
        return tuple("m" if self.model.joints[j].shortname().startswith("JointModelP")
                     else "rad" for j in range(1, self.model.njoints))

    @property
    def gravity(self) -> np.ndarray:
        """Gravity acceleration in the world frame [m/s²]."""
        return self.model.gravity.linear.copy()

    @property
    def K(self) -> np.ndarray:
        """Diagonal of K, Eq. (47) [N·m/V]."""
        return self.drives.K

    @property
    def u_max(self) -> np.ndarray:
        """Voltage limits, Constraint 2.1 [V]."""
        return self.drives.u_max

    @property
    def lower_limits(self) -> np.ndarray:
        return self.model.lowerPositionLimit.copy()

    @property
    def upper_limits(self) -> np.ndarray:
        return self.model.upperPositionLimit.copy()

    @property
    def rest_posture(self) -> np.ndarray:
        """The middle of the joint limits, each clipped to ±π [rad]: where a run starts its
        search for q₀ and where the law's null-space posture task pulls, unless told."""
        return 0.5 * (np.clip(self.lower_limits, -np.pi, np.pi) +
                      np.clip(self.upper_limits, -np.pi, np.pi))

    # --- dynamics, Eq. (1)–(3) -------------------------------------------------------------
    def inertia(self, q) -> np.ndarray:
        """D(q) [kg·m²], shape (n, n), reflected rotor inertia included (Eq. 38–40)."""
        D = pin.crba(self.model, self.data, q)
        return D.copy() if self._copy_crba else D

    def coriolis_gravity(self, q, dq) -> np.ndarray:
        """V_m(q, q̇) q̇ + G(q) [N·m], shape (n,)."""
        return pin.rnea(self.model, self.data, q, dq, self._zero).copy()

    def gravity_torque(self, q) -> np.ndarray:
        """G(q) [N·m], Eq. (42) for the elbow."""
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def h(self, q, dq, t: float = 0.0) -> np.ndarray:
        """h(q, q̇, t) of Eq. (2) [N·m]."""
        return self.coriolis_gravity(q, dq) + self.drives.passive_torque(dq, t)

    def forward_dynamics(self, q, dq, u, t: float = 0.0) -> np.ndarray:
        """q̈ = D(q)⁻¹ (K u − h(q, q̇, t)) [rad/s²] for the voltages ``u`` [V] (Eq. 3), by ABA."""
        tau = self.drives.K * u - self.drives.passive_torque(dq, t)
        ddq = pin.aba(self.model, self.data, q, dq, tau)
        return ddq.copy() if self._copy_aba else ddq

    def energy(self, q, dq) -> float:
        """Kinetic (armature included) plus gravitational potential energy [J]."""
        kinetic = 0.5 * dq @ pin.crba(self.model, self.data, q) @ dq
        return float(kinetic + pin.computePotentialEnergy(self.model, self.data, q))

    # --- kinematics, Eq. (12), (13), (48), (49) -------------------------------------------
    def task_position(self, q) -> np.ndarray:
        """X(q): the task frame's origin in the world [m], selected axes, shape (m,); for a
        pose task (p [m], quaternion x, y, z, w), shape (7,)."""
        pin.forwardKinematics(self.model, self.data, q)
        placement = pin.updateFramePlacement(self.model, self.data, self.frame_id)
        if self.task.kind == "pose":
            quat = pin.Quaternion(placement.rotation).coeffs()
            return np.concatenate([placement.translation, quat])
        return placement.translation[self.rows].copy()

    def task_error(self, x, x_des, out=None) -> np.ndarray:
        """The task error e [m] (and [rad] for pose tasks), shape (m,); written into ``out``
        if given."""
        return self.task.error(x, x_des, out)

    def task_pose(self, q) -> pin.SE3:
        """Full placement of the task frame in the world."""
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self.frame_id).copy()

    def jacobian(self, q) -> np.ndarray:
        """J(q) = ∂X/∂q [m/rad] (rows ω: [rad/rad] for pose tasks), shape (m, n)."""
        J = pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, _LWA)
        return J.reshape(6, self.model.nv)[self.rows].copy()  # 1 joint: Pinocchio gives (6,)

    def jacobian_drift(self, q, dq) -> np.ndarray:
        """J̇(q, q̇) q̇ [m/s²] (and [rad/s²]), shape (m,): the task acceleration at q̈ = 0
        (Eq. 13); for pose tasks the classical acceleration (linear, angular)."""
        pin.forwardKinematics(self.model, self.data, q, dq, self._zero)
        a = pin.getFrameClassicalAcceleration(self.model, self.data, self.frame_id, _LWA)
        return a.vector[self.rows].copy()

    def task_velocity(self, q, dq) -> np.ndarray:
        """Ẋ = J(q) q̇ [m/s] (and ω [rad/s] for pose tasks), Eq. (12)."""
        return self.jacobian(q) @ dq

    def jacobian_and_drift(self, q, dq, out=None) -> tuple[np.ndarray, np.ndarray]:
        """(J(q), J̇(q, q̇) q̇) of :meth:`jacobian` and :meth:`jacobian_drift` from one
        forward-kinematics pass: what a controller step needs, in four Pinocchio calls.

        J has shape (m, n) (a view of a fresh array), the drift shape (m,); it is written into
        ``out`` if given.
        """
        model, data, fid = self.model, self.data, self.frame_id
        _fk(model, data, q, dq, self._zero)
        _joint_jacobians(model, data)
        J = _frame_jacobian(model, data, fid, _LWA)
        a = _classical_acceleration(model, data, fid, _LWA)
        if self._pose:
            drift = a.vector
        elif self._xyz:
            drift, J = a.linear, J[:3]
        else:
            drift, J = a.vector[self._select], J[self._select]
        if out is None:
            return J, drift.copy()
        out[...] = drift
        return J, out

    def measure(self, q, dq, out=None) -> tuple[np.ndarray, np.ndarray]:
        """(X, Ẋ) of :meth:`task_position` and :meth:`task_velocity` from one
        forward-kinematics pass: the simulator's sensors (the paper's vision sensor).

        ``out``: a pair of arrays (shapes (size,), (m,)) to write X and Ẋ into, or None for
        fresh ones.
        """
        model, data, fid = self.model, self.data, self.frame_id
        _fk(model, data, q, dq)
        placement = _frame_placement(model, data, fid)
        twist = _frame_velocity(model, data, fid, _LWA)
        x, dx = (np.empty(self.task.size), np.empty(self.m)) if out is None else out
        if self._pose:
            x[:3] = placement.translation
            x[3:] = pin.Quaternion(placement.rotation).coeffs()
            dx[...] = twist.vector
        elif self._xyz:
            x[...] = placement.translation
            dx[...] = twist.linear
        else:
            x[...] = placement.translation[self._select]
            dx[...] = twist.linear[self._select]
        return x, dx

    # --- derived robots --------------------------------------------------------------------
    def with_model(self, model: pin.Model, drives: Drives | None = None, name=None,
                   task: TaskSpace | None = None) -> Robot:
        """A new Robot on another Pinocchio model (copied), same geometry source; the same
        drives and task unless given."""
        return Robot(model, drives or self.drives, task or self.task, name=name or self.name,
                     urdf=self.urdf, package_dirs=self.package_dirs, origin=self.origin,
                     locked_joints=self.locked_joints)

    def with_task(self, task: TaskSpace) -> Robot:
        """A new Robot on the same model and drives with another task (frame, kind, axes)."""
        return self.with_model(self.model, task=task)

    def with_payload(self, mass: float, offset=(0.0, 0.0, 0.0), drives: Drives | None = None
                     ) -> Robot:
        """A new Robot carrying a point mass [kg] at ``offset`` [m] in the task frame (on
        ``drives`` in place of its own, if given: one new Robot for both)."""
        if mass < 0:
            raise RobotModelError(f"payload mass must be >= 0 kg, got {mass}", key="payload.mass")
        model = self.model.copy()
        frame = model.frames[self.frame_id]
        at_joint = frame.placement * pin.SE3(np.eye(3), np.asarray(offset, dtype=float))
        point = pin.Inertia(mass, np.zeros(3), np.zeros((3, 3)))
        model.inertias[frame.parentJoint] += at_joint.act(point)
        return self.with_model(model, drives, name=f"{self.name}+payload")

    def __repr__(self) -> str:
        return (f"Robot({self.name!r}, n={self.n}, task={self.task.frame}:"
                f"{''.join(self.task.axes)})")


#: which frame a name means when a URDF gives a link and a joint the same name (ROS URDFs
#: often do): the link, as in URDF tools
_FRAME_PREFERENCE = (pin.FrameType.BODY, pin.FrameType.OP_FRAME, pin.FrameType.FIXED_JOINT,
                     pin.FrameType.JOINT, pin.FrameType.SENSOR)


def _frame_id(model: pin.Model, name: str) -> int:
    """The id of the frame called ``name``, the link's when several frames share the name."""
    ids = [i for i, f in enumerate(model.frames) if f.name == name]
    return min(ids, key=lambda i: _FRAME_PREFERENCE.index(model.frames[i].type)
               if model.frames[i].type in _FRAME_PREFERENCE else len(_FRAME_PREFERENCE))

