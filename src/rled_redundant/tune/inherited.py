"""What a scenario inherits, questioned against the arm before any check.

A new arm's scenario ``extends`` a shipped one and so inherits values sized for another arm.
tune says, and changes, those that do not fit this one:

- **per-joint values of another arm**: a ``[controller]`` vector with another number of
  entries than the arm has joints becomes one number for all (its median; the tuning rules
  size it next), an ``initial.q_guess`` of another size a guess of this arm's (:func:`replacement_guess`: the
  neutral configuration held inside the limits, or the middle of the ranges, bent or not, whichever
  is farthest from a singularity);
- **friction**: its damping through the arm's inertia, λ_f = λ_max(M⁻¹) ∂F/∂q̇ along the path
  (time constant 1/λ_f), is a mode of the plant itself; where it is faster than what the
  scenario's step resolves and more than :data:`FRICTION_EXCESS` times faster than on the arm
  of the scenario it ``extends`` (along that one's reference), it was sized for a heavier arm
  and would force a tiny step: b1 and b2, when the scenario inherits them (its own file does not
  set them), are scaled by κ so that the mode takes :data:`FRICTION_SHARE` of what the step
  resolves (a friction as fast on its own arm is the step's to resolve,
  :func:`~rled_redundant.tune.choose.tune`);
- **disturbances**: an inherited torque disturbance whose amplitude exceeds
  :data:`DISTURBANCE_MAX` of a joint's URDF effort limit (a voltage disturbance of the supply)
  is scaled to :data:`DISTURBANCE_SHARE` of it; rows of another arm are repeated to this arm's
  joints first;
- **payload**: where the known model's payload assumption (``known_model.payload_mass``) moves
  the gravity torque by more than :data:`DISTURBANCE_MAX` of a joint's effort limit, it is said
  (not changed: how far the controller's model is off is the scenario's to say).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..controllers import Choice
from ..schema import to_plain
from ..verdict import RK4_LIMIT
from .path import electromechanical_mode, friction_mode, path_step
from .reach import INSIDE, limits

__all__ = ["fit_sizes", "replacement_guesses", "questions", "own_keys", "FRICTION_SHARE", "FRICTION_EXCESS", "DISTURBANCE_MAX", "DISTURBANCE_SHARE"]

#: The share of what the scenario's step resolves that friction's mode is scaled to.
FRICTION_SHARE = 0.5
#: How many times faster than on the arm it was sized for an inherited friction's mode must be to be questioned.
FRICTION_EXCESS = 5.0
#: A disturbance (or a payload's torque) beyond this share of a joint's effort limit is out of scale.
DISTURBANCE_MAX = 0.25
#: The share of the effort limit (of the supply) an out-of-scale disturbance is scaled to.
DISTURBANCE_SHARE = 0.1


def fit_sizes(scenario, model) -> list[Choice]:
    """Per-joint ``[controller]`` and ``[motors]`` vectors, ``initial.q_guess`` and disturbances of
    another arm's size made this arm's; disturbances out of scale with its efforts and supply scaled."""
    out = []
    for section, table in (("controller", scenario.controller.gains), ("motors", scenario.motors)):
        for name, meta, _ in type(table).fields_doc():
            value = getattr(table, name)
            if meta.shape != ("n",) or value is None:
                continue
            value = np.asarray(value, dtype=float)
            if value.ndim == 1 and value.size != model.n:
                out.append(Choice(f"{section}.{name}", float(f"{np.median(value):.4g}"),
                                  f"the inherited {section}.{name} has {value.size} entries, for another arm, and "
                                  f"this one has {model.n} joints: one number for all, their median"))
    guess = scenario.initial.q_guess
    if guess is not None and np.size(guess) != model.n:
        out.append(replacement_guesses(scenario, model)[0])
    out += _disturbance(scenario, model, "torque_disturbance", np.asarray(model.effort_limits, dtype=float), "N·m",
                        "its URDF effort limit")
    supply = scenario.motors.voltage_limit
    supply = np.full(model.n, np.inf) if supply is None else np.resize(np.asarray(supply, dtype=float), model.n)
    return out + _disturbance(scenario, model, "voltage_disturbance", supply, "V", "the supply")


def replacement_guesses(scenario, model) -> list[Choice]:
    """Start guesses for an arm whose inherited one is of another size, best first: the neutral
    configuration (each joint on or beyond a limit moved :data:`~rled_redundant.tune.reach.INSIDE`
    of its range inside), the middle of the ranges and the middle bent by ±1/8 of each range
    (alternately, an elbow's way), in this order after the first those farther from a singularity
    (√det(J Jᵀ) of the task's Jacobian larger: the neutral configuration of many arms is stretched
    out, at the edge of the reach); each as the choice it makes (:func:`~rled_redundant.tune.choose.prepare` takes the
    first from which the reference stays within the reach)."""
    lo, hi, bounded = limits(model)
    span = np.where(bounded, hi - lo, np.pi)
    middle = np.where(bounded, 0.5 * (lo + hi), 0.0)
    neutral = np.asarray(model.neutral(), dtype=float)
    inside = np.where(bounded, np.clip(neutral, lo + INSIDE * span, hi - INSIDE * span), neutral)
    moved = [model.joint_names[i] for i in np.flatnonzero(np.abs(inside - neutral) > 1e-12)]
    bend = 0.125 * span * np.where(np.arange(model.n) % 2, -1.0, 1.0)
    candidates = [(inside, "the neutral configuration" + (
                       f", {', '.join(moved)} {INSIDE:.0%} of the range inside the limit it lies on or beyond"
                       if moved else "")),
                  (middle, "the middle of each joint's range"),
                  (middle + bend, "the middle of each joint's range, bent by ±1/8 of it alternately"),
                  (middle - bend, "the middle of each joint's range, bent by ∓1/8 of it alternately")]

    def distance(q: np.ndarray) -> float:
        J = model.jacobian(q)
        return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))
    scores = [distance(q) for q, _ in candidates]
    given = np.size(scenario.initial.q_guess)
    return [Choice("initial.q_guess", [float(f"{x:.6g}") for x in q],
                   f"the inherited initial.q_guess has {given} entries, for another arm, and this one has {model.n} "
                   f"joints: {what} (√det(J Jᵀ) = {score:.3g} there)")
            for score, (q, what) in [(scores[0], candidates[0]),
                                     *sorted(zip(scores[1:], candidates[1:]), key=lambda c: -c[0])]]


def questions(setup, path: np.ndarray, share: float) -> tuple[list[Choice], list[str]]:
    """Friction and payload against the arm, once it is built (see the module docstring): the
    choices that scale them, and what is said without a change."""
    return _friction(setup, path, share), _payload(setup, path)


def _friction(setup, path: np.ndarray, share: float) -> list[Choice]:
    spec = setup.scenario.plant
    dt = setup.scenario.simulation.dt
    mode, _ = friction_mode(setup.true_model, setup.system.plant.values.friction, path, path_step(setup, path))
    motors = setup.system.plant.values.motors
    if motors.inductance.size:  # the step the motors need anyway (tune.choose._step) resolves friction as well?
        needs = max(float(np.max(motors.resistance / motors.inductance)),
                    electromechanical_mode(setup.true_model, motors, path)[0])
        dt = min(dt, share * RK4_LIMIT / needs)
    resolved = share * RK4_LIMIT / dt
    if not mode > resolved or (spec.coulomb_friction <= 0 and spec.viscous_friction <= 0):
        return []  # the step resolves it as it is
    if own_keys(setup.scenario, "plant") & {"coulomb_friction", "viscous_friction"}:
        return []  # the user's own friction: the step resolves it (tune says the step it needs)
    base, there = _base_mode(setup.scenario)
    if there is None or not mode > FRICTION_EXCESS * there:
        return []  # as fast on the arm it was sized for: the step's to resolve
    kappa = FRICTION_SHARE * resolved / mode
    inertia = min(1.0 / float(np.max(np.linalg.eigvalsh(np.linalg.inv(setup.true_model.mass_matrix(q)))))
                  for q in path)
    period = setup.config.get("reference_period")
    against = f" against the reference's period {period:.3g} s" if period else ""
    why = (f"friction (b1 = {spec.coulomb_friction:g} N·m, b2 = {spec.viscous_friction:g} N·m·s/rad, inherited from "
           f"{base}) through this arm's inertia (down to {inertia:.3g} kg·m² along the path) is a mode at "
           f"λ = {mode:.3g} 1/s, a time constant of {1e3 / mode:.3g} ms{against}, {mode / there:.3g} × its mode on "
           f"{base}'s arm ({there:.3g} 1/s): sized for a heavier arm, it would need dt ≤ "
           f"{share * RK4_LIMIT / mode:.2g} s; scaled × {kappa:.3g} so that its mode takes {FRICTION_SHARE:.0%} of "
           f"what dt = {dt:g} s resolves, instead of a tiny step")
    return [Choice("plant.coulomb_friction", float(f"{spec.coulomb_friction * kappa:.3g}"), why),
            Choice("plant.viscous_friction", float(f"{spec.viscous_friction * kappa:.3g}"), why)]


def _base_mode(scenario) -> tuple[str, float | None]:
    """The scenario the file ``extends`` and friction's mode on that scenario's own arm along its
    own reference (None: no file, no ``extends``, or a base that does not build)."""
    import tomllib

    from ..exceptions import RledError
    from ..scenario import build, load_scenario
    from .path import path_configurations

    if scenario.source is None:
        return "", None
    try:
        base = tomllib.loads(open(scenario.source, encoding="utf-8").read()).get("extends")
        if not isinstance(base, str):
            return "", None
        looks_like_file = base.endswith(".toml") or "/" in base
        setup = build(load_scenario(str(Path(scenario.source).parent / base) if looks_like_file else base))
        path = path_configurations(setup)
        return base, friction_mode(setup.true_model, setup.system.plant.values.friction, path,
                                   path_step(setup, path))[0]
    except (OSError, tomllib.TOMLDecodeError, RledError):
        return "", None


def own_keys(scenario, section: str) -> set[str]:
    """The keys of ``[section]`` the scenario's own file sets (none for a shipped scenario, whose
    values are all the toolkit's: tune questions them on another arm)."""
    import tomllib

    source = scenario.source
    if source is None:
        return set()
    try:
        return set(tomllib.loads(open(source, encoding="utf-8").read()).get(section, {}))
    except (OSError, tomllib.TOMLDecodeError):
        return set()


def _disturbance(scenario, model, key: str, limit: np.ndarray, unit: str, what: str) -> list[Choice]:
    spec = getattr(scenario.plant, key)
    n = model.n
    if key in own_keys(scenario, "plant"):
        return []  # the user's own disturbance, as given
    sine, cosine = np.atleast_2d(np.asarray(spec.sine, dtype=float)), np.atleast_2d(np.asarray(spec.cosine, dtype=float))
    if sine.size == 0 or sine.shape != cosine.shape:
        return []  # none, or a malformed one build names
    rows = sine.shape[0]
    sine, cosine = sine[np.arange(n) % rows], cosine[np.arange(n) % rows]  # another arm's rows repeated
    amplitude = np.sum(np.hypot(sine, cosine), axis=1)
    bounded = np.isfinite(limit) & (limit > 0)
    ratio = np.where(bounded, amplitude / np.where(bounded, limit, 1.0), 0.0)
    if rows == n and not np.any(ratio > DISTURBANCE_MAX):  # (a limit none: nothing to scale against)
        return []
    factor = np.where(ratio > DISTURBANCE_MAX, DISTURBANCE_SHARE / np.maximum(ratio, 1e-300), 1.0)[:, None]
    i = int(np.argmax(ratio))
    why = (f"the inherited plant.{key} reaches {amplitude[i]:.3g} {unit} on joint {i + 1}, "
           f"{ratio[i]:.0%} of {what} ({limit[i]:.3g} {unit})")
    if rows != n:
        why = f"the inherited plant.{key} has {rows} rows, for another arm: repeated to this arm's {n} joints; " + why
    value = {**to_plain(spec), "sine": np.round(sine * factor, 6).tolist(), "cosine": np.round(cosine * factor, 6).tolist()}
    return [Choice(f"plant.{key}", value, why + (f"; each joint over {DISTURBANCE_MAX:.0%} scaled to "
                                                 f"{DISTURBANCE_SHARE:.0%}" if np.any(ratio > DISTURBANCE_MAX) else ""))]


def _payload(setup, path: np.ndarray) -> list[str]:
    """The known model's payload assumption against the effort limits (said, not changed)."""
    known = setup.scenario.known_model
    if known.payload_mass is None:
        return []
    without = setup.true_model.perturbed(known.replace(payload_mass=None))
    moved = np.max([np.abs(setup.known_model.gravity_torque(q) - without.gravity_torque(q)) for q in path], axis=0)
    effort = np.asarray(setup.true_model.effort_limits, dtype=float)
    bounded = np.isfinite(effort) & (effort > 0)
    ratio = np.where(bounded, moved / np.where(bounded, effort, 1.0), 0.0)
    if not np.any(ratio > DISTURBANCE_MAX):
        return []
    i = int(np.argmax(ratio))
    return [f"the inherited known_model.payload_mass = {known.payload_mass:g} kg moves the known model's gravity torque "
            f"by up to {moved[i]:.3g} N·m on joint {i + 1}, {ratio[i]:.0%} of its effort limit: the controller's model "
            "differs from this arm by that much (leave known_model.payload_mass out to take the URDF's)"]
