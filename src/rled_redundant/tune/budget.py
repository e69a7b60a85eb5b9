"""tune's time budget: how long its checks will take, said before they run, and a cap on them.

A check is a run of the tuned scenario over a horizon H and the step check (its first second
again at dt/2, and at dt unless the run logged every step), so (H + 2 w)/dt steps, or (H + 3 w)/dt,
with w = min(1 s, H), plus what building the
run costs once. :func:`measure` times a short run of the tuned scenario on the engine path the
checks will take (compiled when its form is ready, else interpreted): the cost of a step and
of the build. :class:`Clock` holds the budget (``--budget SECONDS``): before each check its
estimate is compared with what is left (a horizon that does not fit is shortened, to one second
at least, else the check is not run and said so), and a check still running when the budget
ends is stopped there (:class:`OutOfBudget`, its samples kept).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import NamedTuple

from ..exceptions import RledError

__all__ = ["Clock", "StepCost", "OutOfBudget", "measure", "check_steps", "windows", "compiled_form", "wait_compiled",
           "DEFAULT_BUDGET", "PROBE_STEPS", "PROBE_LONGER", "SAFETY", "WAIT_RESERVE"]

#: [s] the checks' budget without ``--budget``.
DEFAULT_BUDGET = 180.0
#: Steps of the shorter run that measures a step's cost.
PROBE_STEPS = 40
#: How many times longer the second run is.
PROBE_LONGER = 4
#: [s] the shortest check worth running (its L²[e] after the first second needs more than a second).
SHORTEST = 1.5
#: The margin on a step's cost by which a check's horizon leaves room for its step check's windows (which
#: stop where the budget ends: planned without it, a slower step than the probe's lost them).
SAFETY = 1.3
#: [s] of the budget kept for a check on the compiled path when tune waits for its form (its measure, the check).
WAIT_RESERVE = 20.0
#: [s] between two looks at the compiled form's state while tune waits for it.
WAIT_EVERY = 2.0


class OutOfBudget(RledError):
    """The budget ended during a check run (raised from its progress: the run stops, its samples kept)."""


class StepCost(NamedTuple):
    step: float       # [s] wall time of one step of the loop
    build: float      # [s] building the run (start, desired motion, composition), once a check
    path: str         # the engine path that ran ("compiled" or "interpreted")
    dt: float         # [s] the step it was measured at
    probe: dict | None = None  # the verdict of the longer probe run (its accuracy: a step too long shows there)

    def check(self, horizon: float, dt: float, log_every: int = 1) -> float:
        """[s] a check's estimate: a horizon run and the step check at ``dt``."""
        return self.build + check_steps(horizon, dt, log_every) * self.step

    def horizon_within(self, seconds: float, dt: float, step_check: bool = True, log_every: int = 1) -> float:
        """[s] the longest horizon whose check (with its step check, or without) fits in ``seconds`` (0: none);
        the step check's windows with the margin :data:`SAFETY` by which they are decided after the run (without
        it, ur5_circle's 5.7 s check left 55 s for windows estimated at 77 s, and ran without them)."""
        steps = max(0.0, seconds - self.build) / self.step
        return max(0.0, steps * dt - (windows(log_every) * SAFETY if step_check else 0.0))


def windows(log_every: int = 1) -> float:
    """The step check's windows in windows of steps at dt (:func:`~rled_redundant.scenario.judging.reruns`):
    2 at dt/2, and 1 at dt unless the run logged every step (its own first window is then the one at dt)."""
    from ..scenario.judging import reruns

    return sum(1.0 / fraction for fraction in reruns(log_every))


def check_steps(horizon: float, dt: float, log_every: int = 1) -> float:
    """Steps of a check: the run, and the step check's window at dt/2 (and at dt, :func:`windows`)."""
    window = min(1.0, horizon)
    return (horizon + windows(log_every) * window) / dt


@dataclass
class Clock:
    """The checks' budget [s] from its start; ``ran_out`` the time [s] into the run at which a
    check was stopped, if one was."""

    seconds: float
    started: float = field(default_factory=time.perf_counter)
    ran_out: float | None = None

    def left(self) -> float:
        return self.seconds - (time.perf_counter() - self.started)

    def spent(self) -> float:
        return time.perf_counter() - self.started

    def watch(self, horizon: float):
        """A run's progress callback that stops it (:class:`OutOfBudget`) where the budget would end
        before its next call (the run's chunks take as long as the last one did)."""
        last = [time.perf_counter()]

        def progress(share: float) -> None:
            now = time.perf_counter()
            chunk, last[0] = now - last[0], now
            if self.left() <= chunk and share < 1.0:
                self.ran_out = share * horizon
                raise OutOfBudget(f"tune's budget of {self.seconds:g} s ended here (--budget)")
        return progress


def measure(scenario, engine: str) -> StepCost:
    """A step's cost and the build's on the path the checks will take: two runs of ``scenario``,
    :data:`PROBE_STEPS` steps and :data:`PROBE_LONGER` times as many, after a first short one that
    pays what a process pays once (the compiled form's loading, the first calls); wall time, the
    machine's load as it is. A step's cost is the difference of the two over the steps between
    them, the build's what the short run took besides its steps; the longer run's verdict kept
    (``probe``)."""
    from ..scenario import run

    dt = scenario.simulation.dt
    walls = []
    for steps in (PROBE_STEPS, PROBE_STEPS, PROBE_LONGER * PROBE_STEPS):  # the first pays the loading (not kept)
        probe = scenario.replace(**{"simulation.horizon": steps * dt})
        started = time.perf_counter()
        results = run(probe, engine=engine)
        walls.append((time.perf_counter() - started, max(1, round(results.final_time / dt))))
    _, (short, n_short), (long, n_long) = walls
    step = max((long - short) / max(n_long - n_short, 1), 1e-9)
    return StepCost(step=step, build=max(0.0, short - n_short * step), path=str(results.config.get("engine", engine)),
                    dt=dt, probe=results.verdict)


def compiled_form(scenario) -> str:
    """The state of the scenario's compiled form (:func:`rled_redundant.accel.status`), queued
    for the background compile when it is missing (then "queued")."""
    from .. import accel
    from ..scenario import build

    setup = build(scenario)
    state = accel.status(setup.composition)
    if state == "missing":
        spec = {"scenario": scenario.to_dict(), "source": None if scenario.source is None else str(scenario.source)}
        if accel.prepare_in_background(spec, setup.composition) is not None:
            state = "queued"
    return state


def wait_compiled(scenario, clock: Clock, keep: float = WAIT_RESERVE) -> str:
    """The state of the scenario's compiled form once it is no longer queued or preparing (the
    background compile), or when waiting longer would leave less than ``keep`` [s] of ``clock``'s
    budget; looked at every :data:`WAIT_EVERY` s."""
    from .. import accel
    from ..scenario import build

    comp = build(scenario).composition
    state = accel.status(comp)
    while state in ("queued", "preparing") and clock.left() - WAIT_EVERY > keep:
        time.sleep(WAIT_EVERY)
        state = accel.status(comp)
    return state
