"""Rotations in 3-D: the exponential and logarithm of SO(3) and the Jacobian that relates
the rate of a rotation vector to an angular velocity.

The full-pose task (``TaskKind.POSE``) measures the orientation error as the rotation
vector ``e_o = log(R_d Rᵀ)`` [rad] (world frame). Plain NumPy, so that references can use
it without the robot model.

Conventions: ``hat(w) x = w × x``; ``exp(φ) = I + sin θ/θ [φ]× + (1 − cos θ)/θ² [φ]×²``
(Rodrigues, θ = ‖φ‖); ``log`` is its inverse with θ ∈ [0, π]. For a rotation
``R_e(t) = exp(φ(t))`` whose world-frame angular velocity is ω (``Ṙ_e = [ω]× R_e``),
``φ̇ = J_l(φ)⁻¹ ω`` with the left Jacobian ``J_l``.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["hat", "cross", "exp_so3", "log_so3", "left_jacobian_inverse", "rpy_matrix"]

_SMALL = 1e-6
_NEXT = np.array([1, 2, 0])  # component i+1 (mod 3) at i


def hat(w: np.ndarray) -> np.ndarray:
    """The skew matrix ``[w]×`` with ``[w]× x = w × x``."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` over the last axis (of size 3), the other axes broadcast as ``np.cross`` does:
    ``(a × b)_i = a_{i+1} b_{i+2} − a_{i+2} b_{i+1}`` (indices mod 3), written as
    ``(a ∘ b_{·+1} − a_{·+1} ∘ b)_{i+1}``: three gathers and three operations, the same products
    and difference as the formula, so the same numbers as ``np.cross``, whose handling of axes
    (moveaxis, its checks) costs several times the product on the small arrays of an arm (the 6×6×3 of
    :func:`~rled_redundant.redundancy.jacobian_derivatives`: 4× on the interpreted path, 2.4× compiled)."""
    return (a * b[..., _NEXT] - a[..., _NEXT] * b)[..., _NEXT]


def exp_so3(phi: np.ndarray) -> np.ndarray:
    """The rotation matrix of the rotation vector ``φ`` [rad] (Rodrigues' formula)."""
    theta2 = float(phi @ phi)
    K = hat(phi)
    if theta2 < _SMALL * _SMALL:
        a, b = 1.0 - theta2 / 6.0, 0.5 - theta2 / 24.0
    else:
        theta = math.sqrt(theta2)
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / theta2
    return np.eye(3) + a * K + b * (K @ K)


def log_so3(R: np.ndarray) -> np.ndarray:
    """The rotation vector ``φ`` with ``exp_so3(φ) = R``, ``‖φ‖ ∈ [0, π]`` [rad].

    Near θ = π the axis is read from the symmetric part ``(R + Rᵀ)/2 = I + (1 − cos θ) a aᵀ``
    (the antisymmetric part vanishes there), its sign from the antisymmetric part.
    """
    cos_theta = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    cos_theta = min(1.0, max(-1.0, cos_theta))
    vee = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])  # sin θ · a
    theta = math.acos(cos_theta)
    if theta < 1e-4:
        return vee * (1.0 + theta * theta / 6.0)  # θ / sin θ to second order
    if theta < math.pi - 1e-3:
        return vee * (theta / math.sin(theta))
    S = 0.5 * (R + R.T) - cos_theta * np.eye(3)  # = (1 − cos θ) a aᵀ
    k = int(np.argmax(np.diag(S)))
    axis = S[k] / math.sqrt(max(S[k, k], 1e-300))
    axis /= np.linalg.norm(axis)
    if axis @ vee < 0.0:
        axis = -axis
    return theta * axis


def left_jacobian_inverse(phi: np.ndarray) -> np.ndarray:
    """``J_l(φ)⁻¹ = I − ½[φ]× + (1/θ² − (1 + cos θ)/(2θ sin θ)) [φ]×²``: maps the world-frame
    angular velocity ω of ``R = exp(φ)`` to ``φ̇``. ``J_l⁻¹ φ = φ``, so ``φᵀ φ̇ = φᵀ ω``."""
    theta2 = float(phi @ phi)
    K = hat(phi)
    if theta2 < 1e-8:
        c = 1.0 / 12.0 + theta2 / 720.0
    else:
        theta = math.sqrt(theta2)
        c = 1.0 / theta2 - (1.0 + math.cos(theta)) / (2.0 * theta * math.sin(theta))
    return np.eye(3) - 0.5 * K + c * (K @ K)


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """``R = R_z(yaw) R_y(pitch) R_x(roll)`` (the URDF convention) [rad]."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])
