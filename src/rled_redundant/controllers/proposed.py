"""The proposed controller: backstepping through the motor currents (section 5).

Step 1 (dynamic level): the desired current I_d from eq. 29, ``K̂_m I_d = …``
(:func:`~rled_redundant.controllers.task_space.dynamic_level`).
Step 2 (actuator level): the voltage of eq. 33,

    U = Ŵ₁ᵀ ξ₁(y₁) + K_d1 e₁ + ρ̂₁² e₁ / (ρ̂₁ ‖e₁‖ + δ₁),     e₁ = I_d − I,

with the adaptation laws of eqs. 35–38 and δ̇ = −γδ, δ̇₁ = −γ₁δ₁. Its state is
``(Ŵ, Ŵ₁, φ̂, ψ̂, δ, δ₁)``, and ζ with the command filter.

The paper leaves all of ``H(y₁) = R I + k_v q̇ + L İ_d`` (eq. 24) to the second network.
With ``feedforward = "filter"`` (a departure, docs/paper-fidelity.md) the controller adds the
part its known motor model gives, ``Ĥ = R̂ I + k̂_v q̇ + L̂ İ̂_d``, and the network learns only
``H − Ĥ`` — the split eq. 21 makes for X — with İ̂_d from the command filter of dynamic-surface
/ command-filtered backstepping (Swaroop et al. 2000; Farrell et al. 2009):
``ζ̇ = (I_d − ζ)/τ_f``, ``İ̂_d = (I_d − ζ)/τ_f``.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass
from typing import Annotated, Any, NamedTuple

import numpy as np

from ..adaptation import bound_rate, current_bound_regressor, delta_rate, robust_term, weight_rate
from ..exceptions import ParameterError
from ..model import KnownTerms
from ..plant import Measurement
from ..rbf import Centers, InputBlock, NetworkSpec, gaussian_basis, on_path
from ..schema import NONNEGATIVE, POSITIVE, Part, param, resolve
from ..redundancy import Subtask
from ..unknowns import proposed_unknowns
from .base import Choice, ControllerKind, Finding, LoopMode, ModePoint, TuningContext
from .loops import bound_growth, outer_loop, start_on_path_with_current, tune_alpha, tune_outer, tune_robust
from .task_space import (
    TaskSpaceGains, TaskTerms, dynamic_level, first_network_on_path, network_input, path_samples, task_space,
)

__all__ = ["CurrentFeedforward", "ProposedGains", "ProposedState", "ProposedSignals", "proposed", "PROPOSED",
           "PROPOSED_WITHOUT_NETWORKS", "current_network_input", "current_network_input_blocks"]


class ProposedState(NamedTuple):
    W: Annotated[np.ndarray, Part(("N", "n"), "N·m", "Ŵ, the weights of the first network (eqs. 25, 35)")]
    W1: Annotated[np.ndarray, Part(("N1", "n"), "V", "Ŵ₁, the weights of the second network (eqs. 31, 36)")]
    phi: Annotated[np.ndarray, Part((4,), "-", "φ̂, estimates of [b1, b2, b3, ε_N] (eqs. 28, 37)")]
    psi: Annotated[np.ndarray, Part((2,), "-", "ψ̂ (eq. 38)")]
    delta: Annotated[float, Part((), "N·m", "δ of eq. 29, δ̇ = −γ(δ − δ_min)")]
    delta1: Annotated[float, Part((), "V", "δ₁ of eq. 33")]
    zeta: Annotated[np.ndarray, Part(("f",), "A", "ζ, the command filter's state (empty without the filter)")]


class ProposedSignals(NamedTuple):
    e_N: Annotated[np.ndarray, Part(("n",), "rad/s", "e_N, the subtask error (eq. 12)")]
    r: Annotated[np.ndarray, Part(("n",), "rad/s", "r, the filtered error (eq. 15)")]
    I_d: Annotated[np.ndarray, Part(("n",), "A", "I_d, the desired current (eq. 29)")]
    e1: Annotated[np.ndarray, Part(("n",), "A", "e₁ = I_d − I")]
    tau_d: Annotated[np.ndarray, Part(("n",), "N·m", "K̂_m I_d, the right side of eq. 29")]
    rho: Annotated[float, Part((), "N·m", "ρ̂ = Bᵀφ̂ (eq. 28)")]
    rho1: Annotated[float, Part((), "V", "ρ̂₁ = Dᵀψ̂")]
    delta: Annotated[float, Part((), "N·m", "δ")]
    delta1: Annotated[float, Part((), "V", "δ₁")]
    W_norm: Annotated[float, Part((), "N·m", "‖Ŵ‖")]
    W1_norm: Annotated[float, Part((), "V", "‖Ŵ₁‖")]
    nn: Annotated[np.ndarray, Part(("n",), "N·m", "Ŵᵀξ(y), the first network's output")]
    nn1: Annotated[np.ndarray, Part(("n",), "V", "Ŵ₁ᵀξ₁(y₁), the second network's output")]
    xi_max: Annotated[float, Part((), "-", "max ξ(y): how much the first network sees its input")]
    xi1_max: Annotated[float, Part((), "-", "max ξ₁(y₁)")]
    phi: Annotated[np.ndarray, Part((4,), "-", "φ̂")]
    psi: Annotated[np.ndarray, Part((2,), "-", "ψ̂")]


class CurrentFeedforward(enum.Enum):
    """How much of H(y₁) (eq. 24) the controller computes from its known motor model."""

    NONE = "none"
    """The paper: all of H is left to the second network."""
    FILTER = "filter"
    """Ĥ = R̂I + k̂_v q̇ + L̂ İ̂_d, İ̂_d from a first-order command filter of I_d."""


@dataclass(frozen=True, kw_only=True)
class ProposedGains(TaskSpaceGains):
    """Step 1's gains (:class:`TaskSpaceGains`), step 2's (eq. 33) and its adaptation (eqs. 36, 38)."""

    Kd1: tuple | float = param(0.5, shape=("n",), unit="V/A", doc="K_d1 of eq. 33, diag(0.5, 0.5, 0.5)",
                               check=POSITIVE)
    gamma_W1: float = param(1.0, doc="Γ_W1 = γ I of eq. 36 (the paper's I₅)", check=NONNEGATIVE)
    gamma_psi: float = param(1.0, doc="Γ_ψ = γ I of eq. 38 (the paper's I₂)", check=NONNEGATIVE)
    gamma_delta1: float = param(1.0, unit="1/s", doc="γ₁ of δ̇₁ = −γ₁δ₁", check=NONNEGATIVE)
    delta1_0: float = param(1.0, unit="V", doc="δ₁(0)", check=NONNEGATIVE)
    psi0: tuple = param((0.0, 0.0), shape=(2,), doc="ψ̂(0) [V, V·s/rad]", check=NONNEGATIVE)
    current_network: NetworkSpec = param(NetworkSpec(), shape=("y1",),
                                         doc="the second network, input y₁ = [q, q̇, r, I] of 4n (eq. 31)")
    feedforward: CurrentFeedforward = param("none", shape=None,
                                            doc="'none' (the paper) or 'filter': Ĥ from the known motors")
    filter_time_constant: float = param(1e-3, unit="s", doc="τ_f of the command filter", check=POSITIVE)


class ProposedParams(NamedTuple):
    gains: Any   # ProposedGainsValues
    motors: Any  # the known motors (Motors)


def current_network_input(q: np.ndarray, v: np.ndarray, r: np.ndarray, I: np.ndarray) -> np.ndarray:
    """``y₁ = [q, q̇, r, I]`` of eq. 31 (a choice: the text says H(y₁) depends on them): 4n entries."""
    return np.concatenate((q, v, r, I))


def current_network_input_blocks(n: int) -> tuple[InputBlock, ...]:
    """The blocks of y₁ for its normalisation along the desired motion: r, zero there, is scaled like q̇."""
    return (InputBlock("q", n), InputBlock("v", n), InputBlock("r", n, like="v"), InputBlock("I", n))


def proposed(t: float, y: Measurement, known: KnownTerms, task: TaskTerms, sub: Subtask, x: ProposedState,
             p: ProposedParams) -> tuple[np.ndarray, ProposedState, ProposedSignals]:
    """Eqs. 29 and 33 with the rates of eqs. 35–38 (see the module docstring)."""
    gains, km, mods = p.gains, p.motors, p.gains.modifications
    ts = task_space(task, known, sub, y.v, gains.alpha)
    step1 = dynamic_level(ts, task, network_input(task, sub, y.q, y.v), y.v, x.W, x.phi, x.delta, gains)
    I_d = step1.force / km.torque_constant                                   # eq. 29: K̂_m I_d = …
    e1 = I_d - y.I
    xi1 = gaussian_basis(current_network_input(y.q, y.v, ts.r, y.I), gains.current_network)   # eq. 31
    D = current_bound_regressor(y.v)
    rho1 = D @ x.psi                                                          # ρ̂₁ = Dᵀψ̂
    nn1 = x.W1.T @ xi1
    U = nn1 + gains.Kd1 * e1 + robust_term(rho1, e1, x.delta1)                # eq. 33
    I_d_rate = (I_d[:x.zeta.size] - x.zeta) / gains.filter_time_constant      # the command filter (empty without)
    if gains.feedforward == "filter":                                         # + Ĥ = R̂ I + k̂_v q̇ + L̂ İ̂_d
        U = U + km.resistance * y.I + km.back_emf_constant * y.v + km.inductance * I_d_rate
    rate = ProposedState(
        W=step1.W_rate, W1=weight_rate(gains.gamma_W1, xi1, e1, x.W1, mods.sigma_weights),          # eq. 36
        phi=step1.phi_rate,
        psi=bound_rate(gains.gamma_psi, D, np.linalg.norm(e1), x.psi, gains.psi0, mods.sigma_bounds,
                       mods.bound_max),                                                               # eq. 38
        delta=step1.delta_rate, delta1=delta_rate(gains.gamma_delta1, x.delta1, mods.delta1_floor), zeta=I_d_rate)
    signals = ProposedSignals(
        e_N=ts.e_N, r=ts.r, I_d=I_d, e1=e1, tau_d=step1.force, rho=step1.rho, rho1=rho1, delta=x.delta,
        delta1=x.delta1, W_norm=np.linalg.norm(x.W), W1_norm=np.linalg.norm(x.W1), nn=step1.nn, nn1=nn1,
        xi_max=step1.xi.max(), xi1_max=xi1.max(), phi=x.phi, psi=x.psi)
    return U, rate, signals


def _values(gains: ProposedGains, context) -> ProposedParams:
    if context.known_motors is None:
        raise ParameterError("controller.kind = 'proposed' outputs motor voltages: the plant needs motors.")
    values = first_network_on_path(gains, resolve(gains, context.dims, "controller"), context)
    return ProposedParams(gains=_current_network_on_path(gains, values, context), motors=context.known_motors)


def _current_network_on_path(gains: ProposedGains, values, context):
    """The second network placed on the desired motion when its ``centers = "path"``: y₁ there
    with r = 0 and I = I_d = X̂ / K̂_m (eq. 29 with r = e = 0 and Ŵ = 0)."""
    spec, key = gains.current_network, "controller.current_network"
    if spec.centers is not Centers.PATH:
        return values
    km = context.known_motors.torque_constant
    y1 = np.array([current_network_input(s.q, s.v, np.zeros_like(s.v), s.ts.X / km)
                   for s in path_samples(context, values.alpha, spec, key)])
    return values._replace(current_network=on_path(spec, y1, current_network_input_blocks(context.dims["n"]), key))


def _values_without_networks(gains: ProposedGains, context) -> ProposedParams:
    """The same controller with Γ_W = Γ_W1 = 0: Ŵ, Ŵ₁ stay at their start, 0 (the ablation)."""
    return _values(gains.replace(gamma_W=0.0, gamma_W1=0.0), context)


def _truth(t, signals, plant, gains, context) -> dict:
    """X − X̂, H − Ĥ and what each stage must supply, from the true plant (:mod:`~rled_redundant.unknowns`)."""
    return proposed_unknowns(t, signals, plant, context.known, context.known_motors,
                             gains.feedforward is CurrentFeedforward.FILTER)


def _dims(gains: ProposedGains, context) -> dict:
    n, m = context.dims["n"], context.dims["m"]
    filtered = gains.feedforward is CurrentFeedforward.FILTER
    return {"N": gains.network.nodes, "N1": gains.current_network.nodes, "f": n if filtered else 0,
            "y": 4 * m + 4 * n, "y1": 4 * n}


def _initial(gains, p, dims) -> ProposedState:
    gains = p.gains
    return ProposedState(W=np.zeros((dims["N"], dims["n"])), W1=np.zeros((dims["N1"], dims["n"])),
                         phi=gains.phi0.copy(), psi=gains.psi0.copy(), delta=gains.delta0, delta1=gains.delta1_0,
                         zeta=np.zeros(dims["f"]))


def _settle(x: ProposedState, signals, p) -> ProposedState:
    """The command filter starts at I_d(0), so that it does not see a step at t = 0."""
    return x._replace(zeta=np.asarray(signals["I_d"])[:x.zeta.size].copy())


def lyapunov(signals, M, L, gains) -> np.ndarray:
    """E of eq. 39 over logged samples, the ideal weights and bounds taken as zero (they are
    unknown): ½eᵀe + ½rᵀMr + ½e₁ᵀLe₁ + ½‖Ŵ‖²/γ_W + ½‖Ŵ₁‖²/γ_W1 + ½‖φ̂‖²/γ_φ + ½‖ψ̂‖²/γ_ψ + δ/γ + δ₁/γ₁
    (a zero adaptation gain drops its term)."""
    e, r, e1 = signals["e"], signals["r"], signals["e1"]
    E = 0.5 * (np.sum(e * e, axis=1) + np.einsum("ki,kij,kj->k", r, M, r) + np.sum(e1 * L * e1, axis=1))
    squares = ((gains.gamma_W, signals["W_norm"] ** 2), (gains.gamma_W1, signals["W1_norm"] ** 2),
               (gains.gamma_phi, np.sum(signals["phi"] ** 2, axis=1)), (gains.gamma_psi, np.sum(signals["psi"] ** 2, axis=1)))
    for gain, value in squares:
        if gain > 0:
            E = E + 0.5 * value / gain
    for gain, value in ((gains.gamma_delta, signals["delta"]), (gains.gamma_delta1, signals["delta1"])):
        if gain > 0:
            E = E + value / gain
    return E


def loop_modes(p, at: ModePoint) -> list[LoopMode]:
    """The outer loop, the current loop — ``L İ = U − R I − k_v q̇`` with ``U = K_d1 e₁ + …``: the mode
    (R̂ + K_d1)/L̂, or K_d1/L̂ when the feedforward's R̂ I cancels R — and the command filter, 1/τ_f."""
    gains, km = p.gains, p.motors
    modes = outer_loop(p, at)
    filtered = gains.feedforward == "filter"
    if km.inductance.size:
        if filtered:
            modes.append(LoopMode("the current loop (K_d1/L̂)", float(np.max(gains.Kd1 / km.inductance))))
        else:
            modes.append(LoopMode("the current loop ((R̂ + K_d1)/L̂)",
                                  float(np.max((km.resistance + gains.Kd1) / km.inductance))))
    if filtered:
        modes.append(LoopMode("the command filter (1/τ_f)", 1.0 / gains.filter_time_constant))
    return modes


def tuning(ctx: TuningContext) -> list[Choice]:
    """K₁ and α (:mod:`.loops`), then the command filter within the step and K_d1 so that the current
    loop is no slower than the outer loop, then the robust terms' caps and floors."""
    choices, omega_o = tune_outer(ctx, ctx.budget)
    choices += tune_alpha(ctx, omega_o)
    choices += _tune_current_loop(ctx, omega_o)
    return choices + tune_robust(ctx, current=True)


def _tune_current_loop(ctx: TuningContext, omega_o: float) -> list[Choice]:
    gains, km = ctx.p.gains, ctx.p.motors
    if km is None or not ctx.motors.inductance.size:
        return []
    out = []
    feedforward = gains.feedforward == "filter"
    if feedforward and 1.0 / float(gains.filter_time_constant) > ctx.resolved:
        tau_f = 1.0 / ctx.resolved
        out.append(Choice("filter_time_constant", float(f"{tau_f:.3g}"),
                          f"its mode 1/τ_f within {ctx.share:.0%} of RK4's limit at dt = {ctx.dt:g} s"))
    # L İ = U − R I − k_v q̇: with U = K_d1 e₁ + …, the mode (R + K_d1)/L; the feedforward's
    # R̂ I cancels R, leaving K_d1/L (what R̂ misses, within the margin)
    own = 0.0 if feedforward else np.asarray(km.resistance, dtype=float)
    Kd1 = np.asarray(gains.Kd1, dtype=float)
    inner = (own + Kd1) * ctx.margin / km.inductance
    wanted = min(omega_o, ctx.budget / ctx.margin)
    fast, slow = inner > ctx.budget, inner < 0.5 * wanted
    if np.any(fast) or np.any(slow):
        # per motor: one too fast for the step down to the step's budget, one slower than half the outer loop up
        # to it, the others kept (a current loop faster than the outer loop holds the torque closer: the rule is
        # "no slower", and lowering a given K_d1 to the outer loop's mode cost ur5_circle 1.9 -> 18 mm over 5 s)
        mode = np.where(fast, ctx.budget / ctx.margin, np.where(slow, wanted, inner / ctx.margin))
        Kd1 = np.clip(mode * km.inductance - own, 0.1, None)
        low, high = float(np.min(inner)) / ctx.margin, float(np.max(inner)) / ctx.margin
        was = f"{low:.3g}" if f"{low:.3g}" == f"{high:.3g}" else f"{low:.3g}–{high:.3g}"
        what = "K_d1/L̂" if feedforward else "(R̂ + K_d1)/L̂"
        out.append(Choice("Kd1", [float(f"{k:.4g}") for k in np.broadcast_to(Kd1, inner.shape)],
                          f"the current loop's mode {what} within the step's {ctx.budget / ctx.margin:.3g} rad/s and "
                          f"no slower than the outer loop's {wanted:.3g} rad/s (was {was} rad/s)"
                          + ("" if np.all(fast | slow) else f"; motors {_motor_list(~(fast | slow))} kept")))
    return out


def _motor_list(which: np.ndarray) -> str:
    """Motors as 1-based numbers, e.g. "4, 5, 6"."""
    return ", ".join(str(i + 1) for i in np.flatnonzero(which))


def review(results, gains, thresholds) -> list[Finding]:
    """The adaptive bounds ρ̂ (eq. 37) and ρ̂₁ (eq. 38) still growing in the run's second half."""
    return bound_growth(results, gains, (("rho", "ρ̂"), ("rho1", "ρ̂₁")), thresholds.bound_growth)


PROPOSED = ControllerKind(
    name="proposed", law=proposed, gains=ProposedGains, state=ProposedState, signals=ProposedSignals,
    output="voltage", values=_values, dims=_dims, initial=_initial, settle=_settle, lyapunov=lyapunov, truth=_truth,
    on_path=start_on_path_with_current, loop_modes=loop_modes, tuning=tuning, review=review,
    label="proposed (RBF backstepping)",
    doc="the paper's RBF-network backstepping controller (section 5): outputs motor voltages")

#: The ablation: :data:`PROPOSED` with both networks off (Γ_W = Γ_W1 = 0, Ŵ = Ŵ₁ = 0), every
#: other gain, law and state as the scenario gives them.
PROPOSED_WITHOUT_NETWORKS = dataclasses.replace(
    PROPOSED, name="proposed_without_networks", values=_values_without_networks,
    label="proposed without networks (the ablation)",
    doc="the proposed controller with both RBF networks off (Γ_W = Γ_W1 = 0, Ŵ = Ŵ₁ = 0): the ablation")
