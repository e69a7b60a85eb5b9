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

from .._numba import Pack, law, part
from .._validation import nonnegative_entries, positive_diagonal
from .._products import dot, mv, vm
from ..adaptation import Modifications, bound_rate, current_bound_regressor, delta_rate, robust_term, weight_rate
from ..exceptions import ParameterError
from ..model import RobotModel, frame_jacobians_lwa
from ..motors import MotorParameters
from ..plant import plant_rate
from ..rbf import RBFNetwork, gaussian_basis
from .base import (
    _INV_DENOMINATOR, _STAGE_GAINS, STAGE_PARTS, ControlOutput, SignalRow, StateLayout, TaskSpaceGains,
    TaskSpaceStage, network_parts, put, put_task_signals, task_space_step,
)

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
        object.__setattr__(self, "Kd1", positive_diagonal(self.Kd1, "K_d1"))
        object.__setattr__(self, "psi0", nonnegative_entries(self.psi0, 2, "CurrentLoopGains.psi0"))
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
        m, mz = known.m, 6 if self.stage.pose else known.m
        self.signal_layout = StateLayout(
            z=(mz,), z_d=(m,), e=(m,), e_N=(n,), r=(n,), g=(n,), I_d=(n,), e1=(n,), tau_d=(n,), rho=(), rho1=(),
            delta=(), delta1=(), W_norm=(), W1_norm=(), nn=(n,), nn1=(n,), xi_max=(), xi1_max=(), phi=(4,), psi=(2,))
        cg, km = current_gains, known_motors
        self.pack = Pack(*self.stage.parts, km.torque_constant, self.Kd1, km.resistance, km.back_emf_constant,
                         km.inductance, cg.psi0, current_network.centers, current_network._inv_denominator,
                         current_network.input_scale, current_network.input_offset,
                         (cg.gamma_W1, cg.gamma_psi, cg.gamma_delta1, modifications.delta1_floor, filter_time_constant))
        self._feedforward = _FEEDFORWARD[self.feedforward]
        self._lyapunov_slices = tuple(self.signal_layout.slices[k] for k in ("e", "r", "e1"))
        g = self.stage.gains
        self._lyapunov_gains = np.array([g.gamma_W, current_gains.gamma_W1, g.gamma_phi, current_gains.gamma_psi,
                                         g.gamma_delta, current_gains.gamma_delta1], dtype=float)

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
        """Eqs. 29 and 33 with the rates of eqs. 35–38: one call into :func:`proposed_step`."""
        stage = self.stage
        Id_rate = None
        if self._feedforward == _MODEL:
            L = self.layout
            W, phi, delta = L.view(zc, "W"), L.view(zc, "phi"), L.view(zc, "delta")
            _, dW, dphi, ddelta, *_ = stage.evaluate(t, q, v, W, phi, delta)
            Id_rate = self._desired_current_rate(t, q, v, current, W, phi, delta, dW, dphi, ddelta)
        constants = (self.pack.values, self.pack.bounds, stage.bound_max, self._feedforward, Id_rate)
        return stage.evaluate_with(proposed_step, t, q, v, current, zc, constants, want_signals, self.layout.size,
                                   self.signal_layout)

    @property
    def fused_step(self):
        """``(law, constants, dynamics, views)`` for the simulator's fused stage, or None (the
        MODEL feedforward, whose İ̂_d is computed in Python; a reference, subtask or task the
        pack does not hold, see :meth:`TaskSpaceStage.fused_inputs`). With ``M, C, G, _ =
        dynamics(q, q̇)``, ``law(t, M, C, G, *views, q, q̇, I, z_c, *constants, want_signals,
        command, out, *plant_constants, x, ẋ)`` is :meth:`evaluate` without its Python wrapper
        (U into ``command``, ``[ż_c, signals]`` into ``out``) followed by the plant's rate for
        that U (:attr:`RLEDPlant.fused_rate`); it returns the status of step 1."""
        inputs = self.stage.fused_inputs()
        if self._feedforward == _MODEL or inputs is None:
            return None
        constants = (self.pack.values, self.pack.bounds, self.stage.bound_max, self._feedforward, None)
        return (proposed_closed_loop, constants, *inputs)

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

    def lyapunov(self, signals, M: np.ndarray, inductance: np.ndarray, zc: np.ndarray) -> float:
        """E of eq. 39 with the ideal weights and bounds taken as zero (they are unknown):
        ½eᵀe + ½rᵀMr + ½e₁ᵀLe₁ + ½‖Ŵ‖²/γ_W + ½‖Ŵ₁‖²/γ_W1 + ½‖φ̂‖²/γ_φ + ½‖ψ̂‖²/γ_ψ + δ/γ + δ₁/γ₁."""
        if isinstance(signals, SignalRow):
            values, (se, sr, se1) = signals.values, self._lyapunov_slices
            e, r, e1 = values[se], values[sr], values[se1]
        else:
            e, r, e1 = signals["e"], signals["r"], signals["e1"]
        return lyapunov_function(e, r, e1, M, np.asarray(inductance, dtype=float), zc, self.stage.network.nodes,
                                 self.current_network.nodes, self._lyapunov_gains)

    @property
    def lyapunov_terms(self) -> tuple:
        """``(slices, N, N1, gains)`` of :func:`lyapunov_function` for compiled code: the
        ``[start, stop)`` of e, r, e₁ in a signal row, the nodes of the two networks and
        ``[γ_W, γ_W1, γ_φ, γ_ψ, γ, γ₁]``."""
        se, sr, se1 = self._lyapunov_slices
        slices = np.array([se.start, se.stop, sr.start, sr.stop, se1.start, se1.stop], dtype=np.int64)
        return slices, self.stage.network.nodes, self.current_network.nodes, self._lyapunov_gains

    def to_dict(self) -> dict:
        return {"kind": "proposed", **self.stage.to_dict(), "current_gains": self.current_gains.to_dict(),
                "current_network": self.current_network.to_dict(), "known_motors": self.motors.to_dict(),
                "feedforward": self.feedforward.value, "filter_time_constant": self.filter_time_constant}


_NONE, _MODEL, _FILTER = 0, 1, 2
_FEEDFORWARD = {CurrentFeedforward.NONE: _NONE, CurrentFeedforward.MODEL: _MODEL, CurrentFeedforward.FILTER: _FILTER}

# the parts of ProposedController.pack after the TaskSpaceStage's, in their order
(_KM, _KD1, _R, _KV, _L, _PSI0, _CENTERS1, _INV_DENOMINATOR1, _INPUT_SCALE1, _INPUT_OFFSET1,
 _CURRENT_GAINS) = range(STAGE_PARTS, STAGE_PARTS + 11)


@law
def current_loop_law(I_d, current, q, v, r, W1, psi, delta1, Id_rate, values, bounds, bound_max,
                     sigma_weights, sigma_bounds, feedforward):
    """Step 2: eq. 33 and the rates of eqs. 36, 38 and δ̇₁ = −γ₁δ₁, for the desired current
    I_d of step 1; with ``feedforward`` the part Ĥ = R̂I + k̂_v q̇ + L̂ İ̂_d of H (eq. 24) the
    known motors give is added. Returns ``(U, Ŵ̇₁, ψ̂̇, δ̇₁, e₁, ξ₁, ρ̂₁, Ŵ₁ᵀξ₁)``."""
    Kd1, psi0 = part(values, bounds, _KD1), part(values, bounds, _PSI0)
    gains = part(values, bounds, _CURRENT_GAINS)
    gamma_W1, gamma_psi, gamma_delta1, delta1_floor = gains[0], gains[1], gains[2], gains[3]
    centers, inv_denominator, scale, offset = network_parts(values, bounds, _CENTERS1)
    e1 = I_d - current                                                         # e₁ = I_d − I
    xi1 = gaussian_basis(np.concatenate((q, v, r, current)), centers, inv_denominator, scale, offset)  # y₁
    D = current_bound_regressor(v)
    rho1 = dot(D, psi)                                                         # ρ̂₁ = Dᵀψ̂
    nn1 = mv(W1.T, xi1)
    U = nn1 + Kd1 * e1 + robust_term(rho1, e1, delta1)                         # eq. 33
    if feedforward:
        R, kv, L = part(values, bounds, _R), part(values, bounds, _KV), part(values, bounds, _L)
        U = U + R * current + kv * v + L * Id_rate                             # Ĥ
    dW1 = weight_rate(gamma_W1, xi1, e1, W1, sigma_weights)                    # eq. 36
    e1_norm = math.sqrt(dot(e1, e1))
    dpsi = bound_rate(gamma_psi, D, e1_norm, psi, psi0, sigma_bounds, bound_max)  # eq. 38
    ddelta1 = delta_rate(gamma_delta1, delta1, delta1_floor)                  # δ̇₁ = −γ₁δ₁
    return U, dW1, dpsi, ddelta1, e1, xi1, rho1, nn1


@law
def proposed_step(t, J6, Jdot6, M, C, G, z, errors, samples, g_given, gdot_given, joint_jacobians, q, v, current, zc,
                  values, bounds, bound_max, feedforward, Id_rate_model, want_signals, command, out):
    """One evaluation of :class:`ProposedController` at t: step 1 (:func:`task_space_step`,
    which takes the arguments up to ``q̇``, see :meth:`TaskSpaceStage.step_inputs`) and step 2;
    write U into ``command`` and ``[ż_c, signals]`` into ``out`` (the signals in the order of
    its ``signal_layout``, if wanted) and return the status of step 1. ``Id_rate_model`` is İ̂_d
    for the MODEL feedforward, else None."""
    n = q.size
    N = part(values, bounds, _INV_DENOMINATOR).size
    N1 = part(values, bounds, _INV_DENOMINATOR1).size
    W = zc[:N * n].reshape((N, n))
    W1 = zc[N * n:(N + N1) * n].reshape((N1, n))
    k = (N + N1) * n
    phi, psi, delta, delta1 = zc[k:k + 4], zc[k + 4:k + 6], zc[k + 6], zc[k + 7]
    status, force, dW, dphi, ddelta, xi, rho, nn, z_task, zd, e, eN, r, g = task_space_step(
        t, J6, Jdot6, M, C, G, z, errors, samples, g_given, gdot_given, joint_jacobians, q, v, W, phi, delta,
        values, bounds, bound_max)
    gains = part(values, bounds, _STAGE_GAINS)
    sigma_weights, sigma_bounds = gains[3], gains[4]
    I_d = force / part(values, bounds, _KM)                                    # eq. 29: K̂_m I_d = …
    if feedforward == _FILTER:  # the command filter: ζ̇ = İ̂_d = (I_d − ζ)/τ
        Id_rate = (I_d - zc[k + 8:k + 8 + n]) / part(values, bounds, _CURRENT_GAINS)[4]
    elif Id_rate_model is None:
        Id_rate = np.zeros(n)  # no feedforward: not used
    else:
        Id_rate = Id_rate_model
    U, dW1, dpsi, ddelta1, e1, xi1, rho1, nn1 = current_loop_law(
        I_d, current, q, v, r, W1, psi, delta1, Id_rate, values, bounds, bound_max, sigma_weights, sigma_bounds,
        feedforward != _NONE)
    command[:] = U
    rate = out
    rate[:N * n] = dW.ravel()
    rate[N * n:k] = dW1.ravel()
    rate[k:k + 4] = dphi
    rate[k + 4:k + 6] = dpsi
    rate[k + 6] = ddelta
    rate[k + 7] = ddelta1
    if feedforward == _FILTER:
        rate[k + 8:k + 8 + n] = Id_rate
    if want_signals:  # in the order of ProposedController.signal_layout
        j = k + 8 + (n if feedforward == _FILTER else 0)
        j = put_task_signals(out, j, z_task, zd, e, eN, r, g)
        j = put(out, j, I_d)
        j = put(out, j, e1)
        j = put(out, j, force)
        w, w1 = W.ravel(), W1.ravel()
        out[j], out[j + 1], out[j + 2], out[j + 3] = rho, rho1, delta, delta1
        out[j + 4], out[j + 5] = math.sqrt(dot(w, w)), math.sqrt(dot(w1, w1))  # ‖Ŵ‖, ‖Ŵ₁‖
        j = put(out, j + 6, nn)
        j = put(out, j, nn1)
        out[j], out[j + 1] = xi.max(), xi1.max()
        j = put(out, j + 2, phi)
        put(out, j, psi)
    return status


@law
def proposed_closed_loop(t, M, C, G, Jw, dJw, joint_linear, joint_angular, tip, in_support, joint_jacobians, q, v,
                         current, zc, values, bounds, bound_max, feedforward, Id_rate_model, want_signals, command, out,
                         plant_values, plant_bounds, x, x_rate):
    """The tip's J, J̇ (:func:`~rled_redundant.model.frame_jacobians_lwa`), :func:`proposed_step`,
    then :func:`~rled_redundant.plant.plant_rate` of the plant state ``x`` for its U: one RK4
    stage of the closed loop but the arm's acceleration, in one call from Python (see
    :attr:`ProposedController.fused_step`)."""
    J6, Jdot6 = frame_jacobians_lwa(Jw, dJw, joint_linear, joint_angular, tip, in_support)
    status = proposed_step(t, J6, Jdot6, M, C, G, tip, None, None, None, None, joint_jacobians, q, v, current, zc,
                           values, bounds, bound_max, feedforward, Id_rate_model, want_signals, command, out)
    plant_rate(t, x, command, plant_values, plant_bounds, x_rate)
    return status


@law
def lyapunov_function(e, r, e1, M, inductance, zc, N, N1, gains):
    """E of eq. 39 (see :meth:`ProposedController.lyapunov`) for the controller state zc
    (N, N1 nodes) and ``gains = [γ_W, γ_W1, γ_φ, γ_ψ, γ, γ₁]``."""
    n = e1.size
    k = (N + N1) * n
    W, W1, phi, psi, delta, delta1 = zc[:N * n], zc[N * n:k], zc[k:k + 4], zc[k + 4:k + 6], zc[k + 6], zc[k + 7]
    gamma_W, gamma_W1, gamma_phi, gamma_psi, gamma_delta, gamma_delta1 = (
        gains[0], gains[1], gains[2], gains[3], gains[4], gains[5])
    value = 0.5 * (dot(e, e) + dot(vm(r, M), r) + dot(e1, inductance * e1))
    if gamma_W > 0:
        value += 0.5 * dot(W, W) / gamma_W
    if gamma_W1 > 0:
        value += 0.5 * dot(W1, W1) / gamma_W1
    if gamma_phi > 0:
        value += 0.5 * dot(phi, phi) / gamma_phi
    if gamma_psi > 0:
        value += 0.5 * dot(psi, psi) / gamma_psi
    if gamma_delta > 0:
        value += delta / gamma_delta
    if gamma_delta1 > 0:
        value += delta1 / gamma_delta1
    return value
