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
from ..rotations import exp_so3, left_jacobian_inverse, log_so3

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
        z, e, edot, e_rate = _pose_errors(mt, reference, zd, dzd, J, v)
    else:
        z = mt.z
        e = zd - z                       # eq. 11
        edot = e_rate = dzd - J @ v      # eq. 13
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
    vr_dot = Jp_dot @ w + Jp @ (ddzd + alpha * e_rate) + N_dot @ g + N @ gdot
    X = mt.M @ vr_dot + mt.C @ vr + mt.G  # eq. 21 (known part X̂)
    return TaskTerms(z=z, zd=zd, dzd=dzd, ddzd=ddzd, e=e, edot=edot, J=J, Jpinv=Jp, g=g, gdot=gdot,
                     vr=vr, vr_dot=vr_dot, r=r, eN=eN, M=mt.M, C=mt.C, G=mt.G, X=X)


def _pose_errors(mt, reference, zd, dzd, J, v):
    """The full-pose errors ``(z, e, ė, de/dt)`` for a pose reference (see
    :class:`~rled_redundant.reference.PoseReference`): ``z_d = [p_d, φ_d]`` with
    ``R_d = exp(φ_d) R_0`` (``R_0 = reference.rotation``, identity if it has none) and
    ``ż_d = [ṗ_d, ω_d]``, ω_d the world-frame angular velocity.

    * ``e = [p_d − p, e_o]`` with the rotation vector ``e_o = log(R_d Rᵀ)`` [m, rad]
      (world frame: ``R_d = exp(e_o) R``).
    * ``ė = [ṗ_d − J_v q̇, ω_d − J_ω q̇] = ż_d − J q̇`` (eq. 13 with ω in the angular rows
      of the LOCAL_WORLD_ALIGNED Jacobian). It is the velocity error, not the rate of e_o:
      ``R_e = R_d Rᵀ`` turns at ``ω_d − R_e ω``, so ``de_o/dt = J_l(e_o)⁻¹ (ω_d − R_e ω)``.
      Both ``J_l⁻¹`` and ``R_e`` leave e_o unchanged, hence ``e_oᵀ de_o/dt = e_oᵀ (ω_d − ω)``
      exactly: ``d/dt ½eᵀe = eᵀė``, the identity the Lyapunov argument of eq. 39 uses, holds
      for the rotation vector as for a position, and the term ``Jᵀe`` of eq. 29 cancels it.
    * ``de/dt``, the exact rate, goes into ``v̇_r`` (so that X̂ of eq. 21 is
      ``M̂ v̇_r + Ĉ v_r + Ĝ`` with the true derivative of ``v_r = J⁺(ż_d + αe) + N g``).

    ``z = [p, log(R R_0ᵀ)]``: the tip in the reference's coordinates, for the logs.
    """
    R = mt.rotation
    R0 = getattr(reference, "rotation", None)
    R0 = np.eye(3) if R0 is None else R0
    Re = exp_so3(zd[3:]) @ R0 @ R.T
    e_o = log_so3(Re)
    e = np.concatenate([zd[:3] - mt.z, e_o])
    edot = dzd - J @ v
    omega = J[3:] @ v
    e_rate = edot.copy()
    e_rate[3:] = left_jacobian_inverse(e_o) @ (dzd[3:] - Re @ omega)
    z = np.concatenate([mt.z, log_so3(R @ R0.T)])
    return z, e, edot, e_rate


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
