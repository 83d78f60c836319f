r"""The actuator rows of ``tdbs check`` (issue 31): the margins of :mod:`tdbs.margins` and
:mod:`tdbs.backlash` at the config's gains as findings against the drives' own values, and
what those margins leave out (docs/theory.md, "The actuator margins").
"""

from __future__ import annotations

import math

import numpy as np

from .finding import Finding

__all__ = ["actuator_findings"]


#: what an L/R or delay margin says when the loop is unstable without either
_FIRST = "another margin fails first (the gears' stiffness, the sensors or the gains)"


def actuator_findings(experiment, D_hat_of, K_hat, Q, t, path=None) -> list[Finding]:
    """The actuator margins of the module's docstring (:func:`tdbs.margins.path_margins`) as
    findings, against the drives' own values (the largest of them; the paper's drives: told,
    not counted). ``path``: the path's ``u`` (the voltage it needs [V]), ``dq`` [rad/s] and
    ``ddq`` [rad/s²] at the points of ``t``, for the backlash margin (None: zero)."""
    d = experiment.plant.drives
    linear_loop = getattr(experiment.controller, "linear_loop", None)
    if linear_loop is None:
        # the margins linearise a law whose loop near the path is linear (its LinearTaskLoop):
        # an adaptive or switching gain has no such loop to bisect
        told = not (np.any(d.inductance > 0) or np.any(d.delay > 0) or np.any(d.compliant))
        return [Finding(
            "actuator margins", math.nan, math.nan, math.nan, None, "ok" if told else "warn",
            f"not computed for controller '{experiment.config.controller.type}': its loop "
            "near the path is not linear (the margins are those of law (34)/(36) and of "
            "classical TDC, docs/theory.md)", informative=told)]
    from .margins import path_margins

    margins = path_margins(experiment, D_hat_of, K_hat, Q, t, linear_loop())
    ms = lambda v: f"{v * 1e3:.3g} ms" if math.isfinite(v) else "any"  # noqa: E731
    out = []
    tau, at = margins["time_constant"]
    own = float(np.max(d.inductance / d.R))
    margin = 1.0 - own / tau if tau > 0 else -1.0
    out.append(Finding(
        "armature L/R", own, tau, margin, at, "ok" if margin > 0 else "fail",
        f"the largest L/R of every drive the estimate survives: {ms(tau)} (now {ms(own)})"
        if tau > 0 else f"the estimate is unstable already without inductance (now "
        f"{ms(own)}): {_FIRST}", informative=own == 0))
    delay, at = margins["delay"]
    own = int(np.max(d.delay))
    margin = (delay - own + 1) / max(delay + 1, 1)
    out.append(Finding(
        "command delay", own, delay, margin, at, "ok" if margin > 0 else "fail",
        f"the largest delay of every command the estimate survives: {delay} periods "
        f"(now {own})" if delay >= 0 else f"the estimate is unstable already without a delay "
        f"(now {own} periods): {_FIRST}", informative=own == 0))
    if margins.get("stiffness") is not None:
        k, at = margins["stiffness"]
        own = float(np.min(d.stiffness))
        margin = 1.0 - k / own if math.isfinite(k) else -1.0
        damping = ", ".join(f"{c:g}" for c in d.spring_damping)
        status = "ok" if margin > 0 else "fail"
        band = ""
        if status == "fail" and margins["stable_as_is"]:
            # stability is not monotonic in k: the gears as they are sit in a stable band
            status, band = "warn", "; the gears as they are: stable (a band below k*)"
        out.append(Finding(
            "gear stiffness", own, k, margin, at, status,
            f"the smallest stiffness of every gear the estimate survives: {k:.3g} N·m/rad "
            f"with the spring damping {damping} N·m·s/rad (now "
            f"{'rigid' if math.isinf(own) else f'{own:.3g} N·m/rad'}){band}",
            informative=not np.any(d.compliant)))
    unmodelled = []
    if np.any(d.compliant):
        from .backlash import path_backlash

        found = path_backlash(margins["loops"], *_backlash_inputs(experiment,
                                                                  margins["loops"], t, path))
        if found is not None:
            out.append(_backlash_finding(found, float(np.max(d.backlash))))
        elif np.any(d.backlash > 0):
            unmodelled.append(f"backlash {np.max(d.backlash):.3g} rad: no margin, the gears' "
                              "loop is unstable without it")
    return out + _beyond_the_margins(d, margins["loops"], experiment.plant.joint_names,
                                     unmodelled)


def _backlash_inputs(experiment, loops, t, path):
    """(the law's voltage limit [V] (inf: none), the switching term's (μ, σ, ρ) or None, the
    path's voltage [V] and each gear's steady torque K ū − B q̇ − J_r q̈ [N·m] at the loops'
    points, the run's tolerance [m]) for :func:`tdbs.backlash.path_backlash`."""
    from .sim.simulate import default_tolerance

    d = experiment.plant.drives
    params = getattr(experiment.controller, "params", None)
    law = ((params.mu, params.sigma, params.rho)
           if all(hasattr(params, key) for key in ("mu", "sigma", "rho")) else None)
    voltages, torques = [], []
    for _, _, at in loops:
        k = int(np.argmin(np.abs(np.asarray(t) - at)))
        u, dq, ddq = ((path["u"][k], path["dq"][k], path["ddq"][k]) if path is not None
                      else (np.zeros(len(d.K)),) * 3)
        voltages.append(np.asarray(u, float))
        torques.append(d.K * u - d.B * dq - d.armature * ddq)
    sim = experiment.config.simulation
    tolerance = (sim.tolerance if sim.tolerance is not None
                 else default_tolerance(experiment.trajectory, sim.duration))
    limited = getattr(params, "voltage_limit", sim.voltage_limit)
    return d.u_max if limited else np.full(len(d.K), np.inf), law, voltages, torques, tolerance


def _beyond_the_margins(d, loops, names, unmodelled) -> list[Finding]:
    """What the margins' linear loop does not hold, said: the PWM quantum as a bounded noise
    (:func:`tdbs.margins.quantisation_bound`, the tip error it may add), and in one line the
    configured elements the margins do not model (a current limit: a saturation; and the
    ``unmodelled`` already found)."""
    from .margins import quantisation_bound

    out = []
    if np.any(d.pwm_step > 0):
        bound = max(quantisation_bound(loop, d.pwm_step, J) for loop, J, _ in loops)
        bits = ", ".join(sorted({str(b) for b in d.pwm_bits if b is not None}))
        out.append(Finding(
            "PWM quantisation", bound, math.nan, math.nan, None, "ok",
            f"pwm_bits {bits} (a quantum of {np.max(d.pwm_step):.3g} V): adds at most "
            f"{bound * 1e3:.3g} mm to the tip error (±half a quantum each period through the "
            "linear loop, docs/theory.md)", informative=True))
    limited = np.flatnonzero(np.isfinite(d.current_limit))
    unmodelled = list(unmodelled)
    if len(limited):
        values = ", ".join(f"{names[j]} {d.current_limit[j]:g} A" for j in limited)
        unmodelled.insert(0, f"current_limit ({values}): a saturation, not in the margins' "
                             "linear loop")
    if unmodelled:
        out.append(Finding("not in the margins", math.nan, math.nan, math.nan, None, "warn",
                           "; ".join(unmodelled) + "; simulate (tdbs run)", informative=True))
    return out


def _backlash_finding(found, own) -> Finding:
    """The backlash margin (:func:`tdbs.backlash.path_backlash`): the width at which the
    exact sampled loop with the gears' dead zones leaves the run's tolerance (docs/beyond.md,
    "A backlash margin")."""
    b, at, cycle, point = found
    if math.isinf(b):
        why = ("no limit cycle for any backlash: the gears' loop is stable at every effective "
               "stiffness (describing function)" if point is None else
               f"any backlash limit-cycles at {cycle.frequency:.0f} Hz, but the exact loop's "
               "cycle keeps the tip within the run's tolerance at every width tried")
        return Finding("gear backlash", own, b, 1.0, at, "ok", why, informative=own == 0)
    margin = 1.0 - own / b
    return Finding(
        "gear backlash", own, b, margin, at, "ok" if margin > 0 else "fail",
        f"any backlash limit-cycles at {cycle.frequency:.0f} Hz (the gears' loop is unstable "
        f"below {cycle.scale:.2f} of their stiffness, describing function), "
        f"{np.max(point.volts_per_rad) * 1e-6:.3g} V per µrad (its exact cycle, unbiased); "
        f"with the path's voltage against u_max and the gears' steady torque the tip leaves "
        f"the run's tolerance at {b:.3g} rad (now {own:.3g} rad)", informative=own == 0)
