r"""The backlash margin of ``tdbs check`` (docs/beyond.md, "A backlash margin"; issue 31):
whether a dead zone of width b in the compliant gears limit-cycles in the arm's sampled loop
(:class:`tdbs.margins.ArmLoop`), by the dead zone's describing function, and the width b* at
which the cycle takes the run off track, from the exact sampled loop with the dead zones, the
gears' steady torque, the path's voltage against ±u_max and the switching term
(:class:`tdbs.gap_loop.GapLoop`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .gap_loop import GapLoop
from .margins import ArmLoop, _bisect, _stable

__all__ = ["BacklashCycle", "PointCycle", "backlash_cycle", "point_backlash", "path_backlash",
           "dead_zone_gain", "LOWEST_SCALE"]


def dead_zone_gain(alpha: float) -> float:
    r"""N(A)/k, the describing function of a dead zone of half-width a in a spring k, for a
    sinusoid of amplitude A = a/α (α in [0, 1]; the standard result, e.g. Slotine & Li,
    *Applied Nonlinear Control*, §5.3):

    .. math:: \frac{N(A)}{k} = 1 - \frac{2}{\pi}\Big(\arcsin\alpha + \alpha\sqrt{1-\alpha^2}\Big)

    The damper of the gear, c δ̇ only outside the dead zone, has the same factor (the
    fundamental of c δ̇ [|δ| > a] is c δ̇ times it): the backlashed gear is, to the
    fundamental, a gear of stiffness N/k · k and damping N/k · c."""
    alpha = min(max(float(alpha), 0.0), 1.0)
    return 1.0 - 2.0 / math.pi * (math.asin(alpha) + alpha * math.sqrt(1.0 - alpha * alpha))


@dataclass(frozen=True)
class BacklashCycle:
    """Whether a backlash in every gear limit-cycles, by the describing function
    (:func:`backlash_cycle`).

    Attributes:
        scale: s* = N(A)/k at the cycle (0: the loop is stable for every effective gear
            s·(k, c), s in (0, 1]: no cycle, whatever b).
        frequency: its frequency [Hz].
    """

    scale: float
    frequency: float = math.nan


#: the effective gear scale s below which a backlash cycle is not looked for
LOWEST_SCALE = 1e-6


def backlash_cycle(loop: ArmLoop) -> BacklashCycle | None:
    r"""Whether a dead zone in every compliant gear of ``loop`` limit-cycles, by its
    describing function (docs/beyond.md, "A backlash margin"). The dead zone is, to the
    fundamental, the gear scaled by s = N(A)/k (:func:`dead_zone_gain`), from 0 (A ≤ b/2) up
    to 1 (A ≫ b): a cycle is where the loop with the gear s·(k, c) has an eigenvalue on the
    unit circle, at the largest s* < 1 below which it is unstable, at that eigenvalue's
    frequency. None: the loop is unstable without backlash already (the stiffness margin's
    case). Its amplitude and the width that breaks the run are :func:`point_backlash`'s,
    from the exact sampled loop: one harmonic misses both (docs/beyond.md)."""
    scaled = lambda s: loop.with_(k=s * loop.k, c=s * loop.c)  # noqa: E731
    stable_at = lambda s: _stable(scaled(s))  # noqa: E731
    if not stable_at(1.0):
        return None
    s, step = 1.0, 10**0.5
    while s > LOWEST_SCALE:
        if not stable_at(s / step):
            s = _bisect(stable_at, s, s / step, rel=1e-4)
            values = np.linalg.eigvals(scaled(s).transition())
            z = values[int(np.argmax(np.abs(values)))]
            return BacklashCycle(scale=s, frequency=abs(float(np.angle(z)))
                                 / (2 * math.pi * loop.period))
        s /= step
    return BacklashCycle(scale=0.0)


#: periods the sampled loop of :class:`~tdbs.gap_loop.GapLoop` runs to judge a width, and
#: those it runs without backlash's bias to find the cycle per rad of backlash
JUDGED_PERIODS, CYCLE_PERIODS = 500, 200

#: the relative precision of the bisected width b*
WIDTH_PRECISION = 0.02


@dataclass(frozen=True)
class PointCycle:
    """At one point of the path: the exact cycle per rad of backlash and the largest width."""

    width: float                 # b* [rad] at this point
    volts_per_rad: np.ndarray    # the cycle's peak command per joint [V/rad] (no bias, no clip)
    tip_per_rad: float           # its largest tip deviation [m/rad]


def point_backlash(loop: ArmLoop, J, law, voltage, torque, u_max, tolerance) -> PointCycle:
    r"""The width b* [rad] of backlash in every gear at which the exact sampled loop of
    :class:`~tdbs.gap_loop.GapLoop` at one point (the dead zones, the gears' steady torque
    ``torque`` [N·m], the path's ``voltage`` [V] clipped at ±``u_max``, the switching term
    ``law`` = (μ, σ, ρ)) leaves the run's ``tolerance`` [m] at the tip within
    :data:`JUDGED_PERIODS` periods, started on its cycle (docs/beyond.md, "A backlash
    margin"). Without bias and clip the loop is positively homogeneous in b (the dead zone
    scales with the state): the cycle per rad is found once, from a kick, and each width
    starts on it scaled; b* is scanned up from the width whose unclipped cycle first needs
    u_max on a joint and bisected to :data:`WIDTH_PRECISION`."""
    n = len(loop.r)
    free = GapLoop(loop, J, None, 1.0, np.zeros(n), np.zeros(n), np.inf)
    state, commands, tips = free.run(free.kicked(), CYCLE_PERIODS)
    late = slice(CYCLE_PERIODS // 2, None)
    per_rad = np.abs(commands[late]).max(axis=0)
    tip = float(np.linalg.norm(tips[late], axis=1).max())
    if not np.any(per_rad > 0):
        return PointCycle(math.inf, per_rad, tip)

    def off_track(b):
        loop_b = GapLoop(loop, J, law, b, voltage, torque, u_max)
        s = state * b
        for i in range(JUDGED_PERIODS):
            s, _ = loop_b.step(s)
            if i >= JUDGED_PERIODS // 4 and np.linalg.norm(loop_b.tip(s)) > tolerance:
                return True
        return False

    # the scan starts where the unclipped cycle first needs u_max on a joint (or, without a
    # voltage limit, where its own tip deviation reaches the tolerance)
    headroom = np.asarray(u_max, float) - np.abs(np.asarray(voltage, float))
    start = float(np.min(headroom[per_rad > 0] / per_rad[per_rad > 0]))
    if not math.isfinite(start):
        start = tolerance / tip if tip > 0 else math.inf
    if not math.isfinite(start):
        return PointCycle(math.inf, per_rad, tip)
    good = bad = max(start, 1e-9)
    while not off_track(bad):
        good, bad = bad, bad * 1.25
        if bad > 1e3 * start:
            return PointCycle(math.inf, per_rad, tip)
    if bad == good:                     # off track at the first width already
        while off_track(good) and good > 1e-9:
            bad, good = good, good / 1.25
    return PointCycle(_bisect(lambda b: not off_track(b), good, bad, rel=WIDTH_PRECISION),
                      per_rad, tip)


def path_backlash(loops, u_max, law, voltages, torques, tolerance):
    """(b* [rad], time [s], the describing-function cycle, the point's
    :class:`PointCycle`) at the point of the smallest b* (:func:`point_backlash`) among
    ``loops``, the (:class:`~tdbs.margins.ArmLoop`, J(q), time) of
    :func:`tdbs.margins.path_margins`, with the path's voltages and the gears' steady torques
    there; None when a point's gears are unstable without backlash (the stiffness margin
    fails there). No cycle at any point (the loop stable at every effective stiffness of the
    describing function): b* = inf."""
    found = []
    for (loop, J, at), voltage, torque in zip(loops, voltages, torques, strict=True):
        cycle = backlash_cycle(loop)
        if cycle is None:
            return None
        if cycle.scale == 0.0:
            found.append((math.inf, at, cycle, None))
            continue
        point = point_backlash(loop, J, law, voltage, torque, u_max, tolerance)
        found.append((point.width, at, cycle, point))
    return min(found, key=lambda f: f[0])
