"""tune questions what a scenario inherits (issue 24, item 3), before any check: friction sized
for a heavier arm, disturbances out of scale with the effort limits, another arm's rows, the
known model's payload. Each rule on a hand-written arm that triggers it and one that does not."""

from __future__ import annotations

import numpy as np
import pytest
from support import planar_scenario

from rled_redundant.scenario import build, load_scenario
from rled_redundant.tune import friction_mode, path_configurations, path_step, prepare
from rled_redundant.tune.inherited import DISTURBANCE_SHARE, FRICTION_SHARE
from rled_redundant.urdf import PlanarArmSpec
from rled_redundant.tune.choose import SHARE
from rled_redundant.verdict import RK4_LIMIT


# a hobby-sized 3R arm: 10 cm links of 50 g, the paper's friction (sized for 3.6 kg links) inherited
HOBBY = PlanarArmSpec(lengths=(0.1, 0.1, 0.1), masses=(0.05, 0.05, 0.05), radius=0.005, name="hobby")
HOBBY_REFERENCE = "[reference]\ncenter = [0.2, 0.05]\namplitude = [0.03, 0.03]\n[initial]\nq_guess = [0.2, 0.8, 0.6]\n"
QUIET = "[plant]\ntorque_disturbance = { frequencies = [1.0], sine = [[0.0], [0.0], [0.0]], cosine = [[0.0], [0.0], [0.0]] }\n"


def _friction_mode(scenario) -> float:
    setup = build(scenario)
    path = path_configurations(setup)
    return friction_mode(setup.true_model, setup.system.plant.values.friction, path, path_step(setup, path))[0]


def test_inherited_friction_far_too_fast_for_a_light_arm_is_scaled_before_any_check(tmp_path):
    scenario = planar_scenario(tmp_path, HOBBY, HOBBY_REFERENCE)
    dt = scenario.simulation.dt
    resolved = SHARE * RK4_LIMIT / dt
    assert _friction_mode(scenario) > 5 * resolved  # the premise: the paper's friction on 50 g links
    prepared = prepare(scenario)
    chosen = {c.key: c for c in prepared.choices}
    b1, b2 = chosen["plant.coulomb_friction"], chosen["plant.viscous_friction"]
    assert b1.value == pytest.approx(b2.value, rel=1e-2) and b1.value < 0.1  # both × one factor κ (both were 0.5)
    assert "inherited from paper" in b1.reason and "instead of a tiny step" in b1.reason and "period 12.6 s" in b1.reason
    assert "× its mode on paper's arm" in b1.reason
    # the scaled friction's mode, measured again on the arm, takes FRICTION_SHARE of what dt resolves
    assert _friction_mode(prepared.scenario) == pytest.approx(FRICTION_SHARE * resolved, rel=2e-2)
    assert any(line.startswith("plant.coulomb_friction = ") for line in prepared.said())


def test_friction_the_user_sets_or_that_fits_the_arm_is_kept(tmp_path):
    own = planar_scenario(tmp_path, HOBBY, HOBBY_REFERENCE + "[plant]\ncoulomb_friction = 0.5\nviscous_friction = 0.5\n")
    assert not {"plant.coulomb_friction", "plant.viscous_friction"} & {c.key for c in prepare(own).choices}
    heavy = planar_scenario(tmp_path, PlanarArmSpec(lengths=(0.6, 0.4, 0.35), masses=(3.6, 2.6, 2.0), name="heavy"),
                 "[reference]\ncenter = [0.45, 0.57]\namplitude = [0.2, 0.2]\n")
    assert not {"plant.coulomb_friction", "plant.viscous_friction"} & {c.key for c in prepare(heavy).choices}


def test_an_inherited_disturbance_beyond_the_effort_limits_is_scaled_to_a_share_of_them(tmp_path):
    # the paper's T_d = [4 cos 2t, sin t + cos 2t, 2 sin t] N·m against 2 N·m effort limits
    weak = PlanarArmSpec(lengths=(0.6, 0.4, 0.35), masses=(3.6, 2.6, 2.0), effort_limit=2.0, name="weak")
    prepared = prepare(planar_scenario(tmp_path, weak, "[reference]\ncenter = [0.45, 0.57]\namplitude = [0.2, 0.2]\n"))
    (choice,) = [c for c in prepared.choices if c.key == "plant.torque_disturbance"]
    assert "reaches 4 N·m on joint 1, 200% of its URDF effort limit (2 N·m)" in choice.reason
    amplitude = np.sum(np.hypot(choice.value["sine"], choice.value["cosine"]), axis=1)
    np.testing.assert_allclose(amplitude, [DISTURBANCE_SHARE * 2.0] * 3, rtol=1e-4)  # each joint over 25 %
    assert choice.value["frequencies"] == [1.0, 2.0]
    strong = PlanarArmSpec(lengths=(0.6, 0.4, 0.35), masses=(3.6, 2.6, 2.0), effort_limit=40.0, name="strong")
    kept = prepare(planar_scenario(tmp_path, strong, "[reference]\ncenter = [0.45, 0.57]\namplitude = [0.2, 0.2]\n"))
    assert "plant.torque_disturbance" not in {c.key for c in kept.choices}  # 4 N·m is 10 % of 40


def test_another_arms_disturbance_rows_are_repeated_to_this_arms_joints(tmp_path):
    four = PlanarArmSpec(lengths=(0.4, 0.35, 0.3, 0.25), masses=(2.0, 1.5, 1.0, 0.5), name="four")
    prepared = prepare(planar_scenario(tmp_path, four, "[reference]\ncenter = [0.8, 0.3]\namplitude = [0.15, 0.15]\n"
                                           "[initial]\nq_guess = [0.3, 0.6, 0.5, 0.4]\n"))
    chosen = {c.key: c for c in prepared.choices}
    torque, voltage = chosen["plant.torque_disturbance"], chosen["plant.voltage_disturbance"]
    assert "has 3 rows, for another arm" in torque.reason and "4 joints" in torque.reason
    assert torque.value["sine"] == [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 0.0]]  # joint 4 takes row 1
    assert voltage.value["sine"] == [[0.5]] * 4
    assert "plant.torque_disturbance" not in {c.key for c in prepare(load_scenario("planar_4r")).choices}


def test_a_payload_assumption_that_moves_gravity_by_a_share_of_the_efforts_is_said(tmp_path):
    # gravity in the plane of motion: a 2 kg payload at up to 1.35 m moves joint 1's torque by ~26 N·m of 40
    spec = PlanarArmSpec(lengths=(0.6, 0.4, 0.35), masses=(3.6, 2.6, 2.0), name="upright")
    body = "[reference]\ncenter = [0.45, 0.57]\namplitude = [0.2, 0.2]\n" + QUIET + "[known_model]\npayload_mass = 2.0\n"
    heavy = planar_scenario(tmp_path, spec, body).replace(**{"robot.gravity": [0.0, -9.81, 0.0]})
    (note,) = [n for n in prepare(heavy).notes if "payload_mass" in n]
    assert "known_model.payload_mass = 2 kg" in note and "of its effort limit" in note and "joint 1" in note
    light = heavy.replace(**{"known_model.payload_mass": 0.1})
    assert not any("payload_mass" in n for n in prepare(light).notes)
