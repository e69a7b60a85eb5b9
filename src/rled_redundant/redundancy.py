"""Redundancy resolution: the pseudo-inverse (eq. 4), the null-space projector and the
subtask vectors g(q) of section 7 with their time derivatives ġ.

A subtask is any object with ``evaluate(model, q, q̇) -> (g, ġ)``; the three of the
paper are :class:`NoSubtask` (g1 = 0), :class:`ManipulabilityGradient` (g2, eq. 48) and
:class:`LinearSubtask` (g3, eq. 49 in two readings, see :func:`paper_case3`).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from ._numba import law
from ._products import cross3, dot, mm, mv
from .exceptions import ParameterError, SingularConfigurationError

__all__ = [
    "gram_inverse",
    "pseudo_inverse",
    "pseudo_inverse_rate",
    "null_projector",
    "Subtask",
    "NoSubtask",
    "ManipulabilityGradient",
    "LinearSubtask",
    "Case3Variant",
    "paper_case3",
    "JointLimitAvoidance",
    "CallableSubtask",
    "manipulability",
    "manipulability_gradient",
    "gram_inverse_law",
    "small_symmetric_inverse",
    "pseudo_inverse_rate_law",
    "MANIPULABILITY_FLOOR",
]

#: det(J Jᵀ) / (tr(J Jᵀ)/m)^m below which J Jᵀ counts as singular for m ≤ 3 (a condition number
#: of J Jᵀ past about 1e12 for m = 2): the inverse would carry no correct digits.
GRAM_TOLERANCE = 1e-12


def gram_inverse(J: np.ndarray) -> np.ndarray:
    """``(J Jᵀ)⁻¹``; closed form for m ≤ 3 (a NumPy solve costs more than the arithmetic)."""
    J = np.ascontiguousarray(J, dtype=float)
    try:
        Ainv, regular = gram_inverse_law(J)
    except np.linalg.LinAlgError:
        regular = False
    if not regular:
        raise SingularConfigurationError(_singular_message(manipulability(J)))
    return Ainv


@law
def gram_inverse_law(J: np.ndarray) -> tuple[np.ndarray, bool]:
    """``((J Jᵀ)⁻¹, regular)``: closed forms for m ≤ 3, where ``regular`` says that J Jᵀ is
    numerically invertible — det(J Jᵀ) > GRAM_TOLERANCE (tr(J Jᵀ)/m)^m, a bound relative to the
    arm's size (det/(tr/m)^m ≤ 1, with equality when all singular values of J are equal); an LU
    solve for m > 3, which raises ``numpy.linalg.LinAlgError`` if J Jᵀ is exactly singular."""
    A = mm(J, J.T)
    m = A.shape[0]
    if m == 2 or m == 3:
        inv, det = small_symmetric_inverse(A)
        if m == 2:
            scale = 0.5 * (A[0, 0] + A[1, 1])
            return inv, det > GRAM_TOLERANCE * scale * scale
        scale = (A[0, 0] + A[1, 1] + A[2, 2]) / 3.0
        return inv, det > GRAM_TOLERANCE * scale * scale * scale
    return np.ascontiguousarray(np.linalg.solve(A, np.eye(m))), True


@law
def small_symmetric_inverse(A: np.ndarray) -> tuple[np.ndarray, float]:
    """``(A⁻¹, det A)`` of a symmetric 2×2 or 3×3 A in closed form (the adjugate over the
    determinant): a LAPACK call from compiled code costs more than this arithmetic."""
    if A.shape[0] == 2:
        a, b, d = A[0, 0], A[0, 1], A[1, 1]
        det = a * d - b * b
        inv = np.empty((2, 2))
        inv[0, 0], inv[0, 1], inv[1, 0], inv[1, 1] = d / det, -b / det, -b / det, a / det
        return inv, det
    adj = np.empty((3, 3))  # rows: cofactors of a symmetric A
    adj[0], adj[1], adj[2] = cross3(A[1], A[2]), cross3(A[2], A[0]), cross3(A[0], A[1])
    det = dot(A[0], adj[0])
    return adj / det, det


def _singular_message(det: float) -> str:
    return (f"det(J Jᵀ) = {det:.3g}: the task Jacobian is singular here, J⁺ (eq. 4) does not exist. "
            f"Keep the arm away from singular configurations (e.g. start elsewhere, or use the "
            f"manipulability subtask).")


def pseudo_inverse(J: np.ndarray, gram_inv: np.ndarray | None = None) -> np.ndarray:
    """``J⁺ = Jᵀ (J Jᵀ)⁻¹`` (eq. 4); ``J J⁺ = I_m`` (eq. 5)."""
    return J.T @ (gram_inverse(J) if gram_inv is None else gram_inv)


def pseudo_inverse_rate(J: np.ndarray, Jdot: np.ndarray, Jpinv: np.ndarray,
                        gram_inv: np.ndarray | None = None) -> np.ndarray:
    """d(J⁺)/dt in closed form (:func:`pseudo_inverse_rate_law`)."""
    Ainv = gram_inverse(J) if gram_inv is None else gram_inv
    c = np.ascontiguousarray
    return pseudo_inverse_rate_law(c(J, dtype=float), c(Jdot, dtype=float), c(Jpinv, dtype=float), c(Ainv, dtype=float))


@law
def pseudo_inverse_rate_law(J: np.ndarray, Jdot: np.ndarray, Jpinv: np.ndarray, gram_inv: np.ndarray) -> np.ndarray:
    """d(J⁺)/dt: with ``A = J Jᵀ``, ``d/dt[Jᵀ A⁻¹] = J̇ᵀ A⁻¹ − J⁺ (J̇ Jᵀ + J J̇ᵀ) A⁻¹``."""
    JdJt = mm(Jdot, J.T)
    return mm(Jdot.T - mm(Jpinv, JdJt + JdJt.T), gram_inv)


@law
def null_projector(J: np.ndarray, Jpinv: np.ndarray) -> np.ndarray:
    """``I_n − J⁺ J``: maps joint velocities into the null space of J (eqs. 12, 15)."""
    return np.eye(J.shape[1]) - mm(Jpinv, J)


def manipulability(J: np.ndarray) -> float:
    """``det(J Jᵀ)`` (the square of Yoshikawa's manipulability)."""
    return float(np.linalg.det(J @ J.T))


class Subtask(Protocol):
    """A subtask vector field: ``evaluate(model, q, v) -> (g, ġ)`` [rad/s, rad/s²]."""

    def evaluate(self, model, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

    def to_dict(self) -> dict: ...


@dataclass(frozen=True)
class NoSubtask:
    """Case 1: ``g = 0``."""

    def evaluate(self, model, q, v):
        z = np.zeros(q.shape)
        return z, z

    def to_dict(self) -> dict:
        return {"kind": "none"}


@dataclass(frozen=True, kw_only=True)
class ManipulabilityGradient:
    """Case 2, eq. 48: ``g = k ∂det(J Jᵀ)/∂q``, analytic, with its exact rate.

    With ``A = J Jᵀ``, ``P = A⁻¹ J`` and ``H_k = ∂J/∂q_k``:
    ``g_k = 2k det(A) ⟨P, H_k⟩``; differentiating,
    ``ġ_k = 2k [ḋet ⟨P, H_k⟩ + det (⟨Ṗ, H_k⟩ + ⟨P, Ḣ_k⟩)]`` with
    ``ḋet = 2 det ⟨P, J̇⟩`` and ``Ṗ = A⁻¹ (J̇ − Ȧ P)``.

    Attributes:
        gain: k [rad/s per unit of det(JJᵀ)/rad]; the paper uses 1.
    """

    gain: float = 1.0

    def evaluate(self, model, q, v):
        J, H, Hd = model.jacobian_derivatives(q, v)
        g, gdot, det = manipulability_gradient(J, H, Hd, np.asarray(v, dtype=float), float(self.gain))
        if not det > MANIPULABILITY_FLOOR:
            raise SingularConfigurationError(
                f"det(J Jᵀ) = {det:.3g} at q = {q}: the arm is at a singularity, the manipulability "
                f"gradient is undefined there. Start from a configuration away from it."
            )
        return g, gdot

    def to_dict(self) -> dict:
        return {"kind": "manipulability", "gain": self.gain}


#: Below this det(J Jᵀ) the manipulability gradient counts as undefined (a singularity).
MANIPULABILITY_FLOOR = 1e-14


@law
def _gram_solve(A, Ainv, small, B):
    """A⁻¹ B for :func:`manipulability_gradient`: by the closed-form inverse ``Ainv`` when
    ``small`` (m ≤ 3), else by LAPACK's solve."""
    if small:
        return mm(Ainv, B)
    return np.ascontiguousarray(np.linalg.solve(A, B))


@law
def manipulability_gradient(J: np.ndarray, H: np.ndarray, Hd: np.ndarray, v: np.ndarray,
                            gain: float) -> tuple[np.ndarray, np.ndarray, float]:
    """``(g, ġ, det(J Jᵀ))`` of eq. 48 (see :class:`ManipulabilityGradient`) from J, H = ∂J/∂q
    and Ḣ; g and ġ are zeros when det ≤ :data:`MANIPULABILITY_FLOOR`. A⁻¹ and det A come in
    closed form for m ≤ 3 (:func:`small_symmetric_inverse`), from LAPACK beyond."""
    m, n = J.shape
    Jdot = np.zeros((m, n))  # J̇ = Σ_k H_k q̇_k
    for i in range(m):
        for j in range(n):
            for k in range(n):
                Jdot[i, j] += H[i, j, k] * v[k]
    A = mm(J, J.T)
    small = m == 2 or m == 3
    if small:
        Ainv, det = small_symmetric_inverse(A)
    else:
        Ainv, det = A, np.linalg.det(A)  # (Ainv unused)
    if not det > MANIPULABILITY_FLOOR:
        return np.zeros(n), np.zeros(n), det
    P = _gram_solve(A, Ainv, small, J)
    Adot = mm(Jdot, J.T)
    Adot = Adot + Adot.T
    Pdot = _gram_solve(A, Ainv, small, Jdot - mm(Adot, P))
    det_dot = 2.0 * det * np.sum(P * Jdot)
    products = np.zeros((3, n))  # one array: a small array costs more to allocate than to fill
    PH, PdotH, PHdot = products[0], products[1], products[2]  # ⟨P, H_k⟩, ⟨Ṗ, H_k⟩, ⟨P, Ḣ_k⟩
    for i in range(m):
        for j in range(n):
            for k in range(n):
                PH[k] += P[i, j] * H[i, j, k]
                PdotH[k] += Pdot[i, j] * H[i, j, k]
                PHdot[k] += P[i, j] * Hd[i, j, k]
    g = 2.0 * gain * det * PH
    gdot = 2.0 * gain * (det_dot * PH + det * (PdotH + PHdot))
    return g, gdot, det


@dataclass(frozen=True, kw_only=True, eq=False)
class LinearSubtask:
    """``g = K q + b``, ``ġ = K q̇``."""

    matrix: np.ndarray
    offset: np.ndarray | None = None
    label: str = "linear"

    def __post_init__(self) -> None:
        K = np.atleast_2d(np.asarray(self.matrix, dtype=float))
        if K.shape[0] != K.shape[1]:
            raise ParameterError(f"LinearSubtask.matrix must be square (n×n), got {K.shape}.")
        K.setflags(write=False)
        object.__setattr__(self, "matrix", K)
        b = np.zeros(K.shape[0]) if self.offset is None else np.asarray(self.offset, dtype=float)
        object.__setattr__(self, "offset", b)

    def evaluate(self, model, q, v):
        return linear_subtask(self.matrix, self.offset, np.asarray(q, dtype=float), np.asarray(v, dtype=float))

    def to_dict(self) -> dict:
        return {"kind": "linear", "label": self.label, "matrix": self.matrix.tolist(), "offset": self.offset.tolist()}


@law
def linear_subtask(matrix: np.ndarray, offset: np.ndarray, q: np.ndarray, v: np.ndarray):
    """``(g, ġ) = (K q + b, K q̇)`` of :class:`LinearSubtask`."""
    return mv(matrix, q) + offset, mv(matrix, v)


class Case3Variant(enum.Enum):
    """The two readings of the paper's case 3 (they disagree, see docs/paper-fidelity.md)."""

    TEXT = "text"
    """As printed: ``g = −2(q3 − q2 + 0.5 q1) [1, −1, 1]ᵀ``."""
    GRADIENT = "gradient"
    """The true negative gradient of eq. 49: ``g = −2(q3 − q2 + 0.5 q1) [0.5, −1, 1]ᵀ``."""


def paper_case3(variant: Case3Variant = Case3Variant.TEXT) -> LinearSubtask:
    """Case 3: eq. 49, ``f = ((q3 − 0.5 q2) − 0.5 (q2 − q1))² = (q3 − q2 + 0.5 q1)²``."""
    s = np.array([0.5, -1.0, 1.0])  # f = (s·q)²
    direction = np.array([1.0, -1.0, 1.0]) if Case3Variant(variant) is Case3Variant.TEXT else s
    return LinearSubtask(matrix=-2.0 * np.outer(direction, s), label=f"case3_{Case3Variant(variant).value}")


@dataclass(frozen=True, kw_only=True, eq=False)
class JointLimitAvoidance:
    """``g = −k ∇w`` with ``w = (1/2n) Σ ((q_i − q̄_i)/(q_max,i − q_min,i))²``: pulls each
    joint towards the middle of its range."""

    gain: float = 1.0

    def evaluate(self, model, q, v):
        lo, hi = model.lower_limits, model.upper_limits
        if not self.applies_to(model):
            raise ParameterError(
                "JointLimitAvoidance needs finite joint limits in the URDF for every joint; "
                f"got lower {lo.tolist()} and upper {hi.tolist()}."
            )
        return joint_limit_subtask(lo, hi, float(self.gain), np.asarray(q, dtype=float), np.asarray(v, dtype=float))

    @staticmethod
    def applies_to(model) -> bool:
        """Whether every joint of ``model`` has finite limits (the subtask needs them)."""
        lo, hi = model.lower_limits, model.upper_limits
        return bool(np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo))

    def to_dict(self) -> dict:
        return {"kind": "joint_limits", "gain": self.gain}


@law
def joint_limit_subtask(lower: np.ndarray, upper: np.ndarray, gain: float, q: np.ndarray, v: np.ndarray):
    """``(g, ġ)`` of :class:`JointLimitAvoidance`: ``g = −k (q − q̄) / (n (q_max − q_min)²)``."""
    scale = -gain / (q.size * (upper - lower) ** 2)
    return scale * (q - 0.5 * (lower + upper)), scale * v


@dataclass(frozen=True)
class CallableSubtask:
    """A user's own subtask: ``fn(model, q, v) -> (g, ġ)``."""

    fn: Callable[..., tuple[np.ndarray, np.ndarray]]
    label: str = field(default="callable")

    def evaluate(self, model, q, v):
        g, gdot = self.fn(model, q, v)
        return np.asarray(g, dtype=float), np.asarray(gdot, dtype=float)

    def to_dict(self) -> dict:
        return {"kind": "callable", "label": self.label}
