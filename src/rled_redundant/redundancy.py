"""Redundancy resolution: the pseudo-inverse (eq. 4), the null-space projector, and the
subtask vectors g(q) of section 7 with their rates ġ.

A subtask is a law ``(q, q̇, known, p) -> Subtask(g, ġ)`` of the joint state, the known
model's terms at it (:class:`~rled_redundant.model.KnownTerms`) and its parameters, with a
parameters dataclass: see :data:`SUBTASKS` for those shipped and :class:`SubtaskKind` for a
user's own. The paper's three are g1 = 0 (:func:`no_subtask`), g2 = ∂det(JJᵀ)/∂q
(:func:`manipulability_gradient`, eq. 48) and g3 (:func:`linear_subtask` with eq. 49's
matrix, in two readings, :func:`paper_case3`).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated, Any, Callable, NamedTuple

import numpy as np

from .exceptions import ParameterError, SingularConfigurationError
from .rotations import cross
from .schema import Part, Parameters, param, resolve

if TYPE_CHECKING:  # (the model imports this module's Chain)
    from .model import KnownTerms

__all__ = [
    "Subtask", "Chain", "pseudo_inverse", "pseudo_inverse_rate", "null_projector", "manipulability",
    "jacobian_derivatives", "no_subtask", "manipulability_gradient", "linear_subtask", "joint_limit_subtask",
    "Case3Variant", "paper_case3", "SubtaskKind", "SUBTASKS", "NoSubtaskSpec", "ManipulabilitySpec", "LinearSpec",
    "Case3Spec", "JointLimitsSpec", "GRAM_TOLERANCE", "MANIPULABILITY_FLOOR",
]

#: det(J Jᵀ) / (tr(J Jᵀ)/m)^m below which J Jᵀ counts as singular (its inverse would carry no correct digits).
GRAM_TOLERANCE = 1e-12
#: Below this det(J Jᵀ) the manipulability gradient counts as undefined (a singularity).
MANIPULABILITY_FLOOR = 1e-14


class Subtask(NamedTuple):
    """What a subtask law returns (logged every sample)."""

    g: Annotated[np.ndarray, Part(("n",), "rad/s", "g, the subtask vector of eqs. 12 and 15")]
    g_dot: Annotated[np.ndarray, Part(("n",), "rad/s²", "ġ, its rate")]


def pseudo_inverse(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(J⁺, (J Jᵀ)⁻¹)`` with ``J⁺ = Jᵀ (J Jᵀ)⁻¹`` (eq. 4), so that ``J J⁺ = I_m`` (eq. 5).

    Raises :class:`SingularConfigurationError` where J Jᵀ is singular relative to the arm's
    size — det(A) ≤ GRAM_TOLERANCE (tr(A)/m)^m for A = J Jᵀ (det/(tr/m)^m ≤ 1, equal when all
    singular values of J are equal) — where its inverse would carry no correct digits."""
    A = J @ J.T
    m = A.shape[0]
    if not np.linalg.det(A) > GRAM_TOLERANCE * (np.trace(A) / m) ** m:
        raise SingularConfigurationError("the task Jacobian is singular: J Jᵀ has no inverse, so J⁺ (eq. 4) does "
                                         "not exist")
    A_inv = np.linalg.inv(A)
    return J.T @ A_inv, A_inv


def pseudo_inverse_rate(J: np.ndarray, J_dot: np.ndarray, J_pinv: np.ndarray, A_inv: np.ndarray) -> np.ndarray:
    """``d(J⁺)/dt = J̇ᵀ A⁻¹ − J⁺ (J̇ Jᵀ + J J̇ᵀ) A⁻¹`` with ``A = J Jᵀ``."""
    JdJt = J_dot @ J.T
    return (J_dot.T - J_pinv @ (JdJt + JdJt.T)) @ A_inv


def null_projector(J: np.ndarray, J_pinv: np.ndarray) -> np.ndarray:
    """``I_n − J⁺ J``: maps joint velocities into the null space of J (eqs. 12, 15)."""
    return np.eye(J.shape[1]) - J_pinv @ J


def manipulability(J: np.ndarray) -> float:
    """``det(J Jᵀ)`` (the square of Yoshikawa's manipulability)."""
    return float(np.linalg.det(J @ J.T))


# ---- the paper's subtasks


def no_subtask(q: np.ndarray, v: np.ndarray, known: KnownTerms, p: Any) -> Subtask:
    """Case 1: ``g = 0``."""
    return Subtask(g=np.zeros(q.size), g_dot=np.zeros(q.size))


def linear_subtask(q: np.ndarray, v: np.ndarray, known: KnownTerms, p: Any) -> Subtask:
    """``g = K q + b``, ``ġ = K q̇`` (case 3 with eq. 49's K; ``p`` the values of :class:`LinearSpec`)."""
    return Subtask(g=p.matrix @ q + p.offset, g_dot=p.matrix @ v)


class Chain(NamedTuple):
    """The structure of a serial chain, for :func:`jacobian_derivatives` (from the known model)."""

    revolute: np.ndarray    # (n,) 1.0 for a revolute joint, 0.0 for a prismatic one
    ancestor: np.ndarray    # (n, n) 1.0 where joint k (row) moves the frame of joint j (column)
    in_support: np.ndarray  # (n,) 1.0 for the joints that move the tip


def jacobian_derivatives(Jw: np.ndarray, p: np.ndarray, v: np.ndarray, chain: Chain, rows: int):
    """``(J, H, Ḣ)``: the tip's LOCAL_WORLD_ALIGNED Jacobian (first ``rows`` rows),
    ``H[k] = ∂J/∂q_k`` and ``Ḣ[k] = dH[k]/dt`` along q̇ (shapes (rows, n), (n, rows, n) twice),
    in closed form from the world joint Jacobians ``Jw`` (6×n) and the tip position ``p``.

    A revolute joint's column of Jw is ``(o × a, a)`` for its axis a through any point o of
    it (we take ``o = a × (o × a)``, the point nearest the origin), a prismatic one's ``(a, 0)``.
    A point x carried after a revolute joint k moves as ``∂x/∂q_k = a_k × (x − o_k)``, a
    direction as ``a_k × x`` (a prismatic joint: ``a_k`` and 0). Differentiating the columns
    ``a_j × (p − o_j)`` and ``a_j`` with these rules gives H; the same rules in time
    (``ȧ_j = Σ_k ∂a_j/∂q_k q̇_k``, …) give Ḣ. Index ``[j, k]`` below: joint j, moved by k."""
    rev, support = chain.revolute[:, None], chain.in_support[:, None]
    moves = chain.ancestor.T[:, :, None]
    r_k = chain.revolute[None, :, None]
    a = rev * Jw[3:6].T + (1.0 - rev) * Jw[0:3].T      # each joint's axis (revolute) or direction (prismatic)
    o = rev * cross(a, Jw[0:3].T)                    # a point of each revolute axis
    a_k, a_j, o_k, o_j = a[None, :, :], a[:, None, :], o[None, :, :], o[:, None, :]
    Da = moves * r_k * cross(a_k, a_j)                             # ∂a_j/∂q_k
    Do = moves * (r_k * cross(a_k, o_j - o_k) + (1.0 - r_k) * a_k)  # ∂o_j/∂q_k
    Dp = support * (rev * cross(a, p - o) + (1.0 - rev) * a)        # ∂p/∂q_k, row k: the columns of J_v
    along = v[None, :, None]
    a_dot, o_dot, p_dot = np.sum(Da * along, axis=1), np.sum(Do * along, axis=1), v @ Dp
    ad_k, ad_j, od_k, od_j = a_dot[None, :, :], a_dot[:, None, :], o_dot[None, :, :], o_dot[:, None, :]
    dDa = moves * r_k * (cross(ad_k, a_j) + cross(a_k, ad_j))
    dDo = moves * (r_k * (cross(ad_k, o_j - o_k) + cross(a_k, od_j - od_k)) + (1.0 - r_k) * ad_k)
    dDp = support * (rev * (cross(a_dot, p - o) + cross(a, p_dot - o_dot)) + (1.0 - rev) * a_dot)
    r_j, rd_j = (p - o)[:, None, :], (p_dot - o_dot)[:, None, :]
    rev_j, support_j = rev[:, :, None], support[:, :, None]
    HV = rev_j * (cross(Da, r_j) + cross(a_j, Dp[None, :, :] - Do)) + (1.0 - rev_j) * Da
    dHV = rev_j * (cross(dDa, r_j) + cross(Da, rd_j) + cross(ad_j, Dp[None, :, :] - Do)
                   + cross(a_j, dDp[None, :, :] - dDo)) + (1.0 - rev_j) * dDa
    # [j, k, x] -> [k, x, j]: H[k] is ∂J/∂q_k, its column j that of joint j
    H = np.concatenate((support_j * HV, support_j * rev_j * Da), axis=2).transpose((1, 2, 0))
    H_dot = np.concatenate((support_j * dHV, support_j * rev_j * dDa), axis=2).transpose((1, 2, 0))
    J = np.concatenate((Dp.T, (support * rev * a).T), axis=0)
    return J[:rows].copy(), H[:, :rows, :].copy(), H_dot[:, :rows, :].copy()


def manipulability_gradient(q: np.ndarray, v: np.ndarray, known: KnownTerms, p: ManipulabilityValues) -> Subtask:
    """Case 2, eq. 48: ``g = k ∂det(J Jᵀ)/∂q`` with its exact rate.

    With ``A = J Jᵀ``, ``P = A⁻¹ J`` and ``H_k = ∂J/∂q_k`` (Jacobi's formula):
    ``g_k = 2k det(A) ⟨P, H_k⟩``, and differentiating,
    ``ġ_k = 2k [ḋet ⟨P, H_k⟩ + det (⟨Ṗ, H_k⟩ + ⟨P, Ḣ_k⟩)]`` with ``ḋet = 2 det ⟨P, J̇⟩``,
    ``Ṗ = A⁻¹ (J̇ − Ȧ P)``."""
    J, H, H_dot = jacobian_derivatives(known.Jw, known.p, v, p.chain, p.rows)
    A = J @ J.T
    det = np.linalg.det(A)
    if not det > MANIPULABILITY_FLOOR:
        raise SingularConfigurationError("the arm is at a singularity (det(J Jᵀ) ≈ 0): the manipulability "
                                         "gradient (eq. 48) is undefined there")
    J_dot = np.sum(H * v[:, None, None], axis=0)
    P = np.linalg.solve(A, J)
    A_dot = J_dot @ J.T
    P_dot = np.linalg.solve(A, J_dot - (A_dot + A_dot.T) @ P)
    det_dot = 2.0 * det * np.sum(P * J_dot)
    n = q.size
    # ⟨P, H_k⟩, ⟨Ṗ, H_k⟩, ⟨P, Ḣ_k⟩ for every k at once (H[k] broadcast against P)
    PH = (H * P).reshape(n, -1).sum(axis=1)
    dPH = (H * P_dot).reshape(n, -1).sum(axis=1) + (H_dot * P).reshape(n, -1).sum(axis=1)
    return Subtask(g=2.0 * p.gain * det * PH, g_dot=2.0 * p.gain * (det_dot * PH + det * dPH))


def joint_limit_subtask(q: np.ndarray, v: np.ndarray, known: KnownTerms, p: JointLimitsValues) -> Subtask:
    """``g = −k ∇w`` with ``w = (1/2n) Σ ((q_i − q̄_i)/(q_max,i − q_min,i))²``: each joint
    pulled towards the middle of its range."""
    scale = -p.gain / (q.size * (p.upper - p.lower) ** 2)
    return Subtask(g=scale * (q - 0.5 * (p.lower + p.upper)), g_dot=scale * v)


# ---- parameters, and the subtasks by name


@dataclass(frozen=True, kw_only=True)
class NoSubtaskSpec(Parameters):
    """g1 = 0: no parameters."""


@dataclass(frozen=True, kw_only=True)
class ManipulabilitySpec(Parameters):
    """g2 (eq. 48)."""

    gain: float = param(1.0, unit="rad/s", doc="k of g = k ∂det(JJᵀ)/∂q (the paper's 1)")


class ManipulabilityValues(NamedTuple):
    gain: float
    rows: int
    chain: Chain


@dataclass(frozen=True, kw_only=True)
class LinearSpec(Parameters):
    """``g = K q + b``."""

    matrix: tuple = param(shape=("n", "n"), unit="1/s", doc="K")
    offset: tuple | float = param(0.0, shape=("n",), unit="rad/s", doc="b")


class Case3Variant(enum.Enum):
    """The two readings of the paper's case 3 (they disagree, see docs/paper-fidelity.md)."""

    TEXT = "text"
    """As printed: ``g = −2(q3 − q2 + 0.5 q1) [1, −1, 1]ᵀ``."""
    GRADIENT = "gradient"
    """The true negative gradient of eq. 49: ``g = −2(q3 − q2 + 0.5 q1) [0.5, −1, 1]ᵀ``."""


def paper_case3(variant: Case3Variant = Case3Variant.TEXT) -> LinearSpec:
    """Case 3: eq. 49, ``f = ((q3 − 0.5 q2) − 0.5 (q2 − q1))² = (q3 − q2 + 0.5 q1)²``."""
    s = np.array([0.5, -1.0, 1.0])  # f = (s·q)²
    direction = np.array([1.0, -1.0, 1.0]) if Case3Variant(variant) is Case3Variant.TEXT else s
    return LinearSpec(matrix=tuple(map(tuple, -2.0 * np.outer(direction, s))))


@dataclass(frozen=True, kw_only=True)
class Case3Spec(Parameters):
    """g3 (eq. 49) for the 3R arm: no parameters (the matrix is the paper's)."""


@dataclass(frozen=True, kw_only=True)
class JointLimitsSpec(Parameters):
    """Pull each joint towards the middle of its URDF range."""

    gain: float = param(1.0, unit="rad/s", doc="k of g = −k ∇w")


class JointLimitsValues(NamedTuple):
    gain: float
    lower: np.ndarray
    upper: np.ndarray


@dataclass(frozen=True)
class SubtaskKind:
    """A subtask by name: its law, its parameters dataclass and how its law's values are made
    from the parameters and the known model (``values(spec, model) -> NamedTuple``; default:
    :func:`~rled_redundant.schema.resolve` with the arm's dimensions)."""

    name: str
    law: Callable
    params: type = NoSubtaskSpec
    values: Callable[[Any, Any], Any] | None = None
    doc: str = ""

    def law_values(self, spec, model):
        if self.values is not None:
            return self.values(spec, model)
        return resolve(spec, {"n": model.n, "m": model.m})


def _manipulability_values(spec: ManipulabilitySpec, model) -> ManipulabilityValues:
    return ManipulabilityValues(gain=float(spec.gain), rows=model.m, chain=Chain(*model.chain_structure()))


def _case3_values(variant: Case3Variant):
    def values(spec, model):
        if model.n != 3:
            raise ParameterError(f"subtask case3_{variant.value} is the paper's eq. 49 for its 3R arm, but this arm has "
                                 f"n = {model.n} joints; use kind = 'linear' with a {model.n}×{model.n} matrix.")
        return resolve(paper_case3(variant), {"n": 3, "m": model.m}, "subtask")
    return values


def _joint_limits_values(spec: JointLimitsSpec, model) -> JointLimitsValues:
    lo, hi = model.lower_limits, model.upper_limits
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi > lo)):
        raise ParameterError("subtask.kind = 'joint_limits' needs finite joint limits in the URDF for every joint; "
                             f"got lower {lo.tolist()} and upper {hi.tolist()}.")
    return JointLimitsValues(gain=float(spec.gain), lower=lo.copy(), upper=hi.copy())


#: The shipped subtasks by their scenario name (``[subtask] kind = ...``).
SUBTASKS: dict[str, SubtaskKind] = {k.name: k for k in (
    SubtaskKind("none", no_subtask, NoSubtaskSpec, doc="g1 = 0"),
    SubtaskKind("manipulability", manipulability_gradient, ManipulabilitySpec, _manipulability_values,
                "g2 = k ∂det(JJᵀ)/∂q (eq. 48)"),
    SubtaskKind("case3_text", linear_subtask, Case3Spec, _case3_values(Case3Variant.TEXT),
                "g3 as printed: −2(q3 − q2 + 0.5 q1) [1, −1, 1]"),
    SubtaskKind("case3_gradient", linear_subtask, Case3Spec, _case3_values(Case3Variant.GRADIENT),
                "g3 as the negative gradient of eq. 49"),
    SubtaskKind("linear", linear_subtask, LinearSpec, doc="g = K q + b"),
    SubtaskKind("joint_limits", joint_limit_subtask, JointLimitsSpec, _joint_limits_values,
                "each joint pulled towards the middle of its range"),
)}
