"""What tune chooses for one step dt: the step itself (the plant's passive modes), the
controller's gains (its own tuning rules) and the motors (when sized from the URDF); and,
once before any step, what the scenario brings to the arm (:func:`prepare`: the start guess
inside the limits)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..controllers import Choice, TuningContext
from ..engine.options import dividing_step, round_down
from ..verdict import RK4_LIMIT
from .actuators import drive_limits, held_motors, reference_needs
from .inherited import fit_sizes, questions, replacement_guesses
from .path import electromechanical_mode, friction_mode, path_configurations, path_step, torque_along
from .reach import start_inside
from .rules import before_any_check
from .sizing import sized_motors

__all__ = ["Choice", "Tuning", "Prepared", "prepare", "tune", "SHARE", "MODEL_MARGIN", "ROBUST_SHARE", "round_down",
           "toml"]

#: The share of RK4's stability limit the fastest mode may take: |λ dt| = 0.56, where RK4's
#: local error is a few 1e-4 of the state (the verdict's warning level, 1e-3, with margin).
SHARE = 0.2
#: How much lighter than the known model the true arm may be (its modes faster by this).
MODEL_MARGIN = 1.25
#: The share of each loop's mode budget left to the robust terms' gain inside their boundary layer.
ROBUST_SHARE = 0.25


@dataclass
class Tuning:
    scenario: object                 # the tuned Scenario
    choices: list[Choice] = field(default_factory=list)
    path_samples: int = 0
    notes: list[str] = field(default_factory=list)   # what tune could not choose, and why
    period: float | None = None      # [s] the reference's period (None: it never repeats)

    def lines(self) -> list[str]:
        """Each choice as the file writes it (a key chosen twice: its last value, where it was first)."""
        last = {c.key: c for c in self.choices}
        return [f"{c.key} = {toml(c.value)}  # {c.reason}" for c in last.values()]

    def with_choices(self, extra: list[Choice]) -> "Tuning":
        """This tuning with more choices (a rule's, after a check), the scenario changed by them."""
        if not extra:
            return self
        return Tuning(scenario=self.scenario.replace(**{c.key: c.value for c in extra}),
                      choices=[*self.choices, *extra], path_samples=self.path_samples, notes=self.notes,
                      period=self.period)


def toml(value) -> str:
    """A value as a scenario file writes it."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, str):
        return f'"{value}"'
    return str(value)


@dataclass
class Prepared:
    """The scenario as tune takes it before choosing any step: what it changed (each choice
    said before any check) and what it says of the scenario without changing it."""

    scenario: object
    choices: list[Choice] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    need: np.ndarray | None = None   # [N·m] the peak |τ| the reference needs per joint (true arm, inverse dynamics)
    effort: np.ndarray | None = None  # [N·m] the URDF's effort limits (inf where none)
    outside: set = field(default_factory=set)  # the joints the reference's path itself takes past their limits

    def said(self) -> list[str]:
        """What tune says of the scenario before anything else: each change with its reason, each note."""
        return [f"{c.key} = {toml(c.value)}: {c.reason}" for c in self.choices] + [f"note: {n}" for n in self.notes]


def prepare(scenario, share: float = SHARE) -> Prepared:
    """What the scenario brings to the arm, before any step is chosen: the start guess inside
    the URDF's limits (:func:`~rled_redundant.tune.reach.start_inside`, named first), the
    values it inherits of another arm's size made this arm's, motors sized for another arm's
    efforts rated for this one's step (:func:`~rled_redundant.tune.sizing.sized_motors`), friction and disturbances out of
    scale with the arm scaled, the payload's assumption said (:mod:`~rled_redundant.tune.inherited`);
    the reference's reach (:func:`~rled_redundant.tune.path.path_configurations`); what the
    reference itself needs beyond the URDF's limits and the supply
    (:func:`~rled_redundant.tune.actuators.reference_needs`)."""
    from ..scenario import build, robot_model

    model = robot_model(scenario.robot, scenario.folder)
    choices, original = [], scenario
    for rule in (start_inside, fit_sizes):  # (a guess of another arm's size: replaced by one inside the limits)
        found = rule(scenario, model)
        if found:
            scenario = scenario.replace(**{c.key: c.value for c in found})
        choices += found
    setup, path = _reaching(scenario, model, choices, original)
    scenario = setup.scenario
    rated = sized_motors(setup, path, share)
    if rated:  # (the motors before friction: the step they need is the one friction is held against)
        scenario = scenario.replace(**{c.key: c.value for c in rated})
        setup = build(scenario)
        choices += rated
    found, notes = questions(setup, path, share)
    if found:
        scenario = scenario.replace(**{c.key: c.value for c in found})
    needs = reference_needs(setup, path, path_step(setup, path))
    held = before_any_check(scenario, model, path, needs.outside)  # a joint the path takes past its limits
    if held:
        scenario = scenario.replace(**{c.key: c.value for c in held})
        found += held
    return Prepared(scenario=scenario, choices=choices + found, notes=notes + needs.notes, need=needs.torque,
                    effort=needs.effort, outside=needs.outside)


def _reaching(scenario, model, choices: list[Choice], original):
    """The built scenario and its path; where tune replaced a guess of another arm's size and the
    reference leaves the reach from it, the next replacement from which it does not
    (:func:`~rled_redundant.tune.inherited.replacement_guesses` of the ``original`` scenario),
    ``choices`` changed to it."""
    from ..exceptions import RledError
    from ..scenario import build

    replaced = [i for i, c in enumerate(choices) if c.key == "initial.q_guess" and "for another arm" in c.reason]
    others = replacement_guesses(original, model)[1:] if replaced else []
    try:
        setup = build(scenario)
        return setup, path_configurations(setup)
    except RledError as first:
        for c in others:
            try:
                setup = build(scenario.replace(**{c.key: c.value}))
                path = path_configurations(setup)
            except RledError:
                continue
            why = str(first).removeprefix("tune: ").split("; ")[0]
            choices[replaced[0]] = Choice(c.key, c.value, c.reason + " — tried after the neutral configuration held "
                                          f"inside the limits (and those before it), from which: {why}")
            return setup, path
        raise


def tune(scenario, *, share: float = SHARE, dt: float | None = None, force: bool = False,
         prepared: Prepared | None = None, gains_share: float = 1.0, why: str | None = None) -> Tuning:
    """The tuned scenario and the reason of each choice (see the package's docstring); ``dt``
    another step than the scenario's, ``force`` choose the gains even where the scenario's fit;
    ``prepared`` what :func:`prepare` made of ``scenario`` (made here without it); ``gains_share``
    the share of the step's budget of modes the gains take (below 1 after a check whose
    actuators reached their bounds, :func:`~rled_redundant.tune.actuators.gains_cut`); ``why`` the
    reason of the given ``dt``."""
    from ..scenario import build

    prepared = prepared or prepare(scenario)
    scenario = prepared.scenario
    setup = build(scenario)
    path = path_configurations(setup)
    step = path_step(setup, path)
    choices = list(prepared.choices)
    choices += _step(setup, path, step, share, dt, why)
    dt = next((c.value for c in reversed(choices) if c.key == "simulation.dt"), scenario.simulation.dt)
    gains, notes = _gains(setup, path, step, share, float(dt), force, gains_share)
    motors = _motors(setup, path, step, float(dt))
    choices += gains + motors + drive_limits(setup, motors[0].value if motors else None)
    tuned = scenario.replace(**{c.key: c.value for c in choices}) if choices else scenario
    return Tuning(scenario=tuned, choices=choices, path_samples=len(path), notes=notes,
                  period=setup.config.get("reference_period"))


def _step(setup, path, step: float, share: float, dt: float | None, why: str | None = None) -> list[Choice]:
    """dt: the given one, shorter when the plant's own fast modes need it whatever the gains —
    the motors' electrical R/L, their electromechanical mode with the joint they drive
    (:func:`electromechanical_mode`), and friction's damping on the lightest joint, λ_max(M⁻¹) ∂F/∂q̇."""
    sim = setup.scenario.simulation
    given = dt
    dt = sim.dt if dt is None else dividing_step(sim.horizon, dt)  # (a horizon of whole steps)
    motors = setup.system.plant.values.motors
    passive = []
    if motors.inductance.size:
        passive.append((float(np.max(motors.resistance / motors.inductance)), "the motors' fastest current mode R/L"))
        passive.append(electromechanical_mode(setup.true_model, motors, path))
    damping, where = friction_mode(setup.true_model, setup.system.plant.values.friction, path, step)
    passive.append((damping, f"friction's damping on the arm, λ_max(M⁻¹ ∂F/∂q̇) {where}"))
    fastest, what = max(passive)
    if fastest * dt > share * RK4_LIMIT:
        needed = share * RK4_LIMIT / fastest
        return [Choice("simulation.dt", dividing_step(sim.horizon, round_down(needed)),
                       f"{what} = {fastest:.3g} 1/s needs dt ≤ {needed:.2g} s for RK4 (was {dt:g})")]
    if given is not None and given != sim.dt:
        return [Choice("simulation.dt", float(dt), why or "a shorter step for a faster loop (see the check below)")]
    return []


def _gains(setup, path, step: float, share: float, dt: float, force: bool,
           gains_share: float = 1.0) -> tuple[list[Choice], list[str]]:
    """The controller's own tuning rules within the loops' budgets: the gains take (1 − ROBUST_SHARE)
    of the fastest mode the step resolves, the robust terms' high gain inside their boundary layer the rest
    (both × ``gains_share``)."""
    scenario = setup.scenario
    kind = scenario.controller.controller_kind()
    if kind.tuning is None:
        return [], [f"{kind.name} declares no tuning rules (ControllerKind.tuning): its gains are kept as given; "
                    "the step is chosen from the plant's own modes only (docs/controllers.md)"]
    resolved = share * RK4_LIMIT / dt
    ctx = TuningContext(gains=scenario.controller.gains, p=setup.system.controller.values, known=setup.known_model,
                        model=setup.true_model, motors=held_motors(setup), path=path, path_step=step,
                        dt=dt, resolved=resolved, budget=(1.0 - ROBUST_SHARE) * resolved * gains_share,
                        robust_budget=ROBUST_SHARE * resolved * gains_share, margin=MODEL_MARGIN, share=share,
                        force=force)
    return [Choice(f"controller.{c.key}", c.value, c.reason) for c in kind.tuning(ctx)], []


def _motors(setup, path, step: float, dt: float) -> list[Choice]:
    """The motors, when sized from the URDF: a peak current twice what the reference needs."""
    scenario = setup.scenario
    motors = setup.system.plant.values.motors
    if not (scenario.motors.size_from_urdf and motors.inductance.size):
        return []
    need = torque_along(setup.known_model, path, dt=step)
    current = need / motors.torque_constant
    peak = float(max(scenario.motors.peak_current, 2.0 * np.max(current)))
    if peak <= scenario.motors.peak_current:
        return []
    return [Choice("motors.peak_current", float(f"{peak:.3g}"),
                   f"the reference needs up to {np.max(current):.3g} A (|τ| = {np.max(need):.3g} N·m by inverse "
                   "dynamics along the path); twice that")]


