"""What tune changes when a check falls short for a reason a gain cannot fix: each rule reads
the check's verdict and returns the choices that answer it, said and checked again.

- **Adaptive bounds still growing** (the controller's review, ``bound_growth``): over long runs
  the paper's bounds ρ̂, ρ̂₁ integrate ‖r‖ and never stop; σ-modification holds them, as the
  shipped scenarios do (``controller.modifications.sigma_bounds`` = :data:`SIGMA`, or four
  times the given leak when one is on already).
- **A joint leaving its URDF limits** (``position_limit``, or before any check where the path tune
  follows takes one past them, :func:`before_any_check`): the spare degrees of freedom drift
  in the null space; the joint-limit subtask ``g = −k ∇w`` pulls each joint towards the middle
  of its range at the rate k/(n (q_max − q_min)²): tune makes that rate :data:`PULL` [1/s] for
  the joint that left (the subtask replaces the scenario's, which said nothing of the limits),
  or four times the given gain when the subtask is on already.
"""

from __future__ import annotations

import numpy as np

from ..controllers import Choice
from .reach import limits

__all__ = ["answers", "before_any_check", "SIGMA", "PULL", "STRONGER"]

#: σ [1/s] of σ-modification on the adaptive bounds, as the shipped scenarios have it.
SIGMA = 0.05
#: [1/s] the joint-limit subtask's pull on the joint that left its limits, when tune turns it on.
PULL = 0.5
#: How much stronger a rule makes what was on already and fell short.
STRONGER = 4.0


def answers(scenario, verdict: dict, outside=()) -> list[Choice]:
    """The choices that answer the verdict's reasons that a rule knows (none: no rule applies);
    ``outside`` the joints the reference's path itself takes past their limits, which no subtask
    keeps in (tune said so before any check)."""
    found = {r["code"]: r for r in verdict.get("reasons", ())}
    out = []
    if "bound_growth" in found:
        out += _sigma(scenario, found["bound_growth"])
    if "position_limit" in found and found["position_limit"].get("figures", {}).get("joint") not in outside:
        out += _joint_limits(scenario, found["position_limit"])
    return out


def before_any_check(scenario, model, path: np.ndarray, outside=()) -> list[Choice]:
    """The joint-limit answer before any check, where the path tune follows (minimum-norm inverse
    kinematics along the reference, no subtask) takes a joint past its URDF limits: the one
    furthest past (not one of ``outside``, whose span along the path exceeds its whole range)."""
    lo, hi, bounded = limits(model)
    past = np.where(bounded, np.maximum(lo - path, path - hi), 0.0)
    worst = np.max(past, axis=0)
    names = list(model.joint_names)
    worst[[i for i, name in enumerate(names) if name in outside]] = 0.0
    if not np.max(worst) > 1e-6:
        return []
    j = int(np.argmax(worst))
    k = int(np.argmax(past[:, j]))
    what = (f"the path tune follows takes {names[j]} to {path[k, j]:.3g} rad against its URDF limits "
            f"[{lo[j]:.3g}, {hi[j]:.3g}], before any check")
    return _joint_limits(scenario, {"figures": {"joint": names[j]}, "message": f"joints: {what}"}, found=what)


def _sigma(scenario, reason: dict) -> list[Choice]:
    try:
        sigma = float(scenario.controller.gains.modifications.sigma_bounds)
    except AttributeError:  # a controller without the paper's modifications: its own review's advice stands
        return []
    value = SIGMA if sigma <= 0 else STRONGER * sigma
    why = ("σ-modification off" if sigma <= 0 else f"σ = {sigma:g} 1/s too weak for this run")
    return [Choice("controller.modifications.sigma_bounds", float(f"{value:.4g}"),
                   f"the check found an adaptive bound still growing ({reason['message'].split(';')[0]}) with "
                   f"{why}: σ-modification of eqs. 37–38 holds it (the shipped scenarios have {SIGMA:g})")]


def _joint_limits(scenario, reason: dict, found: str | None = None) -> list[Choice]:
    from ..scenario import robot_model

    model = robot_model(scenario.robot, scenario.folder)
    lo, hi, bounded = limits(model)
    name = reason.get("figures", {}).get("joint")
    i = model.joint_names.index(name) if name in model.joint_names else int(np.argmin(np.where(bounded, hi - lo,
                                                                                                   np.inf)))
    span = float(hi[i] - lo[i])
    what = reason["message"].split(";")[0].removeprefix("joints: ")
    found = found or f"the check found {what}"
    if scenario.subtask.kind == "joint_limits":
        gain = STRONGER * float(scenario.subtask.params.gain)
        return [Choice("subtask.gain", float(f"{gain:.4g}"),
                       f"{found} with the joint-limit subtask on: its pull four times stronger")]
    gain = PULL * model.n * span ** 2
    return [Choice("subtask.kind", "joint_limits",
                   f"{found}: the spare degrees of freedom drift there in the null space; the "
                   f"joint-limit subtask pulls each joint towards the middle of its range (it replaces "
                   f"'{scenario.subtask.kind}')"),
            Choice("subtask.gain", float(f"{gain:.4g}"),
                   f"k = {PULL:g} 1/s × n (q_max − q_min)² of {name}: it is pulled back at {PULL:g} 1/s")]
