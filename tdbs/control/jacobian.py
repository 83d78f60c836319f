r"""Jacobian strategies: how the task-space command ν becomes a joint acceleration command.

- :class:`InverseJacobian`, ``Ĵ⁻¹ ν``: law (34). Square Ĵ only; raises
  :class:`~tdbs.errors.SingularJacobian` when Ĵ is singular or nearly so.
- :class:`TransposeJacobian`, ``Ĵᵀ ν``: law (36), after [19] of the paper; defined everywhere,
  so it passes singular points and serves redundant arms. Note ``Ĵᵀ`` is not an inverse: the
  loop gain becomes ``J Ĵᵀ`` [m²/rad²], so ρ and μ act scaled by it.
- :class:`PseudoInverseJacobian`, ``Ĵ⁺ ν`` (Moore–Penrose, by SVD with a cut-off).
- :class:`DampedLeastSquares`, ``Ĵᵀ (Ĵ Ĵᵀ + λ² I)⁻¹ ν`` (Nakamura & Hanafusa 1986; Wampler 1986),
  with the damping raised as the manipulability w = √det(Ĵ Ĵᵀ) falls below w₀:
  λ² = λ_max² (1 − (w/w₀)²) for w < w₀, else 0 when w₀ is given; a constant λ otherwise.

Each strategy also gives the command with a null-space posture term,
:meth:`JacobianStrategy.with_posture`: ``𝒥 ν + (I − Ĵ# Ĵ) p``. Where 𝒥 is itself the right
inverse Ĵ# (pinv, dls) this is ``p + 𝒥 (ν − Ĵ p)``, one solve instead of two.

The linear algebra calls LAPACK through :mod:`scipy.linalg.lapack` (LU, Cholesky, SVD): on the
2×2 to 7×7 matrices of an arm, numpy.linalg's per-call overhead costs more than the arithmetic
(docs/performance.md).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterLocked, SingularJacobian

__all__ = ["JacobianStrategy", "InverseJacobian", "TransposeJacobian",
           "PseudoInverseJacobian", "DampedLeastSquares", "make_strategy", "singular_jacobian",
           "STRATEGIES"]

_dgesv = _dgetrf = _dgetri = _dposv = _dgesdd = _dgelss = _dgelss_lwork = None


def _load_lapack() -> None:
    """Bind the LAPACK routines, importing scipy.linalg on first use: 0.18 s that the CLI,
    the sweep's processes and every run on the compiled kernel (which never calls them) need
    not pay."""
    global _dgesv, _dgetrf, _dgetri, _dposv, _dgesdd, _dgelss, _dgelss_lwork
    if _dgesdd is None:
        from scipy.linalg import lapack

        _dgesv, _dgetrf, _dgetri = lapack.dgesv, lapack.dgetrf, lapack.dgetri
        _dposv, _dgesdd = lapack.dposv, lapack.dgesdd
        _dgelss, _dgelss_lwork = lapack.dgelss, lapack.dgelss_lwork


class _MinimumNorm:
    r"""``J⁺ b`` as the minimum-norm least-squares solution (LAPACK dgelss, by SVD): singular
    values ≤ ``rcond``·σ_max count as zero, exactly numpy.linalg.pinv's cut-off, in one call.
    Work sizes and the right-hand-side buffer are kept per shape of J."""

    def __init__(self, rcond: float):
        self.rcond = float(rcond)
        self._work = {}

    def __getstate__(self):      # the buffers hold a view of each other: a copy makes them anew
        return {"rcond": self.rcond, "_work": {}}

    def _buffer(self, m, n):
        work = self._work.get((m, n))
        if work is None:
            if _dgelss is None:
                _load_lapack()
            rhs = np.zeros(max(m, n))
            work = self._work[(m, n)] = (rhs, rhs[:m], max(int(_dgelss_lwork(m, n, 1)[0]), 1))
        return work

    def _solve(self, J, rhs, head, lwork) -> np.ndarray:
        _, x, _, _, _, info = _dgelss(J, rhs, cond=self.rcond, lwork=lwork)  # copies rhs
        if info != 0:
            return np.linalg.pinv(J, rcond=self.rcond) @ head
        return x[:J.shape[1]]

    def __call__(self, J, b) -> np.ndarray:
        rhs, head, lwork = self._buffer(*J.shape)
        head[...] = b
        return self._solve(J, rhs, head, lwork)

    def residual(self, J, b, x0) -> np.ndarray:
        """J⁺ (b − J x₀)."""
        rhs, head, lwork = self._buffer(*J.shape)
        np.subtract(b, J.dot(x0), out=head)
        return self._solve(J, rhs, head, lwork)


def _pinv(J, rcond):
    """The Moore–Penrose inverse J⁺ (n, m) by SVD, the cut-off of numpy.linalg.pinv."""
    if _dgesdd is None:
        _load_lapack()
    U, s, Vt, info = _dgesdd(J, compute_uv=1, full_matrices=0)
    if info != 0:
        return np.linalg.pinv(J, rcond=rcond)
    large = s > rcond * s[0]
    inv = np.zeros_like(s)
    np.divide(1.0, s, out=inv, where=large)
    return (Vt.T * inv).dot(U.T)


def _small_inverse(J):
    """(adj J, det J, ‖J‖₁) of a 2×2 or 3×3 matrix, as nested lists and floats."""
    if J.shape[0] == 2:
        (a, b), (c, d) = J.tolist()
        return [[d, -b], [-c, a]], a * d - b * c, max(abs(a) + abs(c), abs(b) + abs(d))
    (a, b, c), (d, e, f), (g, h, i) = J.tolist()
    adj = [[e * i - f * h, c * h - b * i, b * f - c * e],
           [f * g - d * i, a * i - c * g, c * d - a * f],
           [d * h - e * g, b * g - a * h, a * e - b * d]]
    det = a * adj[0][0] + b * adj[1][0] + c * adj[2][0]
    norm = max(abs(a) + abs(d) + abs(g), abs(b) + abs(e) + abs(h), abs(c) + abs(f) + abs(i))
    return adj, det, norm


def _rcond_of(adj, det, norm) -> float:
    """1/(‖J‖₁‖J⁻¹‖₁) = |det J| / (‖J‖₁ ‖adj J‖₁); 0 for a singular J."""
    if det == 0.0 or norm == 0.0 or not math.isfinite(det):
        return 0.0
    if len(adj) == 2:
        (a, b), (c, d) = adj
        norm_adj = max(abs(a) + abs(c), abs(b) + abs(d))
    else:
        (a, b, c), (d, e, f), (g, h, i) = adj
        norm_adj = max(abs(a) + abs(d) + abs(g), abs(b) + abs(e) + abs(h),
                       abs(c) + abs(f) + abs(i))
    return abs(det) / (norm * norm_adj)


class JacobianStrategy:
    """Maps ν [m/s²] (shape (m,)) to a joint acceleration command [rad/s²] (shape (n,)).

    A strategy's options are fixed when it is built (setting one raises ParameterLocked).
    Subclasses declare ``name`` (the registry key), ``option_names`` (their constructor's
    options) and ``config_options`` (run-config key → option, for tdbs.config).
    """

    name = ""
    #: the constructor's options, as read back by :attr:`options`
    option_names: tuple[str, ...] = ()
    #: run-config key of TDCBacksteppingConfig → constructor option
    config_options: dict[str, str] = {}

    def __setattr__(self, name, value):
        if name in type(self).option_names and name in self.__dict__:
            raise ParameterLocked(
                f"the {self.name} strategy's {name} is fixed when it is built",
                hint=f"build another: make_strategy('{self.name}', {name}=...), and a "
                     f"controller with it: controller.with_params(jacobian_options=...)")
        object.__setattr__(self, name, value)

    @property
    def options(self) -> dict:
        """The options this strategy was built with (``make_strategy(name, **options)``)."""
        return {name: getattr(self, name) for name in self.option_names}

    def check_shape(self, m: int, n: int) -> None:
        """Raise ValueError if this strategy cannot serve an m×n Jacobian."""

    def __call__(self, J: np.ndarray, nu: np.ndarray, t: float = 0.0) -> np.ndarray:
        raise NotImplementedError

    def generalized_inverse(self, J: np.ndarray) -> np.ndarray:
        """The right inverse J# whose null-space projector I − J# J carries a posture term.

        The Moore–Penrose inverse by default (for the transpose law too, since Ĵᵀ has no
        null-space projector of its own).
        """
        return _pinv(J, 1e-15)

    def with_posture(self, J: np.ndarray, nu: np.ndarray, posture: np.ndarray,
                     t: float = 0.0) -> np.ndarray:
        """``𝒥 ν + (I − J# J) posture``: the command plus a posture acceleration [rad/s²]
        projected into the null space of J (J# of :meth:`generalized_inverse`)."""
        return self(J, nu, t) + (posture - self.generalized_inverse(J).dot(J.dot(posture)))


class InverseJacobian(JacobianStrategy):
    """``Ĵ⁻¹ ν``, refused when the reciprocal condition number falls below ``rcond``.

    The solution is by LU (LAPACK dgesv). The reciprocal condition number is that of the
    1-norm, 1/(‖Ĵ‖₁‖Ĵ⁻¹‖₁), exact: for 2×2 and 3×3 Jacobians (planar arms) from the adjugate
    (Ĵ⁻¹ = adj Ĵ / det Ĵ) in a few float operations, for larger ones from Ĵ⁻¹ out of the LU
    factors (LAPACK dgetri), as the compiled kernel computes it.
    """

    name = "inverse"
    option_names = ("rcond",)
    config_options = {"singular_rcond": "rcond"}

    def __init__(self, rcond: float = 1e-3):
        self.rcond = float(rcond)

    def check_shape(self, m, n):
        if m != n:
            raise ValueError(f"the inverse strategy needs a square Jacobian, this one is {m}×{n}:"
                             " use 'pinv', 'dls' or 'transpose'")

    def reciprocal_condition(self, J, lu=None, piv=None) -> float:
        """1/(‖J‖₁‖J⁻¹‖₁) (``lu``, ``piv``: J's LU factors, if at hand)."""
        if J.shape[0] <= 3:
            return _rcond_of(*_small_inverse(J))
        _load_lapack()
        if lu is None:
            lu, piv, info = _dgetrf(J)
            if info != 0:
                return 0.0
        inverse, info = _dgetri(lu, piv)
        if info != 0 or not np.all(np.isfinite(inverse)):
            return 0.0
        norm, norm_inv = np.abs(J).sum(axis=0).max(), np.abs(inverse).sum(axis=0).max()
        return 0.0 if norm == 0.0 else float(1.0 / (norm * norm_inv))

    def __call__(self, J, nu, t=0.0):
        if _dgesv is None:  # an unpickled instance, in a fresh process
            _load_lapack()
        lu, piv, x, info = _dgesv(J, nu)
        rcond = 0.0 if info != 0 else self.reciprocal_condition(J, lu, piv)
        if rcond < self.rcond:
            raise singular_jacobian(rcond, self.rcond, t)
        return x


def singular_jacobian(rcond: float, limit: float, t: float) -> SingularJacobian:
    """The error of the inverse strategy at a singular Ĵ (:meth:`SingularJacobian.of_inverse`,
    which the compiled backend raises too)."""
    return SingularJacobian.of_inverse(rcond, limit, t)


class TransposeJacobian(JacobianStrategy):
    """``Ĵᵀ ν``, law (36)."""

    name = "transpose"

    def __call__(self, J, nu, t=0.0):
        return J.T.dot(nu)


class PseudoInverseJacobian(JacobianStrategy):
    """``Ĵ⁺ ν``; singular values below ``rcond``·σ_max are dropped."""

    name = "pinv"
    option_names = ("rcond",)
    config_options = {"pinv_rcond": "rcond"}

    def __init__(self, rcond: float = 1e-6):
        self.rcond = float(rcond)
        self._solve = _MinimumNorm(self.rcond)

    def __call__(self, J, nu, t=0.0):
        return self._solve(J, nu)

    def generalized_inverse(self, J):
        return _pinv(J, self.rcond)

    def with_posture(self, J, nu, posture, t=0.0):
        ddq = self._solve.residual(J, nu, posture)
        ddq += posture
        return ddq


class DampedLeastSquares(JacobianStrategy):
    """``Ĵᵀ (Ĵ Ĵᵀ + λ² I)⁻¹ ν`` with constant or manipulability-dependent damping.

    Args:
        damping: λ (constant), or λ_max when ``manipulability_threshold`` is set [m/rad·…,
            the units of Ĵ].
        manipulability_threshold: w₀; None for constant damping.

    The system is solved by Cholesky (LAPACK dposv): Ĵ Ĵᵀ + λ² I is symmetric positive
    definite whenever λ > 0 or Ĵ has full row rank; otherwise numpy.linalg.solve decides.
    """

    name = "dls"
    option_names = ("damping", "manipulability_threshold")
    config_options = {"damping": "damping",
                      "manipulability_threshold": "manipulability_threshold"}

    def __init__(self, damping: float = 0.05, manipulability_threshold: float | None = None):
        self.damping = float(damping)
        self.manipulability_threshold = (None if manipulability_threshold is None
                                         else float(manipulability_threshold))
        self._eye = {}

    def damping_squared(self, JJt: np.ndarray) -> float:
        w0 = self.manipulability_threshold
        if w0 is None:
            return self.damping**2
        w = math.sqrt(max(_det(JJt), 0.0))
        return 0.0 if w >= w0 else self.damping**2 * (1.0 - (w / w0) ** 2)

    def _damped(self, J) -> np.ndarray:
        """Ĵ Ĵᵀ + λ² I, a fresh (m, m) array."""
        A = J.dot(J.T)
        constant = self.manipulability_threshold is None
        key = (A.shape[0], self.damping, constant)
        eye = self._eye.get(key)
        if eye is None:  # λ² I for constant damping, I for the manipulability-dependent one
            eye = self._eye[key] = np.eye(key[0]) * (self.damping**2 if constant else 1.0)
        if constant:
            A += eye
        else:
            lam2 = self.damping_squared(A)
            if lam2:
                A += lam2 * eye
        return A

    def _solve(self, J, b):
        if _dposv is None:  # an unpickled instance, in a fresh process
            _load_lapack()
        A = self._damped(J)
        _, y, info = _dposv(A, b)
        if info != 0:
            y = np.linalg.solve(A, b)
        return J.T.dot(y)

    def __call__(self, J, nu, t=0.0):
        return self._solve(J, nu)

    def generalized_inverse(self, J):
        return J.T @ np.linalg.inv(self._damped(J))

    def with_posture(self, J, nu, posture, t=0.0):
        ddq = self._solve(J, nu - J.dot(posture))
        ddq += posture
        return ddq


def _det(A) -> float:
    """det A of a small square matrix (closed form up to 3×3)."""
    m = A.shape[0]
    if m == 1:
        return float(A[0, 0])
    if m == 2:
        (a, b), (c, d) = A.tolist()
        return a * d - b * c
    if m == 3:
        (a, b, c), (d, e, f), (g, h, i) = A.tolist()
        return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return float(np.linalg.det(A))


#: the one registry of strategies: name → class. The run config's accepted names and options
#: are derived from it (tdbs.config); docs/architecture.md says how to add one.
STRATEGIES = {
    "inverse": InverseJacobian,
    "transpose": TransposeJacobian,
    "pinv": PseudoInverseJacobian,
    "dls": DampedLeastSquares,
}


def make_strategy(name: str, **options) -> JacobianStrategy:
    """Build a strategy by name with its options (unknown options are a TypeError)."""
    try:
        cls = STRATEGIES[name]
    except KeyError:
        raise ValueError(f"unknown Jacobian strategy '{name}', choose from "
                         f"{', '.join(STRATEGIES)}") from None
    return cls(**options)
