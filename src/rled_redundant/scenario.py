"""Scenarios: everything one run needs, as data (a TOML file or Python dataclasses).

A :class:`Scenario` names the robot, the motors, the plant's friction and disturbances,
the known model's perturbation, the reference, the subtask, the controller with its gains,
the initial state and the integration. :func:`build` turns it into a plant, a controller
and an initial state; :func:`run` simulates it. The paper's scenario ships as
``scenarios/paper.toml`` (``load_scenario("paper")``); :func:`paper_scenario` gives its
variants (the three subtask cases, the baseline, the literal reading).
"""

from __future__ import annotations

import dataclasses
import enum
import math
import sys
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any, Callable

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from ._products import dot
from .adaptation import Modifications
from .controllers import CurrentLoopGains, ProposedController, TaskSpaceGains, TorqueLevelController
from .controllers.proposed import CurrentFeedforward
from .controllers.task_space import network_input_dim, task_space_terms
from .exceptions import ParameterError, ScenarioError
from .model import InertialPerturbation, RobotModel, TaskKind
from .motors import MotorParameters
from .plant import Disturbance, Friction, FrictionKind, RLEDPlant
from .rbf import GaussianForm, RBFNetwork
from .redundancy import (
    CallableSubtask, Case3Variant, JointLimitAvoidance, ManipulabilityGradient, NoSubtask, paper_case3,
)
from .reference import CircleReference, PoseReference, SinusoidReference
from .rotations import rpy_matrix
from .results import Results
from .simulator import SimulationOptions, simulate

__all__ = [
    "RobotSpec", "MotorSpec", "PlantSpec", "ReferenceSpec", "SubtaskSpec", "NetworkSpec",
    "ControllerSpec", "InitialSpec", "Scenario", "Setup", "StartKind", "ControllerKind",
    "load_scenario", "scenario_from_dict", "shipped_scenarios", "build", "run", "paper_scenario",
    "PAPER_CASES", "SweepSpec",
]


class ControllerKind(enum.Enum):
    PROPOSED = "proposed"
    BASELINE = "baseline"


class StartKind(enum.Enum):
    ON_PATH = "on_path"
    """Tip on z_d(0), moving with q̇ = the reference joint velocity (r(0) = 0), drives
    carrying I_d(0) (e₁(0) = 0)."""
    REST_ON_PATH = "rest_on_path"
    """Tip on z_d(0), at rest, no current."""
    REST_OFFSET = "rest_offset"
    """At rest, no current, the tip ``offset`` metres from z_d(0)."""


@dataclass(frozen=True, kw_only=True)
class RobotSpec:
    """Attributes: urdf (a path or a shipped name), tip_frame, task ("planar", "position",
    "pose"), gravity [m/s²], locked_joints, allow_no_redundancy."""

    urdf: str = "planar_3r"
    tip_frame: str = "tool"
    task: str = "planar"
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    locked_joints: tuple[str, ...] = ()
    allow_no_redundancy: bool = False

    def model(self) -> RobotModel:
        task = _enum(TaskKind, self.task, "robot.task")
        return RobotModel.from_urdf(self.urdf, self.tip_frame, task, gravity=self.gravity,
                                    locked_joints=self.locked_joints, allow_no_redundancy=self.allow_no_redundancy)

    def from_urdf_kwargs(self) -> dict:
        return {"urdf": self.urdf, "tip_frame": self.tip_frame, "task": self.task,
                "gravity": list(self.gravity), "locked_joints": list(self.locked_joints)}


@dataclass(frozen=True, kw_only=True)
class MotorSpec:
    """The true motors, per joint or one value for all; ``size_from_urdf`` sizes them from
    the URDF's effort and velocity limits instead (then the four constants are ignored).
    The known (controller's) motors are the true ones times the ``known_scale`` factors.

    Attributes: inductance [H], resistance [Ω], torque_constant [N·m/A],
    back_emf_constant [V·s/rad], voltage_limit [V], current_limit [A],
    supply_voltage [V], peak_current [A], electrical_time_constant [s] (for sizing),
    known_scale {parameter: factor}."""

    inductance: float | tuple[float, ...] = 5.0
    resistance: float | tuple[float, ...] = 1.0
    torque_constant: float | tuple[float, ...] = 2.0
    back_emf_constant: float | tuple[float, ...] = 0.2
    voltage_limit: float | None = None
    current_limit: float | None = None
    size_from_urdf: bool = False
    supply_voltage: float = 48.0
    peak_current: float = 10.0
    electrical_time_constant: float = 0.002
    known_scale: dict = field(default_factory=dict)

    def true_motors(self, model: RobotModel) -> MotorParameters:
        n = model.n
        if self.size_from_urdf:
            m = MotorParameters.sized_from_limits(
                model.effort_limits, model.velocity_limits, supply_voltage=self.supply_voltage,
                electrical_time_constant=self.electrical_time_constant, peak_current=self.peak_current)
        else:
            vec = lambda x: np.broadcast_to(np.asarray(x, dtype=float), (n,)).copy()  # noqa: E731
            try:
                m = MotorParameters(inductance=vec(self.inductance), resistance=vec(self.resistance),
                                    torque_constant=vec(self.torque_constant),
                                    back_emf_constant=vec(self.back_emf_constant))
            except ValueError as exc:
                raise ScenarioError(f"[motors]: {exc}") from None
        lim = lambda x: None if x is None else np.full(n, float(x))  # noqa: E731
        return m.with_limits(voltage_limit=lim(self.voltage_limit), current_limit=lim(self.current_limit))

    def known_motors(self, true: MotorParameters) -> MotorParameters:
        allowed = {"inductance", "resistance", "torque_constant", "back_emf_constant"}
        bad = set(self.known_scale) - allowed
        if bad:
            raise ScenarioError(f"[motors.known_scale] has unknown keys {sorted(bad)}; allowed: {sorted(allowed)}.")
        return true.scaled(**self.known_scale).with_limits()


@dataclass(frozen=True, kw_only=True)
class PlantSpec:
    """Friction (b1 [N·m], b2 [N·m·s/rad], kind) and the disturbances T_d [N·m] and K_d [V],
    each ``{frequencies = [...], sine = [[...]], cosine = [[...]]}`` (see :class:`Disturbance`)."""

    coulomb_friction: float = 0.0
    viscous_friction: float = 0.0
    friction_kind: str = "aligned"
    torque_disturbance: dict | None = None
    voltage_disturbance: dict | None = None

    def build(self, model: RobotModel, motors: MotorParameters | None) -> RLEDPlant:
        def dist(d, label):
            if d is None:
                return None
            try:
                return Disturbance(**d)
            except (TypeError, ValueError) as exc:
                raise ScenarioError(f"[plant.{label}]: {exc}") from None
        return RLEDPlant(model, motors,
                         friction=Friction(coulomb=self.coulomb_friction, viscous=self.viscous_friction,
                                           kind=_enum(FrictionKind, self.friction_kind, "plant.friction_kind")),
                         torque_disturbance=dist(self.torque_disturbance, "torque_disturbance"),
                         voltage_disturbance=dist(self.voltage_disturbance, "voltage_disturbance"))


@dataclass(frozen=True, kw_only=True)
class ReferenceSpec:
    """The position reference: ``kind = "sinusoid"`` (center, amplitude [m], frequency
    [rad/s], phase [rad]) or ``kind = "circle"`` (center, radius [m], frequency [Hz],
    normal, radius2 [m] for an ellipse, phase [rad]); ``relative_to_start`` adds the tip's
    position at ``initial.q_guess`` to the centre.

    For a pose task (``robot.task = "pose"``), the orientation (see :class:`PoseReference`):
    ``orientation`` roll, pitch, yaw of R_d(0) [rad] (world frame; omitted: the tip's
    orientation at ``initial.q_guess``), turning about ``rotation_axis`` (world) at
    ``rotation_rate`` [rad/s] plus an oscillation of ``rotation_amplitude`` [rad] at
    ``rotation_frequency`` [Hz]."""

    kind: str = "sinusoid"
    center: tuple[float, ...] = (0.45, 0.57)
    amplitude: tuple[float, ...] = (0.2, 0.2)
    frequency: Any = (0.5, 1.0)
    phase: Any = (0.0, -math.pi / 2.0)
    radius: float = 0.1
    radius2: float | None = None
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    relative_to_start: bool = False
    orientation: tuple[float, float, float] | None = None
    rotation_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    rotation_rate: float = 0.0
    rotation_amplitude: float = 0.0
    rotation_frequency: float = 0.0

    def build(self, start_position: np.ndarray | None = None, *, start_rotation: np.ndarray | None = None,
              task: TaskKind | str | None = None):
        """The reference; for a pose ``task`` a :class:`PoseReference` whose R_d(0) defaults to
        ``start_rotation``."""
        task = None if task is None else _enum(TaskKind, task, "robot.task")
        pose = task is TaskKind.POSE
        if not pose and (self.orientation is not None or self.rotation_rate or self.rotation_amplitude):
            raise ScenarioError("[reference] orientation and rotation_* describe an orientation: they apply to "
                                "robot.task = 'pose' only; remove them or change the task.")
        center = np.asarray(self.center, dtype=float)
        if self.relative_to_start:
            if start_position is None:
                raise ScenarioError("[reference] relative_to_start needs the start position of the tip.")
            if center.shape != np.shape(start_position):
                raise ScenarioError(f"[reference] center has {center.size} entries but the tip position has "
                                    f"{np.size(start_position)}; give reference.center with {np.size(start_position)}.")
            center = center + start_position
        try:
            if self.kind == "sinusoid":
                position = SinusoidReference(center=center, amplitude=self.amplitude, frequency=self.frequency,
                                             phase=self.phase)
            elif self.kind == "circle":
                if center.size != 3:
                    raise ScenarioError(f"[reference] a circle needs reference.center with 3 entries [m], got "
                                        f"{center.size} ({center.tolist()}).")
                if np.size(self.frequency) != 1:
                    raise ScenarioError(f"[reference] a circle needs one reference.frequency [Hz], got "
                                        f"{self.frequency!r} (the sinusoid's default if it was left out).")
                position = CircleReference(center=center, radius=self.radius, frequency=float(self.frequency),
                                           normal=self.normal, radius2=self.radius2,
                                           phase=float(np.ravel(self.phase)[0]))
            else:
                raise ScenarioError(f"[reference] kind = '{self.kind}' is not known; use 'sinusoid' or 'circle'.")
            if not pose:
                reference = position
            else:
                R0 = (rpy_matrix(*self.orientation) if self.orientation is not None
                      else np.eye(3) if start_rotation is None else np.asarray(start_rotation, dtype=float))
                reference = PoseReference(position=position, rotation=R0, axis=self.rotation_axis,
                                          rate=self.rotation_rate, amplitude=self.rotation_amplitude,
                                          frequency=self.rotation_frequency)
        except ScenarioError:
            raise
        except (ValueError, TypeError) as exc:  # ParameterError is a ValueError
            raise ScenarioError(f"[reference]: {exc}") from None
        if task is not None and reference.dimension != task.dimension:
            raise ScenarioError(
                f"[reference] gives {reference.dimension} coordinates but robot.task = '{task.value}' has "
                f"m = {task.dimension}; give reference.center (and amplitude, frequency, phase) with "
                f"{min(task.dimension, 3)} entries, or kind = 'circle' for a 3-D task.")
        return reference


@dataclass(frozen=True, kw_only=True)
class SubtaskSpec:
    """``kind``: "none" (g1), "manipulability" (g2, eq. 48), "case3_text" / "case3_gradient"
    (g3, eq. 49, the two readings), "joint_limits"; ``gain`` for the last ones; "callable"
    with ``function(model, q, q̇) -> (g, ġ)`` [rad/s, rad/s²] (Python API only: a TOML file
    cannot hold a function)."""

    kind: str = "none"
    gain: float = 1.0
    function: Callable | None = None

    def build(self):
        if self.kind == "callable" or self.function is not None:
            if self.kind != "callable" or not callable(self.function):
                raise ScenarioError("[subtask] kind = 'callable' needs subtask.function, a Python callable "
                                    "(model, q, q̇) -> (g, ġ), and a function needs kind = 'callable'.")
            return CallableSubtask(self.function, label=getattr(self.function, "__name__", "callable"))
        kinds = {
            "none": lambda: NoSubtask(),
            "manipulability": lambda: ManipulabilityGradient(gain=self.gain),
            "case3_text": lambda: paper_case3(Case3Variant.TEXT),
            "case3_gradient": lambda: paper_case3(Case3Variant.GRADIENT),
            "joint_limits": lambda: JointLimitAvoidance(gain=self.gain),
        }
        if self.kind not in kinds:
            raise ScenarioError(f"[subtask] kind = '{self.kind}' is not known; use one of {sorted([*kinds, 'callable'])}.")
        return kinds[self.kind]()


@dataclass(frozen=True, kw_only=True)
class NetworkSpec:
    """An RBF network: ``nodes`` centres on the input-space diagonal from ``low`` to ``high``,
    width σ, Gaussian ``form`` ("2sigma2" or "sigma2"), and the input scaling: "raw" (the
    paper) or a list of per-input factors."""

    nodes: int = 5
    low: float = -2.0
    high: float = 2.0
    width: float = 0.2
    form: str = "2sigma2"
    input_scale: Any = "raw"

    def build(self, dim: int, key: str = "controller.network") -> RBFNetwork:
        scale = 1.0 if self.input_scale == "raw" else np.asarray(self.input_scale, dtype=float)
        if not isinstance(scale, float) and scale.shape not in ((), (dim,)):
            raise ScenarioError(f"[{key}] input_scale needs {dim} factors, got {scale.shape}.")
        return RBFNetwork.diagonal(self.nodes, dim, low=self.low, high=self.high, width=self.width,
                                   input_scale=scale, form=_enum(GaussianForm, self.form, f"{key}.form"))


@dataclass(frozen=True, kw_only=True)
class ControllerSpec:
    """The controller and every gain (see :class:`TaskSpaceGains`, :class:`CurrentLoopGains`,
    :class:`Modifications`). ``baseline_plant`` says where the baseline runs: "rled" (through
    the static motor model) or "torque" (the ideal torque-driven arm it was designed for)."""

    kind: str = "proposed"
    alpha: tuple[float, ...] = (5.0, 10.0)
    K1: float | tuple[float, ...] = 100.0
    gamma_W: float = 1.0
    gamma_phi: float = 1.0
    gamma_delta: float = 1.0
    delta0: float = 1.0
    phi0: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    Kd1: float | tuple[float, ...] = 0.5
    gamma_W1: float = 1.0
    gamma_psi: float = 1.0
    gamma_delta1: float = 1.0
    delta1_0: float = 1.0
    psi0: tuple[float, float] = (0.0, 0.0)
    network: NetworkSpec = field(default_factory=NetworkSpec)
    current_network: NetworkSpec = field(default_factory=NetworkSpec)
    modifications: Modifications = field(default_factory=Modifications)
    feedforward: str = "none"
    filter_time_constant: float = 1e-3
    baseline_plant: str = "rled"


@dataclass(frozen=True, kw_only=True)
class InitialSpec:
    """``kind``: "on_path", "rest_on_path" or "rest_offset"; ``offset`` [m] and its
    ``direction`` (unit vector in task space) for the last; ``q_guess`` [rad] seeds the
    inverse kinematics (the arm's branch)."""

    kind: str = "on_path"
    offset: float = 0.05
    direction: tuple[float, ...] | None = None
    q_guess: tuple[float, ...] | None = None


@dataclass(frozen=True, kw_only=True)
class SweepSpec:
    """What a Monte Carlo sweep (``rled-redundant sweep``, :mod:`rled_redundant.sweep`) draws:
    the TRUE plant varies, the controller's known model and motors stay as the scenario says.
    Each range is ``[low, high]`` (or one number: fixed), drawn uniformly and independently
    per link or per joint: ``mass``, ``inertia`` factors on each link's mass and rotational
    inertia (the payload link excepted) [-]; ``payload`` the payload mass [kg];
    ``inductance``, ``resistance``, ``torque_constant``, ``back_emf_constant`` factors on each
    true motor's constant [-]; ``torque_disturbance``, ``voltage_disturbance`` factors on T_d
    and K_d [-]. ``controllers``: those run on every draw. The defaults are for the paper:
    ±20 % links, a 0–2 kg payload, ±10 % motors, disturbances ×0.5–1.5."""

    mass: tuple[float, float] = (0.8, 1.2)
    inertia: tuple[float, float] = (0.8, 1.2)
    payload: tuple[float, float] = (0.0, 2.0)
    inductance: tuple[float, float] = (0.9, 1.1)
    resistance: tuple[float, float] = (0.9, 1.1)
    torque_constant: tuple[float, float] = (0.9, 1.1)
    back_emf_constant: tuple[float, float] = (0.9, 1.1)
    torque_disturbance: tuple[float, float] = (0.5, 1.5)
    voltage_disturbance: tuple[float, float] = (0.5, 1.5)
    controllers: tuple[str, ...] = ("proposed", "baseline")

    RANGES = ("mass", "inertia", "payload", "inductance", "resistance", "torque_constant", "back_emf_constant",
              "torque_disturbance", "voltage_disturbance")

    def __post_init__(self) -> None:
        for name in self.RANGES:
            value = getattr(self, name)
            pair = (value, value) if isinstance(value, (int, float)) else tuple(value)
            if len(pair) != 2 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in pair):
                raise ParameterError(f"sweep.{name} = {value!r}: give [low, high] (two numbers) or one number.")
            low, high = float(pair[0]), float(pair[1])
            positive = name not in ("payload", "torque_disturbance", "voltage_disturbance")
            if low > high or (low <= 0.0 if positive else low < 0.0):
                raise ParameterError(f"sweep.{name} = [{low}, {high}]: need low <= high and low "
                                     f"{'> 0 (a factor)' if positive else '>= 0'}.")
            object.__setattr__(self, name, (low, high))
        kinds = [k.value for k in ControllerKind]
        controllers = (self.controllers,) if isinstance(self.controllers, str) else tuple(self.controllers)
        if not controllers or any(c not in kinds for c in controllers) or len(set(controllers)) != len(controllers):
            raise ParameterError(f"sweep.controllers = {list(controllers)}: name each of {kinds} at most once, "
                                 "and at least one.")
        object.__setattr__(self, "controllers", controllers)


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One run, all of it. See the module docstring."""

    name: str = "scenario"
    description: str = ""
    robot: RobotSpec = field(default_factory=RobotSpec)
    motors: MotorSpec = field(default_factory=MotorSpec)
    plant: PlantSpec = field(default_factory=PlantSpec)
    known_model: InertialPerturbation = field(default_factory=InertialPerturbation)
    reference: ReferenceSpec = field(default_factory=ReferenceSpec)
    subtask: SubtaskSpec = field(default_factory=SubtaskSpec)
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    initial: InitialSpec = field(default_factory=InitialSpec)
    simulation: SimulationOptions = field(default_factory=SimulationOptions)
    sweep: SweepSpec = field(default_factory=SweepSpec)

    def to_dict(self) -> dict:
        return _to_plain(self)

    def replace(self, **changes) -> "Scenario":
        """A copy with nested changes: ``s.replace(**{"controller.K1": 50, "simulation.horizon": 5})``."""
        out = self
        for dotted, value in changes.items():
            out = _replace_dotted(out, dotted.split("."), value)
        return out


@dataclass
class Setup:
    """What :func:`build` makes of a scenario."""

    scenario: Scenario
    plant: RLEDPlant
    controller: Any
    x0: np.ndarray
    known_model: RobotModel
    config: dict


def build(scenario: Scenario) -> Setup:
    """Plant, controller and initial state of ``scenario``."""
    kind = _enum(ControllerKind, scenario.controller.kind, "controller.kind")
    true_model = scenario.robot.model()
    known_model = true_model.perturbed(scenario.known_model)
    torque_plant = kind is ControllerKind.BASELINE and scenario.controller.baseline_plant == "torque"
    if scenario.controller.baseline_plant not in ("rled", "torque"):
        raise ScenarioError(f"[controller] baseline_plant = '{scenario.controller.baseline_plant}'; use 'rled' or 'torque'.")
    true_motors = scenario.motors.true_motors(true_model)
    known_motors = scenario.motors.known_motors(true_motors)
    plant = scenario.plant.build(true_model, None if torque_plant else true_motors)
    q_guess = _initial_guess(scenario, true_model)
    start = true_model.tip_placement(q_guess)
    reference = scenario.reference.build(start.translation[: min(true_model.m, 3)], start_rotation=start.rotation,
                                         task=true_model.task)
    subtask = scenario.subtask.build()
    c = scenario.controller
    m, n = true_model.m, true_model.n
    try:
        gains = TaskSpaceGains(alpha=c.alpha, K1=c.K1, gamma_W=c.gamma_W, gamma_phi=c.gamma_phi,
                               gamma_delta=c.gamma_delta, delta0=c.delta0, phi0=c.phi0)
        network = c.network.build(network_input_dim(m, n))
        if kind is ControllerKind.PROPOSED:
            current_gains = CurrentLoopGains(Kd1=c.Kd1, gamma_W1=c.gamma_W1, gamma_psi=c.gamma_psi,
                                             gamma_delta1=c.gamma_delta1, delta1_0=c.delta1_0, psi0=c.psi0)
            controller = ProposedController(
                known_model, known_motors, reference, subtask, gains, current_gains, network,
                c.current_network.build(4 * n, "controller.current_network"), c.modifications,
                feedforward=_enum(CurrentFeedforward, c.feedforward, "controller.feedforward"),
                filter_time_constant=c.filter_time_constant)
        else:
            controller = TorqueLevelController(known_model, reference, subtask, gains, network, c.modifications,
                                               motor_model=None if torque_plant else known_motors)
    except ParameterError as exc:
        raise ScenarioError(f"[controller]: {exc}") from None
    x0 = _initial_state(scenario, plant, controller, known_model, reference, subtask, gains.alpha, q_guess)
    config = {"scenario": scenario.to_dict(), "robot": scenario.robot.from_urdf_kwargs(),
              "controller": controller.to_dict(), "x0": x0.tolist()}
    return Setup(scenario=scenario, plant=plant, controller=controller, x0=x0, known_model=known_model, config=config)


def run(scenario: Scenario, *, progress: Callable[[float], None] | None = None) -> Results:
    """Build and simulate ``scenario``."""
    setup = build(scenario)
    return simulate(setup.plant, setup.controller, setup.x0, scenario.simulation, config=setup.config,
                    progress=progress)


def _initial_guess(scenario: Scenario, model: RobotModel) -> np.ndarray:
    if scenario.initial.q_guess is None:
        return model.neutral()
    q = np.asarray(scenario.initial.q_guess, dtype=float)
    if q.shape != (model.n,):
        raise ScenarioError(f"[initial] q_guess needs {model.n} joint angles, got {q.size}.")
    return q


def _initial_state(scenario, plant, controller, known, reference, subtask, alpha, q_guess) -> np.ndarray:
    init = scenario.initial
    kind = _enum(StartKind, init.kind, "initial.kind")
    zd0 = reference.sample(0.0)[0]
    model = plant.model
    rotation = reference.orientation(0.0)[0] if model.task is TaskKind.POSE else None
    position = zd0[:3] if model.task is TaskKind.POSE else zd0
    q0 = model.inverse_kinematics(position, q_guess, rotation=rotation)
    n = model.n
    zeros = np.zeros(n)
    if kind is StartKind.REST_OFFSET:
        direction = np.asarray(init.direction if init.direction is not None else -np.eye(len(position))[-1],
                               dtype=float)
        direction = direction / math.sqrt(dot(direction, direction))  # compiled: BLAS rounds by processor
        q0 = model.inverse_kinematics(position + init.offset * direction, q0, rotation=rotation)
    _check_start(model, q0)
    if kind in (StartKind.REST_OFFSET, StartKind.REST_ON_PATH):
        return plant.initial_state(q0, zeros, zeros if plant.electric else None)
    v0 = zeros
    for _ in range(3):  # r(0) = 0: q̇ is the reference joint velocity (it depends on q̇ through ġ)
        v0 = task_space_terms(known, reference, subtask, alpha, 0.0, q0, v0).vr
    if not plant.electric:
        return plant.initial_state(q0, v0)
    probe = controller.evaluate(0.0, q0, v0, zeros, controller.initial_state(0.0, q0, v0, zeros), True)
    current0 = probe.signals.get("I_d", zeros)
    return plant.initial_state(q0, v0, current0)


def _check_start(model: RobotModel, q0: np.ndarray) -> None:
    """The controller needs J⁺ from the first instant: refuse a singular start by name."""
    model.check_regular(q0, hint=(
        "This is the initial configuration (inverse kinematics from initial.q_guess to the reference at t = 0): "
        "change initial.q_guess (e.g. bend the elbow so the arm is neither stretched nor folded) or move the "
        "reference (reference.center) so that its start is reached away from the singularity."))


def _enum(cls, value, key):
    try:
        return cls(value)
    except ValueError:
        raise ScenarioError(f"[{key}] = '{value}' is not one of {[e.value for e in cls]}.") from None


def _to_plain(obj):
    if dataclasses.is_dataclass(obj):
        return {f.name: _to_plain(getattr(obj, f.name)) for f in fields(obj)}
    if isinstance(obj, enum.Enum):
        return obj.value
    if isinstance(obj, (list, tuple)):
        return [_to_plain(x) for x in obj]
    if isinstance(obj, dict):
        return {str(k): _to_plain(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if callable(obj):  # a Python-API subtask function: recorded by name
        return f"<callable {getattr(obj, '__module__', '?')}.{getattr(obj, '__qualname__', repr(obj))}>"
    return obj


def _replace_dotted(obj, path, value):
    head = path[0]
    names = {f.name for f in fields(obj)}
    if head not in names:
        raise ScenarioError(f"'{head}' is not a field of {type(obj).__name__}; fields: {sorted(names)}.")
    if len(path) == 1:
        return replace(obj, **{head: value})
    return replace(obj, **{head: _replace_dotted(getattr(obj, head), path[1:], value)})


_SECTIONS = {
    "robot": RobotSpec, "motors": MotorSpec, "plant": PlantSpec, "known_model": InertialPerturbation,
    "reference": ReferenceSpec, "subtask": SubtaskSpec, "controller": ControllerSpec,
    "initial": InitialSpec, "simulation": SimulationOptions, "sweep": SweepSpec,
}
_NESTED = {("controller", "network"): NetworkSpec, ("controller", "current_network"): NetworkSpec,
           ("controller", "modifications"): Modifications}
_UNITS = {"horizon": "s", "dt": "s", "inductance": "H", "resistance": "Ω", "torque_constant": "N·m/A",
          "back_emf_constant": "V·s/rad", "offset": "m", "radius": "m", "radius2": "m",
          "frequency": "Hz for a circle, rad/s for a sinusoid", "amplitude": "m", "center": "m", "phase": "rad",
          "gravity": "m/s²", "voltage_limit": "V", "current_limit": "A", "supply_voltage": "V",
          "peak_current": "A", "electrical_time_constant": "s", "filter_time_constant": "s",
          "rotation_rate": "rad/s", "rotation_amplitude": "rad", "rotation_frequency": "Hz",
          "orientation": "rad", "q_guess": "rad", "coulomb_friction": "N·m", "viscous_friction": "N·m·s/rad",
          "max_joint_velocity": "rad/s", "max_current": "A", "max_task_error": "m"}


def _build_section(cls, data: dict, key: str):
    if not isinstance(data, dict):
        raise ScenarioError(f"[{key}] must be a table, got {type(data).__name__}.")
    known = {f.name: f for f in fields(cls)}
    unknown = set(data) - set(known)
    if unknown:
        raise ScenarioError(f"Unknown key(s) {', '.join(f'{key}.{u}' for u in sorted(unknown))} in the scenario; "
                            f"[{key}] takes: {', '.join(sorted(known))}.")
    kwargs = {}
    for name, value in data.items():
        sub = _NESTED.get((key, name))
        if sub is not None:
            value = _build_section(sub, value, f"{key}.{name}")
        elif isinstance(value, list):
            value = tuple(tuple(v) if isinstance(v, list) else v for v in value) if name not in (
                "sine", "cosine", "frequencies") else value
        if name in _UNITS and (isinstance(value, str) or (isinstance(value, tuple) and any(isinstance(v, str) for v in value))):
            raise ScenarioError(f"{key}.{name} = {value!r}: give a number in {_UNITS[name]} (no unit string).")
        kwargs[name] = value
    missing = [f.name for f in known.values()
               if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING and f.name not in kwargs]
    if missing:
        raise ScenarioError(f"[{key}] is missing {', '.join(f'{key}.{m}' for m in missing)}.")
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ScenarioError(f"[{key}]: {exc}") from None


def scenario_from_dict(data: dict) -> Scenario:
    """A :class:`Scenario` from nested tables, rejecting unknown keys by name."""
    top = {"name", "description", *_SECTIONS}
    unknown = set(data) - top
    if unknown:
        raise ScenarioError(f"Unknown top-level key(s) {sorted(unknown)} in the scenario; allowed: {sorted(top)}.")
    kwargs = {k: data[k] for k in ("name", "description") if k in data}
    for key, cls in _SECTIONS.items():
        if key in data:
            kwargs[key] = _build_section(cls, data[key], key)
    return Scenario(**kwargs)


def shipped_scenarios() -> list[str]:
    return sorted(p.name[:-5] for p in resources.files("rled_redundant.scenarios").iterdir() if p.name.endswith(".toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A scenario from a TOML file, or a shipped one by name (``"paper"``).

    A file may start with ``extends = "paper"`` (a shipped name, or a path relative to the
    file): its tables then complete that scenario, key by key (nested tables too), so a
    variant states only what it changes. Without ``extends``, every key left out takes the
    default of its dataclass, which is not necessarily paper.toml's.
    """
    return scenario_from_dict(_scenario_data(name_or_path, ()))


def _scenario_data(name_or_path: str | Path, chain: tuple[str, ...]) -> dict:
    """The tables of a scenario file, merged over those of the scenario it ``extends``."""
    text, where = _scenario_text(name_or_path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{name_or_path} is not valid TOML: {exc}.") from None
    base = data.pop("extends", None)
    if base is None:
        return data
    if not isinstance(base, str):
        raise ScenarioError(f"{name_or_path}: extends = {base!r} must name a shipped scenario or a file.")
    key = str(where or name_or_path)
    if key in chain:
        raise ScenarioError(f"Scenario files extend each other in a cycle: {' -> '.join((*chain, key))}.")
    if where is not None and not Path(base).is_absolute() and (where.parent / base).exists():
        base = where.parent / base
    return _merged(_scenario_data(base, (*chain, key)), data)


def _scenario_text(name_or_path: str | Path) -> tuple[str, Path | None]:
    """The TOML text of a scenario file (and its path), or of a shipped one by name (None)."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ScenarioError(f"Scenario file not found: '{path}'. Shipped scenarios: {', '.join(shipped_scenarios())}.")
        return path.read_text(), path
    res = resources.files("rled_redundant.scenarios").joinpath(f"{name_or_path}.toml")
    if not res.is_file():
        raise ScenarioError(f"No shipped scenario '{name_or_path}' and no such file. "
                            f"Shipped scenarios: {', '.join(shipped_scenarios())}.")
    return res.read_text(), None


def _merged(base: dict, over: dict) -> dict:
    """``over`` on top of ``base``: tables merged key by key, other values replaced."""
    out = dict(base)
    for key, value in over.items():
        out[key] = _merged(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


PAPER_CASES = {"g1": "none", "g2": "manipulability", "g3": "case3_text"}


def paper_scenario(case: str = "g1", controller: str = "proposed", *, variant: str = "reproduction",
                   start: str = "on_path") -> Scenario:
    """The paper's section-7 scenario for one case and controller.

    ``variant = "reproduction"`` is ``scenarios/paper.toml`` (every open choice and every
    departure documented there and in docs/paper-fidelity.md); ``"literal"`` keeps the
    paper's laws as printed (no δ floors, no current feedforward), to show what they do.
    ``start = "rest_offset"`` starts at rest 5 cm off the path.
    """
    if case not in PAPER_CASES:
        raise ScenarioError(f"Unknown paper case '{case}'; the paper has {', '.join(PAPER_CASES)}.")
    base = load_scenario("paper")
    s = base.replace(**{"subtask.kind": PAPER_CASES[case], "controller.kind": controller,
                        "initial.kind": start, "name": f"paper-{case}-{controller}"})
    if controller == "baseline":
        s = s.replace(**{"controller.feedforward": "none"})
    if variant == "literal":
        s = s.replace(**{"controller.modifications": Modifications(), "controller.feedforward": "none",
                         "name": f"paper-{case}-{controller}-literal"})
    elif variant != "reproduction":
        raise ScenarioError(f"Unknown variant '{variant}'; use 'reproduction' or 'literal'.")
    return s
