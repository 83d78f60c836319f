r"""Before the hardware: what a config's run will meet, without simulating the closed loop.

Along the desired path (inverse kinematics on the configured branch, q̇_d and q̈_d by the
minimum-norm inverse of J), with the true plant and the controller's estimated model:

- **Time-delay estimate** (docs/theory.md). With Eq. (8) and (9), the plant D q̈ + h = K u and
  h slow over one period λ, the joint acceleration obeys

  .. math:: \ddot q_k = M \dot w_k + (I - M)\,\ddot q_{k-1},\qquad
            M = D(q)^{-1}\, K \hat K^{-1}\, \hat D(q)

  where w is the law's command 𝒥(Ĵ)ν: the estimate converges when the spectral radius
  ρ(I − M) < 1 (Youcef-Toumi and Ito's condition, with the drives' K̂ ≠ K included; the
  2-norm ‖I − M‖ < 1 is the sufficient form for a time-varying q). Margin: 1 − worst ρ.
- **Task-space gain.** Once q̈ = w, Ẍ − J̇q̇ = J 𝒥(Ĵ) ν: the switching term γ decreases
  ‖Z‖ only where the symmetric part of J 𝒥(Ĵ) is positive definite (J Ĵ⁻¹ for law 34, J Ĵᵀ
  for law 36). Margin: its smallest eigenvalue along the path (relative to the largest).
- **Voltage budget.** u = (D q̈_d + h(q_d, q̇_d, t)) / K, Eq. (9) with the true model, split
  into its terms (inertial, Coriolis, gravity, back-EMF and motor damping, viscous and static
  friction, disturbance) against u_max: the peak, when, and the dominant term.
- **Actuator margins** (issue 31, :mod:`tdbs.margins`): at the config's gains, the largest
  armature L/R, the largest whole command delay d and the smallest gear stiffness k for
  which the time-delay estimate stays stable, from the linearised sampled loop of each joint
  at points of the path, printed against the drives' own values (0, 0 and a rigid gear for the
  paper's drives, whose margins are then told but not counted in the verdict).
- **Current budget** (with a ``current_limit``): i = (u − K_b q̇/r)/R of that voltage
  against the limit.
- **Geometry and sizing.** σ_min(J)/σ_max(J) along the path against the singular threshold,
  the joints' distance to their limits, the drives' no-load speed K u_max / B against the
  path's joint speeds, and the stall torque K u_max against the URDF's effort limit and the
  largest gravity torque.

:func:`check` returns a :class:`CheckReport`; ``tdbs check CONFIG`` prints its table and
writes its plot, exit 0 when no margin is negative, 16 otherwise (docs/troubleshooting.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import SingularJacobian
from .finding import Finding

__all__ = ["check", "check_config", "CheckReport", "Finding", "path_states"]

#: σ_min/σ_max of J below this is called singular by the geometry check (the inverse
#: strategy's own default threshold, controller.singular_rcond)
SINGULAR_RCOND = 1e-3
#: samples along the path
SAMPLES = 400


@dataclass
class CheckReport:
    """The findings of :func:`check` and the samples they come from (arrays along the path:
    ``t`` [s], ``tde_radius``, ``tde_norm``, ``task_gain``, ``rcond``, ``u_need`` [V] (N, n),
    ``terms`` {name: (N, n) [V]}, ``limit_margin`` [rad or m])."""

    findings: list[Finding]
    samples: dict = field(default_factory=dict)
    name: str = ""

    @property
    def ok(self) -> bool:
        return all(f.status != "fail" for f in self.findings)

    def verdict(self) -> str:
        """One line: ok, or the failed checks."""
        failed = [f for f in self.findings if f.status == "fail"]
        if not failed:
            # the stall-against-effort note is sizing, not a margin of this run
            worst = min((f for f in self.findings if f.status == "ok"
                         and f.name != "stall against effort" and not f.informative),
                        key=lambda f: f.margin)
            return f"check: ok (smallest margin: {worst.name}, {worst.margin:.3g})"
        return "check: " + "; ".join(
            f"{f.name} fails" + ("" if f.time is None else f" at t = {f.time:.3f} s")
            + f" ({f.text})" for f in failed)

    def table(self) -> str:
        rows = [f"{'check':<22}{'value':>12}{'limit':>12}{'margin':>10}{'at t [s]':>10}  "
                "status  what"]
        for f in self.findings:
            at = "" if f.time is None else f"{f.time:.3f}"
            value, limit, margin = (("—" if math.isnan(v) else format(v, spec)) for v, spec
                                    in ((f.value, ".4g"), (f.limit, ".4g"), (f.margin, ".3g")))
            rows.append(f"{f.name:<22}{value:>12}{limit:>12}{margin:>10}"
                        f"{at:>10}  {f.status:<6}  {f.text}")
        return "\n".join(rows)

    def plot(self, path=None, format=None):
        """The margins along the path (Figure; written when ``path`` is given)."""
        from .plots import figure, finished, legend

        s = self.samples
        fig, axes = figure((7, 7.5), nrows=3, sharex=True)
        t = s["t"]
        axes[0].plot(t, s["tde_radius"], label="ρ(I − M)")
        axes[0].plot(t, s["tde_norm"], "--", label="‖I − M‖₂")
        axes[0].axhline(1.0, color="k", ls=":", lw=1)
        axes[0].set_ylabel("time-delay estimate")
        legend(axes[0], loc="best", fontsize=8)
        for i, name in enumerate(s["joints"]):
            line, = axes[1].plot(t, s["u_need"][:, i], lw=1, label=name)
            axes[1].axhline(s["u_max"][i], color=line.get_color(), ls=":", lw=1)
            axes[1].axhline(-s["u_max"][i], color=line.get_color(), ls=":", lw=1)
        axes[1].set_ylabel("voltage needed [V]")
        legend(axes[1], loc="best", fontsize=7)
        axes[2].semilogy(t, np.maximum(s["rcond"], 1e-12), label="σ_min/σ_max of J")
        axes[2].axhline(SINGULAR_RCOND, color="k", ls=":", lw=1)
        if np.isfinite(s["task_gain"]).any():
            axes[2].semilogy(t, np.clip(s["task_gain"], 1e-12, None),
                             label="task-space gain λ_min/λ_max")
        axes[2].set_ylabel("geometry")
        axes[2].set_xlabel("time along the path [s]")
        legend(axes[2], loc="best", fontsize=8)
        for ax in axes:
            ax.grid(alpha=0.3, which="both")
        axes[0].set_title(f"{self.name}: tdbs check" if self.name else "tdbs check")
        return finished(fig, path, format)


def path_states(robot, trajectory, duration: float, q_start, samples: int = SAMPLES):
    """(t, q_d, q̇_d, q̈_d) along the path: q_d by inverse kinematics from ``q_start`` (the
    branch the run starts on), q̇_d = J⁺ Ẋ_d, q̈_d = J⁺ (Ẍ_d − J̇ q̇_d) (minimum norm: for a
    redundant arm the run's null-space motion is not predicted). A joint-space path (one
    with ``joint_samples``, :class:`~tdbs.trajectories.JointFourier`) is given in joint
    space: its own q_d, q̇_d, q̈_d, no inverse kinematics."""
    from .model.ik import inverse_kinematics

    times = np.linspace(0.0, duration, samples + 1)
    if _joint_space(trajectory):
        return (times, *trajectory.joint_samples(times))
    q = np.array(q_start, dtype=float)
    out_q, out_dq, out_ddq = [], [], []
    for t in times:
        x, dx, ddx = trajectory(float(t))
        q, _ = inverse_kinematics(robot, x, q, tol=1e-12)
        J = robot.jacobian(q)
        dq = np.linalg.lstsq(J, dx, rcond=1e-9)[0]
        ddq = np.linalg.lstsq(J, ddx - robot.jacobian_drift(q, dq), rcond=1e-9)[0]
        out_q.append(q.copy())
        out_dq.append(dq)
        out_ddq.append(ddq)
    return times, np.array(out_q), np.array(out_dq), np.array(out_ddq)


def _joint_space(trajectory) -> bool:
    """A path given in joint space (q_d(t) itself, followed by a joint controller)."""
    return callable(getattr(trajectory, "joint_samples", None))


def check(experiment, samples: int = SAMPLES) -> CheckReport:
    """The checks of the module's docstring for a built :class:`~tdbs.experiment.Experiment`
    (``tdbs.build(config)``), along ``samples`` + 1 points of its path."""
    from . import budget

    samples = budget.bound_count(
        samples, key="--samples", limit=budget.MAX_CHECK_SAMPLES, unit="path points",
        why=f"about {budget.CHECK_POINT_S * 1e3:.2g} ms and {budget.CHECK_POINT_B / 1e3:.0f} "
            "kB each; the margins vary on the scale of the path, not of its points")
    budget.announce(f"tdbs check of {samples + 1:,} path points",
                    (samples + 1) * budget.CHECK_POINT_S, (samples + 1) * budget.CHECK_POINT_B)
    plant, controller = experiment.plant, experiment.controller
    duration = experiment.config.simulation.duration
    t, Q, dQ, ddQ = path_states(plant, experiment.trajectory, duration, experiment.q0, samples)
    n = plant.n
    drives = plant.drives
    tdc = _tdc_parts(controller, experiment.q0)
    tde_radius, tde_norm, task_gain, rcond = (np.full(len(t), np.nan) for _ in range(4))
    terms = {k: np.zeros((len(t), n)) for k in ("inertial", "Coriolis", "gravity",
                                                "back-EMF and damping", "viscous friction",
                                                "static friction", "disturbance")}
    gravity_torque = np.zeros((len(t), n))
    K = drives.K
    if tdc is not None:
        D_hat_of, K_hat, strategy, model = tdc
        gamma = (K / K_hat)[:, None]                                   # K K̂⁻¹
    for k, (tk, q, dq, ddq) in enumerate(zip(t, Q, dQ, ddQ, strict=True)):
        D = plant.inertia(q)
        G = plant.gravity_torque(q)
        gravity_torque[k] = G
        for name, torque in (("inertial", D @ ddq),
                             ("Coriolis", plant.coriolis_gravity(q, dq) - G),
                             ("gravity", G), ("back-EMF and damping", drives.B * dq),
                             ("viscous friction", drives.Fd * dq),
                             ("static friction", drives.static_friction_torque(dq)),
                             ("disturbance", drives.disturbance_torque(float(tk)))):
            terms[name][k] = torque / K
        J = plant.jacobian(q)
        sv = np.linalg.svd(J, compute_uv=False)
        rcond[k] = sv[-1] / sv[0] if sv[0] > 0 else 0.0
        if tdc is not None:
            A = np.eye(n) - np.linalg.solve(D, gamma * D_hat_of(q))
            tde_radius[k] = max(abs(np.linalg.eigvals(A)))
            tde_norm[k] = np.linalg.norm(A, 2)
            task_gain[k] = _task_gain(J, model.jacobian(q), strategy)
    u_need = sum(terms.values())
    findings = []
    if tdc is not None:
        findings.append(_worst(
            "time-delay estimate", tde_radius, 1.0, t, larger_is_worse=True,
            say=lambda v: f"ρ(I − D⁻¹ K K̂⁻¹ D̂) = {v:.3g}" + (
                "" if v < 1 else ": the estimate diverges (D̂ or K̂ too far from D, K)")))
        findings.append(_task_gain_finding(task_gain, t))
        identified = _identified_finding(experiment, D_hat_of, K_hat, Q, t)
        if identified is not None:
            findings.append(identified)
        from .check_actuators import actuator_findings

        findings += actuator_findings(experiment, D_hat_of, K_hat, Q, t,
                                      {"u": u_need, "dq": dQ, "ddq": ddQ})
    findings.append(_voltage_finding(u_need, terms, drives.u_max, t, plant.joint_names))
    if np.any(np.isfinite(drives.current_limit)):
        # the armature's voltage equation at rest, u = R i + (K_b/r) q̇ (L di/dt = 0)
        i_need = np.abs(u_need - drives.Kb / drives.r * dQ) / drives.R
        limited = np.isfinite(drives.current_limit)
        findings.append(_need_against(
            "current budget", np.where(limited, i_need, 0.0), drives.current_limit, t,
            plant.joint_names, "the current the path needs, (u − K_b q̇/r)/R, against "
            "current_limit [A]"))
    if not _joint_space(experiment.trajectory):   # a joint path meets no task-space inverse
        findings.append(_worst(
            "singularity", rcond, SINGULAR_RCOND, t, larger_is_worse=False,
            say=lambda v: f"σ_min/σ_max of J = {v:.3g}" + (
                "" if v > SINGULAR_RCOND else ": the path passes a singular configuration")))
    findings += _sizing(plant, Q, dQ, gravity_torque, t)
    report = CheckReport(findings, {
        "t": t, "q": Q, "dq": dQ, "ddq": ddQ, "tde_radius": tde_radius, "tde_norm": tde_norm,
        "task_gain": task_gain, "rcond": rcond, "u_need": u_need, "terms": terms,
        "u_max": drives.u_max, "joints": plant.joint_names},
        name=experiment.config.name or "")
    return report


def check_config(path, fixed=(), *, samples: int = SAMPLES, monte_carlo: int | None = None,
                 seed: int = 0) -> CheckReport:
    """:func:`check` of a config file (``fixed``: ``--set`` overrides) and, when it has a
    ``montecarlo`` section, over ``monte_carlo`` of its samples (default 20; 0: none): each
    margin is then the worst over the nominal config and the samples, and says which.
    ``path`` may be the config already loaded with ``fixed`` (a :class:`RunConfig`)."""
    from dataclasses import replace

    from .config import RunConfig, load_config
    from .experiment import build

    config = path if isinstance(path, RunConfig) else load_config(path, list(fixed))
    path = config.source
    report = check(build(config), samples=samples)
    count = (20 if monte_carlo is None else monte_carlo) if config.montecarlo else 0
    if count:
        from . import budget
        from .montecarlo import make_samples

        _, cases, _ = make_samples(path, count, seed, list(fixed))
        points = max(50, samples // 4) + 1
        budget.announce(f"tdbs check of {count:,} Monte Carlo samples", count * (
            budget.RUN_START_S + points * budget.CHECK_POINT_S), points * budget.CHECK_POINT_B)
        worst = {f.name: (f, "the nominal config") for f in report.findings}
        for case in cases:
            other = check(build(load_config(path, list(case.overrides))),
                          samples=max(50, samples // 4))
            for f in other.findings:
                if f.name in worst and f.margin < worst[f.name][0].margin:
                    worst[f.name] = (f, case.name)
        report.findings = [replace(f, text=f"{f.text} [worst of the nominal config and {count} "
                                   f"Monte Carlo samples: {where}]")
                           for f, where in worst.values()]
        report.name += f" (+{count} Monte Carlo samples, seed {seed})"
    return report


#: samples of the identified parameters' confidence set, and the confidence level
IDENTIFIED_SAMPLES = 200
IDENTIFIED_LEVEL = 0.95


def _identified_finding(experiment, D_hat_of, K_hat, Q, t):
    """The time-delay condition over the confidence set of the identified parameters
    (:mod:`tdbs.identify.confidence`) when the controller's model is an identified folder
    (``estimate:`` with its ``identification.json``); None otherwise. At most 100 points of
    the path are used."""
    from pathlib import Path

    config = experiment.config
    if getattr(config, "estimate", None) is None:
        return None
    from .identify.confidence import read_identification, tde_confidence

    folder = Path(config.base_dir) / config.estimate
    report = read_identification(folder)
    if report is None:
        return None
    every = max(1, len(Q) // 100)
    c = tde_confidence(experiment.estimated, report, D_hat_of, K_hat, Q[::every],
                       count=IDENTIFIED_SAMPLES, level=IDENTIFIED_LEVEL)
    margin = 1.0 - c.bound
    return Finding("time-delay (identified)", c.bound, 1.0, margin, None,
                   "ok" if margin > 0 else "fail",
                   c.text() + "; the task-space gain does not depend on them (the "
                   "kinematics are the nominal's)")


def _tdc_parts(controller, q0):
    """(D̂(q) as a function, K̂, the strategy, the estimated model) of a controller with a
    time-delay estimate (its ``time_delay_inertia``: the paper's law, ``tdc``,
    ``tde_asmc``); None for the others (no time-delay estimate to check)."""
    inertia_of = getattr(controller, "time_delay_inertia", None)
    if inertia_of is None:
        return None
    return (inertia_of(q0), np.asarray(controller.K, dtype=float), controller.strategy,
            controller.model)


def _task_gain(J, J_hat, strategy) -> float:
    """λ_min of sym(J 𝒥(Ĵ)) over λ_max (the task-space loop gain's worst direction)."""
    m = J.shape[0]
    try:
        G = np.column_stack([strategy(J_hat, e) for e in np.eye(m)])
    except SingularJacobian:
        return -np.inf  # the law stops there: no gain at all
    S = J @ G
    eig = np.linalg.eigvalsh(0.5 * (S + S.T))
    return eig[0] / eig[-1] if eig[-1] > 0 else -np.inf


def _worst(name, values, limit, t, *, larger_is_worse, say) -> Finding:
    finite = np.where(np.isfinite(values), values, np.inf if larger_is_worse else -np.inf)
    k = int(np.argmax(finite) if larger_is_worse else np.argmin(finite))
    value = float(finite[k])
    margin = (limit - value) / limit if larger_is_worse else (value - limit) / limit
    return Finding(name, value, limit, margin, float(t[k]), "ok" if margin > 0 else "fail",
                   say(value))


def _task_gain_finding(gain, t) -> Finding:
    k = int(np.argmin(gain))
    value = float(gain[k])
    status = "ok" if value > 0 else "fail"
    text = (f"λ_min/λ_max of sym(J 𝒥(Ĵ)) = {value:.3g}" + (
        "" if value > 0 else ": the switching term cannot reduce ‖Z‖ in every direction")
        if math.isfinite(value) else "the strategy cannot be applied there (singular Ĵ)")
    return Finding("task-space gain", value, 0.0, value, float(t[k]), status, text)


def _voltage_finding(u_need, terms, u_max, t, joints) -> Finding:
    """|u| needed against u_max (:func:`_closest`), saying which term of Eq. (9) is largest."""
    j, k, margin = _closest(np.abs(u_need), u_max)
    value = float(abs(u_need[k, j]))
    dominant = max(terms, key=lambda name: abs(terms[name][k, j]))
    return Finding("voltage budget", value, float(u_max[j]), margin, float(t[k]),
                   "ok" if margin > 0 else "fail",
                   f"{joints[j]} needs {value:.1f} V of {u_max[j]:g} V; largest term: "
                   f"{dominant} {terms[dominant][k, j]:.1f} V")


def _closest(need, have) -> tuple[int, int, float]:
    """(joint j, sample k, margin 1 − need/have) of the joint whose largest ``need``
    (samples × joints) comes closest to its ``have``."""
    peak = need.max(axis=0)
    j = int(np.argmax(peak / have))
    return j, int(np.argmax(need[:, j])), 1.0 - float(peak[j] / have[j])


def _need_against(name, need, have, t, joints, what) -> Finding:
    j, k, margin = _closest(need, have)
    return Finding(name, float(need[k, j]), float(have[j]), margin, float(t[k]),
                   "ok" if margin > 0 else "fail", f"{joints[j]}: {what}")


def _sizing(plant, Q, dQ, gravity_torque, t) -> list[Finding]:
    drives, names = plant.drives, plant.joint_names
    out = []
    lo, hi = plant.lower_limits, plant.upper_limits
    room = np.minimum(Q - lo, hi - Q)
    k, j = np.unravel_index(int(np.argmin(room)), room.shape)
    out.append(Finding("joint limits", float(room[k, j]), 0.0, float(room[k, j]), float(t[k]),
                       "ok" if room[k, j] > 0 else "fail",
                       f"{names[j]} comes closest to a limit [rad or m]"))
    stall = drives.K * drives.u_max                                       # [N·m]
    no_load = stall / np.maximum(drives.damping, 1e-300)                  # [rad/s], link side
    out.append(_need_against("drive speed", np.abs(dQ), no_load, t, names,
                             "path speed against the no-load speed K u_max / B"))
    out.append(_need_against("gravity against stall", np.abs(gravity_torque), stall, t, names,
                             "largest gravity torque against K u_max [N·m]"))
    effort = np.asarray(plant.model.effortLimit, dtype=float)
    if effort.size == len(stall) and np.all(effort > 0) and np.all(np.isfinite(effort)):
        j = int(np.argmax(stall / effort))
        margin = 1.0 - float(stall[j] / effort[j])
        out.append(Finding("stall against effort", float(stall[j]), float(effort[j]), margin,
                           None, "ok" if margin > -1e-6 else "warn",
                           f"{names[j]}: K u_max against the URDF's effort limit [N·m]"))
    return out
