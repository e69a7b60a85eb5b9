"""Scenarios: everything one run needs, as data (a TOML file, or the same tables in Python).

A :class:`Scenario` holds the tables of a scenario file — ``robot``, ``motors``, ``plant``,
``known_model``, ``reference``, ``subtask``, ``controller``, ``initial``, ``simulation``,
``sweep`` — each checked on construction against the parameters dataclass that declares it
(:mod:`rled_redundant.schema`): a key it does not take, a value of the wrong type, range or
size is an error that names the key. :func:`build` turns it into a closed loop for the engine
(:class:`~rled_redundant.engine.compose.System`) and its initial state; :func:`run` simulates
it. The paper's scenario ships as ``scenarios/paper.toml`` (``load_scenario("paper")``);
:func:`paper_scenario` gives its variants (the three subtask cases, the baseline, the
literal reading).

A reference, subtask or controller ``kind`` is a shipped name, or a user's own law:
``"my_laws.py:my_subtask"`` (a file, relative to the scenario's folder) or
``"my_package.laws:my_subtask"`` (a module) — a subtask function ``(q, q̇, known, p) -> (g, ġ)``
whose other keys become ``p``, or a :class:`~rled_redundant.controllers.ControllerKind`.
"""

from __future__ import annotations

import copy
import enum
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Callable, NamedTuple

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from .controllers import BASELINE_TORQUE, CONTROLLERS, Context, ControllerKind, pose_task, position_task
from .controllers.task_space import TaskTerms
from .engine.compose import Component, System, compose, interpreted
from .engine.simulate import SimulationOptions, simulate
from .exceptions import ParameterError, ScenarioError
from .model import InertialPerturbation, RobotModel, TaskKind
from .motors import MotorSpec, known_motor_values, motor_values
from .plant import (
    PlantSpec, RLEDSignals, RLEDState, TorqueSignals, TorqueState, plant_values, rled_measure,
    rled_plant, torque_measure, torque_plant,
)
from .redundancy import SUBTASKS, Subtask, SubtaskKind
from .reference import REFERENCES, OrientationSpec, exp_turning, orientation_values
from .results import INTERRUPTED, Results
from .userlaws import is_user_kind, load_object
from .userlaws import values as user_values
from .sensors import SensorSpec, digital, sensor_values
from .verdict import VerdictSpec, fit, judge, step_check
from .schema import NONNEGATIVE, POSITIVE, Parameters, numbers, param, sized, to_plain

__all__ = [
    "RobotSpec", "ReferenceSpec", "SubtaskSpec", "ControllerSpec", "InitialSpec", "SweepSpec", "Scenario", "Setup",
    "StartKind", "load_scenario", "scenario_from_dict", "shipped_scenarios", "scenario_descriptions", "build", "run",
    "paper_scenario", "PAPER_CASES", "SECTIONS",
]


@dataclass(frozen=True, kw_only=True)
class RobotSpec(Parameters):
    """The arm: a URDF (a path, relative to the scenario's folder, or a shipped name), its tip
    frame, its task and gravity."""

    urdf: str = param("planar_3r", shape=None, doc="a URDF file or a shipped robot name (planar_3r, panda, ur5, …)")
    tip_frame: str = param("tool", shape=None, doc="the frame whose task coordinates are controlled")
    task: TaskKind = param("planar", shape=None, doc="'planar' (x–y), 'position' (3-D) or 'pose' (position and orientation)")
    gravity: tuple = param((0.0, 0.0, -9.81), shape=(3,), unit="m/s²", doc="gravity in the world frame")
    locked_joints: tuple = param((), shape=None, doc="joints held at 0 (e.g. a gripper's fingers)")
    allow_no_redundancy: bool = param(False, shape=None, doc="run a task with as many coordinates as joints")

    def __post_init__(self) -> None:
        super().__post_init__()
        locked = self.locked_joints
        if isinstance(locked, str) or not all(isinstance(j, str) for j in locked):
            raise ParameterError(f"{self.key()}.locked_joints = {locked!r}: give a list of joint names.")
        object.__setattr__(self, "locked_joints", tuple(locked))


class StartKind(enum.Enum):
    ON_PATH = "on_path"
    """Tip on z_d(0), moving with q̇ = the reference joint velocity (r(0) = 0), drives
    carrying I_d(0) (e₁(0) = 0)."""
    REST_ON_PATH = "rest_on_path"
    """Tip on z_d(0), at rest, no current."""
    REST_OFFSET = "rest_offset"
    """At rest, no current, the tip ``offset`` metres from z_d(0)."""


@dataclass(frozen=True, kw_only=True)
class InitialSpec(Parameters):
    """The start: on the path (moving with it), at rest on it, or at rest off it."""

    kind: StartKind = param("on_path", shape=None, doc="'on_path', 'rest_on_path' or 'rest_offset'")
    offset: float = param(0.05, unit="m", doc="rest_offset: the tip's distance from z_d(0)", check=NONNEGATIVE)
    direction: tuple | None = param(None, shape=("m",), optional=True,
                                    doc="rest_offset: its direction in task space (none: minus the last coordinate)")
    q_guess: tuple | None = param(None, shape=("n",), unit="rad", optional=True,
                                  doc="seeds the inverse kinematics (chooses the arm's branch)")


@dataclass(frozen=True, kw_only=True)
class SweepSpec(Parameters):
    """What a Monte Carlo sweep (``rled-redundant sweep``, :mod:`rled_redundant.sweep`) draws:
    the TRUE plant varies, the controller's known model and motors stay as the scenario says.
    Each range is ``[low, high]`` (or one number: fixed), drawn uniformly and independently
    per link or per joint. The defaults are for the paper: ±20 % links, a 0–2 kg payload,
    ±10 % motors, disturbances ×0.5–1.5."""

    mass: tuple = param((0.8, 1.2), shape=(2,), doc="factor on each link's mass", check=POSITIVE)
    inertia: tuple = param((0.8, 1.2), shape=(2,), doc="factor on each link's rotational inertia", check=POSITIVE)
    payload: tuple = param((0.0, 2.0), shape=(2,), unit="kg", doc="the payload mass", check=NONNEGATIVE)
    inductance: tuple = param((0.9, 1.1), shape=(2,), doc="factor on each true motor's L", check=POSITIVE)
    resistance: tuple = param((0.9, 1.1), shape=(2,), doc="… R", check=POSITIVE)
    torque_constant: tuple = param((0.9, 1.1), shape=(2,), doc="… K_m", check=POSITIVE)
    back_emf_constant: tuple = param((0.9, 1.1), shape=(2,), doc="… k_v", check=POSITIVE)
    torque_disturbance: tuple = param((0.5, 1.5), shape=(2,), doc="factor on T_d", check=NONNEGATIVE)
    voltage_disturbance: tuple = param((0.5, 1.5), shape=(2,), doc="factor on K_d", check=NONNEGATIVE)
    controllers: tuple = param(("proposed", "baseline"), shape=None, doc="the controllers run on every draw")

    RANGES = ("mass", "inertia", "payload", "inductance", "resistance", "torque_constant", "back_emf_constant",
              "torque_disturbance", "voltage_disturbance")

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in self.RANGES:
            value = getattr(self, name)
            pair = (value, value) if isinstance(value, float) else tuple(value)
            if len(pair) != 2 or pair[0] > pair[1]:
                raise ParameterError(f"{self.key()}.{name} = {value!r}: give [low, high] with low <= high, or one number.")
            object.__setattr__(self, name, (float(pair[0]), float(pair[1])))
        controllers = (self.controllers,) if isinstance(self.controllers, str) else tuple(self.controllers)
        if not controllers or any(c not in CONTROLLERS for c in controllers) or len(set(controllers)) != len(controllers):
            raise ParameterError(f"{self.key()}.controllers = {list(controllers)}: name each of {sorted(CONTROLLERS)} "
                                 "at most once, and at least one.")
        object.__setattr__(self, "controllers", controllers)


# ---- the kinds: shipped names or a user's own laws


@dataclass(frozen=True)
class ReferenceSpec:
    """The ``[reference]`` table: a ``kind`` (see :data:`~rled_redundant.reference.REFERENCES`)
    and its keys, ``relative_to_start`` (the centre is relative to the tip at
    ``initial.q_guess``), and for a pose task the orientation's keys
    (:class:`~rled_redundant.reference.OrientationSpec`)."""

    kind: str = "sinusoid"
    params: Parameters = field(default_factory=lambda: REFERENCES["sinusoid"].params())
    orientation: OrientationSpec = field(default_factory=OrientationSpec)
    relative_to_start: bool = False
    orientation_given: bool = False

    @classmethod
    def from_table(cls, table: dict, key: str = "reference") -> "ReferenceSpec":
        table = dict(table)
        kind = table.pop("kind", "sinusoid")
        if kind not in REFERENCES:
            raise ScenarioError(f"{key}.kind = {kind!r} is not known; use one of {sorted(REFERENCES)}.")
        relative = table.pop("relative_to_start", False)
        if not isinstance(relative, bool):
            raise ScenarioError(f"{key}.relative_to_start = {relative!r}: give true or false.")
        orientation_keys = {f for f, _, _ in OrientationSpec.fields_doc()}
        own = {k: v for k, v in table.items() if k not in orientation_keys}
        params_cls = REFERENCES[kind].params
        allowed = {f for f, _, _ in params_cls.fields_doc()} | orientation_keys | {"kind", "relative_to_start"}
        unknown = sorted(set(own) - allowed)
        if unknown:
            raise ScenarioError(f"Unknown key(s) {', '.join(f'{key}.{u}' for u in unknown)} for a {kind} reference; "
                                f"[{key}] takes: {', '.join(sorted(allowed))}.")
        orientation = {k: v for k, v in table.items() if k in orientation_keys}
        return cls(kind=kind, params=params_cls.from_table(own, key),
                   orientation=OrientationSpec.from_table(orientation, key), relative_to_start=relative,
                   orientation_given=bool(orientation))


@dataclass(frozen=True)
class SubtaskSpec:
    """The ``[subtask]`` table: a ``kind`` (see :data:`~rled_redundant.redundancy.SUBTASKS`,
    or a user's function ``"file.py:name"``) and its keys."""

    kind: str = "none"
    params: Any = None
    user: SubtaskKind | None = None

    @classmethod
    def from_table(cls, table: dict, key: str = "subtask", where: Path | None = None) -> "SubtaskSpec":
        table = dict(table)
        kind = table.pop("kind", "none")
        if is_user_kind(kind):
            law = load_object(kind, where, f"{key}.kind")
            if not callable(law):
                raise ScenarioError(f"{key}.kind = '{kind}' is not a function (q, q̇, known, p) -> (g, ġ).")
            values = {k: numbers(v, f"{key}.{k}") for k, v in table.items()}
            return cls(kind=kind, params=values, user=SubtaskKind(name=kind, law=law,
                                                                  values=lambda spec, model: user_values(values)))
        if kind not in SUBTASKS:
            raise ScenarioError(f"{key}.kind = {kind!r} is not known; use one of {sorted(SUBTASKS)}, or a function of "
                                "yours as 'file.py:name'.")
        return cls(kind=kind, params=SUBTASKS[kind].params.from_table(table, key))

    def subtask_kind(self) -> SubtaskKind:
        return self.user if self.user is not None else SUBTASKS[self.kind]


@dataclass(frozen=True)
class ControllerSpec:
    """The ``[controller]`` table: a ``kind`` (see :data:`~rled_redundant.controllers.CONTROLLERS`,
    or a user's ``ControllerKind`` as ``"file.py:NAME"``), its gains, and ``baseline_plant``
    ("rled": the baseline meets the motors through the static motor model; "torque": it runs
    on the torque-driven arm it was designed for). Gains of another shipped kind may stay in
    the table (one file for both controllers); they are listed in :attr:`unused`."""

    kind: str = "proposed"
    gains: Parameters = field(default_factory=lambda: CONTROLLERS["proposed"].gains())
    baseline_plant: str = "rled"
    unused: tuple = ()
    user: ControllerKind | None = None

    @classmethod
    def from_table(cls, table: dict, key: str = "controller", where: Path | None = None) -> "ControllerSpec":
        table = dict(table)
        kind = table.pop("kind", "proposed")
        plant = table.pop("baseline_plant", "rled")
        if plant not in ("rled", "torque"):
            raise ScenarioError(f"{key}.baseline_plant = {plant!r}: use 'rled' or 'torque'.")
        user = None
        if is_user_kind(kind):
            user = load_object(kind, where, f"{key}.kind")
            if not isinstance(user, ControllerKind):
                raise ScenarioError(f"{key}.kind = '{kind}' is not a ControllerKind.")
            gains_cls = user.gains
        elif kind in CONTROLLERS:
            gains_cls = CONTROLLERS[kind].gains
        else:
            raise ScenarioError(f"{key}.kind = {kind!r} is not known; use one of {sorted(CONTROLLERS)}, or a "
                                "ControllerKind of yours as 'file.py:NAME'.")
        own_keys = {f for f, _, _ in gains_cls.fields_doc()}
        any_keys = set().union(*({f for f, _, _ in k.gains.fields_doc()} for k in CONTROLLERS.values()))
        unknown = sorted(set(table) - own_keys - any_keys)
        if unknown:
            raise ScenarioError(f"Unknown key(s) {', '.join(f'{key}.{u}' for u in unknown)}; a {kind} controller "
                                f"takes: {', '.join(sorted(own_keys | {'kind', 'baseline_plant'}))}.")
        gains = gains_cls.from_table({k: v for k, v in table.items() if k in own_keys}, key)
        return cls(kind=kind, gains=gains, baseline_plant=plant, unused=tuple(sorted(set(table) - own_keys)),
                   user=user)

    def controller_kind(self) -> ControllerKind:
        if self.user is not None:
            return self.user
        if self.kind == "baseline" and self.baseline_plant == "torque":
            return BASELINE_TORQUE
        return CONTROLLERS[self.kind]


SECTIONS = ("robot", "motors", "plant", "known_model", "reference", "subtask", "controller", "initial", "simulation",
            "sensors", "sweep", "verdict")


class Scenario:
    """One run, all of it: the tables of a scenario file, checked (see the module docstring).

    ``Scenario(data, source)`` with ``data`` the tables (as :func:`tomllib.loads` gives them)
    and ``source`` the file they came from (relative paths in them are relative to its
    folder). The sections are read as their parameters objects: ``scenario.controller.gains.K1``.
    """

    def __init__(self, data: dict | None = None, source: str | Path | None = None) -> None:
        data = copy.deepcopy(dict(data or {}))
        self.source = None if source is None else Path(source)
        top = {"name", "description", *SECTIONS}
        unknown = sorted(set(data) - top)
        if unknown:
            raise ScenarioError(f"Unknown top-level key(s) {unknown} in the scenario; allowed: {sorted(top)}.")
        for key in ("name", "description"):
            if key in data and not isinstance(data[key], str):
                raise ScenarioError(f"{key} = {data[key]!r}: give a string.")
        self.data = data
        where = self.folder
        for key in SECTIONS:
            table = data.get(key, {})
            if not isinstance(table, dict):
                raise ScenarioError(f"[{key}] must be a table, got {type(table).__name__} {table!r}.")
        self.robot: RobotSpec = RobotSpec.from_table(data.get("robot", {}), "robot")
        self.motors: MotorSpec = MotorSpec.from_table(data.get("motors", {}), "motors")
        self.plant: PlantSpec = PlantSpec.from_table(data.get("plant", {}), "plant")
        self.known_model: InertialPerturbation = InertialPerturbation.from_table(data.get("known_model", {}),
                                                                                 "known_model")
        self.reference = ReferenceSpec.from_table(data.get("reference", {}), "reference")
        self.subtask = SubtaskSpec.from_table(data.get("subtask", {}), "subtask", where)
        self.controller = ControllerSpec.from_table(data.get("controller", {}), "controller", where)
        self.initial: InitialSpec = InitialSpec.from_table(data.get("initial", {}), "initial")
        self.simulation: SimulationOptions = SimulationOptions.from_table(data.get("simulation", {}), "simulation")
        self.sensors: SensorSpec = SensorSpec.from_table(data.get("sensors", {}), "sensors")
        self.sweep: SweepSpec = SweepSpec.from_table(data.get("sweep", {}), "sweep")
        self.verdict: VerdictSpec = VerdictSpec.from_table(data.get("verdict", {}), "verdict")

    @property
    def name(self) -> str:
        return self.data.get("name", "scenario")

    @property
    def description(self) -> str:
        return self.data.get("description", "")

    @property
    def folder(self) -> Path | None:
        return None if self.source is None else self.source.parent

    def to_dict(self) -> dict:
        return copy.deepcopy(self.data)

    def replace(self, **changes) -> "Scenario":
        """A copy with keys changed, named as in the file: ``s.replace(**{"controller.K1": 50,
        "simulation.horizon": 5})``; a value may also be a parameters object (``robot=RobotSpec(…)``)."""
        data = copy.deepcopy(self.data)
        for dotted, value in changes.items():
            path = dotted.split(".")
            if path[0] not in (*SECTIONS, "name", "description"):
                raise ScenarioError(f"'{path[0]}' is not a section of a scenario; sections: {', '.join(SECTIONS)}.")
            value = _table(value)
            target = data
            for part in path[:-1]:
                target = target.setdefault(part, {})
                if not isinstance(target, dict):
                    raise ScenarioError(f"'{dotted}': {part} is not a table.")
            if path[0] == "controller" and path[-1] == "kind" and isinstance(value, ControllerKind):
                raise ScenarioError("controller.kind takes a name or 'file.py:NAME'.")
            target[path[-1]] = value
        return Scenario(data, self.source)

    def __eq__(self, other) -> bool:
        return isinstance(other, Scenario) and to_plain(self.data) == to_plain(other.data)

    def __repr__(self) -> str:
        return f"Scenario({self.name!r}{'' if self.source is None else f', from {str(self.source)!r}'})"


def _table(value):
    """A parameters object (or nested ones) as the plain table a scenario file would hold."""
    if isinstance(value, Parameters):
        return {k: v for k, v in to_plain(value).items() if v is not None}
    if isinstance(value, (ReferenceSpec, SubtaskSpec, ControllerSpec)):
        raise ScenarioError("give the table's keys (e.g. {'kind': 'circle', 'radius': 0.1}), not a spec object.")
    return to_plain(value) if isinstance(value, (tuple, list, np.ndarray, enum.Enum)) else value


# ---- files


def shipped_scenarios() -> list[str]:
    return sorted(p.name[:-5] for p in resources.files("rled_redundant.scenarios").iterdir() if p.name.endswith(".toml"))


def scenario_descriptions() -> dict[str, str]:
    """Each shipped scenario's one-line description (its ``description``)."""
    out = {}
    for name in shipped_scenarios():
        text = resources.files("rled_redundant.scenarios").joinpath(f"{name}.toml").read_text()
        out[name] = tomllib.loads(text).get("description", "")
    return out


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A scenario from a TOML file, or a shipped one by name (``"paper"``).

    A file may start with ``extends = "paper"`` (a shipped name, or a path relative to the
    file): its tables then complete that scenario, key by key (nested tables too), so a
    variant states only what it changes. Without ``extends``, every key left out takes its
    default (:mod:`rled_redundant.schema`), which is not necessarily paper.toml's."""
    data, path = _scenario_data(name_or_path, ())
    if not any(data.get(key, {}) != {} for key in SECTIONS):  # (an empty [table] is no more than none)
        raise ScenarioError(f"{name_or_path} has no tables ([robot], [controller], …) or only empty ones: an empty "
                            "scenario would run every default. Give at least one table, or extends = \"paper\".")
    return Scenario(data, path)


def scenario_from_dict(data: dict, source: str | Path | None = None) -> Scenario:
    """A :class:`Scenario` from nested tables, rejecting unknown keys by name."""
    return Scenario(data, source)


def _scenario_data(name_or_path: str | Path, chain: tuple[str, ...]) -> tuple[dict, Path | None]:
    text, path = _scenario_text(name_or_path, chain)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path or name_or_path} is not valid TOML: {exc}.") from None
    base = data.pop("extends", None)
    if base is None:
        return data, path
    if not isinstance(base, str):
        raise ScenarioError(f"{path or name_or_path}: extends = {base!r} must name a shipped scenario or a file.")
    where = str(path or name_or_path)
    if where in chain:
        raise ScenarioError(f"Scenario files extend each other in a cycle: {' -> '.join((*chain, where))}.")
    if base.endswith(".toml") or "/" in base:
        base_path = Path(base)
        if not base_path.is_absolute():
            base_path = (path.parent if path is not None else Path.cwd()) / base_path
        if not base_path.is_file():
            raise ScenarioError(f"{where}: extends = '{base}', but {base_path} does not exist (a path in extends is "
                                "relative to the file that names it).")
        base = base_path
    merged, base_file = _scenario_data(base, (*chain, where))
    if base_file is not None and (path is None or base_file.parent != path.parent):
        merged = _rebased(merged, base_file.parent)  # its paths are relative to its folder, not to this file's
    return _merged(merged, data), path


def _scenario_text(name_or_path: str | Path, chain=()) -> tuple[str, Path | None]:
    """The TOML text of a scenario file (and its path), or of a shipped one by name (None)."""
    path = Path(name_or_path)
    looks_like_file = (path.suffix == ".toml" or len(path.parts) > 1 or isinstance(name_or_path, Path)
                       or "/" in str(name_or_path))
    shipped = None if looks_like_file else resources.files("rled_redundant.scenarios").joinpath(f"{name_or_path}.toml")
    if shipped is not None and shipped.is_file():  # a shipped name, whatever this folder holds (./NAME: the file)
        return shipped.read_text(), None
    if looks_like_file or path.is_file():
        if not path.is_file():
            hint = " (it is a folder)" if path.is_dir() else ""
            raise ScenarioError(f"Scenario file not found: '{path}'{hint}. Shipped scenarios: "
                                f"{', '.join(shipped_scenarios())}.")
        try:
            return path.read_text(encoding="utf-8"), path.resolve()
        except UnicodeDecodeError:
            raise ScenarioError(f"{path} is not a scenario file: not text (UTF-8), as a TOML file is.") from None
        except OSError as exc:
            raise ScenarioError(f"Cannot read the scenario file {path} ({exc.strerror or exc}).") from None
    raise ScenarioError(f"No shipped scenario '{name_or_path}' and no such file. "
                        f"Shipped scenarios: {', '.join(shipped_scenarios())}.")


def _rebased(data: dict, folder: Path) -> dict:
    """A base scenario's tables with their relative paths (``robot.urdf``, a law's
    ``"file.py:name"``) made absolute from its own ``folder``: a file in another folder that
    extends it must not look for them beside itself."""
    from .urdf import shipped_robot_names

    out = copy.deepcopy(data)
    robot = out.get("robot")
    if isinstance(robot, dict) and isinstance(robot.get("urdf"), str) and robot["urdf"] not in shipped_robot_names():
        urdf = Path(robot["urdf"]).expanduser()
        robot["urdf"] = str(urdf if urdf.is_absolute() else folder / urdf)
    for section in ("subtask", "controller"):
        table = out.get(section)
        kind = table.get("kind") if isinstance(table, dict) else None
        if is_user_kind(kind):
            target, _, name = kind.rpartition(":")
            if target.endswith(".py") and not Path(target).expanduser().is_absolute():
                table["kind"] = f"{folder / target}:{name}"
    return out


def _merged(base: dict, over: dict) -> dict:
    """``over`` on top of ``base``: tables merged key by key, other values replaced."""
    out = dict(base)
    for key, value in over.items():
        out[key] = _merged(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


# ---- building a closed loop


@dataclass
class Setup:
    """What :func:`build` makes of a scenario: the closed loop, its composition and its models."""

    scenario: Scenario
    system: System
    true_model: RobotModel
    known_model: RobotModel
    config: dict

    @property
    def composition(self):
        if not hasattr(self, "_composition"):
            self._composition = compose(self.system)
        return self._composition


class _TaskValues(NamedTuple):
    rotation: np.ndarray  # R_0 of a pose reference (identity for a position task)


def _robot_model(spec: RobotSpec, where: Path | None) -> RobotModel:
    from .urdf import shipped_robot_names

    urdf = spec.urdf
    if urdf not in shipped_robot_names():  # a file (whatever its suffix): relative to the scenario's folder
        path = Path(urdf).expanduser()
        urdf = str(path if where is None or path.is_absolute() else where / path)
    return RobotModel.from_urdf(urdf, spec.tip_frame, spec.task, gravity=spec.gravity,
                                locked_joints=spec.locked_joints, allow_no_redundancy=spec.allow_no_redundancy)


def build(scenario: Scenario) -> Setup:
    """The closed loop of ``scenario`` (its plant, controller, reference, task, subtask and
    initial state) for the engine."""
    true_model = _robot_model(scenario.robot, scenario.folder)
    known_model = true_model.perturbed(scenario.known_model)
    n, m = true_model.n, true_model.m
    ckind = scenario.controller.controller_kind()
    torque_driven = ckind.output == "torque"
    motors = None if torque_driven else motor_values(scenario.motors, true_model)
    known_motors = None if torque_driven else known_motor_values(scenario.motors, true_model)
    plant = Component(law=torque_plant if torque_driven else rled_plant,
                      measure=torque_measure if torque_driven else rled_measure,
                      state=TorqueState if torque_driven else RLEDState,
                      signals=TorqueSignals if torque_driven else RLEDSignals,
                      values=plant_values(scenario.plant, true_model, motors), name="torque" if torque_driven else "rled")

    q_guess = _initial_guess(scenario, true_model)
    start = true_model.tip_placement(q_guess)
    pose = true_model.task is TaskKind.POSE
    reference, orientation = _reference(scenario, true_model, start, pose)
    task = Component(law=pose_task if pose else position_task, signals=TaskTerms,
                     values=_TaskValues(rotation=orientation.rotation if pose else np.eye(3)),
                     name=true_model.task.value)
    skind = scenario.subtask.subtask_kind()
    try:
        subtask_values = skind.law_values(scenario.subtask.params, known_model)
    except ParameterError as exc:
        raise ScenarioError(str(exc)) from None
    subtask = Component(law=skind.law, values=subtask_values, signals=Subtask, name=skind.name)

    dims = {"n": n, "m": m}
    supply = None if motors is None or not np.all(np.isfinite(motors.voltage_limit)) else motors.voltage_limit
    context = Context(known=known_model, known_motors=known_motors, dims=dims, supply=supply)
    gains = scenario.controller.gains
    dims.update(ckind.dims(gains, context))
    context = Context(known=known_model, known_motors=known_motors, dims=dims, supply=supply)
    values = ckind.values(gains, context)
    derived = None if ckind.lyapunov is None else _lyapunov(ckind, gains)
    controller = Component(law=ckind.law, values=values, state=ckind.state, signals=ckind.signals,
                           initial=ckind.initial(gains, values, dims), derived=derived, name=ckind.name)
    sim = scenario.simulation
    sensor = None if scenario.sensors.is_exact else Component(
        law=digital, values=sensor_values(scenario.sensors, n, sim.dt * (sim.control_period or 1)), name="digital")
    system = System(plant=plant, controller=controller, reference=reference, task=task, subtask=subtask,
                    known=known_model, dims=dims, sensor=sensor)
    system = _with_start(scenario, system, true_model, q_guess, orientation if pose else None, ckind)
    x0 = system.plant.initial
    config = {"scenario": scenario.to_dict(), "source": None if scenario.source is None else str(scenario.source),
              "robot": _robot_config(scenario, true_model), "controller": {"kind": ckind.name, "doc": ckind.doc},
              "motors": None if motors is None else {k: [None if not np.isfinite(x) else float(x) for x in v]
                                                     for k, v in motors._asdict().items()},
              "x0": {k: np.asarray(v).tolist() for k, v in x0._asdict().items()},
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


def _lyapunov(ckind: ControllerKind, gains):
    """The controller's Lyapunov function over the logged samples, with the plant's own M(q) and
    L (whatever plant the run had: a sweep's draw is not the nominal one)."""
    def derived(signals, plant):
        robot, q = plant.robot, signals["q"]
        M = np.stack([robot.mass_matrix(qk) for qk in q]) if len(q) else np.zeros((0, robot.n, robot.n))
        L = plant.motors.inductance if plant.motors.inductance.size else np.zeros(robot.n)
        if "e1" not in signals:
            signals = {**signals, "e1": np.zeros((len(q), robot.n))}
        return {"lyapunov": ckind.lyapunov(signals, M, L, gains)}
    return derived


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
        return Component(law=kind.law, values=position, name=spec.kind), None
    orientation = orientation_values(spec.orientation, start.rotation)
    from .reference import PoseValues

    return Component(law=kind.pose_law, values=PoseValues(position=position, orientation=orientation),
                     name=f"pose {spec.kind}"), orientation


def _initial_guess(scenario: Scenario, model: RobotModel) -> np.ndarray:
    if scenario.initial.q_guess is None:
        return model.neutral()
    return sized(scenario.initial.q_guess, ("n",), {"n": model.n}, "initial.q_guess")


def _with_start(scenario: Scenario, system: System, model: RobotModel, q_guess, orientation, ckind) -> System:
    """The system with its plant and controller starting as ``initial.kind`` says (by inverse
    kinematics to z_d(0); on the path, moving with the reference joint velocity and the
    drives carrying I_d(0), which one evaluation of the closed loop gives), and the
    controller's state settled on its first evaluation (its ``settle``)."""
    init = scenario.initial
    ref0 = system.reference.law(0.0, system.reference.values)
    pose = orientation is not None
    rotation = exp_turning(0.0, orientation) if pose else None
    position = ref0.z_d[:3] if pose else ref0.z_d
    q0 = model.inverse_kinematics(position, q_guess, rotation=rotation)
    n = model.n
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
    state = system.plant.state
    zeros = np.zeros(n)
    fields = {"q": q0, "v": zeros, "I": zeros} if "I" in state._fields else {"q": q0, "v": zeros}
    system = _replace_component(system, "plant", initial=state(**fields))
    if init.kind is StartKind.ON_PATH:
        v0 = zeros
        for _ in range(3):  # r(0) = 0: q̇ is the reference joint velocity v_r (which depends on q̇ through ġ)
            signals = _first_signals(system)
            if "r" not in signals:
                break
            v0 = v0 + signals["r"]
            system = _replace_component(system, "plant", initial=state(**{**fields, "v": v0}))
        signals = _first_signals(system)
        if "I" in state._fields and "I_d" in signals:
            system = _replace_component(system, "plant", initial=state(**{**fields, "v": v0, "I": signals["I_d"]}))
    if ckind.settle is not None:  # whatever the start, e.g. a command filter at the desired current
        signals = _first_signals(system)
        system = _replace_component(system, "controller", initial=ckind.settle(system.controller.initial, signals,
                                                                                 system.controller.values))
    return system


def _replace_component(system: System, role: str, **changes) -> System:
    from dataclasses import replace

    return replace(system, **{role: replace(getattr(system, role), **changes)})


def _first_signals(system: System) -> dict:
    """The signals of one evaluation of the closed loop at t = 0 (the interpreted path)."""
    comp = compose(system)
    module = interpreted(comp)
    s = comp.initial_state()
    rate, row = np.zeros(comp.size), np.zeros(comp.row_size)
    params = comp.params(system.known, system.plant.values.robot, SimulationOptions())
    module.closed_loop(0.0, s, rate, row, True, params)
    out = {}
    for lay in comp.signal_layouts.values():
        out.update({k: v[0] for k, v in lay.columns(row[None, :]).items()})
    return out


def run(scenario: Scenario, *, progress: Callable[[float], None] | None = None, engine: str = "auto",
        check_step: bool = False) -> Results:
    """Build and simulate ``scenario`` (see :func:`~rled_redundant.engine.simulate`), and judge
    the run (:func:`~rled_redundant.verdict.judge`: its ``verdict``), with ``check_step`` also by
    rerunning its first second at dt and dt/2 (:func:`~rled_redundant.verdict.step_check`)."""
    setup = build(scenario)
    results = simulate(setup.system, scenario.simulation, config=setup.config, progress=progress, engine=engine)
    results.verdict = judge_run(setup, results, engine=engine, check_step=check_step).to_dict()
    return results


def judge_run(setup: Setup, results: Results, *, engine: str = "auto", check_step: bool = False):
    """The verdict on a run of ``setup``: :func:`~rled_redundant.verdict.judge` with the true
    arm's limits, the scenario's thresholds, whether its gains and step fit
    (:func:`~rled_redundant.verdict.fit`), and with ``check_step`` the rerun of its first second."""
    spec = setup.scenario.verdict
    step = None
    if check_step and results.completed:
        window = min(1.0, setup.scenario.simulation.horizon)

        base = setup.scenario.simulation

        def run_window(dt):
            # a sampled controller keeps its sample rate: as many more steps per sample as dt is shorter
            period = None if base.control_period is None else max(1, round(base.control_period * base.dt / dt))
            options = base.replace(horizon=window, dt=dt, log_every=1, control_period=period)
            rerun = simulate(setup.system, options, engine=engine, config=setup.config)
            if rerun.status.startswith(INTERRUPTED):  # Ctrl-C, which the engine made a status: no verdict of it
                raise KeyboardInterrupt
            return rerun

        step = step_check(run_window, results, window)
    verdict = judge(results, setup.true_model, spec, step)
    reasons = fit(setup, spec) + list(verdict.reasons)
    from .verdict import INVALID, VALID, WARNINGS, Verdict

    level = verdict.level
    if level in (VALID, WARNINGS) and reasons:
        level = INVALID if any(r.severity == "invalid" for r in reasons) else WARNINGS
    return Verdict(level=level, reasons=tuple(reasons))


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
    if variant not in ("reproduction", "literal"):
        raise ScenarioError(f"Unknown variant '{variant}'; use 'reproduction' or 'literal'.")
    base = load_scenario("paper")
    s = base.replace(**{"subtask.kind": PAPER_CASES[case], "controller.kind": controller, "initial.kind": start,
                        "name": f"paper-{case}-{controller}"})
    if controller == "baseline":
        s = s.replace(**{"controller.feedforward": "none"})
    if variant == "literal":
        s = s.replace(**{"controller.modifications": {}, "controller.feedforward": "none",
                         "name": f"paper-{case}-{controller}-literal"})
    return s
