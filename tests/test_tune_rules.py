"""tune checks what it promises (issue 24, item 1): its check covers the scenario's horizon or two
periods of the reference, whichever is longer; adaptive bounds still growing turn σ-modification
on; a joint leaving its limits turns the joint-limit subtask on (or strengthens it); each said and
checked again."""

from __future__ import annotations

import math

import numpy as np

import pytest

from rled_redundant.scenario import load_scenario
from rled_redundant.tune import tune, tune_and_check
from rled_redundant.tune.check import check_horizon
from rled_redundant.tune.rules import PULL, SIGMA, STRONGER, answers
from rled_redundant.urdf import PlanarArmSpec, write_planar_arm


def test_a_check_covers_the_horizon_or_two_periods_whichever_is_longer():
    paper = load_scenario("paper")          # x_d at 0.5 rad/s, y_d at 1 rad/s: a period of 4π s
    tuning = tune(paper.replace(**{"simulation.horizon": 5.0}))
    assert tuning.period == pytest.approx(4 * math.pi)
    assert check_horizon(tuning) == pytest.approx(8 * math.pi)
    long = tune(paper.replace(**{"simulation.horizon": 30.0}))
    assert check_horizon(long) == pytest.approx(30.0)
    assert check_horizon(tuning, 3.0) == 3.0  # --horizon as given


GROWING = {"code": "bound_growth", "severity": "warning", "message": "controller: the adaptive bound ρ̂ still grows, "
           "1.2 → 3.4 over the second half of the run; over long runs …", "figures": {"name": "rho"}}


def _left(joint: str) -> dict:
    return {"code": "position_limit", "severity": "invalid", "figures": {"joint": joint},
            "message": f"joints: {joint} goes to [0.1, 4.01] against its URDF limits [-2.62, 2.62] (joints outside: "
                       f"{joint}); a joint-limit subtask (subtask.kind = 'joint_limits') keeps them in"}


def test_bounds_still_growing_turn_sigma_modification_on_or_stronger():
    paper = load_scenario("paper")          # the paper's text: σ off
    (choice,) = answers(paper, {"reasons": [GROWING]})
    assert (choice.key, choice.value) == ("controller.modifications.sigma_bounds", SIGMA)
    assert "still grows, 1.2 → 3.4" in choice.reason and "σ-modification off" in choice.reason
    on = load_scenario("ur5_circle")         # σ = 0.05 already: four times that
    (stronger,) = answers(on, {"reasons": [GROWING]})
    assert stronger.value == pytest.approx(STRONGER * on.controller.gains.modifications.sigma_bounds)
    assert answers(paper, {"reasons": [{"code": "accuracy", "severity": "warning", "message": "…"}]}) == []


def test_a_joint_leaving_its_limits_turns_the_joint_limit_subtask_on_or_stronger():
    ur5 = load_scenario("ur5_circle")        # the manipulability subtask, nothing on the limits
    kind, gain = answers(ur5, {"reasons": [_left("shoulder_pan_joint")]})
    assert (kind.key, kind.value) == ("subtask.kind", "joint_limits") and "'manipulability'" in kind.reason
    # the pull k/(n (q_max − q_min)²) on the joint that left is PULL: the UR5's pan joint spans 4π
    assert gain.key == "subtask.gain" and gain.value == pytest.approx(PULL * 6 * (4 * math.pi) ** 2, rel=1e-3)
    panda = load_scenario("panda_circle")    # the joint-limit subtask on already: four times its gain
    (stronger,) = answers(panda, {"reasons": [_left("panda_joint1")]})
    assert stronger.key == "subtask.gain" and stronger.value == pytest.approx(STRONGER * 10.0)
    assert answers(ur5, {"reasons": [GROWING | {"code": "effort"}]}) == []
    # a joint the reference's own path takes out: no subtask keeps it in (said before any check instead)
    assert answers(ur5, {"reasons": [_left("shoulder_pan_joint")]}, outside={"shoulder_pan_joint"}) == []


def _narrow(tmp_path):
    # a 4-link planar arm whose last joint has a narrow range, [0, 0.5]: the start (inverse kinematics
    # from the guess) and the null-space motion take it out
    write_planar_arm(PlanarArmSpec(lengths=(0.4, 0.35, 0.3, 0.25), masses=(2.0, 1.5, 1.0, 0.5), name="narrow"),
                     tmp_path / "narrow.urdf")
    text = (tmp_path / "narrow.urdf").read_text()
    head, _, tail = text.rpartition('lower="-3.141592653589793" upper="3.141592653589793"')
    (tmp_path / "narrow.urdf").write_text(head + 'lower="0.0" upper="0.5"' + tail)
    (tmp_path / "narrow.toml").write_text('''extends = "paper"
name = "narrow"
[robot]
urdf = "narrow.urdf"
[reference]
center = [0.8, 0.4]
amplitude = [0.15, 0.15]
[initial]
q_guess = [0.3, 0.6, 0.5, 0.4]
[plant]
torque_disturbance = { frequencies = [1.0], sine = [[0.0], [0.0], [0.0], [0.0]], cosine = [[0.0], [0.0], [0.0], [0.0]] }
voltage_disturbance = { frequencies = [1.0], sine = [[0.0], [0.0], [0.0], [0.0]], cosine = [[0.0], [0.0], [0.0], [0.0]] }
''')
    return load_scenario(tmp_path / "narrow.toml")


@pytest.mark.slow
def test_a_check_that_finds_a_joint_leaving_its_limits_is_answered_and_checked_again(tmp_path, monkeypatch):
    from rled_redundant.tune import choose

    # the path tune follows takes joint4 past [0, 0.5] too, which turns the subtask on before any check
    # (test_a_path_that_takes_a_joint_past…): here the check's own rule, without that
    monkeypatch.setattr(choose, "before_any_check", lambda *args: [])
    lines = []
    checked = tune_and_check(_narrow(tmp_path), horizon=1.5, halvings=0, engine="interpreted", log=lines.append)
    said = next(i for i, line in enumerate(lines) if line.startswith('subtask.kind = "joint_limits": the check found'))
    assert any("checking by" in line for line in lines[said:])  # checked again after the rule
    assert checked.tuning.scenario.subtask.kind == "joint_limits"
    assert "subtask.kind" in {c.key for c in checked.tuning.choices}  # in the file it writes


def test_a_check_valid_with_warnings_ranks_before_an_invalid_one_with_a_smaller_error():
    from rled_redundant.tune.check import Checked

    warned = Checked(None, None, [3e-3], {"level": "valid with warnings", "reasons": []})
    invalid = Checked(None, None, [1e-4], {"level": "invalid", "reasons": []})
    valid = Checked(None, None, [4e-3], {"level": "valid", "reasons": []})
    assert sorted([invalid, warned, valid], key=Checked.rank) == [valid, warned, invalid]


@pytest.mark.slow
def test_answers_the_budget_leaves_no_check_for_are_written_and_said(tmp_path, monkeypatch):
    from rled_redundant.tune import check

    real, calls = check._within_budget, []

    def one_check(*args):  # the budget ends after the first check (what a slow step does, without the wait)
        calls.append(args)
        return real(*args) if len(calls) == 1 else (None, args[2])  # (not run; the step's cost as it was)
    monkeypatch.setattr(check, "_within_budget", one_check)
    from rled_redundant.tune import choose

    monkeypatch.setattr(choose, "before_any_check", lambda *args: [])  # (the check's own rule, as above)
    lines = []
    checked = tune_and_check(_narrow(tmp_path), horizon=1.5, halvings=0, engine="interpreted", log=lines.append)
    assert len(calls) == 2 and checked.verdict["level"] == "invalid"  # the one check that ran
    assert checked.tuning.scenario.subtask.kind == "joint_limits"  # its answer, in the file
    (said,) = [u for u in checked.unchecked if u.startswith("the answers to the last check are in the file")]
    assert 'subtask.kind = "joint_limits"' in said and said in lines


def test_the_next_step_is_half_or_the_verdicts_own_estimate_when_that_is_shorter():
    from rled_redundant.tune.budget import Clock
    from rled_redundant.tune.check import _Checks

    checks = _Checks(target=5e-3, engine="interpreted", say=print, clock=Clock(1.0))
    assert checks.next_step(1e-3) == 5e-4  # no estimate: half
    checks.suggested = 4.2e-4             # the accuracy check's O(dt⁴) estimate, read as a step one reads
    assert checks.next_step(1e-3) == 2e-4 and checks.suggested is None  # used once
    checks.suggested = 8e-4               # longer than half: half
    assert checks.next_step(1e-3) == 5e-4


def test_a_path_that_takes_a_joint_past_its_limits_turns_the_joint_limit_subtask_on_before_any_check(tmp_path):
    from rled_redundant.scenario import robot_model
    from rled_redundant.tune.rules import before_any_check

    write_planar_arm(PlanarArmSpec(lengths=(0.4, 0.35, 0.3, 0.25), masses=(2.0, 1.5, 1.0, 0.5), joint_limit=1.5,
                                   name="four"), tmp_path / "four.urdf")
    (tmp_path / "four.toml").write_text('extends = "paper"\nname = "four"\n[robot]\nurdf = "four.urdf"\n')
    scenario = load_scenario(tmp_path / "four.toml")
    model = robot_model(scenario.robot, scenario.folder)
    inside = np.column_stack([np.linspace(0.2, 0.6, 20), np.linspace(0.5, 1.4, 20), np.full(20, 0.3), np.zeros(20)])
    assert before_any_check(scenario, model, inside) == []
    past = inside.copy()
    past[:, 1] = np.linspace(1.0, 1.8, 20)  # joint2 to 1.8 rad against ±1.5, a span of 0.8 within its range
    kind, gain = before_any_check(scenario, model, past)
    assert (kind.key, kind.value) == ("subtask.kind", "joint_limits")
    assert "takes joint2 to 1.8 rad against its URDF limits [-1.5, 1.5], before any check" in kind.reason
    assert gain.value == pytest.approx(PULL * 4 * 3.0 ** 2, rel=1e-3)
    assert before_any_check(scenario, model, past, outside={"joint2"}) == []  # round its own axis: said instead
