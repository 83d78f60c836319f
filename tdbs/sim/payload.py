"""A payload the true plant picks up during a run (``payload.pickup_time`` of a run config).

The payload is a point mass m [kg] at ``offset`` [m] in the task frame, attached to the
task frame's link from the **first control period that starts at** ``time`` **or after** (to
within half an integration step, the rounding of k λ): the true plant's dynamics change at
that instant and the estimated model never knows. Before it the arm carries nothing. Which
dynamics a period runs is a function of its start time only, so a run continued from a
checkpoint (``tdbs continue``) before or after the pick-up is the uninterrupted run, bit for
bit.

Both engines carry it: tdbs's RK4 plant (:class:`~tdbs.sim.plant.Plant`) sets the inertia of
the task frame's body to the one with the payload (``Robot.with_payload``'s) or back; the
MuJoCo plant (:class:`~tdbs.sim.mujoco_plant.MujocoPlant`) has a body of its own at the task
frame, massless until the pick-up, m from then on. The compiled RK4 takes the body's
inertia at the pick-up as the Python one does (``set_body_inertia``), and the compiled loop
runs a call up to the pick-up period and the next from it
(:mod:`tdbs.kernel.loop`: ``FEATURES["plant changes"]``, ``["loop plant changes"]``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Payload", "add_payload_body", "payload_chain"]

#: the MuJoCo plant's payload body
BODY = "tdbs_payload"


@dataclass(frozen=True)
class Payload:
    """A point mass picked up by the true plant.

    Attributes:
        mass: [kg], ≥ 0.
        offset: its position in the task frame [m], 3 values.
        time: when it is picked up [s]; 0: carried from the start.
    """

    mass: float
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    time: float = 0.0

    def held(self, t: float, dt: float) -> bool:
        """Whether the plant carries the payload over the step that starts at ``t`` [s] (the
        integration step ``dt`` [s]: the start times k λ are rounded sums)."""
        return t + 0.5 * dt >= self.time

    def pick_up_in(self, plant, hold) -> None:
        """Give ``plant`` (whose ``t``, ``dt`` and ``payload_held`` are read) the dynamics of
        its next step: ``hold(True)`` / ``hold(False)`` when that changes."""
        held = self.held(plant.t, plant.dt)
        if held is not plant.payload_held:
            hold(held)
            plant.payload_held = held


def add_payload_body(spec, robot, payload: Payload) -> None:
    """A massless body for ``payload`` in a MuJoCo ``spec`` (``mujoco.MjSpec``) of ``robot``:
    the task frame, on its joint's body, its centre of mass at the payload's offset; the
    compiler keeps it apart (``fusestatic`` off), so that its mass can change during the
    run."""
    frame = robot.model.frames[robot.frame_id]
    body = spec.joint(robot.model.names[frame.parentJoint]).parent
    # ipos given: MuJoCo's default centre of mass of a body without one is not the offset
    body.add_body(name=BODY, pos=frame.placement.translation,
                  quat=_quaternion_wxyz(frame.placement.rotation),
                  ipos=[float(v) for v in payload.offset], mass=0.0, inertia=[0.0] * 3,
                  explicitinertial=True)
    spec.compiler.fusestatic = False


def payload_chain(model) -> np.ndarray:
    """The ids of the payload's body and of its ancestors in a compiled MuJoCo ``model``,
    whose subtree masses change with its mass."""
    chain = [model.body(BODY).id]
    while chain[-1]:
        chain.append(int(model.body_parentid[chain[-1]]))
    return np.array(chain)


def _quaternion_wxyz(rotation) -> list[float]:
    import pinocchio as pin

    x, y, z, w = pin.Quaternion(np.asarray(rotation, dtype=float)).coeffs()
    return [float(w), float(x), float(y), float(z)]
