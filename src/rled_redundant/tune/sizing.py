"""The motors sized to the arm, before any step is chosen.

A scenario that sizes its motors from the URDF (``motors.size_from_urdf``, :func:`~rled_redundant.motors.sized_from_limits`)
gives each joint a motor that makes the joint's URDF effort limit: K_m = τ_max / I_p, k_v = K_m,
L = R T_e. On a light joint (a wrist, a hobby arm) such a motor and the joint exchange energy
through torque and back-EMF at ω_j = √(K_m k_v (M⁻¹)_jj / L) (eqs. 6, 9, 10 for one joint alone,
:func:`~rled_redundant.tune.path.electromechanical_modes`), a passive mode of the plant that the
step must resolve whatever the gains: the UR5-sized motors an arm inherits from ``ur5_circle``
put it at 4.6e3 1/s on an SO-100 (dt 0.1 ms). With K_m = k_v = τ_r / I_p and
L = T_e (U_s − k_v q̇_max)/I_p, ω_j grows with the rated torque τ_r (ω² ≈ τ_r² (M⁻¹)_jj / (I_p U_s T_e)),
so a motor rated for less torque resolves at the scenario's step.

:func:`sized_motors`: where the modes need a shorter step than the scenario's, each joint whose
mode is beyond :data:`MODE_SHARE` of what the step resolves gets the rated torque that puts it
there (``motors.rated_torque``), at least :data:`HEADROOM` times the torque the reference needs of
it (inverse dynamics of the true arm along the path, with friction and the torque disturbance)
and at most its URDF effort limit. Where the reference needs more than that, the need wins and
the step is shortened for the rest (:func:`~rled_redundant.tune.choose.tune` says by how much).
The scenario's own ``motors.rated_torque`` is kept.
"""

from __future__ import annotations

import numpy as np

from ..controllers import Choice
from ..motors import sized_from_limits
from ..plant import friction
from ..verdict import RK4_LIMIT
from .inherited import own_keys
from .path import electromechanical_modes, mode_of, path_step, torque_history

__all__ = ["sized_motors", "needed_torque", "rated_for", "MODE_SHARE", "HEADROOM"]

#: The share of what the step resolves (``share`` × RK4's limit / dt) a resized motor's electromechanical mode takes.
MODE_SHARE = 0.5
#: How many times the torque the reference needs a resized motor makes at least (transients, the adaptive terms).
HEADROOM = 3.0


def needed_torque(setup, path: np.ndarray) -> np.ndarray:
    """[N·m] per joint, the peak along the path of |M q̈ + C q̇ + G| + |F(q̇)| + the torque
    disturbance's amplitude (eq. 6 on the true arm, q̇ and q̈ by differences of the path)."""
    step = path_step(setup, path)
    values = setup.system.plant.values
    speeds = np.gradient(path, step, axis=0)
    rigid = torque_history(setup.true_model, path, step)
    rubbing = np.abs(np.array([friction(v, values.friction) for v in speeds]))
    d = values.torque_disturbance
    disturbance = np.sum(np.hypot(d.sine, d.cosine), axis=1) if np.size(d.sine) else 0.0
    return np.max(rigid + rubbing, axis=0) + disturbance


def _modes(spec, model, rated: np.ndarray, inverse: np.ndarray) -> np.ndarray:
    """ω_j of motors sized (:func:`~rled_redundant.motors.sized_from_limits`) for ``rated``."""
    c = sized_from_limits(rated, model.velocity_limits, supply_voltage=spec.supply_voltage,
                          electrical_time_constant=spec.electrical_time_constant, peak_current=spec.peak_current)
    return mode_of(c["torque_constant"], c["back_emf_constant"], c["inductance"], inverse)


def rated_for(spec, model, inverse: np.ndarray, target: float, effort: np.ndarray) -> np.ndarray:
    """[N·m] per joint, the rated torque at most ``effort`` whose mode is ``target`` [1/s] (the effort
    where that mode is slower); ω_j grows with τ_r, bisected on log τ_r."""
    lo, hi = np.log(effort * 1e-9), np.log(effort)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        fast = _modes(spec, model, np.exp(mid), inverse) > target
        hi, lo = np.where(fast, mid, hi), np.where(fast, lo, mid)
    return np.where(_modes(spec, model, effort, inverse) > target, np.exp(lo), effort)


def sized_motors(setup, path: np.ndarray, share: float) -> list[Choice]:
    """``motors.rated_torque`` that brings the motors' electromechanical modes within the scenario's
    step (see the module docstring); nothing where they are within it already, the motors are not
    sized from the URDF, or the scenario's own file rates them."""
    scenario = setup.scenario
    spec = scenario.motors
    motors = setup.system.plant.values.motors
    if not (spec.size_from_urdf and motors.inductance.size) or "rated_torque" in own_keys(scenario, "motors"):
        return []
    model = setup.true_model
    dt = scenario.simulation.dt
    resolved = share * RK4_LIMIT / dt
    omega, inverse = electromechanical_modes(model, motors, path)
    if not np.max(omega) > resolved:
        return []
    effort = np.asarray(model.effort_limits, dtype=float)
    target = MODE_SHARE * resolved
    need = needed_torque(setup, path)
    rated = np.minimum(effort, np.maximum(rated_for(spec, model, inverse, target, effort), HEADROOM * need))
    rated = np.array([float(f"{x:.3g}") for x in rated])
    after = _modes(spec, model, rated, inverse)
    j = int(np.argmax(omega))
    names = model.joint_names
    changed = [names[i] for i in np.flatnonzero(rated < effort)]
    held = [names[i] for i in np.flatnonzero((rated < effort) & (after > target * 1.01))]
    return [Choice("motors.rated_torque", [float(x) for x in rated],
                   f"the motors sized for the URDF's effort limits ({', '.join(f'{e:.3g}' for e in effort)} N·m) make "
                   f"the electromechanical mode √(K_m k_v (M⁻¹)_jj / L) {omega[j]:.3g} 1/s at {names[j]} ((M⁻¹)_jj up "
                   f"to {inverse[j]:.3g} 1/(kg·m²) along the path), which needs dt ≤ {share * RK4_LIMIT / omega[j]:.2g} "
                   f"s; the motors of {', '.join(changed)} rated for the torque that puts their mode at "
                   f"{MODE_SHARE:.0%} of what dt = {dt:g} s resolves ({target:.3g} 1/s), at least {HEADROOM:g} × what "
                   f"the reference needs (|M q̈ + C q̇ + G| + |F| + T_d along the path: "
                   f"{', '.join(f'{x:.3g}' for x in need)} N·m), at most the effort limit; K_m = τ_r / I_p = "
                   f"{', '.join(f'{x / spec.peak_current:.3g}' for x in rated)} N·m/A, the modes then up to "
                   f"{np.max(after):.3g} 1/s" + (f" ({', '.join(held)} held above it by the reference's need)"
                                                 if held else ""))]
