"""The tracking error tune predicts before any check, and the step it needs.

The controller does not know the torque τ_u = (M − M̂) q̈ + (C − Ĉ) q̇ + (G − Ĝ) + F(q̇) + T_d(t)
(eq. 6 on the true arm against the known model); the velocity loop answers it with K₁ r ≈ τ_u
and the task loop turns r into the error ė = −α e + J r, so that without the adaptive and robust
terms the task error settles near e ≈ J K₁⁻¹ τ_u / α (per coordinate). :func:`predicted` takes it
along the reference's path (inverse kinematics, q̇ and q̈ by differences) and gives its RMS per
task coordinate. The gains tune chooses take a share of what the step resolves, K₁ and α each
∝ 1/dt, so the prediction falls as dt²: where it exceeds :data:`GOAL_SHARE` of the verdict's
tracking tolerance or of tune's ``--target``, :func:`fit_step` shortens the step before any check
(measured on the held-out arms, the runs' L²[e] after the first second came within a factor of two
of it and fell faster than dt²: the SO-100 at 1 ms predicted 4.2 mm, ran 7.8 mm; at 0.5 ms 0.45 mm).
"""

from __future__ import annotations

import numpy as np

from ..engine.options import round_down
from ..plant import friction, sinusoids
from ..verdict import reference_extent
from .path import path_configurations, path_step

__all__ = ["predicted", "over_goal", "fit_step", "GOAL_SHARE"]

#: The share of the tolerance (and of ``--target``) the predicted error may take.
GOAL_SHARE = 0.5
#: [m] the least tracking tolerance (the verdict's, for a path of no extent).
LEAST = 1e-3
#: A shorter step whose prediction is not below this share of the longer one's did not help (the scenario's own gains).
FALLS = 0.9


def predicted(setup, path: np.ndarray | None = None) -> np.ndarray | None:
    """[m] (rad for a pose task's orientation) the RMS along the path of |J K₁⁻¹ τ_u| / α per task
    coordinate (see the module docstring); None for a controller without gains K₁ and α."""
    gains = setup.system.controller.values.gains
    if not {"K1", "alpha"} <= set(type(gains)._fields):
        return None
    K1, alpha = gains.K1, gains.alpha
    path = path_configurations(setup) if path is None else path
    step = path_step(setup, path)
    true, known, values = setup.true_model, setup.known_model, setup.system.plant.values
    K1 = np.resize(np.asarray(K1, dtype=float), true.n)
    v = np.gradient(path, step, axis=0)
    a = np.gradient(v, step, axis=0)
    errors = []
    for k, (q, vk, ak) in enumerate(zip(path, v, a)):
        tau = ((true.mass_matrix(q) - known.mass_matrix(q)) @ ak
               + (true.coriolis_matrix(q, vk) - known.coriolis_matrix(q, vk)) @ vk
               + true.gravity_torque(q) - known.gravity_torque(q) + friction(vk, values.friction)
               + (sinusoids(k * step, values.torque_disturbance) if np.size(values.torque_disturbance.sine) else 0.0))
        J = true.jacobian(q)
        errors.append(np.abs(J @ (tau / K1)) / np.resize(np.asarray(alpha, dtype=float), J.shape[0]))
    return np.sqrt(np.mean(np.square(errors), axis=0))


def over_goal(setup, error: np.ndarray, target: float) -> tuple[float, str] | None:
    """How far the predicted position error ``error`` [m] is over its goal — :data:`GOAL_SHARE` of the
    verdict's tracking tolerance (held to the RMS norm over the position coordinates, as the verdict
    holds a run's) and of ``target`` (each coordinate, as tune's check) — as (error ÷ goal, what it was
    held to); None within both."""
    scenario = setup.scenario
    spec = scenario.verdict
    period = setup.config.get("reference_period") or 0.0
    position = error[:3] if setup.true_model.task.value == "pose" else error
    extent = reference_extent(setup.system.reference, max(scenario.simulation.horizon, period))[:position.size]
    # (the verdict's default tolerance, verdict.tracking: given, else its share of the largest extent, 1 mm at least)
    tolerance = spec.tracking_tolerance or max(spec.tracking_share * float(np.max(extent)), LEAST)
    over = [(float(np.linalg.norm(position)) / (GOAL_SHARE * tolerance),
             f"{1e3 * float(np.linalg.norm(position)):.3g} mm (RMS over the coordinates), over {GOAL_SHARE:.0%} of the "
             f"verdict's tracking tolerance {1e3 * tolerance:.3g} mm"),
            (float(np.max(position)) / (GOAL_SHARE * target),
             f"{1e3 * float(np.max(position)):.3g} mm in a coordinate, over {GOAL_SHARE:.0%} of --target "
             f"{1e3 * target:.3g} mm")]
    worst = max(over)
    return worst if worst[0] > 1.0 else None


def fit_step(tuning, retune, target: float, halvings: int):
    """The tuning at the scenario's step, or at a shorter one where the predicted error exceeds its
    goal (:func:`over_goal`): dt × √(goal / predicted) (half at most), rounded down, retuned there
    (``retune(dt, why)``) and predicted again, at most ``halvings`` times; and what was said."""
    from ..scenario import build

    said, before = [], None
    for _ in range(halvings + 1):
        setup = build(tuning.scenario)
        error = predicted(setup)
        if error is None:
            return tuning, said
        dt = tuning.scenario.simulation.dt
        if before is not None and not np.max(error) < FALLS * np.max(before[1]):
            said[-1] = (f"the tracking error predicted before any check is {before[2]} at dt = "
                        f"{before[0].scenario.simulation.dt:g} s, and no smaller at {dt:g} s (the gains are the "
                        "scenario's own, which a shorter step does not change): the step kept, the check says")
            return before[0], said
        over = over_goal(setup, error, target)
        if over is None or len(said) == halvings:
            if said:
                said.append(f"at dt = {dt:g} s the predicted error is {', '.join(f'{1e3 * x:.3g}' for x in error)} mm")
            return tuning, said
        shorter = round_down(min(dt / 2, dt / np.sqrt(over[0])))
        why = (f"the tracking error predicted before any check, |J K₁⁻¹ τ_u| / α along the path (τ_u the torque the "
               f"controller does not know), is {over[1]} at dt = {dt:g} s; it falls as dt² with the gains the step "
               "allows")
        said.append(f"simulation.dt = {shorter:g}: {why}")
        before, tuning = (tuning, error, over[1]), retune(shorter, why)
    return tuning, said
