"""The baseline: Rani & Kumar (2016), the same task-space law at torque level, motors ignored.

Its command is eq. 29 applied as a torque, ``τ = X̂ + K₁ r + Jᵀe + Ŵᵀξ + ρ̂² r/(ρ̂‖r‖+δ)``,
with the adaptation laws of eqs. 35 and 37. On a torque-driven plant that is the end. On
the RLED plant the torque reaches the motors through the static motor model: the
voltage that would hold the wanted current ``I_w = τ / K̂_m`` in steady state,
``U = R̂ I_w + k̂_v q̇`` — what a designer who ignores the motors' dynamics would send.
"""

from __future__ import annotations

import math

import numpy as np

from .._numba import Pack, law, part
from .._products import dot, vm
from ..adaptation import Modifications
from ..model import RobotModel, frame_jacobians_lwa
from ..motors import MotorParameters, static_voltage
from ..plant import plant_rate
from ..rbf import RBFNetwork
from .base import (
    _INV_DENOMINATOR, STAGE_PARTS, ControlOutput, StateLayout, TaskSpaceGains, TaskSpaceStage,
    put, put_task_signals, task_space_step,
)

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
        n, m = known.n, known.m
        self.layout = StateLayout(W=(network.nodes, n), phi=(4,), delta=())
        shapes = dict(z=(6 if self.stage.pose else m,), z_d=(m,), e=(m,), e_N=(n,), r=(n,), g=(n,), tau_d=(n,), rho=(),
                      delta=(), W_norm=(), nn=(n,), xi_max=(), phi=(4,))
        if motor_model is not None:
            shapes.update(I_d=(n,), e1=(n,))
        self.signal_layout = StateLayout(**shapes)
        S, g = self.signal_layout.slices, self.stage.gains
        self._lyapunov_terms = (
            np.array([S["e"].start, S["e"].stop, S["r"].start, S["r"].stop, 0, 0], dtype=np.int64),
            network.nodes, 0, np.array([g.gamma_W, g.gamma_phi, g.gamma_delta], dtype=float))
        none = np.zeros(0)
        mm = motor_model
        self.pack = Pack(*self.stage.parts, none if mm is None else mm.torque_constant,
                         none if mm is None else mm.resistance, none if mm is None else mm.back_emf_constant)

    def initial_state(self, t: float = 0.0, q=None, v=None, current=None) -> np.ndarray:
        L = self.layout
        return L.pack(W=np.zeros(L.shapes["W"]), phi=self.stage.gains.phi0, delta=self.stage.gains.delta0)

    def evaluate(self, t, q, v, current, zc, want_signals=False) -> ControlOutput:
        """Eq. 29 as a torque (or, with the motor model, its static voltage) with the rates of
        eqs. 35 and 37: one call into :func:`torque_level_step`."""
        constants = (self.pack.values, self.pack.bounds, self.stage.bound_max)
        return self.stage.evaluate_with(torque_level_step, t, q, v, current, zc, constants, want_signals,
                                        self.layout.size, self.signal_layout)

    @property
    def fused_step(self):
        """``(law, constants, dynamics, views)`` for the simulator's fused stage, or None, as
        :attr:`ProposedController.fused_step`."""
        inputs = self.stage.fused_inputs()
        if inputs is None:
            return None
        return (torque_level_closed_loop, (self.pack.values, self.pack.bounds, self.stage.bound_max), *inputs)

    def lyapunov(self, signals: dict, M: np.ndarray, inductance, zc: np.ndarray) -> float:
        """½eᵀe + ½rᵀMr + ½‖Ŵ‖²/γ_W + ½‖φ̂‖²/γ_φ + δ/γ (the torque-level part of eq. 39)."""
        _, N, _, gains = self._lyapunov_terms
        return float(torque_level_lyapunov(np.asarray(signals["e"], dtype=float), np.asarray(signals["r"], dtype=float),
                                           M, zc, N, gains))

    @property
    def lyapunov_terms(self) -> tuple:
        """``(slices, N, N1, gains)`` of the Lyapunov function for compiled code: the
        ``[start, stop)`` of e, r (and e₁: empty here) in a signal row, the nodes of the two
        networks (N1 = 0) and the adaptation gains ``[γ_W, γ_φ, γ]``."""
        return self._lyapunov_terms

    def to_dict(self) -> dict:
        return {"kind": "baseline", **self.stage.to_dict(),
                "motor_model": None if self.motor_model is None else self.motor_model.to_dict()}


# the parts of TorqueLevelController.pack after the TaskSpaceStage's (the motor model; empty without)
_KM, _R, _KV = range(STAGE_PARTS, STAGE_PARTS + 3)


@law
def torque_level_step(t, J6, Jdot6, M, C, G, z, errors, samples, g_given, gdot_given, joint_jacobians, q, v, current,
                      zc, values, bounds, bound_max, want_signals, command, out):
    """One evaluation of :class:`TorqueLevelController` at t: step 1 (:func:`task_space_step`)
    as the torque τ, or through the static motor model ``U = R̂ τ/K̂_m + k̂_v q̇``; write the
    command into ``command`` and ``[ż_c, signals]`` into ``out`` (the signals in the order of
    its ``signal_layout``, if wanted) and return the status of step 1."""
    n = q.size
    N = part(values, bounds, _INV_DENOMINATOR).size
    W = zc[:N * n].reshape((N, n))
    k = N * n
    phi, delta = zc[k:k + 4], zc[k + 4]
    status, tau, dW, dphi, ddelta, xi, rho, nn, z_task, zd, e, eN, r, g = task_space_step(
        t, J6, Jdot6, M, C, G, z, errors, samples, g_given, gdot_given, joint_jacobians, q, v, W, phi, delta,
        values, bounds, bound_max)
    motors = part(values, bounds, _KM).size > 0
    if motors:
        wanted = tau / part(values, bounds, _KM)                               # I_w = τ / K̂_m
        command[:] = static_voltage(part(values, bounds, _R), part(values, bounds, _KV), wanted, v)
    else:
        wanted = tau
        command[:] = tau
    rate = out
    rate[:k] = dW.ravel()
    rate[k:k + 4] = dphi
    rate[k + 4] = ddelta
    if want_signals:  # in the order of TorqueLevelController.signal_layout
        j = k + 5
        j = put_task_signals(out, j, z_task, zd, e, eN, r, g)
        j = put(out, j, tau)
        w = W.ravel()
        out[j], out[j + 1], out[j + 2] = rho, delta, math.sqrt(dot(w, w))           # ρ̂, δ, ‖Ŵ‖
        j = put(out, j + 3, nn)
        out[j] = xi.max()
        j = put(out, j + 1, phi)
        if motors:
            j = put(out, j, wanted)
            if current is not None:  # (a torque-driven plant has no current)
                put(out, j, wanted - current)
    return status


@law
def torque_level_closed_loop(t, M, C, G, Jw, dJw, joint_linear, joint_angular, tip, in_support, joint_jacobians, q, v,
                             current, zc, values, bounds, bound_max, want_signals, command, out, plant_values,
                             plant_bounds, x, x_rate):
    """The tip's J, J̇, :func:`torque_level_step`, then :func:`~rled_redundant.plant.plant_rate`
    for its command (as :func:`~rled_redundant.controllers.proposed.proposed_closed_loop`)."""
    J6, Jdot6 = frame_jacobians_lwa(Jw, dJw, joint_linear, joint_angular, tip, in_support)
    status = torque_level_step(t, J6, Jdot6, M, C, G, tip, None, None, None, None, joint_jacobians, q, v, current, zc,
                               values, bounds, bound_max, want_signals, command, out)
    plant_rate(t, x, command, plant_values, plant_bounds, x_rate)
    return status


@law
def torque_level_lyapunov(e, r, M, zc, N, gains):
    """½eᵀe + ½rᵀMr + ½‖Ŵ‖²/γ_W + ½‖φ̂‖²/γ_φ + δ/γ for the controller state
    ``zc = [Ŵ (N×n), φ̂ (4), δ]`` and ``gains = [γ_W, γ_φ, γ]`` (a zero gain drops its term)."""
    k = N * r.size
    W, phi, delta = zc[:k], zc[k:k + 4], zc[k + 4]
    value = 0.5 * (dot(e, e) + dot(vm(r, M), r))
    if gains[0] > 0:
        value += 0.5 * dot(W, W) / gains[0]
    if gains[1] > 0:
        value += 0.5 * dot(phi, phi) / gains[1]
    if gains[2] > 0:
        value += delta / gains[2]
    return value
