"""The loops the task-space controllers share: their fastest modes, their start on the path, and
the rules that size their gains for an arm.

RK4 is stable for a mode λ only while |λ dt| < 2.785 and accurate well below that, so each loop
declares its fastest mode (:func:`outer_loop`, for ``ControllerKind.loop_modes``) and sizes its
gains within a budget of modes (``ControllerKind.tuning``, :class:`~.base.TuningContext`):

- **K₁** per joint so that the outer loop's fastest mode, max over the path of λ_max(M̂⁻¹K₁)
  (with a margin for the true arm being lighter than the known model), is at the budget, the
  given K₁ kept where it is slower (:func:`tune_outer`);
- **α** (the task-space error's rate) a twentieth of the outer loop's mode, a given one up to a
  tenth kept (:func:`tune_alpha`);
- **the robust terms' caps and floors**, so that each robust term's gain inside its boundary
  layer, ρ_max²/δ_min, adds at most the robust budget to its loop (:func:`tune_robust`).
"""

from __future__ import annotations

import math

import numpy as np

from .base import Choice, Finding, LoopMode, ModePoint, OnPath, TuningContext

__all__ = ["outer_mode", "outer_loop", "start_on_path", "start_on_path_with_current", "tune_outer", "tune_alpha",
           "tune_robust", "path_speed", "bound_growth"]


def outer_mode(M: np.ndarray, K1: np.ndarray) -> float:
    """λ_max(M⁻¹K₁) [1/s]: the fastest mode of the velocity loop ``M ṙ = −K₁ r + …`` (eq. 29 in eq. 6)."""
    return float(np.max(np.real(np.linalg.eigvals(np.linalg.solve(M, np.diag(K1))))))


def outer_loop(p, at: ModePoint) -> list[LoopMode]:
    """The outer loop of a task-space controller whose gains have K₁ (``p.gains.K1``)."""
    return [LoopMode("the outer loop (λ_max(M⁻¹K₁))", outer_mode(at.M, p.gains.K1))]


def start_on_path(signals, p) -> OnPath:
    """On the path: q̇ = v_r, i.e. the filtered error r (eq. 15) is zero; no current to carry."""
    return OnPath(velocity_error=np.asarray(signals["r"]), current=None)


def start_on_path_with_current(signals, p) -> OnPath:
    """On the path with the drives carrying the desired current I_d (e₁ = 0)."""
    return OnPath(velocity_error=np.asarray(signals["r"]), current=np.asarray(signals["I_d"]))


def _path_mode(ctx: TuningContext, K1: np.ndarray) -> float:
    return max(outer_mode(ctx.known.mass_matrix(q), K1) for q in ctx.path)


def tune_outer(ctx: TuningContext, budget: float, why: str = "") -> tuple[list[Choice], float]:
    """K₁ so that max λ(M̂⁻¹K₁) along the path, with the true arm lighter, is at ``budget``:
    each joint's gain in proportion to the inertia it drives when the others are free,
    1/(M̂⁻¹)_ii (least along the path). M̂⁻¹K₁ then has a unit diagonal over that inertia and its
    eigenvalues stay within a few of the gain's ratio however the joints couple (with M̂_ii
    instead, the light wrist's coupling would hold every gain down). The choices, and the outer
    loop's mode ω_o [1/s] the tuned (or kept) K₁ gives. ``why`` adds to the reason."""
    K1 = np.asarray(ctx.p.gains.K1, dtype=float)
    mode = _path_mode(ctx, K1) * ctx.margin
    choices = []
    if mode > budget or ctx.force:
        inertia = np.min([1.0 / np.diag(np.linalg.inv(ctx.known.mass_matrix(q))) for q in ctx.path], axis=0)
        K1 = inertia * budget / (_path_mode(ctx, inertia) * ctx.margin)
        choices.append(Choice("K1", [float(f"{k:.4g}") for k in K1],
                              f"each joint's gain ∝ the inertia it drives, 1/(M̂⁻¹)_ii down to "
                              f"{', '.join(f'{m:.3g}' for m in inertia)} kg·m² along the path, the fastest mode "
                              f"max λ(M̂⁻¹K₁) × {ctx.margin} (a lighter true arm) at {budget:.3g} rad/s: {why}"
                              f"{ctx.budget / ctx.resolved:.0%} of {ctx.share:.0%} of RK4's limit at dt = {ctx.dt:g} s (the "
                              f"scenario's gave {mode:.3g} rad/s)"))
        mode = budget
    return choices, mode / ctx.margin


def tune_alpha(ctx: TuningContext, omega_o: float) -> list[Choice]:
    """α, the task error's own rate (ė = −αe + J r), a twentieth of the velocity loop it rides on;
    a given α between a twentieth and a tenth of it kept (slower than the loop it rides on all the
    same: lowering ur5_circle's α = 10 to 7.1 raised its L²[e] after 1 s by half over 5 s)."""
    alpha = np.asarray(ctx.p.gains.alpha, dtype=float)
    wanted = np.full(alpha.shape, omega_o / 20.0)
    if np.allclose(alpha, wanted, rtol=0.05) or np.all((alpha >= wanted) & (alpha <= 2.0 * wanted)):
        return []
    return [Choice("alpha", [float(f"{a:.4g}") for a in wanted],
                   f"a twentieth of the outer loop's mode {omega_o:.3g} rad/s: the task error converges at "
                   f"{wanted[0]:.3g} 1/s, slower than the velocity loop it rides on")]


def path_speed(ctx: TuningContext) -> float:
    """Twice the path's largest joint speed ‖q̇‖ [rad/s]."""
    return 2.0 * float(np.max(np.linalg.norm(np.gradient(ctx.path, ctx.path_step, axis=0), axis=1)))


def _caps(ctx: TuningContext, speed: float, current: bool) -> tuple[list[float], list[str]]:
    """Where ρ̂ (and ρ̂₁) stop helping: the torque the motors make, the supply's voltage."""
    caps, why = [], []
    motors = ctx.motors
    if motors is None or not motors.inductance.size:
        return caps, why
    torque = float(np.min(motors.torque_constant * motors.current_limit))
    if not math.isfinite(torque):  # no current limit: the URDF's effort limits, where it has them
        efforts = np.asarray(ctx.model.effort_limits, dtype=float)
        torque = float(np.min(efforts)) if efforts.size and np.all(efforts > 0) else math.inf
    if math.isfinite(torque):
        caps.append(torque / (3.0 + speed))
        why.append(f"ρ̂ = φ̂ᵀ[1, ‖q̇‖, 1, 1] ≤ the {torque:.3g} N·m the motors make")
    supply = float(np.min(motors.voltage_limit))
    if current and math.isfinite(supply):
        caps.append(supply / (1.0 + speed))
        why.append(f"ρ̂₁ = ψ̂ᵀ[1, ‖q̇‖] ≤ the {supply:.3g} V supply")
    return caps, why


def tune_robust(ctx: TuningContext, current: bool) -> list[Choice]:
    """``modifications.bound_max`` and the δ floors (and δ(0)s) so that each robust term's gain
    at the cap, ρ_max²/δ_min, adds at most the robust budget to its loop's mode: λ_max(M̂⁻¹) ρ²/δ
    for step 1 (on r), ρ₁²/(δ₁ L̂) for step 2 (on e₁, with ``current``); nothing when they fit."""
    gains = ctx.p.gains
    mods = gains.modifications
    speed = path_speed(ctx)
    inv_mass = max(float(np.max(np.linalg.eigvalsh(np.linalg.inv(ctx.known.mass_matrix(q))))) for q in ctx.path)
    has_motors = ctx.motors is not None and ctx.motors.inductance.size
    caps, why = _caps(ctx, speed, current)
    given = math.nan if mods.bound_max is None else float(mods.bound_max)
    cap = min(caps) if caps else given
    if not math.isfinite(cap):
        return []  # nothing to cap ρ̂ by: the verdict watches the bounds' growth
    if math.isfinite(given):
        cap = min(cap, given)
    omega = ctx.robust_budget
    delta_floor = (cap * (3.0 + speed)) ** 2 * inv_mass * ctx.margin / omega
    keys = [("delta_floor", "delta0", delta_floor, "step 1's (eq. 29)", f"λ_max(M̂⁻¹) = {inv_mass:.3g} 1/(kg·m²)")]
    if current and has_motors:
        L = float(np.min(ctx.p.motors.inductance))
        delta1_floor = (cap * (1.0 + speed)) ** 2 * ctx.margin / (omega * L)
        keys.append(("delta1_floor", "delta1_0", delta1_floor, "step 2's (eq. 33)", f"L̂ = {L:.3g} H"))
    capped = math.isfinite(given) and given <= cap * 1.001
    if capped and all(getattr(mods, floor) >= value * 0.999 and getattr(gains, start) >= value * 0.999
                      for floor, start, value, _, _ in keys):
        return []
    out = []
    if not capped:
        out.append(Choice("modifications.bound_max", float(f"{cap:.4g}"),
                          f"the adaptive bounds stop where they stop helping: {'; '.join(why)}, at ‖q̇‖ up to "
                          f"{speed:.3g} rad/s (twice the path's)"))
    share = ctx.robust_budget / ctx.resolved
    for floor, start, value, which, figure in keys:
        value = float(f"{value:.4g}")
        reason = (f"{which} robust term's gain inside its boundary layer, ρ_max²/δ, adds at most {omega:.3g} rad/s "
                  f"({share:.0%} of the budget) to its loop at dt = {ctx.dt:g} s ({figure})")
        if getattr(mods, floor) < value * 0.999:
            out.append(Choice(f"modifications.{floor}", value, reason))
        if getattr(gains, start) < value * 0.999:
            out.append(Choice(start, value, f"δ(0) at its floor: {reason}"))
    return out


def bound_growth(results, gains, bounds, threshold: float) -> list[Finding]:
    """Adaptive bounds (eqs. 37, 38: ``bounds`` their signals' names and symbols) still growing
    over the second half of a run (by more than ``threshold`` of their end value), with
    advice that knows the gains: without a leak such a bound integrates ‖r‖ and never stops; with
    σ-modification on it settles where γ‖s‖ balances σθ̂, later; with a cap it stops there."""
    t = results.t
    if not (t.size and t[-1] > 2.0):
        return []
    half = t >= t[-1] / 2
    if np.count_nonzero(half) <= 2:
        return []
    mods = gains.modifications
    out = []
    for name, symbol in bounds:
        if name not in results:
            continue
        values = np.asarray(results[name], dtype=float)[half]
        start, end = float(values[0]), float(values[-1])
        if not (end > 1e-9 and (end - start) / end > threshold):
            continue
        if mods.bound_max is not None:
            continue  # capped: it grows to bound_max at most, as the file says
        if mods.sigma_bounds > 0:
            advice = (f"σ-modification is on (controller.modifications.sigma_bounds = {mods.sigma_bounds:g}): it "
                      "settles where γ‖s‖ balances σθ̂, later than this run; a larger sigma_bounds settles it sooner, "
                      "controller.modifications.bound_max caps it")
        else:
            advice = ("over long runs its robust term's gain grows without limit; σ-modification "
                      "(controller.modifications.sigma_bounds, e.g. 0.05) holds it, bound_max caps it")
        out.append(Finding("bound_growth", "warning",
                           f"controller: the adaptive bound {symbol} still grows, {start:.3g} → {end:.3g} over the "
                           f"second half of the run; {advice}", {"name": name, "from": start, "to": end}))
    return out
