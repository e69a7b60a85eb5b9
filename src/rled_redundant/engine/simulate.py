"""Running a closed loop: options, the choice of path, chunks, stops, and the results.

:func:`simulate` composes a :class:`~rled_redundant.engine.compose.System`, runs its loop in
chunks (so that progress is reported, Ctrl-C is honoured and a stop keeps every sample), on
the compiled path when its compiled form is ready (:mod:`rled_redundant.accel`) and on the
interpreted one otherwise, and returns :class:`~rled_redundant.results.Results`.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from ..exceptions import LawError, ParameterError, RledError, SimulationDiverged
from ..interrupts import behind, describe
from ..results import COMPLETED, INTERRUPTED, STOPPED_BY_ERROR, Results
from ..schema import to_plain
from ..userlaws import ExitCalled, exception_text, exits_guarded
from . import loop
from .checks import raised_in_user_code
from .compose import Composition, Logs, System, Work, compose, interpreted
from .options import SimulationOptions, allocate

__all__ = ["SimulationOptions", "simulate", "ENGINES"]

ENGINES = ("auto", "interpreted", "compiled")


def simulate(system: System | Composition, options: SimulationOptions = SimulationOptions(), *,
             config: dict | None = None, progress: Callable[[float], None] | None = None,
             engine: str = "auto", derive: bool = True) -> Results:
    """Run ``system`` and return its :class:`Results`.

    ``engine``: "interpreted" runs the loop as Python; "compiled" needs its compiled form
    (:func:`rled_redundant.accel.status`; else an error that says how to make it); "auto" takes
    the compiled form when it is ready and the interpreted path otherwise, going on compiled from
    the moment it becomes ready mid-run (the results' config says which ran, and ``compiled_from``
    [s] when it switched). A run that diverges or whose laws stop it (a singular Jacobian, …) ends
    with a status saying why and keeps every sample before; Ctrl-C ends it with the status
    ``interrupted``, the samples kept. ``derive=False`` leaves out the controller's signals derived after
    the run (its Lyapunov function, its ``truth``), for a caller that reads none (a sweep's row)."""
    if engine not in ENGINES:
        raise ParameterError(f"engine = {engine!r}: choose one of {ENGINES}.")
    comp = system if isinstance(system, Composition) else compose(system)
    runner, known, robot, path = _runner(comp, engine)
    started = time.perf_counter()
    s, work, logs, opts = allocate(comp, options)
    steps, params, chunk = opts.steps, comp.params(known, robot, options), 2000 if path == "compiled" else 250
    status, first = COMPLETED, 0
    switch = _Switch(comp) if engine == "auto" and path == "interpreted" else None
    marks = []  # the joint state, work and status at the start of the last two chunks (to find a NaN's law)
    try:
        while first <= steps:
            if switch is not None and (taken := switch.ready()) is not None:
                # the compiled form became ready meanwhile (the background compile): the same arrays go on
                # compiled — the state, work and logs are the engine's, whichever path steps them
                runner, params, path, chunk = taken[0], comp.params(*taken[1:], options), "compiled", 2000
                switch, config = None, {**(config or {}), "compiled_from": first * options.dt}
            marks = [*marks[-1:], (s.copy(), tuple(a.copy() for a in work), logs.status.copy())]
            # a law's NaN is said by name (the status), not as NumPy's warning; a law that calls os._exit
            # mid-run stops the run as one that raised (its samples kept), instead of ending the process unsaid
            with np.errstate(all="ignore"), exits_guarded():
                runner.run(first, min(first + chunk, steps + 1), s, work, logs, params, opts)
            stop = int(logs.status[loop.STOP])
            if stop != loop.RUNNING:
                status = COMPLETED if stop == loop.HORIZON else _divergence(
                    comp, logs, options, lambda: _nonfinite_law(comp, runner, params, opts, options, marks, s, logs))
                break
            first = int(logs.status[loop.STEP])
            if progress is not None:
                progress(min(first / max(steps, 1), 1.0))
    except (KeyboardInterrupt, Exception, SystemExit, ExitCalled) as exc:  # noqa: BLE001 — its samples kept, the status says why
        if (stop := behind(exc)) is not None:  # Ctrl-C, SIGTERM, or an error a library raised over one while unwinding
            status = f"{INTERRUPTED} at t = {logs.status[loop.STEP] * options.dt:.3f} s ({describe(stop)})"
        else:  # a law's fault
            status = _law_stop(comp, exc, logs, options, s, work,
                               lambda: _nonfinite_law(comp, runner, params, opts, options, marks, s, logs))
    if progress is not None and status == COMPLETED:
        progress(1.0)
    results = _results(comp, logs, s, status, options, config, path, time.perf_counter() - started, derive)
    if results.status != COMPLETED and options.raise_on_divergence:
        err = SimulationDiverged(f"The run {results.status}; the results up to then are in .results.")
        err.results = results
        raise err
    return results


def _law_stop(comp: Composition, exc: BaseException, logs: Logs, options: SimulationOptions, s: np.ndarray,
              work: Work, cause: Callable) -> str:
    """The status of a run that a law's exception stopped: a numerical stop (a singular matrix, …),
    or a law's NaN that then stopped another (``cause()``, the law that began it), or a fault."""
    if isinstance(exc, (RledError, ArithmeticError, np.linalg.LinAlgError)) and not raised_in_user_code(exc):
        status = _stopped(comp, logs, options, exc, s)  # a numerical stop (a singular matrix, …)
        found = cause()
        if found and (found.user or not _diagnosed(exc)):
            # a law's NaN that then stopped another (a singular J⁺ of a NaN state): the law that began it —
            # a user's always; the toolkit's unless the stop is a singular matrix, which _stopped diagnoses
            # where it is (a massless link's M: the plant's NaN rate is its consequence, not its cause)
            status = f"{_stop_word(found, 'stopped at')} t = {logs.status[loop.STEP] * options.dt:.3f} s: {found} (what then " \
                     f"stopped it: {str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__})"
        return status
    return _faulted(comp, logs, options, exc, s, work)


def _runner(comp: Composition, engine: str):
    """``(module, known, plant robot, path)``: the loop to run and the robots as it takes them."""
    known, robot = comp.system.known, comp.system.plant.values.robot
    if engine != "interpreted":
        from .. import accel

        loaded = accel.load(comp, required=engine == "compiled")
        if loaded is not None:
            return *_compiled(comp, loaded), "compiled"
    return interpreted(comp), known, robot, "interpreted"


def _compiled(comp: Composition, loaded) -> tuple:
    """``(module, known, plant robot)`` of a loaded compiled form (``accel.load``'s module and the
    C library's copies of the two robots)."""
    module, handles = loaded
    return module, handles(comp.system.known), handles(comp.system.plant.values.robot)


class _Switch:
    """Under ``auto``, a run that began interpreted looks, about once a second between its chunks,
    whether its compiled form has become ready (the compile queue's worker, or another process,
    made it): ``ready()`` is then ``(module, known, robot)`` to go on with, once; else None."""

    EVERY = 1.0  # [s] of wall time between two looks (a look reads a few files)

    def __init__(self, comp: Composition) -> None:
        from .. import accel

        self.comp, self.accel = comp, accel if accel.available()[0] else None
        self.next = time.perf_counter() + self.EVERY

    def ready(self):
        if self.accel is None or time.perf_counter() < self.next:
            return None
        self.next = time.perf_counter() + self.EVERY
        if self.accel.status(self.comp) != "ready":
            return None
        loaded = self.accel.load(self.comp)
        if loaded is None:  # damaged, said by load: the run goes on interpreted
            self.accel = None
            return None
        return _compiled(self.comp, loaded)


def _divergence(comp: Composition, logs: Logs, options: SimulationOptions, cause: Callable[[], str]) -> str:
    """Why the run stopped at a bound or a value that is not finite; for the latter (and a bound
    reached by NaN) the law that first returned it, ``cause()``, when one did."""
    t = logs.status[loop.STEP] * options.dt
    which, value = int(logs.status[loop.WHICH]), float(logs.value[0])
    if logs.status[loop.STOP] == loop.NOT_FINITE:
        role, name, index = _entry(comp, which)
        found = cause()
        return (f"{_stop_word(found)} t = {t:.3f} s: {f'{found}; then ' if found else ''}the {role} state "
                f"({name}[{index}]) is no longer finite")
    if not np.isfinite(value) and (found := cause()):
        return f"{_stop_word(found)} t = {t:.3f} s: {found}"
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


def _stop_word(cause, otherwise: str = "diverged at") -> str:
    """How the status of a run that a law's value that is not finite stopped begins: a user's law
    that returned it from a finite state is the user's fault (an error, as one that raised:
    ``run`` exits with 2), the toolkit's a divergence."""
    return STOPPED_BY_ERROR if cause is not None and cause.user else otherwise


def _nonfinite_law(comp: Composition, runner, params, opts, options: SimulationOptions, marks: list,
                   s: np.ndarray, logs: Logs):
    """The law that first returned a value that is not finite (:func:`~.checks.nonfinite_cause`)
    in the step before the state stopped being finite — the run taken again from the start of
    its chunk (``marks``) to that step — or in the current step when ``s`` is still finite, as
    its :class:`~rled_redundant.exceptions.LawError`; None when no law did."""
    from .checks import nonfinite_cause

    step = int(logs.status[loop.STEP])
    if np.all(np.isfinite(s)):
        return nonfinite_cause(comp, step * options.dt, s, options.dt)
    usable = [m for m in marks if int(m[2][loop.STEP]) <= step - 1]
    if step == 0 or not usable:
        return None
    start, kept, status = usable[-1]
    again, work, logs_again, _ = allocate(comp, options)
    again[:] = start
    for into, value in zip(work, kept):
        into[...] = value
    logs_again.status[:] = status
    try:
        runner.run(int(status[loop.STEP]), step - 1, again, work, logs_again, params, opts)
    except Exception:  # noqa: BLE001 — the run's own status still says what stopped it
        return None
    return nonfinite_cause(comp, (step - 1) * options.dt, again, options.dt)


def _entry(comp: Composition, i: int) -> tuple[str, str, int]:
    for role, lay in (("plant", comp.plant_layout), ("controller", comp.controller_layout)):
        for name, s in lay.slices.items():
            if s.start <= i < s.stop:
                return role, name, i - s.start
    return "joint", "s", i


def _diagnosed(exc: BaseException) -> bool:
    """Whether :func:`_stopped` says what is singular where ``exc`` stopped the run."""
    from ..exceptions import SingularConfigurationError

    return isinstance(exc, (np.linalg.LinAlgError, SingularConfigurationError))


def _stopped(comp: Composition, logs: Logs, options: SimulationOptions, exc: BaseException,
             state: np.ndarray | None = None) -> str:
    """The status of a run that a law's exception stopped: its message, and for a singular matrix
    (``LinAlgError``, ``SingularConfigurationError``) what is singular at the state where it
    stopped — ``state``, the joint state at the start of the step that raised (else the last
    logged sample)."""
    from .checks import locate

    t = logs.status[loop.STEP] * options.dt
    message = str(exc) or type(exc).__name__
    found = locate(exc, comp.system)
    if found.user and found.role:  # met in a user's law (NumPy's or the toolkit's function it called): where
        message = f"{found.law} at {found.where}: {message}"
    status = f"stopped at t = {t:.3f} s: {message}"
    from ..exceptions import SingularConfigurationError

    if not isinstance(exc, (np.linalg.LinAlgError, SingularConfigurationError)):
        return status
    if state is None:
        k = int(logs.status[loop.LOGGED])
        if k == 0:
            return status
        state = logs.state[k - 1]
    try:
        found = _what_is_singular(comp, np.asarray(state, dtype=float))
    except Exception:  # noqa: BLE001 — the law's own message is still the status
        return status
    return f"{status.rstrip('.')}. {found}"


def _faulted(comp: Composition, logs: Logs, options: SimulationOptions, exc: BaseException, s: np.ndarray,
             work: Work) -> str:
    """The status of a run that an exception stopped which is no numerical stop: the law it came
    from and where (a user's file and line, or the toolkit's, which is then a bug to report).
    When it came from the glue (a law's results changed shape mid-run), the laws are checked
    again where the step was — at its start, and at its last stage — to name which."""
    from .checks import locate, misfit_at

    t = logs.status[loop.STEP] * options.dt
    found = locate(exc, comp.system)
    if not found.role:
        for when, state in ((t, s), (t + 0.5 * options.dt, work.stage), (t + options.dt, work.stage)):
            misfit = misfit_at(comp, when, state)
            if misfit is not None:
                return f"{STOPPED_BY_ERROR} t = {t:.3f} s: {misfit}"
    what = exception_text(exc)
    law = found.law or "the closed loop's glue (a law's results no longer fit their declarations)"
    where = f" at {found.where}" if found.where else ""
    tail = "" if found.user else " (an error in rled_redundant: please report it)"
    return f"{STOPPED_BY_ERROR} t = {t:.3f} s: {law} raised{where}: {what}{tail}"


def _what_is_singular(comp: Composition, s: np.ndarray) -> str:
    """Which of the task Jacobian (det(J Jᵀ), its smallest singular value) and the mass matrices
    (the plant's M, the controller's M̂; a joint that moves no inertia named) is singular at ``s``."""
    from ..model import inertia_defect, known_terms
    from ..redundancy import GRAM_TOLERANCE

    lay = comp.plant_layout
    q, v = s[lay.slices["q"]], s[lay.slices["v"]]
    where = f"At the state where it stopped (q = {np.array2string(q, precision=4)} rad)"
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
        return f"{where} the joint state is no longer finite."
    known, robot = comp.system.known, comp.system.plant.values.robot
    terms = known_terms(known, q, v)
    J = terms.J6[known.task.rows]
    A = J @ J.T
    m = A.shape[0]
    det = float(np.linalg.det(A))
    sigma = float(np.linalg.svd(J, compute_uv=False)[-1])
    jacobian_singular = not det > GRAM_TOLERANCE * (np.trace(A) / m) ** m  # the test of J⁺ (redundancy.pseudo_inverse)
    jacobian = (f"the task Jacobian is {'singular' if jacobian_singular else 'regular'} "
                f"(det(J Jᵀ) = {det:.3g}, smallest singular value {sigma:.3g})")
    plant_defect = inertia_defect(robot, robot.mass_matrix(q))
    known_defect = inertia_defect(known, terms.M)
    if plant_defect == known_defect:
        masses = "the mass matrices M (the plant's) and M̂ (the controller's known model) are " + (
            f"singular: {plant_defect}" if plant_defect else "regular")
    else:
        masses = "; ".join(f"the mass matrix {name} is {f'singular: {text}' if text else 'regular'}"
                           for name, text in (("M (the plant's)", plant_defect),
                                              ("M̂ (the controller's known model)", known_defect)))
    if not (plant_defect or known_defect):
        tail = "" if jacobian_singular else (": neither is singular there, so the law met it within the step "
                                             "(an RK4 stage)")
        return f"{where}, {jacobian}; {masses}{tail}."
    return (f"{where}, {jacobian}, {'and' if jacobian_singular else 'but'} {masses}. Give every moving link a mass "
            "and an inertia in the URDF.")


def _results(comp: Composition, logs: Logs, s: np.ndarray, status: str, options: SimulationOptions,
             config: dict | None, path: str, wall_time: float, derive: bool = True) -> Results:
    K = int(logs.status[loop.LOGGED])
    signals = comp.plant_layout.columns(logs.state[:K])
    rows = logs.signals[:K]
    for lay in comp.signal_layouts.values():
        signals.update(lay.columns(rows))
    summed = max(int(logs.status[loop.SUMMED]), 1)
    peaks, means, errors, ranges, squares = {}, {}, {}, {}, {}
    total = logs.total
    for lay in comp.signal_layouts.values():
        for name, where in lay.slices.items():
            peaks[name] = logs.peak[where].reshape(lay.shapes[name]).copy()
            means[name] = (total[loop.SUM, where] / summed).reshape(lay.shapes[name])
            squares[name] = total[[loop.SQUARES, loop.SQUARES_SINCE], where].reshape(2, *lay.shapes[name])
    offset = comp.row_size
    for lay in (comp.plant_layout, comp.controller_layout):
        for name, where in lay.slices.items():
            key = name if lay is comp.plant_layout else f"controller.{name}"
            peaks[key] = logs.peak[offset + where.start:offset + where.stop].reshape(lay.shapes[name]).copy()
            errors[key] = logs.error[where].reshape(lay.shapes[name]).copy()
            ranges[key] = np.stack([logs.low[where], logs.high[where]]).reshape(2, *lay.shapes[name])
    derived = comp.system.controller.derived if derive else None
    if derived is not None and K > 0:
        try:
            signals.update(derived(logs.t[:K], signals, comp.system.plant.values))
        except LawError as exc:  # a user's hook (lyapunov, truth) failed on the logs: the run's samples are kept
            if not exc.user:
                raise
            ended = "the end of the run" if status == COMPLETED else f"where the run {status}"
            status = f"{STOPPED_BY_ERROR} t = {logs.t[K - 1]:.3f} s ({ended}), computing its derived signals from " \
                     f"the samples: {exc}"
    last = int(logs.status[loop.SUMMED]) - 1  # the last step summed
    since = int(logs.status[loop.SINCE])
    spans = {"run": max(last, 0) * options.dt, "after": max(last - since, 0) * options.dt, "from": since * options.dt}
    return Results(t=logs.t[:K].copy(), signals=signals,
                   config={**(config or {}), "engine": path, "simulation": to_plain(options)},
                   status=status, wall_time=wall_time, peaks=peaks, means=means, local_errors=errors,
                   ranges=ranges, final_state=s.copy(), steps=int(logs.status[loop.SUMMED]), squares=squares,
                   spans=spans)
