r"""The time-delay condition over what was identified: ρ(I − M) with a stated confidence.

When the controller's model is an identified folder (``estimate:``, with its
``identification.json``), the true arm is not known, but the identification says where its
parameters lie: φ ~ N(φ̂, cov) (:mod:`tdbs.identify.fit`, step 4; the unseen directions have
no spread and stay at the values written). For each of ``count`` seeded samples φ_s of that
set, the condition of docs/theory.md is evaluated along the path with the sample as the arm
and the identified folder as the controller's model:

.. math::  \rho_s = \max_k \rho\bigl(I - (K_s^{-1} D_s(q_k))^{-1}\, \hat K^{-1} \hat D(q_k)\bigr)

(M = D⁻¹ K K̂⁻¹ D̂; only K⁻¹D enters, so the scale K₁ drops out). The reported bound is the
``level`` quantile of ρ_s: "ρ(I − M) ≤ 0.31 with 95 % confidence". D_s(q) is linear in φ,
so it is one contraction of a basis evaluated once per path point (Pinocchio's joint-torque
regressor at q̈ = e_j, gravity taken out) with all the samples at once.

The task-space gain sym(J 𝒥(Ĵ)) depends on the kinematics only, which the identification
takes from the nominal unchanged: it is the same for every sample.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import IdentificationError

__all__ = ["Confidence", "tde_confidence", "read_identification"]


@dataclass(frozen=True)
class Confidence:
    """ρ(I − M) over the identified parameters' confidence set.

    Attributes:
        bound: the ``level`` quantile of the worst ρ along the path, over the samples.
        level: the confidence [0, 1]; count: the number of samples; seed: their seed.
        worst: the largest over the samples; at_estimate: ρ at φ̂ itself (≈ 0).
        radii: each sample's worst ρ along the path, shape (count,).
    """

    bound: float
    level: float
    count: int
    seed: int
    worst: float
    at_estimate: float
    radii: np.ndarray

    def text(self) -> str:
        return (f"ρ(I − M) ≤ {self.bound:.3g} with {100 * self.level:g} % confidence "
                f"({self.count} samples of the identified parameters; largest "
                f"{self.worst:.3g})")


def read_identification(folder) -> dict | None:
    """The content of ``folder/identification.json``, or None when there is none.

    Raises:
        IdentificationError: the file is there but cannot be read or lacks the covariance.
    """
    path = Path(folder) / "identification.json"
    if not path.exists():
        return None
    try:
        report = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise IdentificationError(f"cannot be read: {exc}", file=path) from None
    for key in ("parameters", "covariance", "K_N_m_per_V"):
        if key not in report:
            raise IdentificationError(f"has no '{key}'", file=path,
                                      hint="write it again with tdbs identify")
    return report


def _basis(robot, links, Q) -> np.ndarray:
    """∂(D(q)) / ∂(link parameters, armature) at each row of Q: shape (N, n, n, 10n + n)."""
    import pinocchio as pin

    n = robot.n
    zero = np.zeros(n)
    data = robot.model.createData()
    out = np.zeros((len(Q), n, n, 10 * n + n))
    for k, q in enumerate(Q):
        gravity = pin.computeJointTorqueRegressor(robot.model, data, q, zero, zero)
        for j in range(n):
            out[k, :, j, :10 * n] = pin.computeJointTorqueRegressor(
                robot.model, data, q, zero, np.eye(n)[j]) - gravity
            out[k, j, j, 10 * n + j] = 1.0
    return out


def tde_confidence(identified, report: dict, model_of, K_hat, Q, *, count: int = 200,
                   level: float = 0.95, seed: int = 0) -> Confidence:
    """:class:`Confidence` of the module docstring.

    Args:
        identified: the identified robot (its kinematics and parameter layout).
        report: its ``identification.json`` (:func:`read_identification`).
        model_of: q → D̂(q) [kg·m²] the controller uses; K_hat: its K̂ [N·m/V].
        Q: the path's configurations [rad], shape (N, n).
    """
    from .regressor import layout

    ratios = bool(report.get("settings", {}).get("ratios_identified", False))
    lay = layout(identified, ratios)
    params = report["parameters"]
    missing = [name for name in lay.names if name not in params]
    if missing:
        raise IdentificationError("identification.json does not hold the parameters of this "
                                  "robot: " + ", ".join(missing[:5]))
    value = np.array([params[name]["value"] for name in lay.names])
    cov = np.asarray(report["covariance"], dtype=float)
    n = lay.n
    K_nominal = np.array([report["K_N_m_per_V"][j] for j in lay.joints])
    rng = np.random.default_rng(seed)
    # a factor of cov (positive semi-definite: zero on the unseen directions)
    w, V = np.linalg.eigh(0.5 * (cov + cov.T))
    factor = V * np.sqrt(np.clip(w, 0.0, None))
    draws = value + rng.standard_normal((count, lay.size)) @ factor.T
    phi = np.vstack([value, draws])
    dynamic = list(range(lay.links_size)) + [lay.drive_index("Ia", i) for i in range(n)]
    basis = _basis(identified, lay.links, Q)                            # (N, n, n, P)
    D = np.einsum("kijp,sp->skij", basis, phi[:, dynamic])              # (S, N, n, n)
    if ratios:
        kappa = np.column_stack([np.ones(len(phi))]
                                + [phi[:, lay.ratio_index(i)] for i in range(1, n)])
        K = K_nominal[0] * kappa                                          # (S, n)
    else:
        K = np.tile(K_nominal, (len(phi), 1))
    KinvD = D / K[:, None, :, None]
    KinvD_hat = np.array([model_of(q) for q in Q]) / np.asarray(K_hat, dtype=float)[:, None]
    M = np.linalg.solve(KinvD, KinvD_hat[None])                         # (S, N, n, n)
    radius = np.abs(np.linalg.eigvals(np.eye(n) - M)).max(axis=-1).max(axis=-1)
    radii = radius[1:]
    return Confidence(float(np.quantile(radii, level)), float(level), int(count), int(seed),
                      float(radii.max()), float(radius[0]), radii)
