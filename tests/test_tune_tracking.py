"""The tracking error tune predicts before any check (issue 24: a file written without a full check
must still be right): |J K₁⁻¹ τ_u| / α along the path, τ_u the torque the controller does not know;
where it exceeds half the verdict's tolerance or of --target, the step is shortened before any
check. And a check the budget stopped is judged as far as it ran."""

from __future__ import annotations

import numpy as np
import pytest

from rled_redundant.scenario import build, load_scenario
from rled_redundant.tune import prepare, tune
from rled_redundant.tune.check import as_far_as_it_ran, predicted_tuning
from rled_redundant.tune.tracking import predicted

EXACT = {"known_model.mass_scale": 1.0, "known_model.inertia_scale": 1.0, "known_model.payload_mass": None,
         "plant.coulomb_friction": 0.0, "plant.viscous_friction": 0.0,
         "plant.torque_disturbance.sine": [[0.0], [0.0], [0.0]], "plant.torque_disturbance.cosine": [[0.0], [0.0], [0.0]],
         "plant.torque_disturbance.frequencies": [1.0]}


@pytest.mark.slow  # (prepare, tune and inverse kinematics along the path: a few seconds)
def test_the_prediction_is_the_unknown_torque_through_the_gains_and_falls_as_dt_squared():
    paper = load_scenario("paper")
    prepared = prepare(paper)
    coarse, fine = (build(tune(paper, prepared=prepared, dt=dt).scenario) for dt in (1e-3, 5e-4))
    # K₁ and α each twice as large at half the step: the predicted error a quarter
    np.testing.assert_allclose(predicted(fine), predicted(coarse) / 4, rtol=0.05)
    exact = build(tune(paper, prepared=prepared).scenario.replace(**EXACT))
    assert np.all(predicted(exact) == 0.0)  # the controller knows the arm: nothing unknown to answer
    rubbing = exact.scenario.replace(**{"plant.viscous_friction": 0.2})
    twice = exact.scenario.replace(**{"plant.viscous_friction": 0.4})
    np.testing.assert_allclose(predicted(build(twice)), 2 * predicted(build(rubbing)), rtol=1e-9)  # linear in b2


@pytest.mark.slow  # (prepare, tune and inverse kinematics along the path: a few seconds)
def test_a_predicted_error_over_half_the_tolerance_shortens_the_step_before_any_check():
    paper = load_scenario("paper")
    prepared = prepare(paper)
    tuning, said = predicted_tuning(paper, prepared, 5e-3, 3)
    assert tuning.scenario.simulation.dt == pytest.approx(5e-4)
    assert said[0].startswith("simulation.dt = 0.0005: the tracking error predicted before any check")
    assert "over 50% of --target 5 mm at dt = 0.001 s" in said[0] and said[-1].startswith("at dt = 0.0005 s")
    (choice,) = [c for c in tuning.choices if c.key == "simulation.dt"]
    assert "predicted before any check" in choice.reason  # the file says why
    loose = paper.replace(**{"verdict.tracking_tolerance": 1.0})
    kept, none = predicted_tuning(loose, prepare(loose), 1.0, 3)
    assert kept.scenario.simulation.dt == paper.simulation.dt and none == []


@pytest.mark.slow  # (prepare, tune and inverse kinematics along the path: a few seconds)
def test_a_scenarios_own_gains_which_a_shorter_step_does_not_change_keep_the_step():
    ur5 = load_scenario("ur5_circle")  # its gains fit its step: tune keeps them
    tuning, said = predicted_tuning(ur5, prepare(ur5), 5e-3, 3)
    assert tuning.scenario.simulation.dt == ur5.simulation.dt
    assert len(said) == 1 and "the gains are the scenario's own" in said[0] and "the step kept" in said[0]


def test_a_check_the_budget_stopped_is_judged_as_far_as_it_ran():
    stopped = {"code": "stopped", "severity": "invalid", "message": "the run stopped at t = 2.000 s: tune's budget"}
    slow = {"code": "accuracy", "severity": "warning", "message": "integration: …"}
    verdict = as_far_as_it_ran({"level": "invalid", "reasons": [stopped]}, 2.0)
    assert verdict["level"] == "valid" and [r["code"] for r in verdict["reasons"]] == ["budget"]
    assert "as far as it ran, to t = 2 s" in verdict["reasons"][0]["message"]
    assert as_far_as_it_ran({"level": "invalid", "reasons": [stopped, slow]}, 2.0)["level"] == "valid with warnings"
