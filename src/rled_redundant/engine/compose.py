"""A closed loop as the engine runs it: its components, the layout of its state and signals,
and the module that binds :mod:`~rled_redundant.engine.loop` to their laws.

:class:`System` names the components (plant, controller, reference, task, subtask), each a
:class:`Component`: a law, the values it reads, and the ``NamedTuple`` types of its state and
signals. :func:`compose` derives from their schemas everything the loop needs — where each
part sits in the joint state and in a row of signals, the divergence bounds, and the glue
that unpacks, packs and logs the parts by name — as the text of one module: the loop's source
followed by that glue (:attr:`Composition.source`). :func:`interpreted` runs that text as
Python; :mod:`rled_redundant.accel` compiles the same text.
"""

from __future__ import annotations

import ast
import functools
import getpass
import hashlib
import importlib.util
import inspect
import os
import sysconfig
import tempfile
import types
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, NamedTuple

import numpy as np

from ..cache import cache_dir, write_whole
from ..exceptions import ParameterError
from ..schema import Layout, parts
from .borrow import borrow
from ..userlaws import TOOLKIT_DIR
from .checks import check_system, name_clash

__all__ = ["Component", "System", "Composition", "EngineParams", "Options", "Work", "Logs", "compose",
           "interpreted", "free_names", "LOOP_SOURCE"]

LOOP_SOURCE = Path(__file__).with_name("loop.py")


@functools.lru_cache(maxsize=None)
def free_names() -> frozenset[str]:
    """The names loop.py declares free (``name = … = None`` at its top level): what a composition binds."""
    names = set()
    for node in ast.parse(LOOP_SOURCE.read_text()).body:
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant) and node.value.value is None:
            names |= {target.id for target in node.targets if isinstance(target, ast.Name)}
    return frozenset(names)


@dataclass(frozen=True)
class Component:
    """One component of a closed loop.

    Attributes:
        law: its law (see :mod:`~rled_redundant.engine.loop` for each role's signature).
        values: the parameters its law reads (a ``NamedTuple`` of floats and arrays).
        state: the ``NamedTuple`` class of its state parts (integrated), or None.
        signals: the ``NamedTuple`` class of what it logs: the plant's and the controller's
            second result, or the task's and the subtask's output.
        initial: its state at t = 0 (an instance of ``state``).
        measure: the plant's ``y = measure(x)``.
        derived: the controller's signals computed after the run from the logged ones and the
            plant's values (``(t, signals, plant values) -> {name: array}``, t the samples'
            times, e.g. the Lyapunov function, which needs the plant's M(q) and L), or None.
        name: what it is, for messages and the results' configuration.
        frequencies: the frequencies its law contains (:class:`~rled_redundant.schema.Frequency`:
            a reference's coordinates, a disturbance's), which the verdict holds against dt and a
            sampled controller's rate before the run; a law of your own declares its own here.
    """

    law: Callable
    values: Any = None
    state: type | None = None
    signals: type | None = None
    initial: Any = None
    measure: Callable | None = None
    derived: Callable | None = None
    name: str = ""
    frequencies: tuple = ()


@dataclass(frozen=True)
class System:
    """A closed loop: a plant and a controller, the reference, the task and the subtask, the
    controller's known model (the engine gives its terms to the laws) and the dimensions of
    the parts (``n``, ``m`` and the controller's own)."""

    plant: Component
    controller: Component
    reference: Component
    task: Component
    subtask: Component
    known: Any
    dims: dict = field(default_factory=dict)
    sensor: Component | None = None  # what the controller measures (None: the exact state)


class EngineParams(NamedTuple):
    """What the loop's laws read, as one argument."""

    known: Any
    reference: Any
    task: Any
    subtask: Any
    controller: Any
    plant: Any
    sensor: Any
    plant_offsets: np.ndarray
    controller_offsets: np.ndarray
    signal_offsets: np.ndarray
    bounds: np.ndarray


class Options(NamedTuple):
    nx: int        # entries of the plant state (the first of the joint state)
    dt: float      # [s]
    steps: int     # the run's last step
    log_every: int
    period: int    # the controller's sample period in steps, 0: continuous
    delay: int     # 1: a sampled command reaches the plant one sample late (the computation's delay)


class Work(NamedTuple):
    k1: np.ndarray
    k2: np.ndarray
    k3: np.ndarray
    k4: np.ndarray
    stage: np.ndarray
    row: np.ndarray
    scratch: np.ndarray
    held_u: np.ndarray
    held_rate: np.ndarray
    pending: np.ndarray   # with a delay: the command computed at the last sample, not yet applied
    acc: np.ndarray       # the RK4 update and the error estimate (the joint state's size)
    row_abs: np.ndarray   # |row| for the peaks (a row's size)


class Logs(NamedTuple):
    t: np.ndarray        # (K,) [s]
    state: np.ndarray    # (K, nx) the plant state
    signals: np.ndarray  # (K, row size)
    peak: np.ndarray     # max |·| of every signal entry, then of every joint-state entry, over every step
    total: np.ndarray    # the sum of every signal entry over every step
    low: np.ndarray      # the least value of every joint-state entry over every step
    high: np.ndarray     # the greatest
    error: np.ndarray    # max over steps of |local error estimate| of every joint-state entry
    status: np.ndarray   # int64, see loop.py
    value: np.ndarray    # (1,) the value that stopped the run


@dataclass
class Composition:
    """What :func:`compose` makes of a :class:`System`."""

    system: System
    plant_layout: Layout
    controller_layout: Layout
    signal_layouts: dict[str, Layout]   # role -> layout of its logged parts in a row
    row_size: int
    bounds: list[tuple[str, str, str, int, int]]  # (kind, role, part, start, stop) for each bound row
    bound_names: list[str]               # the SimulationOptions field of each bound row
    source: str                          # the module's text: loop.py, then the glue
    bindings: dict[str, Any]             # free name of the text -> object

    @property
    def nx(self) -> int:
        return self.plant_layout.size

    @property
    def size(self) -> int:
        return self.controller_layout.stop

    def initial_state(self) -> np.ndarray:
        s = np.zeros(self.size)
        self.plant_layout.pack(self.system.plant.initial, s)
        self.controller_layout.pack(self.system.controller.initial, s)
        return s

    def params(self, known, plant_robot, options) -> EngineParams:
        """The loop's parameters, with the robots as the path needs them (models, or handles)."""
        sys_ = self.system
        bounds = np.array([(0.0 if kind == "state" else 1.0, start, stop, float(getattr(options, name)))
                           for (kind, _, _, start, stop), name in zip(self.bounds, self.bound_names)],
                          dtype=float).reshape(-1, 4)
        return EngineParams(
            known=known, reference=sys_.reference.values, task=sys_.task.values, subtask=sys_.subtask.values,
            controller=sys_.controller.values, plant=sys_.plant.values._replace(robot=plant_robot),
            sensor=0.0 if sys_.sensor is None else sys_.sensor.values,
            plant_offsets=self.plant_layout.offsets, controller_offsets=self.controller_layout.offsets,
            signal_offsets=np.concatenate([lay.offsets for lay in self.signal_layouts.values()]).astype(np.int64),
            bounds=bounds)

    def signal_names(self) -> dict[str, tuple[str, str]]:
        """Every logged signal's name -> (role, part)."""
        return {name: (role, name) for role, lay in self.signal_layouts.items() for name in lay.shapes}

    def key(self) -> str:
        """A digest of what the compiled form of this composition depends on in the sources:
        the module's text and the source files of every function it reaches."""
        digest = hashlib.sha256(self.source.encode())
        for name, obj in sorted(self.bindings.items()):
            digest.update(f"{name}={obj.__module__}.{obj.__qualname__}\n".encode())
        for path in sorted(self.source_files()):
            digest.update(path.encode() + Path(path).read_bytes())
        return digest.hexdigest()[:16]

    def source_files(self) -> set[str]:
        return {inspect.getsourcefile(fn) for fn in reachable_functions(self.bindings.values())} - {None}


def _logged(cls: type) -> list[str]:
    return [name for name, part in parts(cls).items() if part.log]


def compose(system: System) -> Composition:
    """The layouts, bounds and module text of ``system`` (see the module docstring)."""
    dims = system.dims
    plant_layout = Layout(system.plant.state, dims)
    controller_layout = Layout(system.controller.state, dims, start=plant_layout.stop)
    groups = {"task": system.task.signals, "subtask": system.subtask.signals,
              "controller": system.controller.signals, "plant": system.plant.signals}
    signal_layouts, start, seen = {}, 0, {name: "plant state" for name in plant_layout.shapes}
    for role, cls in groups.items():
        lay = Layout(cls, dims, start=start, select=_logged(cls))
        for name in lay.shapes:
            if name in seen:
                raise ParameterError(name_clash(system, name, role, seen[name]))
            seen[name] = role
        signal_layouts[role], start = lay, lay.stop
    bounds, bound_names = [], []
    for role, lay, kind in (("plant", plant_layout, "state"), ("controller", controller_layout, "state"),
                            *((r, lay, "signal") for r, lay in signal_layouts.items())):
        for name, part in lay.parts.items():
            if part.bound is not None and name in lay.slices:
                s = lay.slices[name]
                bounds.append((kind, role, name, s.start, s.stop))
                bound_names.append(part.bound)
    bindings = {
        "plant_measure": system.plant.measure, "plant_law": system.plant.law,
        "reference_law": system.reference.law, "task_law": system.task.law, "subtask_law": system.subtask.law,
        "controller_law": system.controller.law, "PlantState": system.plant.state,
        "ControllerState": system.controller.state,
    }
    from ..sensors import exact

    bindings["sensor_law"] = exact if system.sensor is None else system.sensor.law
    from ..model import known_terms
    from ..redundancy import Subtask

    bindings["known_terms"] = known_terms
    bindings["Subtask"] = Subtask
    bindings["borrow"] = borrow
    glue = "\n\n".join([
        _unpack("unpack_plant", "PlantState", plant_layout), _unpack("unpack_controller", "ControllerState",
                                                                     controller_layout),
        _pack("pack_plant", plant_layout), _pack("pack_controller", controller_layout),
        _write("write_signals", ("task", "sub", "signals", "plant_signals"), signal_layouts, list(signal_layouts)),
        _write("write_plant_signals", ("plant_signals",), signal_layouts, ["plant"]),
    ])
    source = LOOP_SOURCE.read_text() + "\n\n# ---- the glue of this configuration, from its components' schemas\n\n" + glue + "\n"
    glued = {node.name for node in ast.parse(glue).body if isinstance(node, ast.FunctionDef)}
    unbound = free_names() - glued - {k for k in bindings if k not in ("PlantState", "ControllerState")}
    if unbound:  # the loop names a law that compose does not bind: a bug of the engine, said at once
        raise AssertionError(f"engine/loop.py leaves {sorted(unbound)} free and compose binds nothing to them")
    check_system(system)  # every law's results against its declarations, before any step
    return Composition(system=system, plant_layout=plant_layout, controller_layout=controller_layout,
                       signal_layouts=signal_layouts, row_size=start, bounds=bounds, bound_names=bound_names,
                       source=source, bindings=bindings)


def _view(flat: str, layout: Layout, i: int, name: str) -> str:
    shape, start = layout.shapes[name], f"at[{4 * i}]"
    if shape == ():
        return f"{flat}[{start}]"
    if len(shape) == 1:
        return f"{flat}[{start}:at[{4 * i + 1}]]"
    return f"{flat}[{start}:at[{4 * i + 1}]].reshape((at[{4 * i + 2}], at[{4 * i + 3}]))"


def _unpack(fn: str, cls: str, layout: Layout) -> str:
    fields = ", ".join(f"{name}={_view('s', layout, i, name)}" for i, name in enumerate(layout.shapes))
    return f"def {fn}(s, at):\n    return {cls}({fields})"


def _pack(fn: str, layout: Layout) -> str:
    lines = []
    for i, (name, shape) in enumerate(layout.shapes.items()):
        if shape == ():
            lines.append(f"    out[at[{4 * i}]] = x.{name}")
        else:
            lines.append(f"    put(out, at[{4 * i}], at[{4 * i + 1}], x.{name}{'.ravel()' if len(shape) == 2 else ''})")
    return f"def {fn}(out, at, x):\n" + ("\n".join(lines) or "    pass")


def _write(fn: str, args: tuple[str, ...], layouts: dict[str, Layout], roles: list[str]) -> str:
    lines, base, names = [], 0, dict(zip(roles, args))
    for role, lay in layouts.items():
        for name, shape in lay.shapes.items():
            if role in names:
                arg, k = names[role], base
                value = f"{arg}.{name}" + (".ravel()" if len(shape) == 2 else "")
                lines.append(f"    row[at[{k}]] = {value}" if shape == () else f"    put(row, at[{k}], at[{k + 1}], {value})")
            base += 4
    return f"def {fn}(row, at, {', '.join(args)}):\n" + ("\n".join(lines) or "    pass")


def interpreted(composition: Composition) -> types.ModuleType:
    """The composition's module, run as Python: its text written to a file of the cache folder
    (``engine/rled_engine_<key>_py.py``, so that tracebacks, coverage and breakpoints see it) and
    imported with the components' own objects bound to its free names."""
    name = f"rled_engine_{composition.key()}_py"
    path = _engine_file(name, composition.source)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.__dict__.update(composition.bindings)  # over loop.py's declarations of its free names
    return module


def _engine_file(name: str, text: str) -> Path:
    """``text`` as the file ``name``.py in the cache folder (a temporary folder when the cache
    cannot be written), written only when it differs."""
    for folder in (cache_dir() / "engine", Path(tempfile.gettempdir()) / f"rled_redundant-engine-{getpass.getuser()}"):
        path = folder / f"{name}.py"
        if not _writable(folder):
            continue
        try:
            if not (path.is_file() and path.read_text() == text):
                folder.mkdir(parents=True, exist_ok=True)
                write_whole(path, text)
            return path
        except OSError:
            continue
    raise ParameterError(f"cannot write the engine's module {name}.py into {cache_dir()} nor the temporary folder; "
                         "set RLED_REDUNDANT_CACHE to a folder you can write.")


def _writable(folder: Path) -> bool:
    """Whether ``folder`` can be written, or made where it does not exist yet."""
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    return os.access(folder, os.W_OK)


_LIBRARIES = {"numpy", "numba", "scipy", "math", "cmath", "builtins", "pinocchio"}
_STDLIB_DIR = Path(sysconfig.get_paths()["stdlib"]).resolve()


def reachable_functions(roots) -> list:
    """The Python functions ``roots`` call, directly or through the functions they call (the
    globals their code names, and the attributes of modules it names), outside the standard
    library and the installed packages' NumPy: what a compiler of the laws must compile."""
    found, todo = {}, [r for r in roots if isinstance(r, types.FunctionType)]
    while todo:
        fn = todo.pop()
        if id(fn) in found:
            continue
        found[id(fn)] = fn
        for name in _names(fn.__code__):
            target = fn.__globals__.get(name)
            candidates = [target]
            if isinstance(target, types.ModuleType):
                candidates = [target.__dict__.get(attr) for attr in _names(fn.__code__)]
            for c in candidates:
                if isinstance(c, types.FunctionType) and _is_user_code(c):
                    todo.append(c)
    return list(found.values())


def law_sources(functions) -> set[str]:
    """The files that the compiled code of ``functions`` depends on: where each is defined, where
    every module, class and function its code names is (a constant named from another module is
    that module's), and, within this package, every module those import (statically, with their
    packages' ``__init__``) — so that configurations of different shipped laws share one set,
    while the commands around the laws (which no law module imports) stay out of it."""
    files = set()
    for fn in functions:
        files.add(inspect.getsourcefile(fn))
        for name in _names(fn.__code__):
            target = fn.__globals__.get(name)
            module = target if isinstance(target, types.ModuleType) else (
                inspect.getmodule(target) if isinstance(target, (type, types.FunctionType)) else None)
            if module is not None:
                files.add(module.__dict__.get("__file__"))
    files = {str(Path(f).resolve()) for f in files if f and _is_project_file(f)}
    todo = list(files)
    while todo:
        for found in _package_imports(Path(todo.pop())):
            if found not in files:
                files.add(found)
                todo.append(found)
    return files




def _package_imports(path: Path) -> set[str]:
    """The files of this package that the module at ``path`` imports at its top level (what its
    functions' globals can come from; an import inside a function is no law's), and its packages'
    ``__init__``."""
    if not path.is_relative_to(TOOLKIT_DIR):
        return set()
    parts = path.relative_to(TOOLKIT_DIR.parent).with_suffix("").parts
    package = ".".join(parts[:-1])  # (of an __init__: its own package)
    found = {str(TOOLKIT_DIR.parent.joinpath(*parts[:i], "__init__.py")) for i in range(1, len(parts))}
    for node in _top_level(ast.parse(path.read_text()).body):
        if isinstance(node, ast.ImportFrom):
            base = importlib.util.resolve_name("." * node.level + (node.module or ""), package) if node.level else (
                node.module or "")
            names = [base] + [f"{base}.{alias.name}" for alias in node.names]
        elif isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        else:
            continue
        for name in names:
            if name.split(".")[0] == TOOLKIT_DIR.name:
                where = TOOLKIT_DIR.parent.joinpath(*name.split("."))
                for candidate in (where.with_suffix(".py"), where / "__init__.py"):
                    if candidate.is_file():
                        found.add(str(candidate))
    return found - {str(path)}


def _is_project_file(path: str) -> bool:
    """This package's, or a user's: not the standard library's nor an installed package's (numba
    keys those by their own versions)."""
    resolved = Path(path).resolve()
    if resolved.is_relative_to(Path(__file__).resolve().parents[1]):
        return True
    installed = any(part in ("site-packages", "dist-packages") for part in resolved.parts)
    return resolved.suffix == ".py" and not installed and not resolved.is_relative_to(_STDLIB_DIR)


def _top_level(statements):
    """The statements of a module's top level, into its ``if`` and ``try`` blocks."""
    for node in statements:
        yield node
        if isinstance(node, ast.If):
            yield from _top_level([*node.body, *node.orelse])
        elif isinstance(node, ast.Try):
            yield from _top_level([*node.body, *node.orelse, *node.finalbody, *(s for h in node.handlers for s in h.body)])


def _names(code) -> set[str]:
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _names(const)
    return names


def _is_user_code(fn) -> bool:
    """Whether ``fn`` is a law to compile: not NumPy's, numba's or the standard library's."""
    if fn.__module__.partition(".")[0] in _LIBRARIES:
        return False
    path = inspect.getsourcefile(fn)
    return path is None or not Path(path).resolve().is_relative_to(_STDLIB_DIR)
