"""tune within the actuators (issue 24, item 2): what the reference itself needs beyond the URDF's
effort and velocity limits is said (how much, which joint, when); the drives hold the torque
within the effort limits; a check whose actuators reached their bounds cuts the gains. Each rule
on a hand-written arm that triggers it and one that does not."""

from __future__ import annotations

import re

import numpy as np
import pytest

from rled_redundant.scenario import build, load_scenario
from rled_redundant.tune import path_configurations, path_step, prepare, tune
from rled_redundant.tune.actuators import EFFORT_SHARE, GAIN_CUT, gains_cut
from rled_redundant.tune.path import torque_history
from rled_redundant.urdf import PlanarArmSpec, write_planar_arm

QUIET = ("[plant]\ntorque_disturbance = { frequencies = [1.0], sine = [[0.0], [0.0], [0.0]], cosine = [[0.0], [0.0], "
         "[0.0]] }\n")


def _arm(tmp_path, body: str = "", **spec) -> object:
    arm = PlanarArmSpec(lengths=(0.6, 0.4, 0.35), masses=(3.6, 2.6, 2.0), name="arm", **spec)
    write_planar_arm(arm, tmp_path / "arm.urdf")
    (tmp_path / "arm.toml").write_text('extends = "paper"\nname = "arm"\n[robot]\nurdf = "arm.urdf"\n'
                                       "gravity = [0.0, -9.81, 0.0]\n" + QUIET + body)
    return load_scenario(tmp_path / "arm.toml")


def test_a_reference_that_needs_more_torque_than_the_urdf_allows_is_said_with_joint_and_time(tmp_path):
    # gravity in the plane of motion: joint 1 holds ~40 N·m of the 3-link arm against 20 N·m
    scenario = _arm(tmp_path, effort_limit=20.0)
    prepared = prepare(scenario)
    (note,) = [n for n in prepared.notes if "|τ| = M q̈ + C q̇ + G" in n]
    setup = build(prepared.scenario)
    path = path_configurations(setup)
    step = path_step(setup, path)
    tau = torque_history(setup.true_model, path, step)
    k = int(np.argmax(tau[:, 0]))
    assert f"up to {tau[k, 0]:.3g} N·m at joint1, t ≈ {k * step:.3g} s ({tau[k, 0] / 20:.2f} × its URDF effort limit" \
        in note and "no gain fixes that" in note
    assert f"note: {note}" in prepared.said()  # before any check
    assert not [n for n in prepare(_arm(tmp_path, effort_limit=200.0)).notes if "|τ|" in n]


def test_a_reference_faster_than_the_velocity_limits_is_said(tmp_path):
    slow = prepare(_arm(tmp_path, velocity_limit=0.1)).notes   # the paper's path moves joints at ~0.3 rad/s
    (note,) = [n for n in slow if "|q̇|" in n]
    assert re.search(r"up to [0-9.]+ rad/s at joint\d, t ≈ [0-9.]+ s \([0-9.]+ × its URDF velocity limit, 0.1 rad/s",
                     note)
    assert not [n for n in prepare(_arm(tmp_path, velocity_limit=10.0)).notes if "|q̇|" in n]


def test_the_drives_hold_the_torque_within_the_effort_limits(tmp_path):
    tuned = tune(_arm(tmp_path, effort_limit=60.0))
    (choice,) = [c for c in tuned.choices if c.key == "motors.current_limit"]
    motors = build(tuned.scenario).system.plant.values.motors
    np.testing.assert_allclose(motors.torque_constant * motors.current_limit, EFFORT_SHARE * 60.0)  # K_m = 2 N·m/A
    assert choice.value == pytest.approx(EFFORT_SHARE * 60.0 / 2.0)
    given = tune(_arm(tmp_path, "[motors]\ncurrent_limit = 50.0\n", effort_limit=60.0))
    assert "motors.current_limit" not in {c.key for c in given.choices}  # the scenario's own limit kept


def test_a_shorter_budget_of_modes_gives_proportionally_lower_gains(tmp_path):
    scenario = _arm(tmp_path, effort_limit=200.0)
    full, cut = tune(scenario), tune(scenario, gains_share=GAIN_CUT)
    k_full, k_cut = (np.asarray(t.scenario.controller.gains.K1) for t in (full, cut))
    np.testing.assert_allclose(k_cut, GAIN_CUT * k_full, rtol=2e-3)  # the outer loop's mode ∝ K₁


EFFORT = {"code": "effort", "severity": "warning", "message": "actuators: |τ| reaches 53 N·m at joint1 against its URDF "
          "effort limit 50 (joints over: joint1)", "figures": {}}


def test_the_gains_are_cut_only_when_the_actuators_reached_their_bounds_and_the_reference_needs_less():
    effort = np.array([50.0, 50.0])
    why = gains_cut({"reasons": [EFFORT]}, np.array([20.0, 5.0]), effort)
    assert "|τ| reaches 53 N·m at joint1 against its URDF effort limit 50" in why and f"× {GAIN_CUT:g}" in why
    assert gains_cut({"reasons": [EFFORT]}, np.array([60.0, 5.0]), effort) is None  # the reference's own need
    assert gains_cut({"reasons": [EFFORT | {"code": "accuracy"}]}, np.array([20.0, 5.0]), effort) is None


def test_a_joint_spinning_off_in_the_null_space_is_the_subtasks_not_the_gains():
    speed = {"code": "velocity_limit", "severity": "warning", "figures": {},
             "message": "joints: joint6 reaches 13.7 rad/s against its URDF velocity limit 3.14 (joints over: joint6)"}
    left = {"code": "position_limit", "severity": "invalid", "figures": {"joint": "joint6"}, "message": "joints: …"}
    need, effort = np.array([1.0, 1.0]), np.array([30.0, 30.0])
    assert "13.7 rad/s" in gains_cut({"reasons": [speed]}, need, effort)
    assert gains_cut({"reasons": [speed, left]}, need, effort) is None


# (rated by the file itself for the URDF's 40 N·m: tune keeps them, tests/test_tune_sizing.py rates inherited ones)
SIZED = "[motors]\nsize_from_urdf = true\nvoltage_limit = 48.0\nrated_torque = 40.0\n" + QUIET + "coulomb_friction = 0.0\nviscous_friction = 0.0\n"


def _sized(tmp_path, masses) -> object:
    write_planar_arm(PlanarArmSpec(lengths=(0.6, 0.4, 0.35), masses=masses, radius=0.01, name="sized"),
                     tmp_path / "sized.urdf")
    (tmp_path / "sized.toml").write_text('extends = "paper"\nname = "sized"\n[robot]\nurdf = "sized.urdf"\n'
                                         + SIZED)
    return load_scenario(tmp_path / "sized.toml")


def test_the_step_resolves_a_light_joint_on_a_motor_sized_for_its_effort(tmp_path):
    # a 10 g last link on a motor sized for 40 N·m: K_m k_v / L against its inertia is a fast, lightly damped mode
    light = _sized(tmp_path, (3.6, 2.6, 0.01))
    setup = build(light)
    path = path_configurations(setup)
    m = setup.system.plant.values.motors
    inverse = np.max([np.diag(np.linalg.inv(setup.true_model.mass_matrix(q))) for q in path], axis=0)
    omega = float(np.max(np.sqrt(m.torque_constant * m.back_emf_constant * inverse / m.inductance)))
    # the same mode from the one-joint system's eigenvalues, L İ = −R I − k_v q̇, J q̈ = K_m I
    j = int(np.argmax(inverse))
    A = np.array([[0.0, inverse[j] * m.torque_constant[j]], [-m.back_emf_constant[j] / m.inductance[j],
                                                             -m.resistance[j] / m.inductance[j]]])
    assert omega == pytest.approx(float(np.sqrt(np.prod(np.abs(np.linalg.eigvals(A))))), rel=1e-6)
    (choice,) = [c for c in tune(light).choices if c.key == "simulation.dt"]
    assert "electromechanical mode" in choice.reason and "joint3" in choice.reason
    assert omega * choice.value <= 0.2 * 2.785 < omega * 2.5 * choice.value
    heavy = _sized(tmp_path, (3.6, 2.6, 2.0))
    assert "electromechanical" not in " ".join(c.reason for c in tune(heavy).choices if c.key == "simulation.dt")


def test_a_reference_whose_own_path_takes_a_joint_past_its_limits_is_said(tmp_path):
    narrow = prepare(_arm(tmp_path, "[initial]\nq_guess = [0.3, 0.6, 0.5]\n", joint_limit=0.9))
    setup = build(narrow.scenario)
    path = path_configurations(setup)
    j = int(np.argmax(np.max(np.abs(path), axis=0)))  # the joint the path takes farthest (the limits are ±0.9)
    assert np.max(np.abs(path[:, j])) > 0.9  # the premise, from the path itself
    name = setup.true_model.joint_names[j]
    (note,) = [n for n in narrow.notes if n.startswith(f"the reference itself takes {name} to ")]
    assert "against its URDF limits [-0.9, 0.9]" in note
    # held out by no subtask only where the path's span exceeds the joint's whole range (around its own axis)
    assert (name in narrow.outside) == (np.ptp(path[:, j]) > 1.8)
    wide = prepare(_arm(tmp_path, "[initial]\nq_guess = [0.3, 0.6, 0.5]\n", joint_limit=3.1))
    assert not wide.outside and not [n for n in wide.notes if "the reference itself takes" in n]
