r"""The backlash margin of ``tdbs check``: the limit cycle a dead zone of width b in the
compliant gears makes in the arm's sampled loop (:class:`tdbs.margins.ArmLoop`), by the
describing function of the dead zone (docs/beyond.md, "A backlash margin"; issue 31).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .gap_loop import GapLoop
from .margins import ArmLoop, _bisect, _stable, expm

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


def _dead_zone_ratio(gain: float) -> float:
    """The α = a/A at which :func:`dead_zone_gain` is ``gain`` (in (0, 1)), by bisection."""
    lo, hi = 0.0, 1.0
    for _ in range(60):
        middle = 0.5 * (lo + hi)
        lo, hi = (middle, hi) if dead_zone_gain(middle) > gain else (lo, middle)
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class BacklashCycle:
    """The limit cycle a backlash b in every gear gives (:func:`backlash_cycle`).

    Attributes:
        scale: s* = N(A)/k at the cycle (0: the loop is stable for every effective gear
            s·(k, c), s in (0, 1]: no cycle, whatever b).
        frequency: its frequency [Hz].
        volts_per_rad: the amplitude of each joint's command [V] per rad of backlash.
        link_per_rad: the complex amplitude of the links' q [rad] per rad of backlash (at the
            samples; the tip's is J times it).
    """

    scale: float
    frequency: float = math.nan
    volts_per_rad: np.ndarray | None = None
    link_per_rad: np.ndarray | None = None

    def largest_backlash(self, u_max: np.ndarray) -> float:
        """The width b [rad] at which the cycle's command reaches ±u_max [V] on some joint
        (inf: no cycle)."""
        if self.scale == 0.0:
            return math.inf
        return float(np.min(np.asarray(u_max) / self.volts_per_rad))


#: the effective gear scale s below which a backlash cycle is not looked for
LOWEST_SCALE = 1e-6


def backlash_cycle(loop: ArmLoop, samples: int = 40) -> BacklashCycle | None:
    r"""The describing-function limit cycle of a dead zone of width b in every compliant gear
    of ``loop`` (docs/beyond.md, "A backlash margin"). The dead zone is, to the fundamental,
    the gear scaled by s = N(A)/k (:func:`dead_zone_gain`), from 0 (A ≤ b/2) up to 1 (A ≫ b):
    the cycle is where the loop with the gear s·(k, c) has an eigenvalue on the unit circle,
    at the largest s* < 1 below which it is unstable (a stable cycle: a larger amplitude
    stiffens the gear back into the stable side). Its amplitude is A = b / (2 α*), α* the
    dead zone ratio of s*, A taken as the peak over the period of the continuous deflection
    θ − q of the joint that deflects most (the eigenvector's free response between samples,
    the command held); the commands and the links scale with it. None: the loop is unstable
    without backlash already (the stiffness margin's case). Assumptions: the same s on every
    gear (exact for one backlashed joint, or equal deflections), no bias (a gear whose torque
    crosses zero; a gear loaded steadily past b/2 sees less), one harmonic."""
    scaled = lambda s: loop.with_(k=s * loop.k, c=s * loop.c)  # noqa: E731
    stable_at = lambda s: _stable(scaled(s))  # noqa: E731
    if not stable_at(1.0):
        return None
    s, step, found = 1.0, 10**0.5, False
    while s > LOWEST_SCALE:
        if not stable_at(s / step):
            s, found = _bisect(stable_at, s, s / step, rel=1e-4), True
            break
        s /= step
    if not found:
        return BacklashCycle(scale=0.0)
    at = scaled(s)
    T = at.transition()
    values, vectors = np.linalg.eig(T)
    top = int(np.argmax(np.abs(values)))
    z, v = values[top], vectors[:, top]
    A, B, C_q, _, _ = at.plant()
    N, n = len(A), len(at.r)
    comp = np.flatnonzero(np.isfinite(at.k))
    TH = 2 * n + np.arange(len(comp))
    u = T[N + n + np.arange(n)] @ v                  # the command of the period
    deflection = np.zeros(len(comp))
    M = np.zeros((N + n, N + n))
    M[:N, :N], M[:N, N:] = A, B
    for tau in np.linspace(0.0, at.period, samples + 1):
        E = expm(M * tau)
        x = E[:N, :N] @ v[:N] + E[:N, N:] @ u
        deflection = np.maximum(deflection, np.abs(x[TH] - x[comp]))
    per_rad = 1.0 / (2.0 * _dead_zone_ratio(s) * deflection.max())
    return BacklashCycle(scale=s, frequency=abs(float(np.angle(z))) / (2 * math.pi * at.period),
                         volts_per_rad=np.abs(u) * per_rad, link_per_rad=(C_q @ v[:N]) * per_rad)


#: periods the sampled loop of :class:`~tdbs.gap_loop.GapLoop` runs to judge a width, and
#: those it runs without backlash's bias to find the cycle per rad of backlash
JUDGED_PERIODS, CYCLE_PERIODS = 800, 400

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

    headroom = np.asarray(u_max, float) - np.abs(np.asarray(voltage, float))
    good = float(np.min(np.where(per_rad > 0, headroom / np.where(per_rad > 0, per_rad, 1),
                                 math.inf)))
    good = max(good, 1e-9)
    bad = good
    while not off_track(bad):
        good, bad = bad, bad * 1.25
        if bad > 1e3 * good:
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
