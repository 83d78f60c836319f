r"""The arm's sampled loop at one point of the path with what the linear loop of
:mod:`tdbs.margins` leaves out and backlash brings in (docs/beyond.md, "A backlash margin";
issue 31): the dead zone of each gear, the steady torque it carries along the path, the
path's own voltage against ±u_max, and the law's switching term outside its boundary layer.

The state is :meth:`tdbs.margins.ArmLoop.sampled`'s, as deviations from the path's point
(the links q − q_d, the rotors θ − θ_d, the law's memory). Per period, the law as it runs
(tdbs/control/tdc_python.py, Eqs. 8, 9 and 33–34):

- ν = c μ e + (c − μ) ė with c = −ρ / max(‖Z‖, σ), Z = μ e + ė, e = J (q − q_d), ė = J q̇
  (the task errors, J the true Jacobian at the point; inside the boundary layer this is the
  linear loop's w), the joints' command K̂ uₖ = D̂ 𝒥(Ĵ) ν + ĥ;
- uₖ clipped to ±u_max about the path's voltage ū (the law clips its own command and
  remembers the clipped one, Constraint 2.1): ū + uₖ ∈ [−u_max, u_max];

and the plant over the period, the command held, advanced exactly in each region of the gears
(every gear in its gap, or in contact on either side: a linear system in each) over
``substeps`` steps, the region taken at the start of each (first order in the time a gear
crosses its gap's edge). Each gear carries the path's steady torque τ̄ (gravity, the path's
acceleration, friction, the disturbance: what the motor gives it, K ū − B q̇_d − J_r q̈_d):
at rest it is deflected by δ̄ = τ̄/k + sign(τ̄) b/2, pressed on one side of its gap, and the
deviation's spring torque is k dz(δ̄ + δ) + c δ̇ [dz ≠ 0] − τ̄. Coriolis terms and the change
of the point along the path are left out (the point is frozen).
"""

from __future__ import annotations

import math

import numpy as np

from .margins import ArmLoop, expm

__all__ = ["GapLoop", "contact_substeps", "CONTACT_STEP"]


#: the largest angle ω Δt a gear's contact oscillation turns in one plant step: the region
#: is taken at each step's start, so the crossing of a gap's edge is late by up to Δt
CONTACT_STEP = 0.2


def contact_substeps(loop: ArmLoop) -> int:
    """Plant steps per period such that the fastest contact oscillation, a rotor J_r on its
    gear k (ω = √(k/J_r), the link held), turns at most :data:`CONTACT_STEP` per step (at
    least 16)."""
    compliant = np.isfinite(loop.k)
    omega = float(np.max(np.sqrt(loop.k[compliant] / loop.Jr[compliant])))
    return max(16, math.ceil(omega * loop.period / CONTACT_STEP))


class GapLoop:
    """The sampled loop of the module's docstring at one point (SI units).

    Args:
        loop: the point's :class:`~tdbs.margins.ArmLoop` (its compliant gears' k and c).
        J: the true task Jacobian at the point (m × n).
        law: (μ [1/s], σ [m/s], ρ [m/s²]) of the switching term, or None: the linear loop's
            w (the loop's own gains) whatever ‖Z‖.
        backlash: b [rad] of every gear (or one per joint).
        voltage: the path's voltage ū at the point [V] (one per joint).
        torque: the steady torque τ̄ each gear carries there [N·m].
        u_max: the voltage limit [V] (inf: none).
        substeps: plant steps per period (None: :func:`contact_substeps`).
    """

    def __init__(self, loop: ArmLoop, J, law, backlash, voltage, torque, u_max,
                 substeps: int | None = None):
        A, B, C_q, C_v, _ = loop.plant()
        T, U, applied = loop.sampled()
        n, N = len(loop.r), len(A)
        self.n, self.N, self.S = n, N, len(T)
        comp = np.flatnonzero(np.isfinite(loop.k))
        nc = len(comp)
        TH, DTH = 2 * n + np.arange(nc), 2 * n + nc + np.arange(nc)
        compliant = np.isfinite(loop.k)
        free = loop.with_(k=np.where(compliant, 0.0, np.inf), c=np.where(compliant, 0.0, loop.c))
        unit = loop.with_(k=np.where(compliant, 1.0, np.inf), c=np.where(compliant, 0.0, loop.c))
        A0 = free.plant()[0]
        G = (unit.plant()[0] - A0)[:, TH]           # how a gear's torque enters ẋ (link +, rotor −)
        k, c = loop.k[comp], loop.c[comp]
        half = 0.5 * np.broadcast_to(np.asarray(backlash, float), (n,))[comp]
        tau = np.asarray(torque, float)[comp]
        rest = tau / k + np.sign(tau) * half         # δ̄: the deflection that carries τ̄
        self._theta, self._q = TH, comp
        self._low, self._high = -half - rest, half - rest   # the gap, in the deviation θ − q
        self._deflection = np.zeros((nc, N))                 # x ↦ θ − q of each gear
        self._deflection[np.arange(nc), TH] = 1.0
        self._deflection[np.arange(nc), comp] = -1.0
        if substeps is None:
            substeps = contact_substeps(loop)
        dt = loop.period / substeps
        # each region's exact step, made when the loop first enters it (3^gears of them)
        self._maps, self._parts = {}, (A0, B, G, k, c, tau, rest, half, TH, DTH, comp, dt)
        self._T, self._applied, self._substeps = T, applied, substeps
        torque_per_volt = loop.eta * loop.Km / (loop.r * loop.R)
        width = 2 * np.broadcast_to(np.asarray(backlash, float), (n,))
        self._kick = 5 * width * loop.Jr / (torque_per_volt * loop.period**2)
        self._now = loop.delay == 0
        self._u = N + n + np.arange(n)
        self._voltage = np.asarray(voltage, float)
        self._u_max = np.broadcast_to(np.asarray(u_max, float), (n,))
        self._task = np.zeros((J.shape[0], self.S))
        self._task[:, :n] = J
        self._task_rate = np.zeros((J.shape[0], self.S))
        self._task_rate[:, n:2 * n] = J
        self._U = U.copy()
        self._law = law
        if law is not None:
            # the linear feedback U holds, G 𝒥(Ĵ) J (−g_v q̇ − g_p q), out; ν of Eq. (33) in
            gain = np.linalg.solve(np.diag(loop.K_hat), loop.D_hat)
            linear = -loop.velocity_gain * C_v - loop.position_gain * C_q
            strategy = np.linalg.pinv(J)             # 𝒥(Ĵ): 𝒥(Ĵ) J J⁺ of the loop's map
            if loop.task_map is not None:
                linear = loop.task_map @ linear
                strategy = loop.task_map @ strategy
            self._U[:, :N] -= gain @ linear
            self._nu = gain @ strategy

    def _step_map(self, region):
        """(Φ, Γ, g) of one plant step in ``region`` (per gear −1, 0, 1: in contact below
        the gap, in it, above it): x ← Φ x + Γ v + g, exact for the step."""
        A0, B, G, k, c, tau, rest, half, TH, DTH, comp, dt = self._parts
        N, n = self.N, self.n
        Ar, g = A0.copy(), np.zeros(N)
        for a, side in enumerate(region):
            if side == 0:                        # in the gap: only −τ̄ acts
                g -= G[:, a] * tau[a]
                continue
            row = np.zeros(N)
            row[TH[a]], row[comp[a]] = k[a], -k[a]
            row[DTH[a]], row[n + comp[a]] = c[a], -c[a]
            Ar += np.outer(G[:, a], row)
            g += G[:, a] * (k[a] * (rest[a] - side * half[a]) - tau[a])
        M = np.zeros((N + n + 1, N + n + 1))
        M[:N, :N], M[:N, N:N + n], M[:N, -1] = Ar, B, g
        E = expm(M * dt)
        return E[:N, :N], E[:N, N:N + n], E[:N, -1]

    def _region(self, x) -> bytes:
        """The gears' region at x as a key: which are above their gap, which below (the
        step's hot path: one product and two comparisons)."""
        d = self._deflection @ x
        return (d > self._high).tobytes() + (d < self._low).tobytes()

    def _sides(self, key: bytes) -> tuple[int, ...]:
        """The region of a :meth:`_region` key, per gear −1, 0, 1 (below, in, above)."""
        gears = len(self._high)
        above = np.frombuffer(key[:gears], dtype=bool).astype(int)
        below = np.frombuffer(key[gears:], dtype=bool).astype(int)
        return tuple((above - below).tolist())

    def command(self, s):
        """The law's clipped command uₖ [V] (a deviation from ū) in the sampled state s."""
        u = self._U @ s
        if self._law is not None:
            mu, sigma, rho = self._law
            e, de = self._task @ s, self._task_rate @ s
            Z = mu * e + de
            c = -rho / max(float(np.sqrt(Z @ Z)), sigma)
            u = u + self._nu @ (c * mu * e + (c - mu) * de)
        return np.clip(self._voltage + u, -self._u_max, self._u_max) - self._voltage

    def step(self, s):
        """(the state one period later, the command uₖ of the period)."""
        u = self.command(s)
        v = self._applied @ s
        v[self._now] = u[self._now]
        out = self._T @ s                          # the law's rows; the plant's replaced below
        out[self._u] = u
        x = s[:self.N]
        held = {}                                  # region → (Φ, Γ v + g) of this period
        for _ in range(self._substeps):
            region = self._region(x)
            step = held.get(region)
            if step is None:
                if region not in self._maps:
                    self._maps[region] = self._step_map(self._sides(region))
                P, Gv, g = self._maps[region]
                step = held[region] = (P, Gv @ v + g)
            x = step[0] @ x + step[1]
        out[:self.N] = x
        return out, u

    def tip(self, s):
        """The tip's deviation [m] in the sampled state s (J (q − q_d))."""
        return self._task @ s

    def run(self, s, periods: int):
        """(the last state, the commands (periods × n) [V], the tip's deviation
        (periods × m) [m]) from the sampled state s."""
        us, tips = np.zeros((periods, self.n)), np.zeros((periods, self._task.shape[0]))
        for i in range(periods):
            s, us[i] = self.step(s)
            tips[i] = self._task @ s
        return s, us, tips

    def kicked(self) -> np.ndarray:
        """A state off the rest: a last command on every joint that would carry a free rotor
        across five times its gap in one period, 10 J_r b / (K λ²) [V]."""
        s = np.zeros(self.S)
        s[self._u] = self._kick
        return s
