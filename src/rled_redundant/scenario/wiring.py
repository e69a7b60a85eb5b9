"""Building a scenario's closed loop for the engine: the plant, the controller, the reference,
the task and the subtask, wired by their schemas (:func:`build`), and its start
(:mod:`rled_redundant.scenario.start`)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from ..controllers import Context, ControllerKind, pose_task, position_task
from ..controllers.desired_motion import DesiredPath
from ..controllers.task_space import TaskTerms, TaskValues
from ..engine.compose import Component, Composition, System, compose
from ..exceptions import ParameterError, ScenarioError
from ..model import RobotModel, TaskKind
from ..motors import known_motor_values, motor_values
from ..plant import (
    RLEDSignals, RLEDState, TorqueSignals, TorqueState, disturbance_frequencies, plant_values, rled_measure, rled_plant,
    torque_measure, torque_plant,
)
from ..redundancy import Subtask
from ..reference import REFERENCES, PoseValues, exp_turning, orientation_values
from ..reference import frequencies as reference_frequencies
from ..reference import period as reference_period
from ..schema import sized
from ..sensors import digital, sensor_values
from ..urdf import shipped_robot_names
from .files import as_scenario
from .specs import RobotSpec
from .start import with_start
from .tables import Scenario

__all__ = ["Setup", "build", "robot_model"]


@dataclass
class Setup:
    """What :func:`build` makes of a scenario: the closed loop, its composition and its models."""

    scenario: Scenario
    system: System
    true_model: RobotModel
    known_model: RobotModel
    config: dict

    @cached_property
    def composition(self) -> Composition:
        return compose(self.system)


def robot_model(spec: RobotSpec, where: Path | None) -> RobotModel:
    """The arm of ``spec``, its URDF file (not a shipped name) relative to the folder ``where``."""
    urdf = spec.urdf
    if urdf not in shipped_robot_names():  # a file (whatever its suffix): relative to the scenario's folder
        path = Path(urdf).expanduser()
        urdf = str(path if where is None or path.is_absolute() else where / path)
    return RobotModel.from_urdf(urdf, spec.tip_frame, spec.task, gravity=spec.gravity,
                                locked_joints=spec.locked_joints, allow_no_redundancy=spec.allow_no_redundancy)


def build(scenario: Scenario) -> Setup:
    """The closed loop of ``scenario`` (its plant, controller, reference, task, subtask and
    initial state) for the engine; a shipped name or a file's path is loaded first."""
    scenario = as_scenario(scenario, "build")
    true_model = robot_model(scenario.robot, scenario.folder)
    known_model = true_model.perturbed(scenario.known_model)
    n, m = true_model.n, true_model.m
    ckind = scenario.controller.controller_kind()
    torque_driven = ckind.output == "torque"
    motors = None if torque_driven else motor_values(scenario.motors, true_model)
    known_motors = None if torque_driven else known_motor_values(scenario.motors, true_model)
    pv = plant_values(scenario.plant, true_model, motors)
    plant = Component(law=torque_plant if torque_driven else rled_plant,
                      measure=torque_measure if torque_driven else rled_measure,
                      state=TorqueState if torque_driven else RLEDState,
                      signals=TorqueSignals if torque_driven else RLEDSignals, values=pv,
                      name="torque" if torque_driven else "rled", frequencies=disturbance_frequencies(pv, torque_driven))

    q_guess = _initial_guess(scenario, true_model)
    start = true_model.tip_placement(q_guess)
    pose = true_model.task is TaskKind.POSE
    reference, orientation = _reference(scenario, true_model, start, pose)
    task = Component(law=pose_task if pose else position_task, signals=TaskTerms,
                     values=TaskValues(rotation=orientation.rotation if pose else np.eye(3)),
                     name=true_model.task.value)
    skind = scenario.subtask.subtask_kind()
    try:
        subtask_values = skind.law_values(scenario.subtask.params, known_model)
    except ParameterError as exc:
        raise ScenarioError(str(exc)) from None
    subtask = Component(law=skind.law, values=subtask_values, signals=Subtask, name=skind.name)

    dims = {"n": n, "m": m}
    supply = None if motors is None or not np.all(np.isfinite(motors.voltage_limit)) else motors.voltage_limit
    path = _desired_path(scenario, reference, task, subtask, known_model, q_guess, orientation if pose else None)
    context = Context(known=known_model, known_motors=known_motors, dims=dims, supply=supply, path=path)
    gains = scenario.controller.gains
    dims.update(ckind.dims(gains, context))
    context = context._replace(dims=dims)
    values = ckind.values(gains, context)
    derived = _derived(ckind, gains, context)
    controller = Component(law=ckind.law, values=values, state=ckind.state, signals=ckind.signals,
                           initial=ckind.initial_state(gains, values, dims), derived=derived, name=ckind.name,
                           frequencies=ckind.declared_frequencies(values))
    sim = scenario.simulation
    sensor = None if scenario.sensors.is_exact else Component(
        law=digital, values=sensor_values(scenario.sensors, n, sim.dt * (sim.control_period or 1)), name="digital")
    system = System(plant=plant, controller=controller, reference=reference, task=task, subtask=subtask,
                    known=known_model, dims=dims, sensor=sensor)
    system = with_start(scenario, system, true_model, q_guess, orientation if pose else None, ckind)
    x0 = system.plant.initial
    config = {"scenario": scenario.to_dict(), "source": None if scenario.source is None else str(scenario.source),
              "robot": _robot_config(scenario, true_model), "controller": {"kind": ckind.name, "doc": ckind.doc,
                                                                          "label": ckind.title,
                                                                          "output": ckind.output.value},
              "motors": None if motors is None else {k: [None if not np.isfinite(x) else float(x) for x in v]
                                                     for k, v in motors._asdict().items()},
              "x0": {k: np.asarray(v).tolist() for k, v in x0._asdict().items()}, "reference_period": path.period,
              "unused_controller_keys": list(scenario.controller.unused)}
    return Setup(scenario=scenario, system=system, true_model=true_model, known_model=known_model, config=config)


def _robot_config(scenario: Scenario, model: RobotModel) -> dict:
    """What a replay needs to rebuild the arm anywhere: the URDF's text when it is a file."""
    spec = scenario.robot
    out = {"urdf": spec.urdf, "tip_frame": spec.tip_frame, "task": spec.task.value, "gravity": list(spec.gravity),
           "locked_joints": list(spec.locked_joints), "source": model.source}
    if Path(model.source).suffix == ".urdf":
        out["urdf_text"] = model.urdf_text
        out["package_dirs"] = list(model.package_dirs)
    return out


def _derived(ckind: ControllerKind, gains, context: Context):
    """The controller's signals after the run: its Lyapunov function over the logged samples,
    with the plant's own M(q) and L (whatever plant the run had: a sweep's draw is not the
    nominal one), and its ``truth`` (what the true plant says of its unknowns)."""
    if ckind.lyapunov is None and ckind.truth is None:
        return None

    def derived(t, signals, plant):
        from ..accel.samples import mass_matrices

        out = {}
        if ckind.lyapunov is not None:
            robot, q = plant.robot, signals["q"]
            M = mass_matrices(robot, q)   # one pass over the samples (accel.samples)
            L = plant.motors.inductance if plant.motors.inductance.size else np.zeros(robot.n)
            out["lyapunov"] = ckind.lyapunov(signals, M, L, gains)
        if ckind.truth is not None:
            out.update(ckind.truth(t, signals, plant, gains, context))
        return out
    return derived


def _desired_path(scenario: Scenario, reference: Component, task: Component, subtask: Component, known: RobotModel,
                  q_guess: np.ndarray, orientation) -> DesiredPath:
    """The controller's desired motion, from the on-path start of its known model (integrated
    only when a controller places something on it)."""
    def start():
        ref0 = reference.law(0.0, reference.values)
        position = ref0.z_d[:3] if orientation is not None else ref0.z_d
        rotation = None if orientation is None else exp_turning(0.0, orientation)
        return known.inverse_kinematics(position, q_guess, rotation=rotation)
    tables = scenario.to_dict()
    key = json.dumps([tables.get(k) for k in ("robot", "known_model", "reference", "subtask")]
                     + [np.asarray(q_guess).tolist(), str(scenario.source)], sort_keys=True, default=str)
    return DesiredPath(reference, task, subtask, known, start,
                       reference_period(scenario.reference.kind, reference.values), key=key)


def _reference(scenario: Scenario, model: RobotModel, start, pose: bool):
    spec = scenario.reference
    kind = REFERENCES[spec.kind]
    if spec.orientation_given and not pose:
        raise ScenarioError("[reference] orientation and rotation_* describe an orientation: they apply to "
                            "robot.task = 'pose' only; remove them or change the task.")
    params = spec.params
    position_dim = 3 if pose else model.m
    if spec.relative_to_start:
        tip = start.translation[:position_dim]
        center = np.asarray(params.center, dtype=float)
        if center.size == 1:
            center = np.full(position_dim, float(center))
        if center.shape != tip.shape:
            raise ScenarioError(f"reference.center has {center.size} entries but the tip position has {tip.size}; "
                                f"give reference.center with {tip.size}.")
        params = params.replace(center=tuple((center + tip).tolist()))
    try:
        position = kind.values(params, position_dim)
    except ParameterError as exc:
        raise ScenarioError(str(exc)) from None
    dimension = np.size(kind.law(0.0, position).z_d)
    if dimension != position_dim:
        raise ScenarioError(f"[reference] gives {dimension} coordinates but robot.task = '{model.task.value}' needs "
                            f"{position_dim} for the position; give reference.center (and amplitude, frequency, "
                            f"phase) with {position_dim} entries, or kind = 'circle' for a 3-D task.")
    if not pose:
        return Component(law=kind.law, values=position, name=spec.kind,
                         frequencies=reference_frequencies(spec.kind, position)), None
    orientation = orientation_values(spec.orientation, start.rotation)
    values = PoseValues(position=position, orientation=orientation)
    return Component(law=kind.pose_law, values=values, name=f"pose {spec.kind}",
                     frequencies=reference_frequencies(spec.kind, values)), orientation


def _initial_guess(scenario: Scenario, model: RobotModel) -> np.ndarray:
    if scenario.initial.q_guess is None:
        return model.neutral()
    return sized(scenario.initial.q_guess, ("n",), {"n": model.n}, "initial.q_guess")

