"""The start of a run: the arm on the path (moving with it, the drives carrying I_d(0)), at
rest on it, or at rest off it, as ``initial.kind`` says; the controller's state settled."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..engine.checks import check_system
from ..engine.compose import System, compose, interpreted
from ..engine.simulate import SimulationOptions
from ..exceptions import ParameterError, ScenarioError
from ..model import RobotModel
from ..reach import REACHED, nearest
from ..reference import exp_turning
from ..schema import sized
from .specs import StartKind
from .tables import Scenario

__all__ = ["with_start", "FirstSignals"]


def with_start(scenario: Scenario, system: System, model: RobotModel, q_guess, orientation, ckind) -> System:
    """The system with its plant and controller starting as ``initial.kind`` says (by inverse
    kinematics to z_d(0); on the path, moving with it and the drives carrying the controller's
    current, as its ``on_path`` says from an evaluation of the closed loop; without ``on_path``
    at rest on the path, which the verdict notes), and the controller's state settled on its
    first evaluation (its ``settle``)."""
    init = scenario.initial
    q0 = _start_configuration(init, system, model, q_guess, orientation)
    state = system.plant.state
    zeros = np.zeros(model.n)
    carries_current = "I" in state._fields  # (the RLED plant's state: q, q̇ and the armature currents)
    fields = {"q": q0, "v": zeros, "I": zeros} if carries_current else {"q": q0, "v": zeros}
    system = _replace_component(system, "plant", initial=state(**fields))
    signals_at_start = FirstSignals()  # (the systems below differ in their initial states only: composed once)
    if init.kind is StartKind.ON_PATH and ckind.on_path is not None:
        v0, current = zeros, None
        for _ in range(3):  # q̇ on the path depends on q̇ itself (through ġ): a few corrections
            start = ckind.start_on_path(signals_at_start(system), system.controller.values, model.n)
            v0 = v0 + np.asarray(start.velocity_error, dtype=float)
            system = _replace_component(system, "plant", initial=state(**{**fields, "v": v0}))
        start = ckind.start_on_path(signals_at_start(system), system.controller.values, model.n)
        current = start.current
        if carries_current and current is not None:
            system = _replace_component(system, "plant", initial=state(**{**fields, "v": v0,
                                                                          "I": np.asarray(current, dtype=float)}))
    if ckind.settle is not None:  # whatever the start, e.g. a command filter at the desired current
        signals = signals_at_start(system)
        system = _replace_component(system, "controller", initial=ckind.settle(system.controller.initial, signals,
                                                                                 system.controller.values))
    return system


def _start_configuration(init, system: System, model: RobotModel, q_guess, orientation) -> np.ndarray:
    """The start's configuration: the tip on z_d(0), or ``init.offset`` from it; regular."""
    ref0 = system.reference.law(0.0, system.reference.values)
    pose = orientation is not None
    rotation = exp_turning(0.0, orientation) if pose else None
    position = ref0.z_d[:3] if pose else ref0.z_d
    try:
        q0 = model.inverse_kinematics(position, q_guess, rotation=rotation)
    except ParameterError as exc:
        raise _start_out_of_reach(model, position, q_guess, pose) or exc from None
    if init.kind is StartKind.REST_OFFSET:
        direction = (sized(init.direction, ("m",), {"m": position.size}, "initial.direction")
                     if init.direction is not None else -np.eye(position.size)[-1])
        if not np.linalg.norm(direction) > 0:
            raise ScenarioError("initial.direction must be a non-zero vector.")
        q0 = model.inverse_kinematics(position + init.offset * direction / np.linalg.norm(direction), q0,
                                      rotation=rotation)
    model.check_mass_matrix(q0)  # first: a joint that moves no inertia is no singularity of the Jacobian
    model.check_regular(q0, hint=(
        "This is the initial configuration (inverse kinematics from initial.q_guess to the reference at t = 0): "
        "change initial.q_guess (e.g. bend the elbow so the arm is neither stretched nor folded) or move the "
        "reference (reference.center) so that its start is reached away from the singularity."))
    return q0


def _start_out_of_reach(model: RobotModel, position: np.ndarray, q_guess, pose: bool) -> ScenarioError | None:
    """Where the start's inverse kinematics fails because z_d(0) is beyond the arm's reach: by how
    much, the nearest point the arm reaches, and the move of reference.center that brings the
    start there (None where the point is within reach: another failure, said as such)."""
    closest = nearest(model, np.asarray(position, dtype=float), np.asarray(q_guess, dtype=float))
    miss = float(np.linalg.norm(closest.miss))
    if miss < REACHED * 1e3:
        return None
    reached = np.asarray(position, dtype=float) - closest.miss
    numbers = lambda v: ", ".join(f"{x:.4g}" for x in v)  # noqa: E731
    return ScenarioError(
        f"the reference starts beyond the arm's reach: z_d(0) = [{numbers(position)}] m is {1e3 * miss:.4g} mm from "
        f"the nearest point the arm reaches, [{numbers(reached)}]{' (position only)' if pose else ''}; move "
        f"reference.center by [{numbers(-closest.miss)}] m or more (or shrink its size), so that the path lies "
        "within reach.")


def _replace_component(system: System, role: str, **changes) -> System:
    return replace(system, **{role: replace(getattr(system, role), **changes)})


class FirstSignals:
    """The signals of one evaluation of the closed loop at t = 0 (the interpreted path), of
    systems that differ only in their initial states: the first system given is composed (its
    composition and module kept), the next ones reuse them — what a composition is made of, the
    laws, their classes and sizes, is the same."""

    def __init__(self) -> None:
        self._comp, self._module = None, None

    def __call__(self, system: System) -> dict:
        if self._comp is None:
            self._comp = compose(system)
            self._module = interpreted(self._comp)
        comp = replace(self._comp, system=system)
        s = comp.initial_state()
        rate, row = np.zeros(comp.size), np.zeros(comp.row_size)
        params = comp.params(system.known, system.plant.values.robot, SimulationOptions())
        try:
            self._module.closed_loop(0.0, s, rate, row, True, params)
        except Exception:
            check_system(system)  # a law that fails at this start (composed once: not checked here yet), said by name
            raise
        out = {}
        for lay in comp.signal_layouts.values():
            out.update({k: v[0] for k, v in lay.columns(row[None, :]).items()})
        return out

