"""Running a closed loop: options, the choice of path, chunks, stops, and the results.

:func:`simulate` composes a :class:`~rled_redundant.engine.compose.System`, runs its loop in
chunks (so that progress is reported, Ctrl-C is honoured and a stop keeps every sample), on
the compiled path when its compiled form is ready (:mod:`rled_redundant.accel`) and on the
interpreted one otherwise, and returns :class:`~rled_redundant.results.Results`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..exceptions import ParameterError, RledError, SimulationDiverged
from ..results import COMPLETED, INTERRUPTED, Results
from ..schema import POSITIVE, Parameters, param, to_plain
from . import loop
from .compose import Composition, Logs, Options, System, Work, compose, interpreted

__all__ = ["SimulationOptions", "simulate", "ENGINES"]

ENGINES = ("auto", "interpreted", "compiled")
_MAX_STEPS = 2 ** 31  # a run beyond this is a typo, not a simulation


@dataclass(frozen=True, kw_only=True)
class SimulationOptions(Parameters):
    """How to integrate, and when a run has diverged."""

    horizon: float = param(20.0, unit="s", doc="the final time", check=POSITIVE)
    dt: float = param(1e-3, unit="s", doc="the RK4 step", check=POSITIVE)
    log_every: int = param(1, shape=None, doc="keep every k-th sample (memory: horizon / (dt k) samples)",
                           check=POSITIVE)
    control_period: int | None = param(None, shape=None, optional=True, check=POSITIVE,
                                       doc="the controller's sample period in steps (none: evaluated in every RK4 stage)")
    max_joint_velocity: float = param(50.0, unit="rad/s", doc="a run with |q̇_i| above this has diverged",
                                      check=POSITIVE)
    max_current: float = param(1e3, unit="A", doc="a run with |I_i| above this has diverged", check=POSITIVE)
    max_task_error: float = param(5.0, unit="m", doc="a run with ‖e‖ above this has diverged", check=POSITIVE)
    raise_on_divergence: bool = param(False, shape=None,
                                      doc="raise SimulationDiverged (the results attached) instead of returning them")

    def __post_init__(self) -> None:
        super().__post_init__()
        key = self.key()
        if self.control_period is not None and (isinstance(self.control_period, bool)
                                                or not isinstance(self.control_period, (int, np.integer))):
            raise ParameterError(f"{key}.control_period = {self.control_period!r}: give a whole number of steps.")
        if self.control_period is not None and self.control_period < 1:
            raise ParameterError(f"{key}.control_period = {self.control_period}: give 1 or more steps (or leave it "
                                 "out: the controller in every RK4 stage).")
        if self.dt > self.horizon:
            raise ParameterError(f"{key}.dt = {self.dt} s is longer than the horizon {self.horizon} s.")
        if self.horizon / self.dt > _MAX_STEPS:
            raise ParameterError(f"{key}: horizon / dt = {self.horizon / self.dt:.3g} steps; give a shorter horizon "
                                 f"or a longer step (at most {_MAX_STEPS} steps).")

    @property
    def steps(self) -> int:
        return int(round(self.horizon / self.dt))


def simulate(system: System | Composition, options: SimulationOptions = SimulationOptions(), *,
             config: dict | None = None, progress: Callable[[float], None] | None = None,
             engine: str = "auto") -> Results:
    """Run ``system`` and return its :class:`Results`.

    ``engine``: "interpreted" runs the loop as Python; "compiled" needs its compiled form
    (:func:`rled_redundant.accel.status`; else an error that says how to make it); "auto" takes
    the compiled form when it is ready and the interpreted path otherwise (the results' config
    says which ran). A run that diverges or whose laws stop it (a singular Jacobian, …) ends
    with a status saying why and keeps every sample before; Ctrl-C ends it with the status
    ``interrupted``, the samples kept."""
    if engine not in ENGINES:
        raise ParameterError(f"engine = {engine!r}: choose one of {ENGINES}.")
    comp = system if isinstance(system, Composition) else compose(system)
    runner, known, robot, path = _runner(comp, engine)
    started = time.perf_counter()
    s = comp.initial_state()
    steps = options.steps
    capacity = steps // options.log_every + 1
    ns, row = comp.size, comp.row_size
    logs = Logs(t=np.zeros(capacity), state=np.zeros((capacity, comp.nx)), signals=np.zeros((capacity, row)),
                peak=np.zeros(row + ns), total=np.zeros(row), error=np.zeros(ns), status=np.zeros(6, dtype=np.int64),
                value=np.zeros(1))
    nu = comp.system.plant.values.robot.n
    sampled = options.control_period is not None  # (only then are the command and ż_c held)
    work = Work(*(np.zeros(ns) for _ in range(5)), np.zeros(row), np.zeros(row), np.zeros(nu if sampled else 0),
                np.zeros(ns - comp.nx if sampled else 0))
    opts = Options(nx=comp.nx, dt=float(options.dt), steps=steps, log_every=int(options.log_every),
                   period=int(options.control_period or 0))
    params = comp.params(known, robot, options)
    chunk = 2000 if path == "compiled" else 250
    status = COMPLETED
    first = 0
    try:
        while first <= steps:
            runner.run(first, min(first + chunk, steps + 1), s, work, logs, params, opts)
            stop = int(logs.status[loop.STOP])
            if stop != loop.RUNNING:
                status = COMPLETED if stop == loop.HORIZON else _divergence(comp, logs, options)
                break
            first = int(logs.status[loop.STEP])
            if progress is not None:
                progress(min(first / max(steps, 1), 1.0))
    except KeyboardInterrupt:
        status = f"{INTERRUPTED} at t = {logs.status[loop.STEP] * options.dt:.3f} s (Ctrl-C)"
    except (RledError, ArithmeticError, np.linalg.LinAlgError) as exc:
        status = _stopped(comp, logs, options, exc)
    if progress is not None and status == COMPLETED:
        progress(1.0)
    results = _results(comp, logs, s, status, options, config, path, time.perf_counter() - started)
    if status != COMPLETED and options.raise_on_divergence:
        err = SimulationDiverged(f"The run {status}; the results up to then are in .results.")
        err.results = results
        raise err
    return results


def _runner(comp: Composition, engine: str):
    """``(module, known, plant robot, path)``: the loop to run and the robots as it takes them."""
    known, robot = comp.system.known, comp.system.plant.values.robot
    if engine != "interpreted":
        from .. import accel

        loaded = accel.load(comp, required=engine == "compiled")
        if loaded is not None:
            module, handles = loaded
            return module, handles(known), handles(robot), "compiled"
    return interpreted(comp), known, robot, "interpreted"


def _divergence(comp: Composition, logs: Logs, options: SimulationOptions) -> str:
    t = logs.status[loop.STEP] * options.dt
    which, value = int(logs.status[loop.WHICH]), float(logs.value[0])
    if logs.status[loop.STOP] == loop.NOT_FINITE:
        role, name, index = _entry(comp, which)
        return f"diverged at t = {t:.3f} s: the {role} state ({name}[{index}]) is no longer finite"
    kind, role, name, _, _ = comp.bounds[which]
    bound = comp.bound_names[which]
    layout = comp.plant_layout if role == "plant" and kind == "state" else (
        comp.controller_layout if kind == "state" else comp.signal_layouts[role])
    part = layout.parts[name]
    unit = f" {part.unit}" if part.unit not in ("", "-") else ""
    what = part.doc.split(",")[0] if part.doc else name
    size = "‖·‖" if kind == "signal" else "|·|"
    return (f"diverged at t = {t:.3f} s: {size} of {name} ({what}) reached {value:.4g}{unit} "
            f"(limit {getattr(options, bound):g}{unit}: simulation.{bound})")


def _entry(comp: Composition, i: int) -> tuple[str, str, int]:
    for role, lay in (("plant", comp.plant_layout), ("controller", comp.controller_layout)):
        for name, s in lay.slices.items():
            if s.start <= i < s.stop:
                return role, name, i - s.start
    return "joint", "s", i


def _stopped(comp: Composition, logs: Logs, options: SimulationOptions, exc: BaseException) -> str:
    t = logs.status[loop.STEP] * options.dt
    message = str(exc) or type(exc).__name__
    return f"stopped at t = {t:.3f} s: {message}"


def _results(comp: Composition, logs: Logs, s: np.ndarray, status: str, options: SimulationOptions,
             config: dict | None, path: str, wall_time: float) -> Results:
    K = int(logs.status[loop.LOGGED])
    signals = comp.plant_layout.columns(logs.state[:K])
    rows = logs.signals[:K]
    for lay in comp.signal_layouts.values():
        signals.update(lay.columns(rows))
    summed = max(int(logs.status[loop.SUMMED]), 1)
    peaks, means, errors = {}, {}, {}
    for lay in comp.signal_layouts.values():
        for name, where in lay.slices.items():
            peaks[name] = logs.peak[where].reshape(lay.shapes[name]).copy()
            means[name] = (logs.total[where] / summed).reshape(lay.shapes[name])
    offset = comp.row_size
    for lay in (comp.plant_layout, comp.controller_layout):
        for name, where in lay.slices.items():
            key = name if lay is comp.plant_layout else f"controller.{name}"
            peaks[key] = logs.peak[offset + where.start:offset + where.stop].reshape(lay.shapes[name]).copy()
            errors[key] = logs.error[where].reshape(lay.shapes[name]).copy()
    derived = comp.system.controller.derived
    if derived is not None and K > 0:
        signals.update(derived(signals, comp.system.plant.values))
    return Results(t=logs.t[:K].copy(), signals=signals,
                   config={**(config or {}), "engine": path, "simulation": to_plain(options)},
                   status=status, wall_time=wall_time, peaks=peaks, means=means, local_errors=errors,
                   final_state=s.copy())
