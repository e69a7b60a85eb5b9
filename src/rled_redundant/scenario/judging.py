"""One run of a scenario, simulated and judged (its verdict)."""

from __future__ import annotations

from typing import Callable

from ..engine.options import whole_steps
from ..engine.simulate import simulate
from ..exceptions import RledError
from ..metrics import SETTLED
from ..results import INTERRUPTED, Results
from ..verdict import Verdict, judge_setup, step_check
from .files import as_scenario
from .tables import Scenario
from .wiring import Setup, build

__all__ = ["run", "judge_run", "reruns"]


def run(scenario: Scenario, *, progress: Callable[[float], None] | None = None, engine: str = "auto",
        check_step: bool = False) -> Results:
    """Build and simulate ``scenario`` (see :func:`~rled_redundant.engine.simulate`), and judge
    the run (:func:`~rled_redundant.verdict.judge`: its ``verdict``), with ``check_step`` also by
    rerunning its first second at dt/2, and at dt unless the run logged every step
    (:func:`~rled_redundant.verdict.step_check`, :func:`judge_run`).
    ``scenario`` may also be a shipped name or a file's path (loaded first). An error while
    judging (a user's ``review`` hook that raises) carries the run, unjudged, as ``.results``."""
    scenario = as_scenario(scenario, "run")
    setup = build(scenario)
    results = simulate(setup.system, scenario.simulation, config=setup.config, progress=progress, engine=engine)
    try:
        results.verdict = judge_run(setup, results, engine=engine, check_step=check_step).to_dict()
    except RledError as exc:
        exc.results = results
        raise
    return results


def reruns(log_every: int) -> tuple[float, ...]:
    """The steps, as fractions of dt, at which the step check runs a run's first second again: dt/2,
    and dt unless the run logged every step (its own first second is then that rerun, step for step)."""
    return (0.5,) if log_every == 1 else (1.0, 0.5)


def judge_run(setup: Setup, results: Results, *, engine: str = "auto", check_step: bool = False,
              progress: Callable[[float], None] | None = None) -> Verdict:
    """The verdict on a run of ``setup`` (:func:`~rled_redundant.verdict.judge_setup`: both its
    parts, whether its gains and step fit, its controller's review), with ``check_step`` the
    rerun of its first second at dt/2 (and at dt, unless the run logged every step: its own first
    second is that rerun); ``progress`` each rerun's progress callback (a caller's budget:
    one that stops a rerun has that rerun's verdict to set aside)."""
    step = None
    if check_step and results.completed:
        base = setup.scenario.simulation
        window = whole_steps(min(SETTLED, base.horizon), base.dt)  # (whole steps of dt, so of dt/2 too)

        def run_window(dt):
            if dt == base.dt and 1.0 not in reruns(base.log_every):
                return results  # the run itself, logged at every step: its first window is the rerun at dt, step for step
            # a sampled controller keeps its sample rate: as many more steps per sample as dt is shorter
            period = None if base.control_period is None else max(1, round(base.control_period * base.dt / dt))
            options = base.replace(horizon=window, dt=dt, log_every=1, control_period=period)
            rerun = simulate(setup.system, options, engine=engine, config=setup.config, progress=progress)
            if rerun.status.startswith(INTERRUPTED):  # Ctrl-C, which the engine made a status: no verdict of it
                raise KeyboardInterrupt
            return rerun

        step = step_check(run_window, results, window)
    return judge_setup(setup, results, step)

