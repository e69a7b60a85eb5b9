"""The task-space pieces both controllers share: errors (eqs. 11–17), X̂(y) (eq. 21 with
the known model), the network input y, and the torque-level law of eq. 29.

Everything is computed from measurements (q, q̇) and the *known* model. The equations are
compiled laws (:mod:`rled_redundant._numba`): :func:`task_errors`, :func:`task_space_law`,
:func:`network_input_law`, :func:`eq29`; the Python functions here wrap them for callers
that want a :class:`TaskTerms`, and the controllers' fused steps call them directly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._numba import law
from .._products import mm, mv
from ..adaptation import robust_term
from ..exceptions import SingularConfigurationError
from ..model import RobotModel, TaskKind
from ..redundancy import _singular_message, gram_inverse_law, manipulability, null_projector, pseudo_inverse_rate_law
from ..rotations import exp_so3, left_jacobian_inverse, log_so3

__all__ = ["TaskTerms", "task_space_terms", "network_input", "network_input_dim", "eq29_generalized_force",
           "task_errors", "task_space_law", "network_input_law", "eq29"]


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
        e, edot = task_errors(z, zd, dzd, J, v)
        e_rate = edot
    g, gdot = subtask.evaluate(known, q, v)
    alpha = np.ascontiguousarray(alpha, dtype=float)
    Jp, vr, vr_dot, r, eN, X, regular = checked(task_space_law, J, J, Jdot, mt.M, mt.C, mt.G, e, e_rate, dzd, ddzd,
                                                g, gdot, alpha, v)
    return TaskTerms(z=z, zd=zd, dzd=dzd, ddzd=ddzd, e=e, edot=edot, J=J, Jpinv=Jp, g=g, gdot=gdot,
                     vr=vr, vr_dot=vr_dot, r=r, eN=eN, M=mt.M, C=mt.C, G=mt.G, X=X)


def checked(fn, J, *args):
    """``fn(*args)``, a law whose result (or its last item) says whether J Jᵀ was regular;
    raise :class:`SingularConfigurationError` if it was not (or if an LU solve failed)."""
    try:
        result = fn(*args)
    except np.linalg.LinAlgError:
        result = False
    if not (result[-1] if isinstance(result, tuple) else result):
        raise SingularConfigurationError(_singular_message(manipulability(J)))
    return result


@law
def task_errors(z, zd, dzd, J, v):
    """``e = z_d − z`` (eq. 11) and ``ė = ż_d − J q̇`` (eq. 13), for position tasks."""
    return zd - z, dzd - mv(J, v)


@law
def task_space_law(J, Jdot, M, C, G, e, e_rate, dzd, ddzd, g, gdot, alpha, v):
    """Eqs. 4, 12, 15, 17 and 21: ``(J⁺, v_r, v̇_r, r, e_N, X̂, regular)`` from the known
    model's J, J̇, M̂, Ĉ, Ĝ, the errors e and de/dt (ė for a position task), the reference
    rates and the subtask (g, ġ); ``regular`` is False when J Jᵀ is singular (then the
    rest is meaningless)."""
    Ainv, regular = gram_inverse_law(J)
    Jp = mm(J.T, Ainv)                   # eq. 4
    N = null_projector(J, Jp)            # I − J⁺J
    w = dzd + alpha * e
    vr = mv(Jp, w) + mv(N, g)
    r = vr - v                           # eq. 15
    eN = mv(N, g - v)                    # eq. 12 (= (I − J⁺J) r, eq. 17)
    Jp_dot = pseudo_inverse_rate_law(J, Jdot, Jp, Ainv)
    N_dot = -(mm(Jp_dot, J) + mm(Jp, Jdot))
    vr_dot = mv(Jp_dot, w) + mv(Jp, ddzd + alpha * e_rate) + mv(N_dot, g) + mv(N, gdot)
    X = mv(M, vr_dot) + mv(C, vr) + G    # eq. 21 (known part X̂)
    return Jp, vr, vr_dot, r, eN, X, regular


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
    return network_input_law(terms.ddzd, terms.dzd, terms.zd, terms.edot, q, v, terms.g, terms.gdot)


@law
def network_input_law(ddzd, dzd, zd, edot, q, v, g, gdot):
    """``y = [z̈_d, ż_d, z_d, ė, q, q̇, g, ġ]`` (after eq. 24)."""
    return np.concatenate((ddzd, dzd, zd, edot, q, v, g, gdot))


def network_input_dim(m: int, n: int) -> int:
    return 4 * m + 4 * n


def eq29_generalized_force(terms: TaskTerms, K1: np.ndarray, nn_output: np.ndarray,
                           rho: float, delta: float) -> np.ndarray:
    """Eq. 29 (:func:`eq29`) from the task-space terms."""
    return eq29(terms.X, K1, terms.r, terms.J, terms.e, nn_output, float(rho), float(delta))


@law
def eq29(X, K1, r, J, e, nn_output, rho, delta):
    """Eq. 29: ``K_m I_d = X̂(y) + K₁ r + Jᵀ e + Ŵᵀ ξ(y) + ρ̂² r / (ρ̂ ‖r‖ + δ)``.

    The same expression is the baseline's torque command (Rani & Kumar 2016).
    """
    return X + K1 * r + mv(J.T, e) + nn_output + robust_term(rho, r, delta)
