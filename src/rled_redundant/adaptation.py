"""Adaptation laws (eqs. 35–38), the adaptive robust term of eqs. 29 and 33, and δ̇ = −γδ.

Plain functions of the controller's adaptive states; every controller variant uses these.
The paper's laws are the ``sigma = 0``, ``upper = None``, ``floor = 0`` case of each
function. They are compiled (:mod:`rled_redundant._numba`): the controllers' fused laws call
them from compiled code, Python calls them as they are. The robust-adaptive modifications (σ-modification, projection onto a box,
a floor on δ) are the standard ones of Ioannou & Sun, "Robust Adaptive Control", ch. 8.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._numba import law
from ._products import dot
from .exceptions import ParameterError

__all__ = [
    "Modifications",
    "robust_term",
    "weight_rate",
    "bound_rate",
    "delta_rate",
    "bound_regressor",
    "current_bound_regressor",
]


@dataclass(frozen=True, kw_only=True)
class Modifications:
    """Robust-adaptive modifications of the paper's laws; all off is the paper's text.

    Attributes:
        sigma_weights: σ-modification leakage on Ŵ, Ŵ₁: ``Ŵ̇ = Γ(ξ rᵀ − σ Ŵ)`` [1/s].
        sigma_bounds: the same on φ̂, ψ̂, pulling them back to their initial values [1/s].
        bound_max: projection of every entry of φ̂, ψ̂ onto ``[0, bound_max]`` (None: no upper bound).
        delta_floor: δ decays to this floor instead of zero: ``δ̇ = −γ (δ − δ_min)`` [N·m].
        delta1_floor: the same for δ₁ [V].
    """

    sigma_weights: float = 0.0
    sigma_bounds: float = 0.0
    bound_max: float | None = None
    delta_floor: float = 0.0
    delta1_floor: float = 0.0

    def __post_init__(self) -> None:
        if min(self.sigma_weights, self.sigma_bounds, self.delta_floor, self.delta1_floor) < 0:
            raise ParameterError("Modifications: σ leakages and the δ floors must be >= 0.")
        if self.bound_max is not None and not self.bound_max > 0:
            raise ParameterError("Modifications.bound_max must be positive or None.")

    @property
    def is_literal(self) -> bool:
        return self == Modifications()


@law
def robust_term(rho: float, error: np.ndarray, delta: float) -> np.ndarray:
    """``ρ̂² s / (ρ̂ ‖s‖ + δ)`` — the adaptive robust term of eqs. 29 (s = r) and 33 (s = e₁)."""
    denominator = rho * math.sqrt(dot(error, error)) + delta
    if denominator <= 0.0:
        return np.zeros_like(error)
    return (rho * rho / denominator) * error


@law
def bound_regressor(v: np.ndarray) -> np.ndarray:
    """``B = [1, ‖q̇‖, 1, 1]`` of eq. 28, so that ``ρ = Bᵀφ = b1 + b2‖q̇‖ + b3 + ε_N``."""
    return np.array([1.0, math.sqrt(dot(v, v)), 1.0, 1.0])


@law
def current_bound_regressor(v: np.ndarray) -> np.ndarray:
    """``D`` with ``ρ₁ = Dᵀψ`` (eq. 33); the paper never gives D (Γ_ψ = I₂ says it has two
    entries). We take ``D = [1, ‖q̇‖]``: a constant for K_d and a speed-proportional part
    for the approximation error ε₁ of H = R I + k_v q̇ + L İ_d."""
    return np.array([1.0, math.sqrt(dot(v, v))])


@law
def weight_rate(gamma: float, basis: np.ndarray, error: np.ndarray, weights: np.ndarray, sigma: float = 0.0) -> np.ndarray:
    """``Ŵ̇ = Γ (ξ sᵀ − σ Ŵ)`` with Γ = γ I: eq. 35 (s = r) and eq. 36 (s = e₁), σ = 0 in the paper."""
    if sigma:
        return gamma * (basis[:, None] * error - sigma * weights)
    return (gamma * basis)[:, None] * error


@law
def bound_rate(
    gamma: float, regressor: np.ndarray, error_norm: float, theta: np.ndarray, theta0: np.ndarray,
    sigma: float = 0.0, upper: float | None = None,
) -> np.ndarray:
    """``θ̂̇ = Γ (B ‖s‖ − σ (θ̂ − θ̂₀))``, projected onto ``[0, upper]``: eq. 37 (θ = φ, s = r)
    and eq. 38 (θ = ψ, s = e₁)."""
    if upper is None:  # on its own: numba drops the test when it compiles for upper = None
        if not sigma:
            return (gamma * error_norm) * regressor
    rate = gamma * (regressor * error_norm - sigma * (theta - theta0))
    if upper is not None:
        for i in range(rate.size):
            if theta[i] >= upper and rate[i] > 0.0:
                rate[i] = 0.0
    if sigma:
        for i in range(rate.size):
            if theta[i] <= 0.0 and rate[i] < 0.0:
                rate[i] = 0.0
    return rate


@law
def delta_rate(gamma: float, delta: float, floor: float = 0.0) -> float:
    """``δ̇ = −γ (δ − δ_min)``; the paper's ``δ̇ = −γ δ`` for δ_min = 0."""
    return -gamma * (delta - floor)
