"""tune sizes the motors to the arm (issue 24, item 3): motors sized for the URDF's effort limits
on a light arm exchange energy with its joints at ω_j = √(K_m k_v (M⁻¹)_jj / L), a mode that
would force a tiny step; tune rates them (``motors.rated_torque``) so that the scenario's step
resolves it, while they still make what the reference needs. On a hand-written arm that
triggers it and one that does not."""

from __future__ import annotations

import numpy as np
import pytest
from support import planar_scenario

from rled_redundant.motors import MotorSpec
from rled_redundant.scenario import build, load_scenario
from rled_redundant.tune import path_configurations, prepare, tune
from rled_redundant.tune.choose import SHARE
from rled_redundant.tune.path import electromechanical_modes
from rled_redundant.tune.sizing import HEADROOM, MODE_SHARE, needed_torque
from rled_redundant.urdf import PlanarArmSpec
from rled_redundant.verdict import RK4_LIMIT

MOTORS = "[motors]\nsize_from_urdf = true\nvoltage_limit = 48.0\n"
QUIET = ("[plant]\ntorque_disturbance = { frequencies = [1.0], sine = [[0.0], [0.0], [0.0]], cosine = [[0.0], [0.0], "
         "[0.0]] }\nvoltage_disturbance = { frequencies = [1.0], sine = [[0.0], [0.0], [0.0]], cosine = [[0.0], "
         "[0.0], [0.0]] }\n")


def _arm(tmp_path, spec: PlanarArmSpec, body: str, motors: str = MOTORS):
    return planar_scenario(tmp_path, spec, f"{motors}{QUIET}{body}")


# 10 cm links of 50 g on motors sized for 40 N·m each: the wrist's mode is far beyond what 1 ms resolves
HOBBY = PlanarArmSpec(lengths=(0.1, 0.1, 0.1), masses=(0.05, 0.05, 0.05), radius=0.005, name="hobby")
HOBBY_BODY = "[reference]\ncenter = [0.2, 0.05]\namplitude = [0.03, 0.03]\n[initial]\nq_guess = [0.2, 0.8, 0.6]\n"


def _modes(scenario) -> tuple[np.ndarray, object, np.ndarray]:
    setup = build(scenario)
    path = path_configurations(setup)
    return electromechanical_modes(setup.true_model, setup.system.plant.values.motors, path)[0], setup, path


def test_motors_sized_for_the_effort_limits_of_a_light_arm_are_rated_for_its_step(tmp_path):
    scenario = _arm(tmp_path, HOBBY, HOBBY_BODY)
    dt = scenario.simulation.dt
    resolved = SHARE * RK4_LIMIT / dt
    before, setup, path = _modes(scenario)
    assert np.max(before) > 5 * resolved  # the premise: 40 N·m motors on 50 g links
    prepared = prepare(scenario)
    (choice,) = [c for c in prepared.choices if c.key == "motors.rated_torque"]
    rated = np.array(choice.value)
    need = needed_torque(setup, path)
    assert np.all(rated <= 40.0) and np.all(rated >= HEADROOM * need * (1 - 1e-2))
    # the motors built from the rated torques, their modes measured again on the arm: at MODE_SHARE of what dt resolves
    after, rebuilt, _ = _modes(prepared.scenario)
    np.testing.assert_allclose(after[rated < 40.0], MODE_SHARE * resolved, rtol=2e-2)
    km = rebuilt.system.plant.values.motors.torque_constant
    np.testing.assert_allclose(km, rated / MotorSpec().peak_current, rtol=1e-9)  # K_m = τ_r / I_p
    assert "electromechanical mode" in choice.reason and "at least 3 × what the reference needs" in choice.reason
    assert any(line.startswith("motors.rated_torque = [") for line in prepared.said())  # said before any check
    tuned = tune(scenario, prepared=prepared)
    assert tuned.scenario.simulation.dt == dt  # the step the scenario had: no 10 µs step for the motors
    assert "simulation.dt" not in {c.key for c in tuned.choices}


def test_motors_that_fit_the_step_or_that_the_file_rates_are_kept(tmp_path):
    heavy = _arm(tmp_path, PlanarArmSpec(lengths=(0.6, 0.4, 0.35), masses=(3.6, 2.6, 2.0), name="heavy"),
                 "[reference]\ncenter = [0.45, 0.57]\namplitude = [0.2, 0.2]\n")
    modes, _, _ = _modes(heavy)
    assert np.max(modes) < SHARE * RK4_LIMIT / heavy.simulation.dt  # the premise: resolved as they are
    assert "motors.rated_torque" not in {c.key for c in prepare(heavy).choices}
    own = _arm(tmp_path, HOBBY, HOBBY_BODY, motors=MOTORS + "rated_torque = 40.0\n")  # the file's own rating
    assert "motors.rated_torque" not in {c.key for c in prepare(own).choices}
    # the paper's own motors (not sized from the URDF) are the scenario's
    assert "motors.rated_torque" not in {c.key for c in prepare(load_scenario("paper")).choices}


def test_rated_torque_sizes_the_motors_instead_of_the_effort_limits():
    model = build(load_scenario("ur5_circle")).true_model
    from rled_redundant.motors import motor_values

    spec = MotorSpec(size_from_urdf=True, rated_torque=(10.0, 10.0, 10.0, 2.0, 2.0, 2.0))
    km = motor_values(spec, model).torque_constant
    np.testing.assert_allclose(km, np.array([10.0, 10.0, 10.0, 2.0, 2.0, 2.0]) / spec.peak_current)
    np.testing.assert_allclose(motor_values(MotorSpec(size_from_urdf=True), model).torque_constant,
                               np.asarray(model.effort_limits) / spec.peak_current)
    with pytest.raises(Exception, match="rated_torque"):
        motor_values(MotorSpec(size_from_urdf=True, rated_torque=(1.0, 2.0)), model)
