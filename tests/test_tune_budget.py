"""tune's time budget (issue 24, item 4): the checks' estimate is said before they run (steps ×
the step's measured cost on the path they take), ``--budget`` caps them, the best file found is
written with what was not checked; tune holds its output while it runs."""

from __future__ import annotations

import argparse

import pytest

from rled_redundant.exceptions import OutputInUseError
from rled_redundant.scenario import load_scenario, run
from rled_redundant.tune import add_tune_arguments, tune_and_check, tune_command
from rled_redundant.tune.budget import SAFETY, Clock, OutOfBudget, StepCost, check_steps


def _args(*argv):
    p = argparse.ArgumentParser()
    add_tune_arguments(p)
    return p.parse_args(list(argv))


def test_a_check_is_estimated_as_its_steps_times_a_steps_cost():
    cost = StepCost(step=2e-3, build=1.5, path="interpreted", dt=1e-3)
    # a 5 s run logged at every step, then the step check's first second at dt/2 (at dt: the run's own): 5 + 2 seconds
    assert check_steps(5.0, 1e-3) == pytest.approx(7000)
    assert check_steps(5.0, 1e-3, log_every=10) == pytest.approx(8000)  # (and the first second at dt again)
    assert cost.check(5.0, 1e-3) == pytest.approx(1.5 + 7000 * 2e-3)
    assert cost.check(5.0, 5e-4) == pytest.approx(1.5 + 14000 * 2e-3)
    # the longest horizon that fits 10 s: (10 − 1.5)/2e-3 steps less the step check's 2 s with its margin
    assert cost.horizon_within(10.0, 1e-3) == pytest.approx((10.0 - 1.5) / 2e-3 * 1e-3 - 2.0 * SAFETY)
    assert cost.horizon_within(10.0, 1e-3, step_check=False) == pytest.approx((10.0 - 1.5) / 2e-3 * 1e-3)
    assert cost.horizon_within(1.0, 1e-3) == 0.0


@pytest.mark.slow  # (the default run under 5 minutes on 2 cores; CI runs it with -m slow)
def test_the_estimate_is_said_before_any_check_with_the_path_it_was_measured_on():
    lines = []
    # (a budget no load can end: at the default 180 s this failed at loads of 7 and more, the check shortened)
    checked = tune_and_check(load_scenario("paper"), horizon=0.1, halvings=1, engine="interpreted", log=lines.append,
                             target=1.0, budget=3600.0)
    plan = next(i for i, line in enumerate(lines) if line.startswith("checks: "))
    first = next(i for i, line in enumerate(lines) if "checking by" in line)
    assert plan < first
    assert "on the interpreted path" in lines[plan] and "budget 3600 s (--budget)" in lines[plan]
    dt = checked.tuning.scenario.simulation.dt
    assert f"{dt:g} s: " in lines[plan]
    assert checked.unchecked == []


@pytest.mark.slow  # (the default run under 5 minutes on 2 cores; CI runs it with -m slow)
def test_a_budget_that_ends_before_a_check_writes_the_best_file_saying_what_was_not_checked(tmp_path, capsys):
    out = tmp_path / "tuned.toml"
    assert tune_command(_args("paper", "--out", str(out), "--budget", "0.001", "--engine", "interpreted")) == 1
    printed = capsys.readouterr().out
    text = out.read_text()
    assert "# not checked: dt = " in text and "s of the budget were left" in text
    assert "verdict of the check: unchecked" in printed and 'extends = "paper"' in text
    assert load_scenario(out).controller.gains.K1  # the file holds the tuned scenario


def test_a_run_still_going_when_the_budget_ends_is_stopped_there_with_its_samples():
    clock = Clock(seconds=0.0)
    with pytest.raises(OutOfBudget):
        clock.watch(2.0)(0.5)
    assert clock.ran_out == pytest.approx(1.0)
    results = run(load_scenario("paper").replace(**{"simulation.horizon": 0.5}), engine="interpreted",
                  progress=Clock(seconds=0.0).watch(0.5))
    assert results.status.startswith("stopped at t = ") and "budget" in results.status
    assert 0 < results.final_time < 0.5 and results.verdict["level"] == "invalid"
    ok = Clock(seconds=60.0)
    ok.watch(2.0)(0.5)  # within the budget: nothing happens
    assert ok.ran_out is None


def test_two_tunes_into_one_file_never_replace_each_other(tmp_path, held_by_another):
    out = tmp_path / "tuned.toml"
    held_by_another(out)
    with pytest.raises(OutputInUseError, match="tuned.toml is being written by pid"):
        tune_command(_args("paper", "--out", str(out), "--no-check"))
    assert not out.exists()
    assert tune_command(_args("paper", "--out", str(tmp_path / "other.toml"), "--no-check")) == 0


@pytest.mark.slow  # (prepare and tune of the paper's arm three times: a few seconds)
def test_a_probe_whose_steps_are_too_long_shortens_the_step_before_any_check(monkeypatch):
    from rled_redundant.tune import check

    slow = {"code": "accuracy", "severity": "warning", "figures": {"dt_suggested": 3e-4},
            "message": "integration: a step's local error reaches 1.7e-03 of the peak of v at dt = 0.001 s; about …"}
    seen = []

    def probe(scenario, engine, reasons):
        seen.append(scenario.simulation.dt)
        return StepCost(step=1.0, build=0.0, path="interpreted", dt=scenario.simulation.dt,
                        probe={"level": "valid", "reasons": reasons(scenario.simulation.dt)})
    paper = load_scenario("paper").replace(**{"verdict.tracking_tolerance": 1.0})  # (the step the prediction keeps)
    monkeypatch.setattr(check, "measure", lambda s, e: probe(s, e, lambda dt: [slow] if dt > 5e-4 else []))
    lines = []
    checked = tune_and_check(paper, horizon=2.0, halvings=2, engine="interpreted", log=lines.append, budget=1e-3,
                             target=1.0)
    assert seen == [1e-3, 2e-4]  # the suggested 0.3 ms rounded down, measured again: clean there
    assert any(line.startswith("simulation.dt = 0.0002: the step's cost probe") for line in lines)
    assert checked.tuning.scenario.simulation.dt == pytest.approx(2e-4)
    seen.clear()
    monkeypatch.setattr(check, "measure", lambda s, e: probe(s, e, lambda dt: []))
    assert tune_and_check(paper, horizon=2.0, halvings=2, engine="interpreted", budget=1e-3,
                          target=1.0).tuning.scenario.simulation.dt == paper.simulation.dt and seen == [1e-3]


@pytest.mark.slow  # (tune of the paper's arm and two short runs with their step checks)
def test_the_step_check_runs_only_where_what_is_left_of_the_budget_holds_it():
    from rled_redundant.tune import tune
    from rled_redundant.tune.check import _check

    tuning = tune(load_scenario("paper"))
    lines = []
    # a step that costs 10 s: the step check's windows (3 × 0.05 s of steps) would take ~2000 s of the 100 left
    dear = StepCost(step=10.0, build=0.0, path="interpreted", dt=tuning.scenario.simulation.dt)
    checked, _, stepped = _check(tuning, 0.05, "interpreted", lines.append, Clock(seconds=100.0), dear)
    assert not stepped and checked.results.completed
    assert any("the step check not run: it would take about" in line for line in lines)
    cheap = dear._replace(step=1e-9)
    _, _, stepped = _check(tuning, 0.05, "interpreted", lines.append, Clock(seconds=100.0), cheap)
    assert stepped


def test_a_check_that_went_on_compiled_mid_run_is_said_so_and_does_not_set_the_steps_cost(monkeypatch):
    import rled_redundant.scenario as scenario_module
    from rled_redundant.tune import tune
    from rled_redundant.tune.check import _check

    tuning = tune(load_scenario("paper"))
    dt = tuning.scenario.simulation.dt
    given = StepCost(step=5.0, build=0.0, path="interpreted", dt=dt)  # (far from what a step costs)
    real = scenario_module.run

    def switched(scenario, **kw):  # the run as the background compile's arrival at t = 0.05 s leaves its config
        results = real(scenario, **kw)
        results.config = {**results.config, "engine": "compiled", "compiled_from": 0.05}
        return results

    lines = []
    monkeypatch.setattr(scenario_module, "run", switched)
    _, cost, _ = _check(tuning, 0.2, "interpreted", lines.append, Clock(seconds=100.0), given, step_check=False)
    # a mix of both paths' costs: the step's cost stays as measured, on its path (the next check measures the compiled)
    assert cost == given
    assert any("s, interpreted, then compiled from t = 0.05 s)" in line for line in lines)
    monkeypatch.setattr(scenario_module, "run", real)
    lines.clear()
    _, cost, _ = _check(tuning, 0.2, "interpreted", lines.append, Clock(seconds=100.0), given, step_check=False)
    assert cost.step < 1.0 and cost.path == "interpreted" and any(line.endswith("s, interpreted)") for line in lines)


def _short_until_compiled(monkeypatch, states):
    """check._within_budget as a check whose horizon the interpreted path's cost shortens to 2 s (and
    the compiled path's does not), the compiled form's state ``states[0]`` at first, then
    ``states[1]`` after tune waited; what was waited for and measured."""
    from types import SimpleNamespace

    from rled_redundant.tune import check

    seen = {"waited": 0, "measured": 0}

    def within(tuning, horizon, cost, clock, engine, say, unchecked):
        ran = horizon if cost.path == "compiled" else 2.0
        if ran < horizon:
            unchecked.append(f"checked over {ran:g} s instead of {horizon:g} s (the budget)")
        return check.Checked(tuning, SimpleNamespace(final_time=ran), [1e-4], {"level": "valid", "reasons": []}), cost

    def wait(scenario, clock):
        seen["waited"] += 1
        return states[1]

    def measure(scenario, engine):
        seen["measured"] += 1
        return StepCost(step=1e-5, build=0.1, path="compiled", dt=scenario.simulation.dt)

    monkeypatch.setattr(check, "_within_budget", within)
    monkeypatch.setattr(check, "compiled_form", lambda scenario: states[0])
    monkeypatch.setattr(check, "wait_compiled", wait)
    monkeypatch.setattr(check, "measure", measure)
    return seen


def _checks(engine="auto"):
    from rled_redundant.tune.check import Tuning, _Checks

    lines = []
    checks = _Checks(target=5e-3, engine=engine, say=lines.append, clock=Clock(seconds=100.0),
                     cost=StepCost(step=5e-3, build=0.1, path="interpreted", dt=1e-3))
    return checks, Tuning(scenario=load_scenario("paper")), lines


def test_a_check_the_budget_shortened_is_checked_again_over_its_horizon_once_its_compiled_form_is_ready(monkeypatch):
    seen = _short_until_compiled(monkeypatch, ("preparing", "ready"))
    checks, tuning, lines = _checks()
    assert checks.at_step(tuning, 8.0)
    assert checks.best.results.final_time == 8.0 and checks.unchecked == []  # the 2 s check's note gone with it
    assert seen == {"waited": 1, "measured": 1} and checks.cost.path == "compiled"
    assert any("waiting for its compiled form (preparing" in line for line in lines)
    assert any("the compiled form became ready after " in line for line in lines)
    assert any("checked again over the whole 8 s" in line for line in lines)


def test_a_check_stays_as_it_ran_when_its_compiled_form_is_not_ready_within_the_budget_or_not_asked_for(monkeypatch):
    seen = _short_until_compiled(monkeypatch, ("preparing", "preparing"))
    checks, tuning, lines = _checks()
    assert checks.at_step(tuning, 8.0)
    assert checks.best.results.final_time == 2.0 and checks.unchecked == ["checked over 2 s instead of 8 s (the budget)"]
    assert seen == {"waited": 1, "measured": 0}
    assert any("the compiled form was not ready within the budget (preparing, waited " in line for line in lines)
    seen = _short_until_compiled(monkeypatch, ("ready", "ready"))
    checks, tuning, lines = _checks(engine="interpreted")  # (the user's choice: no compiled path)
    assert checks.at_step(tuning, 8.0) and checks.best.results.final_time == 2.0 and seen["measured"] == 0
    seen = _short_until_compiled(monkeypatch, ("preparing", "ready"))
    checks, tuning, lines = _checks()
    assert checks.at_step(tuning, 2.0)  # a check that covered its horizon: nothing to check again
    assert checks.best.results.final_time == 2.0 and seen == {"waited": 0, "measured": 0}


@pytest.mark.slow  # (tune of the paper's arm, a short run, the start of a step check)
def test_a_step_check_the_budget_ends_in_is_stopped_and_the_run_judged_without_it(monkeypatch):
    import rled_redundant.scenario as scenario_module
    from rled_redundant.tune import tune
    from rled_redundant.tune.check import _check

    tuning = tune(load_scenario("paper"))
    clock = Clock(seconds=100.0)
    real = scenario_module.judge_run
    windows = []

    def budget_ends_now(setup, results, **kw):  # the budget ends as the step check starts (a load that rose)
        clock.seconds = clock.spent()
        windows.append(kw.get("check_step"))
        return real(setup, results, **kw)

    monkeypatch.setattr(scenario_module, "judge_run", budget_ends_now)
    lines = []
    cheap = StepCost(step=1e-9, build=0.0, path="interpreted", dt=tuning.scenario.simulation.dt)
    # (0.6 s: its windows are runs of several chunks, the budget looked at between them)
    checked, _, stepped = _check(tuning, 0.6, "interpreted", lines.append, clock, cheap)
    assert windows == [True] and not stepped and clock.ran_out is None
    assert any("the step check stopped where the budget ended: the run judged without it" in line for line in lines)
    # the run's own verdict: no step check in it, nothing of the stopped windows
    assert checked.results.completed and checked.verdict is checked.results.verdict
    assert not any("halving dt" in r["message"] or "stopped" in r["message"] for r in checked.verdict["reasons"])



def test_the_step_check_takes_the_runs_own_first_second_at_dt_when_it_logged_every_step(monkeypatch):
    from rled_redundant.scenario import build, judging

    real_simulate, real_step_check = judging.simulate, judging.step_check
    calls, found = [], []
    monkeypatch.setattr(judging, "simulate", lambda *a, **kw: calls.append(a[1].dt) or real_simulate(*a, **kw))
    monkeypatch.setattr(judging, "step_check", lambda *a, **kw: found.append(real_step_check(*a, **kw)) or found[-1])
    for log_every in (1, 2):
        scenario = load_scenario("paper").replace(**{"simulation.horizon": 0.3, "simulation.log_every": log_every})
        setup = build(scenario)
        results = real_simulate(setup.system, scenario.simulation, config=setup.config, engine="interpreted")
        calls.clear()
        judging.judge_run(setup, results, engine="interpreted", check_step=True)
        dt = scenario.simulation.dt
        # logged at every step: only the rerun at dt/2; else the first 0.3 s at dt again too
        assert sorted(calls) == ([dt / 2] if log_every == 1 else [dt / 2, dt])
    # the same figure either way: the run's own first 0.3 s at dt are the rerun's, step for step
    assert found[0]["change"] > 0 and found[0]["change"] == pytest.approx(found[1]["change"], rel=1e-9, abs=0.0)
