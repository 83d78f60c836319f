r"""Physically consistent inertial parameters: the log-Cholesky parametrisation.

A body's 10 parameters π = (m, h, I) (h = m c, I about the origin) are physically consistent
(a positive mass distribution: m > 0, the inertia about the centre of mass positive definite
and satisfying the triangle inequalities) exactly when its 4×4 pseudo-inertia

.. math::  J = \begin{pmatrix} \Sigma & h \\ h^T & m \end{pmatrix}, \qquad
           \Sigma = \tfrac12 \operatorname{tr}(I)\,\mathbb 1 - I

is positive definite (Wensing, Kim, Slotine, RA-L 2018). Writing J = U Uᵀ with

.. math::  U = e^{\alpha}\begin{pmatrix} e^{d_1} & s_{12} & s_{13} & t_1 \\
                                          0 & e^{d_2} & s_{23} & t_2 \\
                                          0 & 0 & e^{d_3} & t_3 \\ 0 & 0 & 0 & 1\end{pmatrix}

maps every θ = (α, d₁, d₂, d₃, s₁₂, s₂₃, s₁₃, t₁, t₂, t₃) ∈ ℝ¹⁰ to a consistent body and back
(Rucker and Wensing, "Smooth parameterization of rigid-body inertia", RA-L 2022): a fit over θ
cannot leave the physical set, so every result is a valid URDF.
"""

from __future__ import annotations

import numpy as np

__all__ = ["pseudo_inertia", "from_pseudo_inertia", "to_log_cholesky", "from_log_cholesky",
           "log_cholesky_jacobian", "is_consistent"]

#: where each θ entry past α and the d's sits in U: s₁₂, s₂₃, s₁₃, t₁, t₂, t₃
_OFF_DIAGONAL = ((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))


def pseudo_inertia(pi) -> np.ndarray:
    """J (4×4) of π = (m, mcx, mcy, mcz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz) [kg, kg·m, kg·m²]."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = np.asarray(pi, dtype=float)
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J[:3, 3] = J[3, :3] = (hx, hy, hz)
    J[3, 3] = m
    return J


def from_pseudo_inertia(J) -> np.ndarray:
    """π of a pseudo-inertia J (the inverse of :func:`pseudo_inertia`)."""
    sigma = J[:3, :3]
    inertia = np.trace(sigma) * np.eye(3) - sigma
    return np.array([J[3, 3], *J[:3, 3], inertia[0, 0], inertia[0, 1], inertia[1, 1],
                     inertia[0, 2], inertia[1, 2], inertia[2, 2]])


def from_log_cholesky(theta) -> np.ndarray:
    """π of θ (always consistent)."""
    U = _factor(theta)
    return from_pseudo_inertia(U @ U.T)


def _factor(theta) -> np.ndarray:
    a, d1, d2, d3, s12, s23, s13, t1, t2, t3 = np.asarray(theta, dtype=float)
    return np.exp(a) * np.array([[np.exp(d1), s12, s13, t1],
                                 [0.0, np.exp(d2), s23, t2],
                                 [0.0, 0.0, np.exp(d3), t3],
                                 [0.0, 0.0, 0.0, 1.0]])


def log_cholesky_jacobian(theta) -> np.ndarray:
    """∂π/∂θ (10×10, column k the derivative by θ_k) of :func:`from_log_cholesky`: π is
    linear in J = U Uᵀ, so each column is π of dJ = dU Uᵀ + U dUᵀ, with dU = U for α,
    e^α e^{d_i} at (i, i) for d_i and e^α at its place for s and t."""
    theta = np.asarray(theta, dtype=float)
    U = _factor(theta)
    scale = np.exp(theta[0])
    out = np.empty((10, 10))
    for k in range(10):
        if k == 0:
            dU = U
        else:
            dU = np.zeros((4, 4))
            if k <= 3:
                dU[k - 1, k - 1] = U[k - 1, k - 1]
            else:
                dU[_OFF_DIAGONAL[k - 4]] = scale
        dJ = dU @ U.T
        out[:, k] = from_pseudo_inertia(dJ + dJ.T)
    return out


def to_log_cholesky(pi) -> np.ndarray:
    """θ of a consistent π (its pseudo-inertia positive definite).

    Raises:
        ValueError: π is not physically consistent.
    """
    J = pseudo_inertia(pi)
    flip = np.eye(4)[::-1]
    try:  # J = U Uᵀ, U upper triangular: the Cholesky factor of J with rows and columns reversed
        L = np.linalg.cholesky(flip @ J @ flip)
    except np.linalg.LinAlgError:
        raise ValueError("the parameters are not physically consistent (pseudo-inertia not "
                         "positive definite)") from None
    U = flip @ L @ flip
    a = np.log(U[3, 3])
    V = U / U[3, 3]
    return np.array([a, np.log(V[0, 0]), np.log(V[1, 1]), np.log(V[2, 2]), V[0, 1], V[1, 2],
                     V[0, 2], V[0, 3], V[1, 3], V[2, 3]])


def is_consistent(pi, tol: float = 0.0) -> bool:
    """Whether π is a physical body: its pseudo-inertia's smallest eigenvalue above ``tol``."""
    return bool(np.linalg.eigvalsh(pseudo_inertia(pi))[0] > tol)
