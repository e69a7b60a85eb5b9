"""Checking what tune chose: a run of the tuned scenario with its verdict and the step check,
at the scenario's step, then at half of it, …, until one is valid with L²[e] after the first
second within the target (:func:`tune_and_check`), within a time budget said before the checks
run (:mod:`.budget`)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..engine.options import whole_steps
from .budget import (DEFAULT_BUDGET, PROBE_LONGER, PROBE_STEPS, SHORTEST, WAIT_RESERVE, Clock, StepCost,
                     compiled_form, measure, wait_compiled, windows)
from .choose import Prepared, Tuning, prepare, round_down, toml, tune
from .actuators import GAIN_CUT, gains_cut
from .rules import answers
from .tracking import fit_step

__all__ = ["Checked", "tune_and_check", "predicted_tuning", "as_far_as_it_ran", "check_horizon", "l2_text", "UNCHECKED", "LEVELS", "PERIODS", "FIXES"]

#: How many periods of the reference a check covers at least.
PERIODS = 2.0
#: How many times the rules may answer a check at one step.
FIXES = 2

#: The verdict's level of a tuning that no check ran on (the budget ended first).
UNCHECKED = "unchecked"
#: The verdict's levels, best first (a check's rank).
LEVELS = {"valid": 0, "valid with warnings": 1, "invalid": 2}


@dataclass
class Checked:
    """A tuning and the run that checked it (``results`` None when none did); ``unchecked``
    what the budget left unchecked, each as a sentence."""

    tuning: Tuning
    results: object
    l2_after_1s: list[float]
    verdict: dict
    unchecked: list[str] = field(default_factory=list)

    def good(self, target: float) -> bool:
        return self.verdict["level"] == "valid" and max(self.l2_after_1s) <= target

    def rank(self) -> tuple:
        """Smaller is better: valid, then valid with warnings, then invalid (and unchecked), then the smaller error."""
        l2 = self.l2_after_1s
        return (LEVELS.get(self.verdict["level"], len(LEVELS)), max(l2) if np.all(np.isfinite(l2)) else np.inf)


def check_horizon(tuning: Tuning, given: float | None = None) -> float:
    """[s] what a check covers: ``given``, else the scenario's horizon or two periods of the
    reference, whichever is longer (a slow drift, a bound still growing, shows only then)."""
    if given is not None:
        return float(given)
    period = tuning.period or 0.0
    return max(float(tuning.scenario.simulation.horizon), PERIODS * period)


def tune_and_check(scenario, *, target: float = 5e-3, horizon: float | None = None, halvings: int = 3,
                   engine: str = "auto", log=None, prepared: Prepared | None = None,
                   budget: float = DEFAULT_BUDGET, started: float | None = None, reserve: float = 0.0) -> Checked:
    """:func:`~rled_redundant.tune.choose.tune` at the scenario's step, then at half of it, …
    (``halvings`` times), each checked by a run over :func:`check_horizon` with its verdict and
    the step check, until one is valid with L²[e] after the first second at most ``target`` [m]
    in every coordinate; the first that is, else the best (the smallest error among the valid,
    else among all). Where a check falls short for a reason a rule answers
    (:func:`~rled_redundant.tune.rules.answers`), the rule's choices are said and checked again
    at the same step, and kept for the steps after. The checks' estimate is said first, and
    they stop at ``budget`` [s] from ``started`` (a :func:`time.perf_counter` reading: the command's
    start; default now) less ``reserve`` [s] (for what comes after them), the best so far kept, what
    was not checked said.
    ``prepared``: what :func:`~rled_redundant.tune.choose.prepare` made of ``scenario`` (made
    and said here without it)."""
    say = log or (lambda line: None)
    if prepared is None:
        prepared = prepare(scenario)
        for line in prepared.said():
            say(line)
    run = _Checks(target=target, engine=engine, say=say, clock=Clock(max(budget - reserve, 0.0),
                                                                  **({} if started is None else {"started": started})),
                  prepared=prepared,
                  retune=lambda dt, share: tune(scenario, dt=dt, prepared=prepared, gains_share=share))
    tuning, said = predicted_tuning(scenario, prepared, target, halvings)
    for line in said:
        say(line)
    horizon = check_horizon(tuning, horizon)
    if engine == "auto":  # queued first, so that the step's cost is measured as the checks will take it
        state = compiled_form(tuning.scenario)
        if state != "ready":
            say(f"the compiled form of this configuration is {state} (in the background, rled-redundant compile "
                "--status): the checks run interpreted until it is ready")
        run.states.add(state)
    tuning, run.cost = _probed(scenario, prepared, tuning, engine, halvings, say)
    say(_plan(run.cost, tuning.scenario.simulation.dt, horizon, halvings, budget, tuning.scenario.simulation.log_every))
    for level in range(halvings + 1):
        if level:
            tuning = run.retune(run.next_step(tuning.scenario.simulation.dt), run.gains_share)
        if run.at_step(tuning, horizon, last=level == halvings):
            break
    best = run.best or Checked(tuning.with_choices(run.extra), None, [math.inf], {"level": UNCHECKED, "reasons": []})
    if run.open is not None and run.open[1] is best and not best.good(target):
        # the budget ended before the answers to the best check were checked: the file holds them, said
        answered = run.open[0].with_choices(run.extra)
        new = [c for c in answered.choices if c not in best.tuning.choices]
        run.unchecked.append("the answers to the last check are in the file without a check of their own (the budget "
                             "ended): " + ", ".join(f"{c.key} = {toml(c.value)}" for c in new))
        say(run.unchecked[-1])
        best = Checked(answered, best.results, best.l2_after_1s, best.verdict)
    best.unchecked = run.unchecked
    return best


def predicted_tuning(scenario, prepared: Prepared, target: float, halvings: int) -> tuple[Tuning, list[str]]:
    """What tune writes without a check: the tuning at the step the predicted tracking error needs
    (:func:`~rled_redundant.tune.tracking.fit_step`), and what was said."""
    return fit_step(tune(scenario, prepared=prepared), _retune(scenario, prepared), target, halvings)


@dataclass
class _Checks:
    """The checks of one tune: the best so far, the rules' choices, what was not checked."""

    target: float
    engine: str
    say: object
    clock: Clock
    cost: StepCost | None = None
    best: Checked | None = None
    extra: list = field(default_factory=list)
    unchecked: list[str] = field(default_factory=list)
    states: set = field(default_factory=set)
    prepared: Prepared | None = None
    retune: object = None            # (dt, gains_share) -> Tuning: tune at that step with that share of its modes
    gains_share: float = 1.0         # cut after a check whose actuators reached their bounds
    open: tuple | None = None        # (the tuning answered, the check it answers) until a check runs on it
    suggested: float | None = None   # [s] the step the last check's verdict estimated (accuracy), if any

    def next_step(self, dt: float) -> float:
        """[s] the step after ``dt``: half of it, or the verdict's own estimate when that is shorter (the
        accuracy check's dt_suggested, O(dt⁴), a step that saves a check)."""
        half = round_down(dt / 2)
        suggested, self.suggested = self.suggested, None
        return min(half, round_down(suggested)) if suggested is not None and suggested < dt / 2 else half

    def at_step(self, tuning: Tuning, horizon: float, last: bool = True) -> bool:
        """Checks at the tuning's step, the rules' answers checked again (at the next step instead, when this
        one is too long too and ``last`` is not set); True: stop (passed, or the budget ended)."""
        for fix in range(FIXES + 1):
            current = tuning.with_choices(self.extra)
            self.compiled(current.scenario)
            mark = len(self.unchecked)
            checked, self.cost = _within_budget(current, horizon, self.cost, self.clock, self.engine, self.say,
                                                self.unchecked)
            if checked is None:
                return True
            checked = self.on_compiled(current, horizon, checked, mark)
            answering, self.open = self.open is not None and self.open[1] is self.best, None
            # the answers to the best check, at its level or better, replace it: the file holds what tune tried last
            if self.best is None or checked.rank() < self.best.rank() or (
                    answering and checked.rank()[0] <= self.best.rank()[0]):
                self.best = checked
            if checked.good(self.target):
                return True
            long = [r for r in checked.verdict.get("reasons", ()) if r["code"] in ("accuracy", "step")]
            self.suggested = min([r.get("figures", {}).get("dt_suggested") or math.inf for r in long] + [math.inf])
            more = answers(current.scenario, checked.verdict, self.prepared.outside if self.prepared else ())
            cut = gains_cut(checked.verdict, self.prepared.need, self.prepared.effort) if self.prepared else None
            if cut and fix < FIXES:
                lowered = self.retune(current.scenario.simulation.dt, self.gains_share * GAIN_CUT)
                if _gains_of(lowered) != _gains_of(tuning):
                    self.gains_share *= GAIN_CUT
                    k1 = next((c for c in _gains_of(lowered) if c.key == "controller.K1"), None)
                    self.say(f"gains: {cut}" + ("" if k1 is None else f": controller.K1 = {toml(k1.value)}, …"))
                    tuning = lowered
                    self.open = (tuning, checked)
                    if not more:
                        continue
            if more and fix == FIXES:
                self.unchecked.append(f"dt = {current.scenario.simulation.dt:g} s: the rules would answer again ("
                                      + ", ".join(f"{c.key} = {toml(c.value)}" for c in more)
                                      + f"), after {FIXES} answers already checked")
                self.say(self.unchecked[-1])
                return False
            if not more:
                return False
            for c in more:
                self.say(f"{c.key} = {toml(c.value)}: {c.reason}")
            self.extra = [c for c in self.extra if c.key not in {m.key for m in more}] + more
            self.open = (tuning, checked)
            if long and not last:  # the step is too long as well: the answers are checked at the next one
                self.say("the step is too long as well (" + long[0]["message"].split(";")[0].removeprefix(
                    "integration: ") + "): the answers are checked at the next step")
                return False
        return False

    def on_compiled(self, tuning: Tuning, horizon: float, checked: Checked, mark: int) -> Checked:
        """A check the budget left short (``self.unchecked`` grew past ``mark``: a shorter horizon, no step
        check, a stop) on the interpreted path under auto, checked again over ``horizon`` on the compiled path
        when the background compile is ready, or becomes ready while tune waits for it (until
        :data:`~rled_redundant.tune.budget.WAIT_RESERVE` s before the budget ends): the run goes on compiled
        the moment the form is ready, but its horizon was fitted to the interpreted path's cost. The longer
        of the two checks kept."""
        dt = tuning.scenario.simulation.dt
        if (self.engine != "auto" or len(self.unchecked) == mark or self.cost.path == "compiled"
                or checked.results is None or self.clock.left() <= WAIT_RESERVE):
            return checked
        state = compiled_form(tuning.scenario)
        if state in ("queued", "preparing"):
            self.say(f"dt = {dt:g} s: waiting for its compiled form ({state}, in the background) to check it again "
                     f"over the whole {horizon:g} s, until {WAIT_RESERVE:g} s before the budget ends …")
            waited = time.perf_counter()
            state = wait_compiled(tuning.scenario, self.clock)
            waited = time.perf_counter() - waited
            if state != "ready":
                self.say(f"dt = {dt:g} s: the compiled form was not ready within the budget ({state}, waited "
                         f"{waited:.0f} s): the check stays as it ran")
            else:
                self.say(f"dt = {dt:g} s: the compiled form became ready after {waited:.0f} s of waiting")
        if state != "ready":
            return checked
        self.cost = measure(tuning.scenario, self.engine)
        self.say(f"the compiled form is ready: a step costs {1e3 * self.cost.step:.3g} ms on the {self.cost.path} path; "
                 f"dt = {dt:g} s checked again over the whole {horizon:g} s")
        left_out = self.unchecked[mark:]
        del self.unchecked[mark:]
        again, self.cost = _within_budget(tuning, horizon, self.cost, self.clock, self.engine, self.say,
                                          self.unchecked)
        if again is None or again.results.final_time < checked.results.final_time:
            self.unchecked[mark:] = left_out
            return checked
        return again

    def compiled(self, scenario) -> None:
        """Under auto, the compiled form queued when missing, and a step's cost measured again once it is ready."""
        if self.engine != "auto" or self.cost.path == "compiled":
            return
        state = compiled_form(scenario)
        if state == "ready":
            self.cost = measure(scenario, self.engine)
            self.say(f"the compiled form is ready: a step costs {1e3 * self.cost.step:.3g} ms on the {self.cost.path} "
                     "path")
        elif state not in self.states:
            self.say(f"the compiled form of this configuration is {state} (in the background, "
                     "rled-redundant compile --status): the checks run interpreted until it is ready")
        self.states.add(state)


def _probed(scenario, prepared: Prepared, tuning: Tuning, engine: str, halvings: int, say) -> tuple[Tuning, StepCost]:
    """The step's cost measured (:func:`~rled_redundant.tune.budget.measure`), and where its probe
    already finds the step too long for the loops' accuracy (their fastest transients are in the
    first steps), a shorter step (the probe's own estimate, half at most) measured again, at most
    ``halvings`` times, before any check."""
    cost = measure(tuning.scenario, engine)
    for _ in range(halvings):
        slow = [r for r in cost.probe["reasons"] if r["code"] == "accuracy"] if cost.probe else []
        if not slow:
            break
        dt = tuning.scenario.simulation.dt
        shorter = round_down(min(dt / 2, slow[0]["figures"]["dt_suggested"]))
        why = (f"the step's cost probe (a {PROBE_LONGER * PROBE_STEPS}-step run) found "
               f"{slow[0]['message'].split(';')[0].removeprefix('integration: ')}, before any check")
        say(f"simulation.dt = {shorter:g}: {why}")
        tuning = tune(scenario, dt=shorter, prepared=prepared, why=why)
        cost = measure(tuning.scenario, engine)
    return tuning, cost


def _retune(scenario, prepared: Prepared):
    """(dt, why) -> the tuning at that step, for :func:`~rled_redundant.tune.tracking.fit_step`."""
    return lambda dt, why: tune(scenario, dt=dt, prepared=prepared, why=why)


def _gains_of(tuning: Tuning) -> list:
    """The controller's gains a tuning chose (what a cut of its budget changes)."""
    return [c for c in tuning.choices if c.key.startswith("controller.")]


def _plan(cost: StepCost, dt: float, horizon: float, halvings: int, budget: float, log_every: int = 1) -> str:
    """What the checks will cost, said before they run."""
    steps = [dt]
    for _ in range(halvings):
        steps.append(round_down(steps[-1] / 2))
    each = ", ".join(f"{s:g} s: {cost.check(horizon, s, log_every):.0f} s" for s in steps)
    return (f"checks: a {horizon:g} s run and the step check at each step until one passes — {each} "
            f"(a step costs {1e3 * cost.step:.3g} ms on the {cost.path} path, a build {cost.build:.1f} s, measured "
            f"now at {cost.dt:g} s); budget {budget:g} s (--budget)")


def _within_budget(tuning: Tuning, horizon: float, cost: StepCost, clock: Clock, engine: str, say,
                   unchecked: list[str]) -> tuple[Checked | None, StepCost]:
    """A check that fits what is left of the budget (its horizon shortened to fit), or None and
    the check said as not run; and the step's cost as the check measured it."""
    dt = tuning.scenario.simulation.dt
    left = clock.left()
    log_every = tuning.scenario.simulation.log_every
    fits, step_check = min(horizon, cost.horizon_within(left, dt, log_every=log_every)), True
    if fits < min(SHORTEST, horizon):  # the run alone, without the step check?
        fits, step_check = min(horizon, cost.horizon_within(left, dt, step_check=False)), False
    if fits < min(SHORTEST, horizon):
        unchecked.append(f"dt = {dt:g} s not checked: its {horizon:g} s check would take about "
                         f"{cost.check(horizon, dt, log_every):.0f} s, {max(left, 0):.0f} s of the budget were left")
        say(unchecked[-1])
        return None, cost
    if fits < horizon or not step_check:
        unchecked.append(f"dt = {dt:g} s checked over {fits:.3g} s instead of {horizon:g} s"
                         f"{'' if step_check else ', without the step check'} (the budget)")
        say(unchecked[-1])
    checked, measured, stepped = _check(tuning, fits, engine, say, clock, cost, step_check)
    if step_check and checked.results.completed and not stepped:
        unchecked.append(f"dt = {dt:g} s checked without the step check (the budget)")
    if clock.ran_out is not None:
        unchecked.append(f"dt = {dt:g} s: its check stopped at t = {clock.ran_out:.3g} s of {fits:.3g} s "
                         "(the budget ended)")
        say(unchecked[-1])
        if clock.ran_out > 1.0:  # (its L²[e] after the first second is there)
            checked.verdict = as_far_as_it_ran(checked.verdict, clock.ran_out)
            say(f"dt = {dt:g} s: {checked.verdict['level']} as far as it ran")
        clock.ran_out = None
    return checked, measured


def as_far_as_it_ran(verdict: dict, until: float) -> dict:
    """The verdict on a check the budget stopped at ``until`` [s], as far as it ran: without the
    run's stop among its reasons, its level that of the others (a note says where it stopped)."""
    reasons = [r for r in verdict["reasons"] if r["code"] != "stopped"]
    severities = {r["severity"] for r in reasons}
    level = "invalid" if "invalid" in severities else "valid with warnings" if "warning" in severities else "valid"
    note = {"code": "budget", "severity": "note", "message": f"tune: the check judged as far as it ran, to t = "
            f"{until:.3g} s (the budget ended there)", "figures": {"until": until}}
    return {**verdict, "level": level, "reasons": [*reasons, note]}


def _check(tuning: Tuning, horizon: float, engine: str, say, clock: Clock, cost: StepCost,
           step_check: bool = True) -> tuple[Checked, StepCost, bool]:
    """One check: a ``horizon`` run of the tuned scenario (stopped where the budget ends), then the
    step check when what is left of the budget holds it at the step's cost the run itself took
    (its windows stopped where the budget ends too, the run's own verdict then kept), its verdict said; the step's cost as the run measured it, and
    whether the step check ran."""
    from ..metrics import l2_per_coordinate
    from ..scenario import build, judge_run, run
    from ..scenario.judging import reruns

    dt = tuning.scenario.simulation.dt
    check = tuning.scenario.replace(**{"simulation.horizon": whole_steps(horizon, dt)})
    started = time.perf_counter()
    again = " and ".join("dt" if f == 1.0 else f"dt/{1 / f:g}" for f in reruns(tuning.scenario.simulation.log_every))
    say(f"dt = {dt:g} s: checking by a {horizon:g} s run" + (f" and the step check (its first second again at {again}) …"
                                                             if step_check else " …"))
    results = run(check, engine=engine, progress=clock.watch(horizon))
    wall = time.perf_counter() - started
    steps = results.final_time / dt
    switched = results.config.get("compiled_from")  # [s] under auto: the compiled form became ready mid-run
    if steps >= 100 and switched is None:  # the step's cost as this run took it (the machine's load as it is now)
        cost = cost._replace(step=max(1e-9, (wall - cost.build) / steps), path=str(results.config.get("engine",
                                                                                                      cost.path)))
    # (a run that went on compiled mid-run took a mix of both paths' costs: the next check measures the compiled one)
    window = windows(tuning.scenario.simulation.log_every) * min(1.0, horizon) / dt * cost.step
    if step_check and results.completed and clock.left() < window:
        say(f"dt = {dt:g} s: the step check not run: it would take about {window:.0f} s, {max(clock.left(), 0):.0f} s "
            "of the budget are left")
        step_check = False
    if step_check and results.completed:
        # its windows stop where the budget ends, as the run does: the run's own verdict then stands, said
        judged = judge_run(build(check), results, engine=engine, check_step=True, progress=clock.watch(1.0))
        if clock.ran_out is None:
            results.verdict = judged.to_dict()
        else:
            clock.ran_out, step_check = None, False
            say(f"dt = {dt:g} s: the step check stopped where the budget ended: the run judged without it")
    late = results.final_time > 1.0
    l2 = l2_per_coordinate(results, 1.0) if late else l2_per_coordinate(results)
    pose = tuning.scenario.robot.task.value == "pose"
    say(f"dt = {dt:g} s: {results.verdict['level']}, L²[e] {'after 1 s' if late else 'over the run'} "
        f"{l2_text(l2, pose)} ({time.perf_counter() - started:.1f} s, {_path_text(results.config, cost.path)})")
    for reason in results.verdict["reasons"]:
        say(f"    {reason['severity']}: {reason['message']}")
    return Checked(tuning, results, l2, results.verdict), cost, step_check and results.completed


def _path_text(config: dict, path: str) -> str:
    """Which engine path a check's run took: one, or interpreted until the compiled form was ready."""
    switched = config.get("compiled_from")
    if switched is not None:
        return f"interpreted, then compiled from t = {switched:.3g} s"
    return str(config.get("engine", path))


def l2_text(l2, pose: bool) -> str:
    """L²[e] in mm, a pose task's orientation coordinates e(4)–e(6) in mrad."""
    values = [f"{1e3 * x:.2f}" for x in l2]
    if pose and len(values) == 6:
        return f"{', '.join(values[:3])} mm; {', '.join(values[3:])} mrad"
    return f"{', '.join(values)} mm"
