"""The task-space pieces both controllers share: errors (eqs. 11–17), X̂(y) (eq. 21 with
the known model), the network input y, and the torque-level law of eq. 29.

Everything is computed from measurements (q, q̇) and the *known* model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..adaptation import robust_term
from ..model import RobotModel, TaskKind
from ..redundancy import gram_inverse, pseudo_inverse_rate

__all__ = ["TaskTerms", "task_space_terms", "network_input", "network_input_dim", "eq29_generalized_force"]


@dataclass(slots=True)
class TaskTerms:
    """The quantities of section 3 at one instant (all from the known model)."""

    z: np.ndarray
    zd: np.ndarray
    dzd: np.ndarray
    ddzd: np.ndarray
    e: np.ndarray       # eq. 11
    edot: np.ndarray    # eq. 13
    J: np.ndarray
    Jpinv: np.ndarray   # eq. 4
    g: np.ndarray
    gdot: np.ndarray
    vr: np.ndarray      # J⁺(ż_d + αe) + (I − J⁺J) g
    vr_dot: np.ndarray  # its exact time derivative
    r: np.ndarray       # eq. 15
    eN: np.ndarray      # eqs. 12 = 17
    M: np.ndarray
    C: np.ndarray
    G: np.ndarray
    X: np.ndarray       # X̂(y), eq. 21 with M̂, V̂, Ĝ


def task_space_terms(known: RobotModel, reference, subtask, alpha: np.ndarray,
                     t: float, q: np.ndarray, v: np.ndarray) -> TaskTerms:
    """Evaluate eqs. 11–17 and 21 at ``(t, q, q̇)`` with the known model."""
    mt = known.evaluate(q, v)
    J, Jdot = mt.J, mt.Jdot
    zd, dzd, ddzd = reference.sample(t)
    if known.task is TaskKind.POSE:
        z, e, edot = _pose_errors(mt, reference, zd, dzd, J, v)
    else:
        z = mt.z
        e = zd - z                       # eq. 11
        edot = dzd - J @ v               # eq. 13
    Ainv = gram_inverse(J)
    Jp = J.T @ Ainv                      # eq. 4
    N = known.identity - Jp @ J          # I − J⁺J
    g, gdot = subtask.evaluate(known, q, v)
    w = dzd + alpha * e
    vr = Jp @ w + N @ g
    r = vr - v                           # eq. 15
    eN = N @ (g - v)                     # eq. 12 (= (I − J⁺J) r, eq. 17)
    Jp_dot = pseudo_inverse_rate(J, Jdot, Jp, Ainv)
    N_dot = -(Jp_dot @ J + Jp @ Jdot)
    vr_dot = Jp_dot @ w + Jp @ (ddzd + alpha * edot) + N_dot @ g + N @ gdot
    X = mt.M @ vr_dot + mt.C @ vr + mt.G  # eq. 21 (known part X̂)
    return TaskTerms(z=z, zd=zd, dzd=dzd, ddzd=ddzd, e=e, edot=edot, J=J, Jpinv=Jp, g=g, gdot=gdot,
                     vr=vr, vr_dot=vr_dot, r=r, eN=eN, M=mt.M, C=mt.C, G=mt.G, X=X)


def _pose_errors(mt, reference, zd, dzd, J, v):
    """Position error plus the rotation-vector error ``log(R_d Rᵀ)`` (world frame)."""
    import pinocchio as pin

    Rd = reference.orientation(0.0) if hasattr(reference, "orientation") else np.eye(3)
    z = np.concatenate([mt.z, pin.log3(mt.rotation)])
    e = np.concatenate([zd[:3] - mt.z, pin.log3(Rd @ mt.rotation.T)])
    edot = dzd - J @ v
    return z, e, edot


def network_input(terms: TaskTerms, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``y = [z̈_d, ż_d, z_d, ė, q, q̇, g, ġ]`` (after eq. 24): 4m + 4n entries."""
    return np.concatenate([terms.ddzd, terms.dzd, terms.zd, terms.edot, q, v, terms.g, terms.gdot])


def network_input_dim(m: int, n: int) -> int:
    return 4 * m + 4 * n


def eq29_generalized_force(terms: TaskTerms, K1: np.ndarray, nn_output: np.ndarray,
                           rho: float, delta: float) -> np.ndarray:
    """Eq. 29: ``K_m I_d = X̂(y) + K₁ r + Jᵀ e + Ŵᵀ ξ(y) + ρ̂² r / (ρ̂ ‖r‖ + δ)``.

    The same expression is the baseline's torque command (Rani & Kumar 2016).
    """
    return terms.X + K1 * terms.r + terms.J.T @ terms.e + nn_output + robust_term(rho, terms.r, delta)
