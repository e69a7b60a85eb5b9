"""Other arms through scenario files — the Franka Panda (position and full pose), the UR5,
a generated planar 4R: every shipped scenario runs and tracks, the full-pose task's errors
and references are exact, subtasks work on the Panda, errors name what is wrong.

Short horizons throughout (a few tenths of a second of simulated time, interpreted)."""

from __future__ import annotations

import importlib.util
import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from rled_redundant import metrics
from rled_redundant.controllers import pose_task
from rled_redundant.controllers.task_space import task_space
from rled_redundant.exceptions import (
    FrameNotFoundError, ParameterError, ScenarioError, SingularConfigurationError, UnsupportedRobotError,
)
from rled_redundant.model import RobotModel, known_terms
from rled_redundant.redundancy import SUBTASKS, JointLimitsSpec, ManipulabilitySpec, Subtask, manipulability
from rled_redundant.reference import (
    CircleSpec, OrientationSpec, PoseValues, Reference, circle_values, exp_turning, orientation_values, pose_circle,
)
from rled_redundant.rotations import exp_so3, hat, left_jacobian_inverse, log_so3, rpy_matrix
from rled_redundant.scenario import build, load_scenario, run, shipped_scenarios
from rled_redundant.userlaws import load_file

ENGINE = "interpreted"
ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "src" / "rled_redundant" / "scenarios"
ARMS = ["planar_4r", "panda_circle", "panda_pose", "ur5_circle"]
FINGERS = ("panda_finger_joint1", "panda_finger_joint2")
READY = np.array([0.0, -0.7854, 0.0, -2.3562, 0.0, 1.5708, 0.7854])
SHORT = 0.3  # [s] of each arm's run


def central_difference(f, x: float, h: float = 1e-5):
    return (-f(x + 2 * h) + 8 * f(x + h) - 8 * f(x - h) + f(x - 2 * h)) / (12 * h)


@pytest.fixture(scope="module")
def short_runs():
    """Each arm's scenario over 0.3 s, run once for the module."""
    cache = {}

    def get(name: str):
        if name not in cache:
            cache[name] = run(load_scenario(name).replace(**{"simulation.horizon": SHORT}), engine=ENGINE)
        return cache[name]

    return get


@pytest.fixture(scope="module")
def panda_position() -> RobotModel:
    return RobotModel.from_urdf("panda", "panda_hand", "position", gravity=(0, 0, -9.81), locked_joints=FINGERS)


@pytest.fixture(scope="module")
def panda_pose() -> RobotModel:
    return RobotModel.from_urdf("panda", "panda_hand", "pose", gravity=(0, 0, -9.81), locked_joints=FINGERS)


def first_sample(scenario) -> dict:
    results = run(scenario.replace(**{"simulation.horizon": scenario.simulation.dt}), engine=ENGINE)
    return {name: results[name][0] for name in results.signals}


# ---- every shipped arm


def test_the_arms_ship_as_package_data():
    assert set(ARMS) | {"paper"} <= set(shipped_scenarios())


@pytest.mark.parametrize("name", ARMS)
def test_shipped_scenario_loads_by_name_and_by_path(name):
    by_name = load_scenario(name)
    assert by_name == load_scenario(SCENARIOS / f"{name}.toml")
    assert by_name.name == name


@pytest.mark.parametrize("name, n, m", [("planar_4r", 4, 2), ("panda_circle", 7, 3), ("panda_pose", 7, 6),
                                        ("ur5_circle", 6, 3)])
def test_shipped_scenario_runs_on_the_path_without_divergence(name, n, m, short_runs):
    results = short_runs(name)
    assert results.completed, results.status
    assert results.final_time == pytest.approx(SHORT)
    assert results["q"].shape[1] == n and results["e"].shape[1] == m
    e = np.linalg.norm(results["e"], axis=1)
    assert e[0] < 1e-9            # starts on the path
    assert e.max() < 0.03         # [m, rad]; measured 1.2–5.5 mm over 0.1 s
    assert np.all(np.isfinite(results["U"])) and np.all(np.isfinite(results["I"]))


@pytest.mark.parametrize("name", ["panda_circle", "panda_pose", "ur5_circle"])
def test_urdf_sized_motors_stay_within_their_supply_and_peak_current(name, short_runs):
    results = short_runs(name)
    assert not results.peaks["at_voltage_limit"].any()     # over every step
    assert results.peaks["U"].max() < 48.0 and results.peaks["I"].max() < 10.0


def test_the_panda_tracks_its_circle(short_runs):
    results = short_runs("panda_circle")
    assert metrics.l2_norm(results["e"], results.t) < 5e-3     # measured 1.7 mm over 0.2 s
    radius = np.linalg.norm(results["z_d"] - results["z_d"].mean(axis=0), axis=1)
    assert radius.max() < 0.1 + 1e-9                            # a circle of radius 0.1 m
    np.testing.assert_allclose(results["z_d"][:, 2], results["z_d"][0, 2], atol=1e-12)   # horizontal


def test_panda_error_from_an_offset_start_decreases():
    s = load_scenario("panda_circle").replace(**{"simulation.horizon": 0.4, "initial.kind": "rest_offset",
                                                  "initial.offset": 0.02})
    results = run(s, engine=ENGINE)
    assert results.completed, results.status
    e, t = np.linalg.norm(results["e"], axis=1), results.t
    assert e[0] == pytest.approx(0.02, rel=1e-6)
    assert e[t >= 0.1][0] < 0.6 * e[0]            # measured 0.0093 / 0.02
    assert e[t >= 0.2].max() < 5e-3                # measured 2.5 mm
    assert e[-1] < 0.25 * e[0]


# ---- rotations and the full-pose task


@pytest.mark.parametrize("angle", [0.0, 1e-7, 1e-3, 0.4, 2.0, math.pi - 1e-5, math.pi])
def test_log_inverts_exp_and_matches_pinocchio(angle, rng):
    axis = rng.normal(size=3)
    phi = angle * axis / np.linalg.norm(axis)
    R = exp_so3(phi)
    np.testing.assert_allclose(R, pin.exp3(phi), atol=1e-14)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    back = log_so3(R)
    np.testing.assert_allclose(exp_so3(back), R, atol=1e-9)
    if angle < math.pi - 1e-3:
        np.testing.assert_allclose(back, phi, atol=1e-9)


def test_log_of_a_hand_pointing_down_is_a_rotation_by_pi():
    R = np.diag([1.0, -1.0, -1.0])
    phi = log_so3(R)
    assert np.linalg.norm(phi) == pytest.approx(math.pi)
    np.testing.assert_allclose(exp_so3(phi), R, atol=1e-12)


def test_left_jacobian_inverse_maps_angular_velocity_to_the_rotation_vector_rate(rng):
    phi, omega = rng.normal(size=3), rng.normal(size=3)
    phi *= 1.3 / np.linalg.norm(phi)
    R = exp_so3(phi)
    rate = central_difference(lambda s: log_so3(exp_so3(s * omega) @ R), 0.0)  # Ṙ = [ω]× R
    np.testing.assert_allclose(left_jacobian_inverse(phi) @ omega, rate, atol=1e-8)
    np.testing.assert_allclose(left_jacobian_inverse(phi) @ phi, phi, atol=1e-14)


def test_rpy_matrix_is_the_urdf_convention():
    roll, pitch, yaw = 0.3, -0.7, 1.9
    np.testing.assert_allclose(rpy_matrix(roll, pitch, yaw), pin.rpy.rpyToMatrix(roll, pitch, yaw), atol=1e-14)


def turning_pose_values() -> PoseValues:
    circle = CircleSpec(center=(0.3, 0.1, 0.5), radius=0.1, frequency=0.25, normal=(1.0, 0.0, 1.0))
    orientation = OrientationSpec(orientation=(math.pi, 0.1, 0.3), rotation_axis=(0.2, -1.0, 0.5),
                                  rotation_rate=0.1, rotation_amplitude=0.3, rotation_frequency=0.2)
    return PoseValues(position=circle_values(circle), orientation=orientation_values(orientation, None))


@pytest.mark.parametrize("t", [0.0, 0.7, 2.3, 6.1])
def test_pose_reference_derivatives_match_finite_differences(t):
    p = turning_pose_values()
    ref = pose_circle(t, p)
    np.testing.assert_allclose(ref.z_d_dot, central_difference(lambda s: pose_circle(s, p).z_d, t), atol=1e-9)
    np.testing.assert_allclose(ref.z_d_ddot, central_difference(lambda s: pose_circle(s, p).z_d_dot, t), atol=1e-9)
    # the orientation coordinates are the rotation vector of R_d relative to R_0 about a fixed axis:
    # their rate is the world angular velocity of R_d
    R_d = exp_turning(t, p.orientation)
    np.testing.assert_allclose(exp_so3(ref.z_d[3:]) @ p.orientation.rotation, R_d, atol=1e-12)
    np.testing.assert_allclose(central_difference(lambda s: exp_turning(s, p.orientation), t),
                               hat(ref.z_d_dot[3:]) @ R_d, atol=1e-9)
    np.testing.assert_allclose(np.cross(ref.z_d[3:], p.orientation.axis), 0.0, atol=1e-15)


def test_a_fixed_orientation_stays_at_r0():
    R0 = rpy_matrix(0.2, -0.4, 1.0)
    p = PoseValues(position=circle_values(CircleSpec(center=(0.3, 0.0, 0.5), radius=0.05, frequency=0.5)),
                   orientation=orientation_values(OrientationSpec(), R0))
    for t in (0.0, 1.0, 5.0):
        ref = pose_circle(t, p)
        np.testing.assert_allclose(exp_turning(t, p.orientation), R0, atol=1e-15)
        assert not ref.z_d[3:].any() and not ref.z_d_dot[3:].any() and not ref.z_d_ddot[3:].any()
        assert ref.z_d.size == 6


class _Rotation:
    def __init__(self, R0):
        self.rotation = R0


def pose_ref(z_d, z_d_dot=np.zeros(6)):
    return Reference(z_d=np.asarray(z_d, dtype=float), z_d_dot=np.asarray(z_d_dot, dtype=float), z_d_ddot=np.zeros(6))


def test_rotation_error_is_zero_when_the_hand_has_the_desired_orientation(panda_pose, rng):
    q, v = READY + rng.normal(scale=0.1, size=7), rng.normal(size=7)
    known = known_terms(panda_pose, q, v)
    dzd = rng.normal(size=6)
    task = pose_task(known, pose_ref(np.concatenate([known.p, np.zeros(3)]), dzd), v, _Rotation(known.R))
    np.testing.assert_allclose(task.e, 0.0, atol=1e-12)
    np.testing.assert_allclose(task.z[3:], 0.0, atol=1e-12)
    np.testing.assert_allclose(task.e_dot, dzd - known.J6 @ v, atol=1e-14)


def test_rotation_error_is_the_rotation_vector_from_the_hand_to_the_desired_orientation(panda_pose, rng):
    q = READY + rng.normal(scale=0.1, size=7)
    known = known_terms(panda_pose, q, np.zeros(7))
    phi = np.array([0.2, -0.5, 0.3])
    # R_d = exp(φ) R: either as the reference's R_0, or as its coordinates relative to R_0 = R
    for z_o, R0 in ((np.zeros(3), exp_so3(phi) @ known.R), (phi, known.R)):
        task = pose_task(known, pose_ref(np.concatenate([known.p, z_o])), np.zeros(7), _Rotation(R0))
        np.testing.assert_allclose(task.e[3:], phi, atol=1e-12)
        np.testing.assert_allclose(task.e[:3], 0.0, atol=1e-15)


def test_pose_error_rate_is_exact_and_keeps_the_lyapunov_identity(panda_pose, rng):
    p = turning_pose_values()
    q, v, t = READY + rng.normal(scale=0.2, size=7), rng.normal(scale=0.5, size=7), 1.7

    def task_at(s):
        qs = q + (s - t) * v
        return pose_task(known_terms(panda_pose, qs, v), pose_circle(s, p), v, p.orientation)

    task = task_at(t)
    e_o, rate = task.e[3:], task.e_rate[3:]
    assert np.linalg.norm(e_o) > 0.1  # a real orientation error, not the small-angle case
    np.testing.assert_allclose(task.e_rate, central_difference(lambda s: task_at(s).e, t), atol=1e-8)
    np.testing.assert_allclose(task.e_rate[:3], task.e_dot[:3], atol=1e-15)
    assert e_o @ rate == pytest.approx(e_o @ task.e_dot[3:], rel=1e-12)  # d/dt ½|e_o|² = e_oᵀ(ω_d − ω)


def test_pose_reference_joint_velocity_rate_is_exact(panda_pose, rng):
    """v̇_r (in X̂, eq. 21) is the derivative of v_r along the motion for the pose task."""
    p = turning_pose_values()
    kind = SUBTASKS["joint_limits"]
    values = kind.law_values(JointLimitsSpec(gain=5.0), panda_pose)
    alpha = np.full(6, 10.0)
    q, v, t = READY + rng.normal(scale=0.2, size=7), rng.normal(scale=0.5, size=7), 0.9

    def terms(s):
        qs = q + (s - t) * v
        known = known_terms(panda_pose, qs, v)
        task = pose_task(known, pose_circle(s, p), v, p.orientation)
        return task_space(task, known, Subtask(*kind.law(qs, v, known, values)), v, alpha)

    np.testing.assert_allclose(terms(t).v_r_dot, central_difference(lambda s: terms(s).v_r, t, h=1e-6), atol=1e-6)


def test_panda_pose_starts_on_the_desired_pose_and_turns_the_hand(short_runs):
    setup = build(load_scenario("panda_pose"))
    assert (setup.known_model.m, setup.known_model.n) == (6, 7)
    s = first_sample(setup.scenario)
    np.testing.assert_allclose(s["e"], 0.0, atol=1e-9)
    np.testing.assert_allclose(s["r"], 0.0, atol=1e-9)
    results = short_runs("panda_pose")
    # z_d rows 3: are the rotation from R_d(0): θ = 0.3 sin(2π 0.05 t) about the vertical
    np.testing.assert_allclose(results["z_d"][-1, 3:], [0.0, 0.0, 0.3 * np.sin(2 * np.pi * 0.05 * SHORT)], atol=1e-12)
    assert np.linalg.norm(results["e"][:, 3:], axis=1).max() < 0.02  # [rad]


# ---- subtasks on the Panda


def test_manipulability_gradient_on_the_panda_matches_finite_differences(panda_position, rng):
    kind = SUBTASKS["manipulability"]
    values = kind.law_values(ManipulabilitySpec(gain=5.0), panda_position)
    q, v = READY + rng.normal(scale=0.2, size=7), rng.normal(size=7)

    def g_at(x):
        return kind.law(x, v, known_terms(panda_position, x, v), values)

    g, g_dot = g_at(q)
    eye = np.eye(7)
    fd = np.array([central_difference(lambda s: 5.0 * manipulability(panda_position.jacobian(q + s * eye[k])), 0.0)
                   for k in range(7)])
    np.testing.assert_allclose(g, fd, atol=1e-9)
    np.testing.assert_allclose(g_dot, central_difference(lambda s: g_at(q + s * v)[0], 0.0), atol=1e-8)


def test_joint_limit_avoidance_on_the_panda_pulls_towards_mid_range(panda_position, rng):
    kind = SUBTASKS["joint_limits"]
    values = kind.law_values(JointLimitsSpec(gain=10.0), panda_position)
    q, v = READY.copy(), rng.normal(size=7)
    g, g_dot = kind.law(q, v, known_terms(panda_position, q, v), values)
    mid = 0.5 * (panda_position.lower_limits + panda_position.upper_limits)
    assert np.all(g * (mid - q) >= 0.0) and np.any(g)
    np.testing.assert_allclose(g_dot, central_difference(
        lambda s: kind.law(q + s * v, v, known_terms(panda_position, q + s * v, v), values)[0], 0.0), atol=1e-9)


DRIFT = '''import numpy as np

SEEN = []


def drift(q, v, known, p):
    """Every joint turning at p.rate, as far as the main task lets it."""
    SEEN.append(known.M.copy())
    return np.full(q.size, p.rate), np.zeros(q.size)
'''


@pytest.fixture(scope="module")
def panda_subtask_runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("subtasks")
    (folder / "my_laws.py").write_text(DRIFT)
    base = load_scenario("panda_circle").replace(**{"simulation.horizon": 0.4})
    kinds = {"none": {"kind": "none"}, "manipulability": {"kind": "manipulability", "gain": 50.0},
             "joint_limits": {"kind": "joint_limits", "gain": 50.0}, "mine": None}
    out = {}
    for name, table in kinds.items():
        if name == "mine":  # a law of one's own is found next to the scenario file
            path = folder / "mine.toml"
            path.write_text('extends = "panda_circle"\n[subtask]\nkind = "my_laws.py:drift"\nrate = 0.3\n')
            s = load_scenario(path).replace(**{"simulation.horizon": 0.4})
            out["module"] = load_file(folder / "my_laws.py")
            out["known"] = build(s).known_model
        else:
            s = base.replace(subtask=table)
        out[name] = run(s, engine=ENGINE)
    return out


def _joint_limit_cost(model, q):
    mid, span = 0.5 * (model.lower_limits + model.upper_limits), model.upper_limits - model.lower_limits
    return float(np.sum(((q - mid) / span) ** 2))


@pytest.mark.parametrize("kind", ["manipulability", "joint_limits", "mine"])
def test_each_subtask_on_the_panda_moves_the_null_space_its_way(kind, panda_subtask_runs, panda_position):
    runs = panda_subtask_runs
    results, free = runs[kind], runs["none"]
    assert results.completed and free.completed, (results.status, free.status)
    assert np.linalg.norm(results["e"], axis=1).max() < 5e-3  # the main task does not suffer
    q, q_free = results["q"][-1], free["q"][-1]
    if kind == "manipulability":
        assert manipulability(panda_position.jacobian(q)) > manipulability(panda_position.jacobian(q_free))
    elif kind == "joint_limits":
        assert _joint_limit_cost(panda_position, q) < _joint_limit_cost(panda_position, q_free)
    else:  # the null-space velocity follows g: e_N = (I − J⁺J)(g − q̇) is small beside (I − J⁺J) g
        J = panda_position.jacobian(q)
        N = np.eye(7) - np.linalg.pinv(J) @ J
        assert np.linalg.norm(results["e_N"][-1]) < 0.2 * np.linalg.norm(N @ results["g"][-1])
        np.testing.assert_array_equal(results["g"], 0.3)
        assert results.config["scenario"]["subtask"] == {"kind": "my_laws.py:drift", "rate": 0.3, "gain": 10.0}


def test_a_subtask_of_ones_own_sees_the_known_model(panda_subtask_runs):
    seen, known = panda_subtask_runs["module"].SEEN, panda_subtask_runs["known"]
    assert seen
    q = panda_subtask_runs["mine"]["q"][0]
    M_known = known.mass_matrix(q)
    assert any(np.allclose(M, M_known, rtol=1e-12) for M in seen)   # the controller's model, 90 % of the mass
    true = build(load_scenario("panda_circle")).true_model
    assert not any(np.allclose(M, true.mass_matrix(q), rtol=1e-3) for M in seen)


# ---- clear errors


def test_a_missing_tip_frame_lists_the_frames():
    with pytest.raises(FrameNotFoundError, match="Tip frame 'hand' is not in panda.*panda_hand"):
        build(load_scenario("panda_circle").replace(**{"robot.tip_frame": "hand"}))


def test_a_task_without_redundancy_says_so_and_runs_when_allowed():
    s = load_scenario("ur5_circle").replace(**{"robot.task": "pose", "subtask": {"kind": "none"}})
    with pytest.raises(UnsupportedRobotError, match="no redundancy.*robot.allow_no_redundancy"):
        build(s)
    results = run(s.replace(**{"robot.allow_no_redundancy": True, "simulation.horizon": 0.05}), engine=ENGINE)
    assert results.completed and results["e"].shape[1] == 6
    np.testing.assert_allclose(results["e_N"], 0.0, atol=1e-9)  # no null space to move in


FLOATING = """<?xml version="1.0"?>
<robot name="floater">
  <link name="world"/>
  <link name="body"><inertial><mass value="1"/>
    <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="{name}" type="{kind}"><parent link="world"/><child link="body"/></joint>
  <link name="arm"><inertial><origin xyz="0.2 0 0"/><mass value="1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="body"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
</robot>
"""


@pytest.mark.parametrize("kind, name", [("floating", "base"), ("planar", "slider")])
def test_a_floating_base_is_refused_by_name(tmp_path, kind, name):
    path = tmp_path / "floater.urdf"
    path.write_text(FLOATING.format(kind=kind, name=name))
    s = load_scenario("panda_circle").replace(**{"robot.urdf": str(path), "robot.tip_frame": "arm",
                                                 "robot.locked_joints": ()})
    with pytest.raises(UnsupportedRobotError, match=f"Joint '{name}'.*floating or planar base"):
        build(s)


def test_an_unsupported_joint_type_is_refused_by_name():
    s = load_scenario("panda_circle").replace(**{"robot.urdf": "kinova", "robot.tip_frame": "j2s6s200_end_effector",
                                                 "robot.locked_joints": ()})
    with pytest.raises(UnsupportedRobotError, match="j2s6s200_joint_1.*continuous"):
        build(s)


def test_a_singular_start_is_refused_naming_the_configuration():
    s = load_scenario("planar_4r").replace(**{
        "initial.q_guess": (0.0, 0.0, 0.0, 0.0), "reference.relative_to_start": True,
        "reference.center": (-0.2, 0.0), "subtask": {"kind": "none"}})  # z_d(0) is the stretched arm's tip
    with pytest.raises(SingularConfigurationError, match=r"singular at q = \[0\. 0\. 0\. 0\.\].*initial\.q_guess"):
        build(s)


def test_check_regular_accepts_the_panda_ready_pose_and_refuses_a_stretched_arm(panda_position):
    panda_position.check_regular(READY)
    planar = RobotModel.from_urdf("planar_3r")
    with pytest.raises(SingularConfigurationError, match="det"):
        planar.check_regular(np.zeros(3))


def test_a_subtask_that_needs_joint_limits_refuses_an_arm_without_them(tmp_path):
    s = load_scenario("planar_4r").replace(subtask={"kind": "joint_limits", "gain": 1.0})
    build(s)  # the generated arm has limits
    s = load_scenario("ur5_circle").replace(**{"subtask": {"kind": "case3_text"}})
    with pytest.raises((ScenarioError, ParameterError), match=r"case3_text.*n = 6 joints.*kind = 'linear'"):
        build(s)


def _mutated(tmp_path, name: str, old: str, new: str) -> Path:
    text = (SCENARIOS / f"{name}.toml").read_text()
    assert text.count(old) == 1, old
    path = tmp_path / f"{name}.toml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize("name, old, new, message", [
    ("panda_circle", "radius = 0.1 ", "raduis = 0.1 ", r"reference\.raduis.*takes:.*radius"),
    ("panda_circle", "radius = 0.1 ", 'radius = "10 cm" ', r"reference\.radius = '10 cm'.*number in m"),
    ("panda_circle", "frequency = 0.25 ", 'frequency = "0.25 Hz" ', r"reference\.frequency = '0\.25 Hz'.*in Hz"),
    ("panda_circle", "supply_voltage = 48.0 ", 'supply_voltage = "48 V" ', r"motors\.supply_voltage.*in V"),
    ("panda_circle", 'task = "position"', 'task = "positon"', r"robot\.task = 'positon'.*'position'"),
    ("panda_circle", "center = [-0.1, 0.0, 0.0] ", "center = [-0.1, 0.0] ",
     r"reference\.center = \[-0\.1, 0\.0\]: give 3 numbers"),
    ("panda_circle", 'kind = "circle" ', 'kind = "circel" ', r"reference\.kind = 'circel' is not known"),
    ("ur5_circle", "gain = 5.0", "gain = 5.0\nweight = 1.0", r"subtask\.weight"),
    ("panda_pose", "rotation_amplitude = 0.3 ", 'rotation_amplitude = "0.3 rad" ',
     r"reference\.rotation_amplitude = '0\.3 rad'"),
    ("panda_pose", 'task = "pose" ', 'task = "position" ', r"orientation.*robot\.task = 'pose'"),
    ("planar_4r", "K1 = [100.0", "K_1 = [100.0", r"controller\.K_1"),
    ("planar_4r", "K1 = [100.0, 40.0, 10.0, 3.0]", "K1 = [100.0, 40.0, 10.0]", r"controller\.K1 has shape \(3,\)"),
])
def test_scenario_mistakes_in_the_arm_files_name_the_key(tmp_path, name, old, new, message):
    path = _mutated(tmp_path, name, old, new)
    with pytest.raises((ScenarioError, ParameterError), match=message):
        build(load_scenario(path))


def test_a_missing_tip_frame_in_a_file_falls_back_to_the_default_and_lists_the_frames(tmp_path):
    path = _mutated(tmp_path, "panda_circle", 'tip_frame = "panda_hand"\n', "")
    with pytest.raises(FrameNotFoundError, match="Tip frame 'tool' is not in panda.*panda_hand"):
        build(load_scenario(path))


# ---- the README's Python API


def test_readme_python_api_snippet_runs(tmp_path, monkeypatch):
    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("## Python API"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    code = re.sub(r'"simulation\.horizon": [0-9.]+', '"simulation.horizon": 0.2', code)
    if importlib.util.find_spec("meshcat") is None:
        code = "\n".join(line for line in code.splitlines() if "replay" not in line and "export_html" not in line)
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code, "README.md (Python API)", "exec"), namespace)
    assert namespace["results"].completed
    assert (tmp_path / "run.png").is_file()
