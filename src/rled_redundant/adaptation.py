"""Adaptation laws (eqs. 35–38), the adaptive robust term of eqs. 29 and 33, and δ̇ = −γδ.

Plain functions of the controller's adaptive states, shared by every controller. The
paper's laws are the ``sigma = 0``, ``upper = NaN`` (no bound), ``floor = 0`` case of each.
The robust-adaptive modifications (σ-modification, projection onto a box, a floor on δ)
are the standard ones of Ioannou & Sun, "Robust Adaptive Control", ch. 8.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .schema import NONNEGATIVE, POSITIVE, Parameters, param

__all__ = ["Modifications", "robust_term", "weight_rate", "bound_rate", "delta_rate", "bound_regressor",
           "current_bound_regressor"]


@dataclass(frozen=True, kw_only=True)
class Modifications(Parameters):
    """Robust-adaptive modifications of the paper's laws; all off is the paper's text."""

    sigma_weights: float = param(0.0, unit="1/s", check=NONNEGATIVE,
                                 doc="σ-modification leakage on Ŵ, Ŵ₁: Ŵ̇ = Γ(ξ sᵀ − σ Ŵ)")
    sigma_bounds: float = param(0.0, unit="1/s", check=NONNEGATIVE,
                                doc="the same on φ̂, ψ̂, pulling them back to their initial values")
    bound_max: float | None = param(None, optional=True, check=POSITIVE,
                                    doc="projection of every entry of φ̂, ψ̂ onto [0, bound_max] (none: no upper bound)")
    delta_floor: float = param(0.0, unit="N·m", check=NONNEGATIVE, doc="δ decays to this floor: δ̇ = −γ (δ − δ_min)")
    delta1_floor: float = param(0.0, unit="V", check=NONNEGATIVE, doc="the same for δ₁")

    @property
    def is_literal(self) -> bool:
        return (self.sigma_weights, self.sigma_bounds, self.bound_max, self.delta_floor, self.delta1_floor) == (
            0.0, 0.0, None, 0.0, 0.0)


def robust_term(rho: float, s: np.ndarray, delta: float) -> np.ndarray:
    """``ρ̂² s / (ρ̂ ‖s‖ + δ)``: the adaptive robust term of eqs. 29 (s = r) and 33 (s = e₁);
    zero when ρ̂ = δ = 0."""
    denominator = rho * np.linalg.norm(s) + delta
    if denominator <= 0.0:
        return np.zeros_like(s)
    return (rho * rho / denominator) * s


def weight_rate(gamma: float, xi: np.ndarray, s: np.ndarray, W: np.ndarray, sigma: float) -> np.ndarray:
    """``Ŵ̇ = Γ (ξ sᵀ − σ Ŵ)``, Γ = γ I: eq. 35 (s = r) and eq. 36 (s = e₁); σ = 0 in the paper."""
    return gamma * (np.outer(xi, s) - sigma * W)


def bound_rate(gamma: float, B: np.ndarray, s_norm: float, theta: np.ndarray, theta0: np.ndarray, sigma: float,
               upper: float) -> np.ndarray:
    """``θ̂̇ = Γ (B ‖s‖ − σ (θ̂ − θ̂₀))`` projected onto ``[0, upper]`` (NaN: no upper bound):
    eq. 37 (θ = φ, s = r) and eq. 38 (θ = ψ, s = e₁)."""
    rate = gamma * (B * s_norm - sigma * (theta - theta0))
    if sigma == 0.0 and not upper >= 0.0:
        return rate  # the paper's law: the rate is >= 0 and there is no upper bound, nothing to project
    stopped = ((theta >= upper) & (rate > 0.0)) | ((theta <= 0.0) & (rate < 0.0))
    return np.where(stopped, 0.0, rate)


def delta_rate(gamma: float, delta: float, floor: float) -> float:
    """``δ̇ = −γ (δ − δ_min)``; the paper's ``δ̇ = −γ δ`` for δ_min = 0."""
    return -gamma * (delta - floor)


def bound_regressor(v: np.ndarray) -> np.ndarray:
    """``B = [1, ‖q̇‖, 1, 1]`` of eq. 28, so that ``ρ = Bᵀφ = b1 + b2‖q̇‖ + b3 + ε_N``."""
    return np.array([1.0, np.linalg.norm(v), 1.0, 1.0])


def current_bound_regressor(v: np.ndarray) -> np.ndarray:
    """``D`` with ``ρ₁ = Dᵀψ`` (eq. 33); the paper never gives D (Γ_ψ = I₂ says it has two
    entries). We take ``D = [1, ‖q̇‖]``: a constant for K_d and a speed-proportional part
    for the approximation error ε₁ of H = R I + k_v q̇ + L İ_d."""
    return np.array([1.0, np.linalg.norm(v)])
