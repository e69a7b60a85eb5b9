"""The baseline: Rani & Kumar (2016), the same task-space law at torque level, motors ignored.

Its command is eq. 29 applied as a torque, ``τ = X̂ + K₁ r + Jᵀe + Ŵᵀξ + ρ̂² r/(ρ̂‖r‖+δ)``,
with the adaptation laws of eqs. 35 and 37. On a torque-driven plant that is the end. On
the RLED plant the torque reaches the motors through the static motor model: the
voltage that would hold the wanted current ``I_w = τ / K̂_m`` in steady state,
``U = R̂ I_w + k̂_v q̇`` — what a designer who ignores the motors' dynamics would send.
"""

from __future__ import annotations

import numpy as np

from ..adaptation import Modifications
from ..model import RobotModel
from ..motors import MotorParameters, steady_state_voltage
from ..rbf import RBFNetwork
from .base import ControlOutput, StateLayout, TaskSpaceGains, TaskSpaceStage, task_signals

__all__ = ["TorqueLevelController"]


class TorqueLevelController:
    """Rani & Kumar (2016). With ``motor_model`` it outputs voltages for an RLED plant."""

    def __init__(self, known: RobotModel, reference, subtask, gains: TaskSpaceGains, network: RBFNetwork,
                 modifications: Modifications = Modifications(), motor_model: MotorParameters | None = None):
        self.stage = TaskSpaceStage(known, reference, subtask, gains, network, modifications)
        self.motor_model = motor_model
        if motor_model is not None:
            motor_model.check_size(known.n)
        self.output_kind = "torque" if motor_model is None else "voltage"
        self.layout = StateLayout(W=(network.nodes, known.n), phi=(4,), delta=())

    def initial_state(self, t: float = 0.0, q=None, v=None, current=None) -> np.ndarray:
        L = self.layout
        return L.pack(W=np.zeros(L.shapes["W"]), phi=self.stage.gains.phi0, delta=self.stage.gains.delta0)

    def evaluate(self, t, q, v, current, zc, want_signals=False) -> ControlOutput:
        L = self.layout
        W, phi, delta = L.view(zc, "W"), L.view(zc, "phi"), L.view(zc, "delta")
        tau, dW, dphi, ddelta, terms, xi, rho = self.stage.evaluate(t, q, v, W, phi, delta)
        rate = L.pack(W=dW, phi=dphi, delta=ddelta)
        if self.motor_model is None:
            command = tau
            wanted = None
        else:
            wanted = tau / self.motor_model.torque_constant
            command = steady_state_voltage(self.motor_model, wanted, v)
        signals = None
        if want_signals:
            signals = task_signals(terms)
            signals.update(tau_d=tau, rho=rho, delta=delta, W_norm=float(np.linalg.norm(W)),
                           nn=W.T @ xi, xi_max=float(xi.max()), phi=phi.copy())
            if wanted is not None:
                signals.update(I_d=wanted, e1=wanted - current)
        return ControlOutput(command, rate, signals)

    def lyapunov(self, signals: dict, M: np.ndarray, inductance, zc: np.ndarray) -> float:
        """½eᵀe + ½rᵀMr + ½‖Ŵ‖²/γ_W + ½‖φ̂‖²/γ_φ + δ/γ (the torque-level part of eq. 39)."""
        L, g = self.layout, self.stage.gains
        e, r = signals["e"], signals["r"]
        value = 0.5 * (e @ e + r @ M @ r)
        if g.gamma_W > 0:
            value += 0.5 * float(np.sum(L.view(zc, "W") ** 2)) / g.gamma_W
        if g.gamma_phi > 0:
            phi = L.view(zc, "phi")
            value += 0.5 * float(phi @ phi) / g.gamma_phi
        if g.gamma_delta > 0:
            value += L.view(zc, "delta") / g.gamma_delta
        return float(value)

    def to_dict(self) -> dict:
        return {"kind": "baseline", **self.stage.to_dict(),
                "motor_model": None if self.motor_model is None else self.motor_model.to_dict()}
