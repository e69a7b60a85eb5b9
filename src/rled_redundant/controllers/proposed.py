"""The proposed controller: backstepping through the motor currents (section 5).

Step 1 (dynamic level): the desired current I_d from eq. 29 (``K̂_m I_d = …``).
Step 2 (actuator level): the voltage (eq. 33)

    U = Ŵ₁ᵀ ξ₁(y₁) + K_d1 e₁ + ρ̂₁² e₁ / (ρ̂₁ ‖e₁‖ + δ₁),     e₁ = I_d − I,

with the adaptation laws of eqs. 35–38 and δ̇ = −γδ, δ̇₁ = −γ₁δ₁. Its state is
``(Ŵ, Ŵ₁, φ̂, ψ̂, δ, δ₁)``.

The paper leaves all of ``H(y₁) = R I + k_v q̇ + L İ_d`` (eq. 24) to the second network.
With a :class:`CurrentFeedforward` other than NONE the controller adds the part its known
motor model gives, ``Ĥ = R̂ I + k̂_v q̇ + L̂ İ̂_d``, and the network learns only ``H − Ĥ`` —
the split eq. 21 makes for X. The rate İ̂_d is either

* MODEL: the rate of eq. 29 along the known model's prediction of the motion
  (``q̈ = M̂⁻¹(K̂_m I − Ĉ q̇ − Ĝ)``, the adaptive states moving at their rates), by a
  central difference of the step-1 law; or
* FILTER: the command filter of dynamic-surface / command-filtered backstepping
  (Swaroop et al. 2000; Farrell et al. 2009): ``ζ̇ = (I_d − ζ)/τ``, ``İ̂_d = (I_d − ζ)/τ``,
  which needs no model of the motion (ζ is a controller state).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from ..adaptation import Modifications, bound_rate, current_bound_regressor, delta_rate, robust_term, weight_rate
from ..exceptions import ParameterError
from ..model import RobotModel
from ..motors import MotorParameters
from ..rbf import RBFNetwork
from .base import ControlOutput, StateLayout, TaskSpaceGains, TaskSpaceStage, task_signals

__all__ = ["CurrentFeedforward", "CurrentLoopGains", "ProposedController"]


class CurrentFeedforward(enum.Enum):
    """How much of H(y₁) (eq. 24) the controller computes from its known motor model."""

    NONE = "none"
    """The paper: all of H is left to the second network."""
    MODEL = "model"
    """Ĥ = R̂I + k̂_v q̇ + L̂ İ̂_d, İ̂_d along the known model's predicted motion."""
    FILTER = "filter"
    """Ĥ = R̂I + k̂_v q̇ + L̂ İ̂_d, İ̂_d from a first-order command filter of I_d."""


@dataclass(frozen=True, kw_only=True, eq=False)
class CurrentLoopGains:
    """Gains of step 2 (eq. 33) and its adaptation (eqs. 36, 38).

    Attributes:
        Kd1: diagonal of K_d1 (the paper's 0.5) [V/A].
        gamma_W1: Γ_W1 = γ I (the paper's I₅).
        gamma_psi: Γ_ψ = γ I (the paper's I₂).
        gamma_delta1: γ₁ of δ̇₁ = −γ₁δ₁ [1/s].
        delta1_0: δ₁(0) [V].
        psi0: ψ̂(0), two entries [V, V·s/rad].
    """

    Kd1: np.ndarray
    gamma_W1: float = 1.0
    gamma_psi: float = 1.0
    gamma_delta1: float = 1.0
    delta1_0: float = 1.0
    psi0: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def __post_init__(self) -> None:
        k = np.atleast_1d(np.asarray(self.Kd1, dtype=float))
        if np.any(~(k > 0)):
            raise ParameterError(f"K_d1 must be positive definite, got {k.tolist()}.")
        object.__setattr__(self, "Kd1", k)
        psi0 = np.asarray(self.psi0, dtype=float)
        if psi0.shape != (2,) or np.any(psi0 < 0):
            raise ParameterError(f"CurrentLoopGains.psi0 must be 2 non-negative entries, got {psi0.tolist()}.")
        object.__setattr__(self, "psi0", psi0)
        if min(self.gamma_W1, self.gamma_psi, self.gamma_delta1, self.delta1_0) < 0:
            raise ParameterError("CurrentLoopGains: adaptation gains, γ₁ and δ₁(0) must be >= 0.")

    def to_dict(self) -> dict:
        return {"Kd1": self.Kd1.tolist(), "gamma_W1": self.gamma_W1, "gamma_psi": self.gamma_psi,
                "gamma_delta1": self.gamma_delta1, "delta1_0": self.delta1_0, "psi0": self.psi0.tolist()}


class ProposedController:
    """The RBF-network backstepping controller of the paper; outputs motor voltages."""

    output_kind = "voltage"

    def __init__(self, known: RobotModel, known_motors: MotorParameters, reference, subtask,
                 gains: TaskSpaceGains, current_gains: CurrentLoopGains,
                 network: RBFNetwork, current_network: RBFNetwork,
                 modifications: Modifications = Modifications(),
                 feedforward: CurrentFeedforward = CurrentFeedforward.NONE,
                 filter_time_constant: float = 1e-3, feedforward_step: float = 1e-5):
        n = known.n
        self.feedforward = CurrentFeedforward(feedforward)
        if not filter_time_constant > 0:
            raise ParameterError(f"filter_time_constant must be positive [s], got {filter_time_constant}.")
        self.filter_time_constant = filter_time_constant
        self.feedforward_step = feedforward_step
        known_motors.check_size(n)
        self.stage = TaskSpaceStage(known, reference, subtask, gains, network, modifications)
        self.motors = known_motors
        self.current_gains = current_gains
        self.Kd1 = np.broadcast_to(current_gains.Kd1, (n,)).copy()
        self.current_network = current_network
        self.modifications = modifications
        if current_network.input_dim != 4 * n:
            raise ParameterError(
                f"The second network takes y₁ = [q, q̇, r, I] of 4n = {4 * n} entries, "
                f"but its centres have {current_network.input_dim}.")
        N, N1 = network.nodes, current_network.nodes
        shapes = dict(W=(N, n), W1=(N1, n), phi=(4,), psi=(2,), delta=(), delta1=())
        if self.feedforward is CurrentFeedforward.FILTER:
            shapes["zeta"] = (n,)
        self.layout = StateLayout(**shapes)

    def initial_state(self, t: float = 0.0, q=None, v=None, current=None) -> np.ndarray:
        """(Ŵ, Ŵ₁, φ̂, ψ̂, δ, δ₁)(0); the command filter, if any, starts at I_d(0) when the
        initial measurements are given (so it does not see a step at t = 0)."""
        L = self.layout
        parts = dict(W=np.zeros(L.shapes["W"]), W1=np.zeros(L.shapes["W1"]), phi=self.stage.gains.phi0,
                     psi=self.current_gains.psi0, delta=self.stage.gains.delta0, delta1=self.current_gains.delta1_0)
        if "zeta" in L.shapes:
            parts["zeta"] = np.zeros(L.shapes["zeta"])
            z = L.pack(**parts)
            if q is not None:
                force = self.stage.evaluate(t, q, v, L.view(z, "W"), L.view(z, "phi"), L.view(z, "delta"))[0]
                parts["zeta"] = force / self.motors.torque_constant
        return L.pack(**parts)

    def evaluate(self, t, q, v, current, zc, want_signals=False) -> ControlOutput:
        L, cg, mods = self.layout, self.current_gains, self.modifications
        W, W1 = L.view(zc, "W"), L.view(zc, "W1")
        phi, psi = L.view(zc, "phi"), L.view(zc, "psi")
        delta, delta1 = L.view(zc, "delta"), L.view(zc, "delta1")
        force, dW, dphi, ddelta, terms, xi, rho = self.stage.evaluate(t, q, v, W, phi, delta)
        I_d = force / self.motors.torque_constant                      # eq. 29: K̂_m I_d = …
        e1 = I_d - current                                             # e₁ = I_d − I
        xi1 = self.current_network.basis(np.concatenate([q, v, terms.r, current]))
        D = current_bound_regressor(v)
        rho1 = float(D @ psi)                                          # ρ̂₁ = Dᵀψ̂
        U = W1.T @ xi1 + self.Kd1 * e1 + robust_term(rho1, e1, delta1)  # eq. 33
        extra = {}
        if self.feedforward is not CurrentFeedforward.NONE:
            if self.feedforward is CurrentFeedforward.FILTER:
                Id_rate = (I_d - L.view(zc, "zeta")) / self.filter_time_constant
                extra["zeta"] = Id_rate
            else:
                Id_rate = self._desired_current_rate(t, q, v, current, W, phi, delta, dW, dphi, ddelta)
            m = self.motors
            U = U + m.resistance * current + m.back_emf_constant * v + m.inductance * Id_rate  # Ĥ
        dW1 = weight_rate(cg.gamma_W1, xi1, e1, W1, mods.sigma_weights)                        # eq. 36
        e1_norm = math.sqrt(float(e1 @ e1))
        dpsi = bound_rate(cg.gamma_psi, D, e1_norm, psi, cg.psi0, mods.sigma_bounds, mods.bound_max)  # eq. 38
        ddelta1 = delta_rate(cg.gamma_delta1, delta1, mods.delta1_floor)                          # δ̇₁ = −γ₁δ₁
        rate = L.pack(W=dW, W1=dW1, phi=dphi, psi=dpsi, delta=ddelta, delta1=ddelta1, **extra)
        signals = None
        if want_signals:
            signals = task_signals(terms)
            signals.update(I_d=I_d, e1=e1, tau_d=force, rho=rho, rho1=rho1, delta=delta, delta1=delta1,
                           W_norm=float(np.linalg.norm(W)), W1_norm=float(np.linalg.norm(W1)),
                           nn=W.T @ xi, nn1=W1.T @ xi1, xi_max=float(xi.max()), xi1_max=float(xi1.max()),
                           phi=phi.copy(), psi=psi.copy())
        return ControlOutput(U, rate, signals)

    @property
    def max_sample_period(self) -> float | None:
        """The longest controller sample period [s] a sampled run may use: the command filter's
        state is updated by forward Euler between samples, stable only for T < 2τ_f."""
        if self.feedforward is CurrentFeedforward.FILTER:
            return 2.0 * self.filter_time_constant
        return None

    def _desired_current_rate(self, t, q, v, current, W, phi, delta, dW, dphi, ddelta):
        """İ_d along the known model's prediction, by a central difference of eq. 29."""
        h = self.feedforward_step
        a = self.stage.known.forward_dynamics(q, v, self.motors.torque_constant * current)
        plus = self.stage.evaluate(t + h, q + h * v, v + h * a, W + h * dW, phi + h * dphi, delta + h * ddelta)[0]
        minus = self.stage.evaluate(t - h, q - h * v, v - h * a, W - h * dW, phi - h * dphi, delta - h * ddelta)[0]
        return (plus - minus) / (2.0 * h * self.motors.torque_constant)

    def lyapunov(self, signals: dict, M: np.ndarray, inductance: np.ndarray, zc: np.ndarray) -> float:
        """E of eq. 39 with the ideal weights and bounds taken as zero (they are unknown):
        ½eᵀe + ½rᵀMr + ½e₁ᵀLe₁ + ½‖Ŵ‖²/γ_W + ½‖Ŵ₁‖²/γ_W1 + ½‖φ̂‖²/γ_φ + ½‖ψ̂‖²/γ_ψ + δ/γ + δ₁/γ₁."""
        L, g, cg = self.layout, self.stage.gains, self.current_gains
        e, r, e1 = signals["e"], signals["r"], signals["e1"]
        value = 0.5 * (e @ e + r @ M @ r + e1 @ (inductance * e1))
        for name, gamma in (("W", g.gamma_W), ("W1", cg.gamma_W1), ("phi", g.gamma_phi), ("psi", cg.gamma_psi)):
            if gamma > 0:
                part = np.ravel(L.view(zc, name))
                value += 0.5 * float(part @ part) / gamma
        if g.gamma_delta > 0:
            value += L.view(zc, "delta") / g.gamma_delta
        if cg.gamma_delta1 > 0:
            value += L.view(zc, "delta1") / cg.gamma_delta1
        return float(value)

    def to_dict(self) -> dict:
        return {"kind": "proposed", **self.stage.to_dict(), "current_gains": self.current_gains.to_dict(),
                "current_network": self.current_network.to_dict(), "known_motors": self.motors.to_dict(),
                "feedforward": self.feedforward.value, "filter_time_constant": self.filter_time_constant}
