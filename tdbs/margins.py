r"""How much actuator the time-delay estimate survives: the margins of ``tdbs check`` for the
armature's L/R, the command delay d and the gear's stiffness k (issue 31; docs/theory.md,
"The actuator margins").

The arm's loop at a point of the path, linearised and sampled exactly:

- **the plant**, continuous, the voltages v held over each period λ (zero-order hold): the links
  D_l(q) q̈ = τ − F_d q̇, per joint the armature L di/dt = v − R i − (K_b/r) ω and the motor
  torque at the link τ_m = η (K_m i / r − B_m ω / r²), with ω = θ̇ and J_r θ̈ = τ_m − τ,
  τ = k (θ − q) + c (θ̇ − q̇) for a compliant gear (D_l leaves its J_r out), or ω = q̇, τ = τ_m
  for a rigid one (D_l holds the rotor); with L = 0 the current is algebraic. D(q) is the true
  arm's at that point; static friction, gravity, the Coriolis terms and the disturbance are
  left out (slow, or smooth along the path);
- **the law**, as it runs (tdbs/control/tdc_python.py): q̈̂ₖ₋₁ = (q̇ₖ − q̇ₖ₋₁)/λ from the
  encoder's q̇ (the link's, or the rotor's θ̇ with a motor-side encoder), ĥ = K̂ uₖ₋₁ − D̂ q̈̂ₖ₋₁
  (Eq. 8, with the command the law sent), and K̂ uₖ = D̂ wₖ + ĥ (Eq. 9) with the task loop
  seen at the joints, wₖ = −𝒥(Ĵ) J [(μ + ρ/σ) q̇ₖ + μ (ρ/σ) qₖ] (its linear part inside the
  switching term's boundary layer, with the true J and the law's strategy 𝒥 of Ĵ), plus a
  redundant arm's posture term projected in the null space, −(I − Ĵ# Ĵ)(k_p qₖ + k_d q̇ₖ);
  D̂(q) and K̂ are the controller's, and the law's low-pass on ĥ or on q̈̂
  (``controller.tde_filter``) runs in its direct form;
- **the amplifier**: the command of period k applied in period k + d.

The closed loop is linear in (plant state, q̇ₖ₋₁, uₖ₋₁ … uₖ₋ₘ, the filter's delay line): it is
stable when the spectral radius of its transition matrix is below 1 (to :data:`MARGINAL`: a
redundant arm's self-motion without a posture term is a pair of integrators at 1). For a
rigid, inductance-free drive without delay, task gains and back-EMF, its eigenvalues include
those of I − D⁻¹ K K̂⁻¹ D̂, the condition ``tdbs check`` already prints (ρ(I − M) < 1;
tests/test_margins.py). Each margin is bisected on that radius at the worst of the path's
points (:func:`path_margins`), with the same value on every drive: the largest L/R [s], the
largest whole delay d, and the smallest stiffness k [N·m/rad] above which every stiffer gear
is stable (the spring damping c the file's); the drives' other keys as they are. A PWM
quantum is a bounded noise through the same loop (:func:`quantisation_bound`); backlash, by
its describing function, is :mod:`tdbs.backlash`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import SingularJacobian

__all__ = ["ArmLoop", "path_margins", "spectral_radius", "largest_time_constant", "largest_delay",
           "smallest_stiffness", "quantisation_bound"]


@dataclass(frozen=True, eq=False)
class ArmLoop:
    """The arm's sampled loop at one point of the path (the module docstring), SI units;
    vectors have one entry per joint.

    Attributes:
        D: the true D(q) with the rotors [kg·m²] (n × n); D_hat: the law's D̂(q) (n × n).
        K_hat: the law's K̂ [N·m/V]; period: λ [s].
        velocity_gain, position_gain: μ + ρ/σ [1/s] and μ ρ/σ [1/s²] of the task loop.
        r, Jr, R, Km, Kb, Bm, eta, Fd: the drives (Jr = Jm/r² [kg·m²] at the link).
        L: inductances [H]; k, c: stiffnesses [N·m/rad] (inf: rigid) and spring dampings;
        delay: whole periods; motor_encoder: the law's q̇ is the rotors' θ̇ (compliant
        joints), the task loop's the link's.
        task_map: 𝒥(Ĵ) J (n × n), how the task loop's feedback reaches the joints; None: I.
        null_map: the strategy's null-space projector I − Ĵ# Ĵ (n × n) of a redundant arm's
            posture term, whose gains are posture_gain k_p [1/s²], posture_damping k_d [1/s];
            None: no posture term.
        tde_filter: the law's low-pass on the estimate, (input, b, a) of
            :class:`~tdbs.control.base.LinearTaskLoop` (None: none).
    """

    D: np.ndarray
    D_hat: np.ndarray
    K_hat: np.ndarray
    period: float
    velocity_gain: float
    position_gain: float
    r: np.ndarray
    Jr: np.ndarray
    R: np.ndarray
    Km: np.ndarray
    Kb: np.ndarray
    Bm: np.ndarray
    eta: np.ndarray
    Fd: np.ndarray
    L: np.ndarray
    k: np.ndarray
    c: np.ndarray
    delay: np.ndarray
    motor_encoder: bool = False
    task_map: np.ndarray | None = None
    null_map: np.ndarray | None = None
    posture_gain: float = 0.0
    posture_damping: float = 0.0
    tde_filter: tuple | None = None

    def with_(self, **changes) -> ArmLoop:
        """A copy with some drive values changed (a scalar: every joint's)."""
        from dataclasses import replace

        n = len(self.r)
        return replace(self, **{key: np.broadcast_to(np.asarray(v), (n,)).copy()
                                for key, v in changes.items()})

    def plant(self):
        """(A, B, C_q, C_dq, C_y) of ẋ = A x + B v: the link's q, q̇ and the encoders' speed as
        rows over x."""
        n = len(self.r)
        Kt = self.eta * self.Km / self.r            # link torque per ampere [N·m/A]
        Kw = self.Kb / self.r                       # back-EMF per link rad/s [V·s/rad]
        Bw = self.eta * self.Bm / self.r**2         # motor friction at the link
        comp = np.flatnonzero(np.isfinite(self.k))
        ind = np.flatnonzero(self.L > 0)
        nc, ni = len(comp), len(ind)
        N = 2 * n + 2 * nc + ni
        Q, V = np.arange(n), n + np.arange(n)
        TH, DTH = 2 * n + np.arange(nc), 2 * n + nc + np.arange(nc)
        I = 2 * n + 2 * nc + np.arange(ni)
        eye = np.eye(N)
        # each joint's motor speed ω as a row over x
        omega = eye[V].copy()
        omega[comp] = eye[DTH]
        # τ_m = Kt i − Bw ω, i the state or (v − Kw ω)/R: rows over x and over v
        tau_m_x = -Bw[:, None] * omega
        tau_m_v = np.zeros((n, n))
        rigid_current = np.ones(n, dtype=bool)
        rigid_current[ind] = False
        for j in range(n):
            if rigid_current[j]:
                tau_m_x[j] -= Kt[j] * Kw[j] / self.R[j] * omega[j]
                tau_m_v[j, j] = Kt[j] / self.R[j]
        for a, j in enumerate(ind):
            tau_m_x[j] += Kt[j] * eye[I[a]]
        # the torque at each link: the motor's (rigid) or the spring's (compliant)
        tau_x, tau_v = tau_m_x.copy(), tau_m_v.copy()
        spring = np.zeros((nc, N))
        for a, j in enumerate(comp):
            spring[a] = (self.k[j] * (eye[TH[a]] - eye[Q[j]])
                         + self.c[j] * (eye[DTH[a]] - eye[V[j]]))
            tau_x[j], tau_v[j] = spring[a], 0.0
        tau_x[:, V] -= np.diag(self.Fd)
        D_link = self.D - np.diag(np.where(np.isfinite(self.k), self.Jr, 0.0))
        A = np.zeros((N, N))
        B = np.zeros((N, n))
        A[Q, V] = 1.0
        A[V] = np.linalg.solve(D_link, tau_x)
        B[V] = np.linalg.solve(D_link, tau_v)
        for a, j in enumerate(comp):
            A[TH[a], DTH[a]] = 1.0
            A[DTH[a]] = (tau_m_x[j] - spring[a]) / self.Jr[j]
            B[DTH[a]] = tau_m_v[j] / self.Jr[j]
        for a, j in enumerate(ind):
            A[I[a]] = -(self.R[j] * eye[I[a]] + Kw[j] * omega[j]) / self.L[j]
            B[I[a], j] = 1.0 / self.L[j]
        C_y = omega if self.motor_encoder else eye[V]
        return A, B, eye[Q], eye[V], C_y

    def transition(self) -> np.ndarray:
        """The closed loop's transition matrix over one period, over the state
        (x, q̇̃ₖ₋₁, uₖ₋₁, …, uₖ₋ₘ, the filter's delay line z₀ … z_{order−1})."""
        return self.sampled()[0]

    def sampled(self):
        """(T, U, applied) of :meth:`transition`: T itself, the law's command uₖ (U, n × S)
        and the voltage applied over the period (applied, n × S: U, or a slot of the
        delay line), as rows over the sampled state; T's plant rows are Φ + Γ · applied
        and its first command slot is U."""
        A, B, C_q, C_v, C_y = self.plant()
        N, n, lam = len(A), len(self.r), self.period
        M = np.zeros((N + n, N + n))
        M[:N, :N], M[:N, N:] = A * lam, B * lam
        E = expm(M)
        Phi, Gamma = E[:N, :N], E[:N, N:]
        m = max(int(self.delay.max()), 1)
        order = 0 if self.tde_filter is None else len(self.tde_filter[1]) - 1
        S = N + n + m * n + order * n
        y_prev = N + np.arange(n)
        u_slot = [N + n + s * n + np.arange(n) for s in range(m)]      # uₖ₋₁₋ₛ
        z_slot = [N + n + m * n + i * n + np.arange(n) for i in range(order)]
        rows = np.eye(S)
        K_hat = np.diag(self.K_hat)
        G = np.linalg.solve(K_hat, self.D_hat)                         # K̂⁻¹ D̂
        feedback = -self.velocity_gain * C_v - self.position_gain * C_q
        if self.task_map is not None:
            feedback = self.task_map @ feedback
        if self.null_map is not None:               # the posture term's linear part
            feedback = feedback + self.null_map @ (-self.posture_gain * C_q
                                                   - self.posture_damping * C_v)
        # q̈(t − λ) = (q̇̃ₖ − q̇̃ₖ₋₁)/λ and ĥ = K̂ uₖ₋₁ − D̂ q̈(t − λ) (Eq. 8), rows over S
        ddq = np.zeros((n, S))
        ddq[:, :N] = C_y / lam
        ddq[:, y_prev] = -np.eye(n) / lam
        h = K_hat @ rows[u_slot[0]] - self.D_hat @ ddq
        filter_rows = []
        if order:
            # the Butterworth in direct form II transposed (tdbs/control/filters.py):
            # y = b₀ x + z₀, zᵢ₋₁ ← bᵢ x − aᵢ y + zᵢ, on ĥ or on q̈(t − λ)
            on, b, a = self.tde_filter
            x = h if on == "estimate" else ddq
            y = b[0] * x + rows[z_slot[0]]
            filter_rows = [b[i] * x - a[i] * y + (rows[z_slot[i]] if i < order else 0.0)
                           for i in range(1, order + 1)]
            h = y if on == "estimate" else K_hat @ rows[u_slot[0]] - self.D_hat @ y
        # K̂ uₖ = D̂ wₖ + ĥ (Eq. 9), wₖ = −g_v q̇ₖ − g_p qₖ (the link's)
        U = np.linalg.solve(K_hat, h)
        U[:, :N] += G @ feedback
        applied = np.zeros((n, S))
        for j in range(n):
            d = int(self.delay[j])
            applied[j] = U[j] if d == 0 else np.eye(S)[u_slot[d - 1][j]]
        T = np.zeros((S, S))
        T[:N, :N] = Phi
        T[:N] += Gamma @ applied
        T[y_prev, :N] = C_y
        T[u_slot[0]] = U
        for s in range(1, m):
            T[u_slot[s], u_slot[s - 1]] = 1.0
        for i, row in enumerate(filter_rows):
            T[z_slot[i]] = row
        return T, U, applied


    def voltage_input(self) -> np.ndarray:
        """(S × n): how an error of the applied voltage [V] over one period (the amplifier's,
        not the law's command: a PWM quantum) enters :meth:`transition`'s state."""
        A, B, *_ = self.plant()
        N, n = len(A), len(self.r)
        M = np.zeros((N + n, N + n))
        M[:N, :N], M[:N, N:] = A * self.period, B * self.period
        out = np.zeros((len(self.transition()), n))
        out[:N] = expm(M)[:N, N:]
        return out


def quantisation_bound(loop: ArmLoop, step: np.ndarray, J: np.ndarray,
                       periods: int = 20000) -> float:
    r"""The largest tip error [m] a voltage error of at most ±step/2 [V] on each joint in every
    period (a PWM quantum ``step``, :mod:`tdbs.model.amplifier`) adds in the linear loop:

    .. math:: \|\delta X\| \le \sum_j \frac{\Delta_j}{2} \sum_{k \ge 0}
              \|J\,C_q\,T^k\,\Gamma_j\|

    the ℓ1 norm of the impulse response from each joint's voltage to the tip (J at the
    point), the worst case of a bounded noise whatever its sequence; summed over ``periods``
    (inf: the loop is unstable)."""
    if not _stable(loop):
        return math.inf
    T = loop.transition()
    n = len(loop.r)
    tip = np.zeros((J.shape[0], len(T)))
    tip[:, :n] = J                                   # q is the state's first n entries
    # in blocks of 64 periods: the tip rows of T⁰ … T⁶³ stacked, V advanced by T⁶⁴
    block, rows = 64, [tip]
    for _ in range(block - 1):
        rows.append(rows[-1] @ T)
    rows, jump = np.vstack(rows), np.linalg.matrix_power(T, block)
    m = J.shape[0]
    V, total = loop.voltage_input(), np.zeros(n)
    for _ in range(0, periods, block):
        terms = np.linalg.norm((rows @ V).reshape(block, m, n), axis=1)    # (block, n)
        total += terms.sum(axis=0)
        if terms[-1].max() <= 1e-12 * max(total.max(), 1e-300):
            break
        V = jump @ V
    return float(np.asarray(step) / 2 @ total)


def expm(M: np.ndarray) -> np.ndarray:
    """e^M of a small matrix: scaling and squaring with an order-16 Taylor series on
    M / 2^s, ‖M / 2^s‖₁ ≤ 1/2 (error below 1e-16 relative before the squarings; scipy's
    Padé costs 5 ms for a 6 × 6 matrix, this 0.1 ms; tests/test_margins.py compares them)."""
    norm = float(np.abs(M).sum(axis=0).max())
    s = max(0, math.ceil(math.log2(norm / 0.5))) if norm > 0.5 else 0
    X = M / 2.0**s
    E = np.eye(len(M))
    term = np.eye(len(M))
    for i in range(1, 17):
        term = term @ X / i
        E = E + term
    for _ in range(s):
        E = E @ E
    return E


def spectral_radius(loop: ArmLoop) -> float:
    return float(max(abs(np.linalg.eigvals(loop.transition()))))


#: a radius up to 1 + MARGINAL is stable: the integrators of a redundant arm's self-motion
#: without a posture term sit at 1 to rounding (a drift, not the estimate diverging)
MARGINAL = 1e-9


def _stable(loop: ArmLoop) -> bool:
    return spectral_radius(loop) < 1.0 + MARGINAL


def _bisect(stable_at, good: float, bad: float, rel: float = 3e-3) -> float:
    """The boundary between ``good`` (stable) and ``bad`` (not), geometric bisection."""
    while abs(bad / good - 1) > rel:
        middle = math.sqrt(good * bad)
        if stable_at(middle):
            good = middle
        else:
            bad = middle
    return good


def largest_time_constant(loop: ArmLoop, lowest: float = 1e-5,
                          highest: float = 1.0) -> float:
    """The largest L/R [s] for which the loop is stable: scanned up from ``lowest`` by
    decades and bisected in the first decade that loses it (inf: stable up to ``highest``;
    0: unstable at ``lowest`` already)."""
    stable_at = lambda tau: _stable(loop.with_(L=tau * loop.R))  # noqa: E731
    if not stable_at(lowest):
        return 0.0
    tau = lowest
    while tau < highest:
        if not stable_at(tau * 10):
            return _bisect(stable_at, tau, tau * 10)
        tau *= 10
    return math.inf


def largest_delay(loop: ArmLoop, most: int = 20) -> int:
    """The largest whole delay [periods] for which the loop is stable (−1: not even 0)."""
    for d in range(most + 1):
        if not _stable(loop.with_(delay=d)):
            return d - 1
    return most


def smallest_stiffness(loop: ArmLoop, highest: float = 1e11) -> float:
    """The stiffness k [N·m/rad] above which every gear up to ``highest`` is stable (with the
    loop's spring damping): scanned down from ``highest`` by half decades and bisected in
    the first that loses it (inf: unstable at ``highest`` already; 0: no loss down to
    1 N·m/rad). Stability is not monotonic in k (a lightly damped resonance passes the
    loop's bands one after another): the scan may step over a band narrower than its step."""
    stable_at = lambda k: _stable(loop.with_(k=k))  # noqa: E731
    if not stable_at(highest):
        return math.inf
    k, step = highest, 10**0.5
    while k > 1.0:
        if not stable_at(k / step):
            return _bisect(stable_at, k, k / step)
        k /= step
    return 0.0


#: points of the path at which the actuator margins are bisected (evenly spread)
MARGIN_POINTS = 3


def path_margins(experiment, D_hat_of, K_hat, Q, t, gains=None) -> dict:
    """At the config's gains, the worst over :data:`MARGIN_POINTS` points of the path
    (the functions above), each as (value, time [s] of the point that sets it):
    ``time_constant`` the largest L/R [s] of every drive, ``delay`` the largest whole delay
    [periods], ``stiffness`` the smallest stiffness [N·m/rad] (None when a drive has no
    rotor inertia, Jm = 0); each with the drives' other keys as they are;
    ``stable_as_is``, whether the loop with the drives as they are is stable at every point;
    and ``loops``, the points' (:class:`ArmLoop`, J(q), time [s]) (for
    :func:`tdbs.backlash.path_backlash`)."""
    plant, controller = experiment.plant, experiment.controller
    gains = controller.linear_loop() if gains is None else gains   # a LinearTaskLoop
    d = plant.drives
    sensors = experiment.sensors
    motor_encoder = (sensors is not None and sensors.resolution is not None
                     and sensors.encoder_side == "motor")
    points = np.unique(np.linspace(0, len(Q) - 1, MARGIN_POINTS).round().astype(int))
    tau, delay, stiff, as_is, loops = [], [], [], [], []
    for k in points:
        J_hat = controller.model.jacobian(Q[k])
        try:
            task_map = np.column_stack([controller.strategy(J_hat, e)
                                        for e in np.eye(plant.m)]) @ plant.jacobian(Q[k])
        except SingularJacobian:
            task_map = None
        null_map, kp, kd = None, 0.0, 0.0
        if gains.posture_gain > 0:
            null_map = np.column_stack([controller.strategy.with_posture(
                J_hat, np.zeros(plant.m), e) for e in np.eye(plant.n)])
            kp, kd = gains.posture_gain, gains.posture_damping
        loop = ArmLoop(task_map=task_map, null_map=null_map, posture_gain=kp,
                         posture_damping=kd,
            D=plant.inertia(Q[k]), D_hat=np.asarray(D_hat_of(Q[k]), dtype=float),
            K_hat=np.asarray(K_hat, dtype=float), period=gains.period,
            velocity_gain=gains.velocity_gain, position_gain=gains.position_gain, r=d.r,
            Jr=d.armature,
            R=d.R, Km=d.Km, Kb=d.Kb, Bm=d.Bm, eta=d.efficiency, Fd=d.Fd, L=d.inductance,
            k=d.stiffness, c=d.spring_damping, delay=d.delay, motor_encoder=motor_encoder,
            tde_filter=gains.tde_filter)
        as_is.append(spectral_radius(loop) < 1.0)
        tau.append(largest_time_constant(loop))
        delay.append(largest_delay(loop))
        if np.all(d.Jm > 0):
            stiff.append(smallest_stiffness(loop))
        loops.append((loop, plant.jacobian(Q[k])))
    out = {"time_constant": (float(min(tau)), float(t[points[int(np.argmin(tau))]])),
           "delay": (int(min(delay)), float(t[points[int(np.argmin(delay))]]))}
    out["stiffness"] = ((float(max(stiff)), float(t[points[int(np.argmax(stiff))]]))
                        if stiff else None)
    out["stable_as_is"] = all(as_is)
    out["loops"] = [(loop, J, float(t[k])) for (loop, J), k in zip(loops, points, strict=True)]
    return out
