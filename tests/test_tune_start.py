"""tune's start and reach (issue 24, item 5): a start guess outside the URDF's limits is named
first and projected inside; a reference that leaves the reach is said by how much, with a
centre that fits. Each rule on a hand-written arm that triggers it and one that does not."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from rled_redundant.exceptions import RledError
from rled_redundant.scenario import build, load_scenario
from rled_redundant.tune import path_configurations, prepare, tune
from rled_redundant.tune.reach import INSIDE
from rled_redundant.urdf import PlanarArmSpec, write_planar_arm

LENGTHS = (0.4, 0.35, 0.3, 0.25)   # a 4-link planar arm: its reach is 1.3 m
LIMIT = 1.5                        # [rad] every joint's URDF limit


def _arm(tmp_path, reference: str, q_guess) -> object:
    write_planar_arm(PlanarArmSpec(lengths=LENGTHS, masses=(2.0, 1.5, 1.0, 0.5), joint_limit=LIMIT, name="four"),
                     tmp_path / "four.urdf")
    (tmp_path / "four.toml").write_text(f'''extends = "paper"
name = "four"
[robot]
urdf = "four.urdf"
[reference]
{reference}
[initial]
q_guess = {list(q_guess)}
[plant]
torque_disturbance = {{ frequencies = [1.0], sine = [[0.0], [0.0], [0.0], [0.0]], cosine = [[0.0], [0.0], [0.0], [0.0]] }}
voltage_disturbance = {{ frequencies = [1.0], sine = [[0.0], [0.0], [0.0], [0.0]], cosine = [[0.0], [0.0], [0.0], [0.0]] }}
''')
    return load_scenario(tmp_path / "four.toml")


INSIDE_REACH = "center = [0.8, 0.3]\namplitude = [0.15, 0.15]"
GUESS = (0.3, 0.6, 0.5, 0.4)


def test_a_start_guess_outside_the_limits_is_named_and_projected_inside(tmp_path):
    scenario = _arm(tmp_path, INSIDE_REACH, (0.3, 1.8, 0.5, -1.7))
    prepared = prepare(scenario)
    choice = prepared.choices[0]  # (the paper's friction, inherited, may be questioned after it)
    assert choice.key == "initial.q_guess"
    margin = INSIDE * 2 * LIMIT
    np.testing.assert_allclose(choice.value, [0.3, LIMIT - margin, 0.5, -LIMIT + margin], rtol=1e-5)
    assert "joint2 = 1.8 rad outside its URDF limits [-1.5, 1.5]" in choice.reason and "joint4 = -1.7" in choice.reason
    assert "joint1" not in choice.reason and "joint3" not in choice.reason
    assert prepared.said()[0].startswith("initial.q_guess = [")  # said before anything else
    tuned = tune(scenario, prepared=prepared)
    assert tuned.choices[0] == choice  # the first choice, and the file's
    assert tuned.scenario.initial.q_guess == pytest.approx(choice.value)


def test_a_start_guess_inside_the_limits_is_kept(tmp_path):
    scenario = _arm(tmp_path, INSIDE_REACH, GUESS)
    assert "initial.q_guess" not in {c.key for c in prepare(scenario).choices}
    assert "initial.q_guess" not in {c.key for c in tune(scenario).choices}


def test_a_reference_that_leaves_the_reach_says_by_how_much_and_a_centre_that_fits(tmp_path):
    # x = 1.2 + 0.2 cos(0.5 t + π), y = 0.2 cos t: it starts within 1.02 m, reaches 1.41 m at t = 2π
    scenario = _arm(tmp_path, "center = [1.2, 0.0]\namplitude = [0.2, 0.2]\nfrequency = [0.5, 1.0]\n"
                              f"phase = [{math.pi}, 0.0]", GUESS)
    setup = build(scenario)
    with pytest.raises(RledError) as caught:
        path_configurations(setup)
    message = str(caught.value)
    assert "\n" not in message and "leaves the arm's reach" in message
    # the worst miss is that of the farthest sample (10 s over 59 intervals) from the 1.3 m the arm reaches
    times = np.linspace(0.0, 10.0, 60)
    farthest = max(math.hypot(1.2 + 0.2 * math.cos(0.5 * t + math.pi), 0.2 * math.cos(t)) for t in times)
    miss = float(re.search(r"z_d is ([0-9.]+) m from the nearest point", message).group(1))
    assert miss == pytest.approx(farthest - sum(LENGTHS), rel=1e-2)
    centre = re.search(r"reference\.center = \[([^\]]+)\]", message)
    assert centre, message
    moved = [float(x) for x in centre.group(1).split(",")]
    assert moved[0] < 1.2 - miss  # towards the base, by more than the miss
    fitted = build(scenario.replace(**{"reference.center": moved}))
    assert len(path_configurations(fitted)) == 60  # the whole path is reached


def test_a_reference_inside_the_reach_has_its_path(tmp_path):
    setup = build(_arm(tmp_path, INSIDE_REACH, GUESS))
    path = path_configurations(setup)
    reached = [setup.true_model.task_position(q) for q in path]
    ref = setup.system.reference
    targets = [ref.law(t, ref.values).z_d for t in np.linspace(0.0, 10.0, 60)]
    np.testing.assert_allclose(reached, targets, atol=1e-9)


def test_a_guess_of_another_arms_size_is_replaced_by_the_neutral_configuration_inside_the_limits(tmp_path):
    from rled_redundant.scenario import robot_model
    from rled_redundant.tune.inherited import fit_sizes

    scenario = _arm(tmp_path, INSIDE_REACH, GUESS)
    text = (tmp_path / "four.urdf").read_text()  # joint2's range [0, 1.5]: the neutral 0 lies on its lower limit
    bound = f'lower="{-LIMIT}" upper="{LIMIT}"'
    head, rest = text.split(bound, 1)
    (tmp_path / "four.urdf").write_text(head + bound + rest.replace(bound, f'lower="0.0" upper="{LIMIT}"', 1))
    six = scenario.replace(**{"initial.q_guess": [0.0, -1.2, 1.5, -1.9, -1.5708, 0.0]})  # a UR5's, inherited
    (choice,) = [c for c in fit_sizes(six, robot_model(six.robot, six.folder)) if c.key == "initial.q_guess"]
    np.testing.assert_allclose(choice.value, [0.0, INSIDE * LIMIT, 0.0, 0.0], atol=1e-6)
    assert "has 6 entries" in choice.reason and "4 joints" in choice.reason and "joint2 25% of the range" in choice.reason
    (tmp_path / "four.urdf").write_text(text)  # every range symmetric: the neutral configuration as it is
    (kept,) = [c for c in fit_sizes(six, robot_model(six.robot, six.folder)) if c.key == "initial.q_guess"]
    assert kept.value == [0.0, 0.0, 0.0, 0.0] and "of the range inside" not in kept.reason


def _upright(tmp_path) -> object:
    """A 4-joint spatial arm (yaw, then three pitch joints) that stands straight up in its neutral
    configuration, a singularity of the position task; a UR5's guess inherited from ur5_circle."""
    links = ""
    for name, mass, length in (("base", 0.5, 0.05), ("l1", 0.4, 0.1), ("l2", 0.6, 0.25), ("l3", 0.4, 0.2), ("l4", 0.2, 0.15)):
        i = mass * length ** 2 / 12
        links += (f'<link name="{name}"><inertial><origin xyz="0 0 {length / 2}"/><mass value="{mass}"/><inertia '
                  f'ixx="{i:.6g}" ixy="0" ixz="0" iyy="{i:.6g}" iyz="0" izz="1e-4"/></inertial></link>')
    joints = ""
    for name, parent, child, z, axis in (("yaw", "base", "l1", 0.05, "0 0 1"), ("shoulder", "l1", "l2", 0.1, "0 1 0"),
                                         ("elbow", "l2", "l3", 0.25, "0 1 0"), ("wrist", "l3", "l4", 0.2, "0 1 0")):
        joints += (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/><origin '
                   f'xyz="0 0 {z}"/><axis xyz="{axis}"/><limit lower="-2.5" upper="2.5" effort="20" velocity="3"/></joint>')
    (tmp_path / "upright.urdf").write_text(f'<?xml version="1.0"?><robot name="upright">{links}<link name="tool"/>{joints}'
                                           '<joint name="t" type="fixed"><parent link="l4"/><child link="tool"/><origin '
                                           'xyz="0 0 0.15"/></joint></robot>')
    (tmp_path / "upright.toml").write_text('extends = "ur5_circle"\nname = "upright"\n[robot]\nurdf = "upright.urdf"\n'
                                           'tip_frame = "tool"\n[reference]\nradius = 0.05\nnormal = [0.0, 0.0, 1.0]\n'
                                           'center = [-0.05, 0.0, 0.0]\n')
    return load_scenario(tmp_path / "upright.toml")


@pytest.mark.slow  # (inverse kinematics along the path from several guesses: about 4 s)
def test_a_replaced_guess_from_which_the_reference_leaves_the_reach_gives_way_to_the_next(tmp_path):
    scenario = _upright(tmp_path)
    choice = next(c for c in prepare(scenario).choices if c.key == "initial.q_guess")
    assert "has 6 entries, for another arm, and this one has 4 joints" in choice.reason
    assert "tried after the neutral configuration" in choice.reason and "det(J Jᵀ) = 0" in choice.reason
    assert np.all(np.abs(choice.value) > 0.1)  # bent: not the neutral configuration, straight up
    kept = _arm(tmp_path, INSIDE_REACH, (0.1, 0.2)).replace(**{"initial.q_guess": [0.1, 0.2]})
    first = next(c for c in prepare(kept).choices if c.key == "initial.q_guess")  # the neutral reaches the path
    assert first.value == [0.0, 0.0, 0.0, 0.0] and "leaves the reach" not in first.reason
