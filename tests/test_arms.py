"""Other arms through scenario files: every shipped scenario runs, the Panda tracks, the
full-pose task's errors and references are exact, subtasks work on the Panda, errors name
what is wrong, and the Python API of the README and examples/panda_circle.py run.

Short horizons throughout (a few tenths of a second of simulated time each)."""

from __future__ import annotations

import importlib.util
import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from rled_redundant import metrics
from rled_redundant.controllers.task_space import _pose_errors, task_space_terms
from rled_redundant.exceptions import (
    FrameNotFoundError, ScenarioError, SingularConfigurationError, UnsupportedRobotError,
)
from rled_redundant.model import ModelTerms, RobotModel
from rled_redundant.redundancy import (
    JointLimitAvoidance, ManipulabilityGradient, manipulability, null_projector, pseudo_inverse,
)
from rled_redundant.reference import CircleReference, PoseReference
from rled_redundant.rotations import exp_so3, hat, left_jacobian_inverse, log_so3, rpy_matrix
from rled_redundant.scenario import SubtaskSpec, build, load_scenario, run, shipped_scenarios

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "src" / "rled_redundant" / "scenarios"
ARMS = ["planar_4r", "panda_circle", "panda_pose", "ur5_circle"]
FINGERS = ("panda_finger_joint1", "panda_finger_joint2")
READY = np.array([0.0, -0.7854, 0.0, -2.3562, 0.0, 1.5708, 0.7854])


def central_difference(f, x: float, h: float = 1e-5):
    return (-f(x + 2 * h) + 8 * f(x + h) - 8 * f(x - h) + f(x - 2 * h)) / (12 * h)


@pytest.fixture(scope="module")
def short_runs():
    """Each arm's scenario over 0.3 s, run once for the module."""
    cache = {}

    def get(name: str):
        if name not in cache:
            cache[name] = run(load_scenario(name).replace(**{"simulation.horizon": 0.3}))
        return cache[name]

    return get


@pytest.fixture(scope="module")
def panda_position() -> RobotModel:
    return RobotModel.from_urdf("panda", "panda_hand", "position", gravity=(0, 0, -9.81), locked_joints=FINGERS)


@pytest.fixture(scope="module")
def panda_pose() -> RobotModel:
    return RobotModel.from_urdf("panda", "panda_hand", "pose", gravity=(0, 0, -9.81), locked_joints=FINGERS)


# --- every shipped scenario ------------------------------------------------------------

def test_the_arms_ship_as_package_data():
    assert set(ARMS) | {"paper"} <= set(shipped_scenarios())


@pytest.mark.parametrize("name", ARMS)
def test_shipped_scenario_loads_by_name_and_by_path(name):
    by_name = load_scenario(name)
    assert by_name == load_scenario(SCENARIOS / f"{name}.toml")
    assert by_name.name == name


@pytest.mark.parametrize("name", ARMS)
def test_shipped_scenario_runs_without_divergence(name, short_runs):
    results = short_runs(name)
    assert results.completed, results.status
    assert results.final_time == pytest.approx(0.3)
    e = np.linalg.norm(results["e"], axis=1)
    assert e[0] < 1e-9  # starts on the path
    assert e.max() < 0.03  # [m, rad]
    assert np.all(np.isfinite(results["U"])) and np.all(np.isfinite(results["I"]))


@pytest.mark.parametrize("name", ["panda_circle", "panda_pose", "ur5_circle"])
def test_urdf_sized_motors_stay_within_their_supply_and_peak_current(name, short_runs):
    results = short_runs(name)
    assert not results["voltage_limit_hit"].any()
    assert np.abs(results["U"]).max() < 48.0
    assert np.abs(results["I"]).max() < 10.0


def test_panda_pose_has_six_task_coordinates_and_one_redundant_joint():
    setup = build(load_scenario("panda_pose").replace(**{"simulation.horizon": 0.01}))
    assert (setup.known_model.m, setup.known_model.n) == (6, 7)
    assert isinstance(setup.controller.stage.reference, PoseReference)


def test_cli_runs_a_shipped_arm_by_name(tmp_path, capsys):
    from rled_redundant.cli import main

    assert main(["run", "ur5_circle", "--horizon", "0.05", "--out", str(tmp_path), "--quiet"]) == 0
    assert (tmp_path / "ur5_circle.npz").is_file()
    assert '"status": "completed"' in capsys.readouterr().out


# --- the Panda tracks --------------------------------------------------------------------

def test_panda_on_path_error_stays_within_the_target(short_runs):
    results = short_runs("panda_circle")
    assert metrics.l2_norm(results["e"], results.t) < 5e-3


def test_panda_error_from_an_offset_start_decreases():
    s = load_scenario("panda_circle").replace(**{"simulation.horizon": 0.4, "initial.kind": "rest_offset",
                                                  "initial.offset": 0.02})
    results = run(s)
    assert results.completed, results.status
    e, t = np.linalg.norm(results["e"], axis=1), results.t
    assert e[0] == pytest.approx(0.02, rel=1e-6)
    assert e[t >= 0.1][0] < 0.6 * e[0]
    assert e[t >= 0.2].max() < 5e-3
    assert e[-1] < 0.25 * e[0]


# --- rotations and the full-pose task ------------------------------------------------------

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
    expected = pin.rpy.rpyToMatrix(roll, pitch, yaw)
    np.testing.assert_allclose(rpy_matrix(roll, pitch, yaw), expected, atol=1e-14)


def _turning_pose_reference() -> PoseReference:
    circle = CircleReference(center=(0.3, 0.1, 0.5), radius=0.1, frequency=0.25, normal=(1.0, 0.0, 1.0))
    return PoseReference(position=circle, rotation=rpy_matrix(math.pi, 0.1, 0.3), axis=(0.2, -1.0, 0.5),
                         rate=0.1, amplitude=0.3, frequency=0.2)


@pytest.mark.parametrize("t", [0.0, 0.7, 2.3, 6.1])
def test_pose_reference_derivatives_match_finite_differences(t):
    ref = _turning_pose_reference()
    z, dz, ddz = ref.sample(t)
    np.testing.assert_allclose(dz, central_difference(lambda s: ref.sample(s)[0], t), atol=1e-9)
    np.testing.assert_allclose(ddz, central_difference(lambda s: ref.sample(s)[1], t), atol=1e-9)
    R, w, dw = ref.orientation(t)
    Rdot = central_difference(lambda s: ref.orientation(s)[0], t)
    np.testing.assert_allclose(Rdot, hat(w) @ R, atol=1e-9)  # ω_d is the world angular velocity of R_d
    np.testing.assert_allclose(dw, central_difference(lambda s: ref.orientation(s)[1], t), atol=1e-9)
    np.testing.assert_allclose(dz[3:], w, atol=1e-15)
    np.testing.assert_allclose(ddz[3:], dw, atol=1e-15)
    np.testing.assert_allclose(exp_so3(z[3:]) @ ref.rotation, R, atol=1e-12)


def test_fixed_orientation_stays_at_r0():
    R0 = rpy_matrix(0.2, -0.4, 1.0)
    ref = PoseReference(position=CircleReference(center=(0.3, 0.0, 0.5), radius=0.05, frequency=0.5), rotation=R0)
    for t in (0.0, 1.0, 5.0):
        R, w, dw = ref.orientation(t)
        np.testing.assert_allclose(R, R0, atol=1e-15)
        assert not w.any() and not dw.any()
    assert ref.dimension == 6 and ref.to_dict()["kind"] == "pose"


def _terms_at(model: RobotModel, q, v) -> ModelTerms:
    return model.evaluate(q, v, dynamics=False)


def test_rotation_error_is_zero_when_the_hand_has_the_desired_orientation(panda_pose, rng):
    q, v = READY + rng.normal(scale=0.1, size=7), rng.normal(size=7)
    mt = _terms_at(panda_pose, q, v)
    ref = PoseReference(position=CircleReference(center=mt.z, radius=0.1, frequency=0.25), rotation=mt.rotation)
    zd, dzd, _ = ref.sample(0.0)
    z, e, edot, _ = _pose_errors(mt, ref, zd, dzd, mt.J, v)
    np.testing.assert_allclose(e[3:], 0.0, atol=1e-12)
    np.testing.assert_allclose(z[3:], 0.0, atol=1e-12)
    np.testing.assert_allclose(edot, dzd - mt.J @ v, atol=1e-15)


def test_rotation_error_is_the_rotation_vector_from_the_hand_to_the_desired_orientation(panda_pose, rng):
    q = READY + rng.normal(scale=0.1, size=7)
    mt = _terms_at(panda_pose, q, np.zeros(7))
    phi = np.array([0.2, -0.5, 0.3])
    ref = PoseReference(position=CircleReference(center=mt.z, radius=0.1, frequency=0.25),
                        rotation=exp_so3(phi) @ mt.rotation)  # R_d = exp(φ) R
    zd, dzd, _ = ref.sample(0.0)
    _, e, _, _ = _pose_errors(mt, ref, zd, dzd, mt.J, np.zeros(7))
    np.testing.assert_allclose(e[3:], phi, atol=1e-12)


def test_pose_error_rate_is_exact_and_keeps_the_lyapunov_identity(panda_pose, rng):
    ref = _turning_pose_reference()
    q, v, t = READY + rng.normal(scale=0.2, size=7), rng.normal(scale=0.5, size=7), 1.7

    def errors(s):
        qs = q + (s - t) * v
        mt = _terms_at(panda_pose, qs, v)
        zd, dzd, _ = ref.sample(s)
        return _pose_errors(mt, ref, zd, dzd, mt.J, v)

    _, e, edot, e_rate = errors(t)
    assert np.linalg.norm(e[3:]) > 0.1  # a real orientation error, not the small-angle case
    np.testing.assert_allclose(e_rate, central_difference(lambda s: errors(s)[1], t), atol=1e-8)
    np.testing.assert_allclose(e_rate[:3], edot[:3], atol=1e-15)
    assert e[3:] @ e_rate[3:] == pytest.approx(e[3:] @ edot[3:], rel=1e-12)  # d/dt ½|e_o|² = e_oᵀ(ω_d − ω)


def test_pose_reference_joint_velocity_rate_is_exact(panda_pose, rng):
    """v̇_r (in X̂, eq. 21) is the derivative of v_r along the motion for the pose task."""
    ref = _turning_pose_reference()
    sub = JointLimitAvoidance(gain=5.0)
    alpha = np.full(6, 10.0)
    q, v, t = READY + rng.normal(scale=0.2, size=7), rng.normal(scale=0.5, size=7), 0.9

    def terms(s):
        return task_space_terms(panda_pose, ref, sub, alpha, s, q + (s - t) * v, v)

    np.testing.assert_allclose(terms(t).vr_dot, central_difference(lambda s: terms(s).vr, t, h=1e-6), atol=1e-6)


def test_panda_pose_starts_on_the_desired_pose():
    setup = build(load_scenario("panda_pose"))
    c, x0 = setup.controller, setup.x0
    out = c.evaluate(0.0, x0[:7], x0[7:14], x0[14:], c.initial_state(0.0, x0[:7], x0[7:14], x0[14:]), True)
    np.testing.assert_allclose(out.signals["e"], 0.0, atol=1e-9)
    np.testing.assert_allclose(out.signals["r"], 0.0, atol=1e-9)


def test_panda_pose_run_turns_the_hand_with_the_reference(short_runs):
    results = short_runs("panda_pose")
    # z_d rows 3: are the rotation from R_d(0): 0.1 rad/s about the vertical
    np.testing.assert_allclose(results["z_d"][-1, 3:], [0.0, 0.0, 0.1 * 0.3], atol=1e-12)
    assert np.linalg.norm(results["e"][:, 3:], axis=1).max() < 0.02  # [rad]


# --- subtasks on the Panda -----------------------------------------------------------------

def test_manipulability_gradient_on_the_panda_matches_finite_differences(panda_position, rng):
    sub = ManipulabilityGradient(gain=5.0)
    q, v = READY + rng.normal(scale=0.2, size=7), rng.normal(size=7)
    g, gdot = sub.evaluate(panda_position, q, v)
    eye = np.eye(7)
    fd = np.array([central_difference(lambda s: 5.0 * manipulability(panda_position.jacobian(q + s * eye[k])), 0.0)
                   for k in range(7)])
    np.testing.assert_allclose(g, fd, atol=1e-9)
    np.testing.assert_allclose(gdot, central_difference(lambda s: sub.evaluate(panda_position, q + s * v, v)[0], 0.0),
                               atol=1e-8)


def test_joint_limit_avoidance_on_the_panda_pulls_towards_mid_range(panda_position, rng):
    sub = JointLimitAvoidance(gain=10.0)
    q, v = READY.copy(), rng.normal(size=7)
    g, gdot = sub.evaluate(panda_position, q, v)
    mid = 0.5 * (panda_position.lower_limits + panda_position.upper_limits)
    assert np.all(g * (mid - q) >= 0.0) and np.any(g)
    np.testing.assert_allclose(gdot, central_difference(lambda s: sub.evaluate(panda_position, q + s * v, v)[0], 0.0),
                               atol=1e-9)


def _go_home(model, q, v):
    """A user's subtask: pull the joints towards the ready pose, g = −2 (q − q_ready)."""
    return -2.0 * (q - READY), -2.0 * v


def _drift(model, q, v):
    """A user's subtask: turn every joint at 0.3 rad/s, as far as the main task lets them."""
    return np.full(q.size, 0.3), np.zeros(q.size)


@pytest.fixture(scope="module")
def panda_subtask_runs():
    base = load_scenario("panda_circle").replace(**{"simulation.horizon": 0.4})
    specs = {"none": SubtaskSpec(kind="none"), "manipulability": SubtaskSpec(kind="manipulability", gain=50.0),
             "joint_limits": SubtaskSpec(kind="joint_limits", gain=50.0),
             "callable": SubtaskSpec(kind="callable", function=_drift)}
    return {k: run(replace(base, subtask=s)) for k, s in specs.items()}


def _joint_limit_cost(model, q):
    mid, span = 0.5 * (model.lower_limits + model.upper_limits), model.upper_limits - model.lower_limits
    return float(np.sum(((q - mid) / span) ** 2))


@pytest.mark.parametrize("kind", ["manipulability", "joint_limits", "callable"])
def test_each_subtask_on_the_panda_moves_the_null_space_its_way(kind, panda_subtask_runs, panda_position):
    runs = panda_subtask_runs
    results, free = runs[kind], runs["none"]
    assert results.completed and free.completed
    assert np.linalg.norm(results["e"], axis=1).max() < 5e-3  # the main task does not suffer
    q, q_free = results["q"][-1], free["q"][-1]
    if kind == "manipulability":
        assert manipulability(panda_position.jacobian(q)) > manipulability(panda_position.jacobian(q_free))
    elif kind == "joint_limits":
        assert _joint_limit_cost(panda_position, q) < _joint_limit_cost(panda_position, q_free)
    else:  # the null-space velocity follows g: e_N = (I − J⁺J)(g − q̇) is small beside (I − J⁺J) g
        J = panda_position.jacobian(q)
        Ng = null_projector(J, pseudo_inverse(J)) @ results["g"][-1]
        assert np.linalg.norm(results["e_N"][-1]) < 0.2 * np.linalg.norm(Ng)
        np.testing.assert_allclose(results["g"], 0.3, atol=0.0)
        assert results.config["controller"]["subtask"] == {"kind": "callable", "label": "_drift"}


def test_a_callable_subtask_in_the_python_api_sees_the_known_model(tmp_path):
    seen = []

    def spy(model, q, v):
        seen.append(model)
        return _go_home(model, q, v)

    s = load_scenario("panda_circle").replace(**{"simulation.horizon": 0.002})
    results = run(replace(s, subtask=SubtaskSpec(kind="callable", function=spy)))
    assert results.completed and seen and all(m.n == 7 for m in seen)
    np.testing.assert_allclose(results["g"], -2.0 * (results["q"] - READY), atol=1e-12)
    assert "spy" in results.config["scenario"]["subtask"]["function"]
    assert results.save(tmp_path / "callable.npz").is_file()  # the configuration stays JSON


def test_a_callable_subtask_needs_a_function():
    with pytest.raises(ScenarioError, match="subtask.function"):
        SubtaskSpec(kind="callable").build()
    with pytest.raises(ScenarioError, match="kind = 'callable'"):
        SubtaskSpec(kind="manipulability", function=_go_home).build()


# --- clear errors ------------------------------------------------------------------------

def test_missing_tip_frame_lists_the_frames():
    with pytest.raises(FrameNotFoundError, match="Tip frame 'hand' is not in panda.*panda_hand"):
        build(load_scenario("panda_circle").replace(**{"robot.tip_frame": "hand"}))


def test_a_task_without_redundancy_says_so_and_runs_when_allowed():
    s = load_scenario("ur5_circle").replace(**{"robot.task": "pose", "subtask.kind": "none"})
    with pytest.raises(UnsupportedRobotError, match="no redundancy.*robot.allow_no_redundancy"):
        build(s)
    results = run(s.replace(**{"robot.allow_no_redundancy": True, "simulation.horizon": 0.05}))
    assert results.completed and results["e"].shape[1] == 6


FLOATING = """<?xml version="1.0"?>
<robot name="floater">
  <link name="world"/>
  <link name="body"><inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="{name}" type="{kind}"><parent link="world"/><child link="body"/></joint>
  <link name="arm"><inertial><origin xyz="0.2 0 0"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="body"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
</robot>
"""


@pytest.mark.parametrize("kind, name, message", [("floating", "base", "floating or planar base"),
                                                 ("planar", "slider", "floating or planar base")])
def test_a_floating_base_is_refused_by_name(tmp_path, kind, name, message):
    path = tmp_path / "floater.urdf"
    path.write_text(FLOATING.format(kind=kind, name=name))
    s = load_scenario("panda_circle").replace(**{"robot.urdf": str(path), "robot.tip_frame": "arm",
                                                 "robot.locked_joints": ()})
    with pytest.raises(UnsupportedRobotError, match=f"Joint '{name}'.*{message}"):
        build(s)


def test_an_unsupported_joint_type_is_refused_by_name():
    s = load_scenario("panda_circle").replace(**{"robot.urdf": "kinova", "robot.tip_frame": "j2s6s200_end_effector",
                                                 "robot.locked_joints": ()})
    with pytest.raises(UnsupportedRobotError, match="j2s6s200_joint_1.*continuous"):
        build(s)


def test_a_singular_start_is_refused_naming_the_configuration():
    s = load_scenario("planar_4r").replace(**{
        "initial.q_guess": (0.0, 0.0, 0.0, 0.0), "reference.relative_to_start": True,
        "reference.center": (-0.2, 0.0), "subtask.kind": "none"})  # z_d(0) is the stretched arm's tip
    with pytest.raises(SingularConfigurationError, match=r"singular at q = \[0\. 0\. 0\. 0\.\].*initial\.q_guess"):
        build(s)


def test_check_regular_accepts_the_panda_ready_pose_and_refuses_a_stretched_arm(panda_position):
    panda_position.check_regular(READY)
    planar = RobotModel.from_urdf("planar_3r")
    with pytest.raises(SingularConfigurationError, match="det"):
        planar.check_regular(np.zeros(3))


def _mutated(tmp_path, name: str, old: str, new: str) -> Path:
    text = (SCENARIOS / f"{name}.toml").read_text()
    assert text.count(old) == 1, old
    path = tmp_path / f"{name}.toml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize("name, old, new, message", [
    ("panda_circle", "radius = 0.1 ", "raduis = 0.1 ", r"reference\.raduis.*takes:.*radius"),
    ("panda_circle", "radius = 0.1 ", 'radius = "10 cm" ', r"reference\.radius = '10 cm'.*number in m"),
    ("panda_circle", "frequency = 0.25 ", 'frequency = "0.25 Hz" ', r"reference\.frequency.*Hz"),
    ("panda_circle", "supply_voltage = 48.0 ", 'supply_voltage = "48 V" ', r"motors\.supply_voltage.*V"),
    ("panda_circle", 'task = "position"', 'task = "positon"', r"robot\.task.*'positon'.*position"),
    ("panda_circle", "center = [-0.1, 0.0, 0.0] ", "", r"reference\.center.*3"),
    ("panda_circle", "frequency = 0.25 ", "", r"one reference\.frequency \[Hz\]"),
    ("panda_circle", "kind = \"circle\" ", "kind = \"circel\" ", r"reference.*'circel'"),
    ("ur5_circle", "gain = 5.0", "gain = 5.0\nweight = 1.0", r"subtask\.weight"),
    ("panda_pose", "rotation_rate = 0.1 ", 'rotation_rate = "0.1 rad/s" ', r"reference\.rotation_rate.*rad/s"),
    ("panda_pose", 'task = "pose" ', 'task = "position" ', r"orientation.*robot\.task = 'pose'"),
    ("planar_4r", "K1 = [100.0", "K_1 = [100.0", r"controller\.K_1"),
])
def test_scenario_mistakes_in_the_arm_files_name_the_key(tmp_path, name, old, new, message):
    path = _mutated(tmp_path, name, old, new)
    with pytest.raises(ScenarioError, match=message):
        build(load_scenario(path))


def test_a_missing_tip_frame_in_a_file_falls_back_to_no_frame_and_lists_the_frames(tmp_path):
    path = _mutated(tmp_path, "panda_circle", 'tip_frame = "panda_hand"\n', "")
    with pytest.raises(FrameNotFoundError, match="Tip frame 'tool' is not in panda.*panda_hand"):
        build(load_scenario(path))


# --- the Python API: examples/panda_circle.py and the README -----------------------------

def _load_example(name: str):
    spec = importlib.util.spec_from_file_location(f"example_{name}", ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_panda_circle_example_saves_results_and_a_plot(tmp_path, capsys):
    out = _load_example("panda_circle").main(["--out", str(tmp_path), "--horizon", "0.2"])
    assert out["status"] == "completed" and out["l2_error"] < 5e-3
    assert out["results"].is_file() and out["plot"].stat().st_size > 20_000
    assert "L2[e]" in capsys.readouterr().out


def test_readme_python_api_snippet_runs(tmp_path, monkeypatch):
    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("## Python API"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert '"simulation.horizon": 8.0' in code
    code = code.replace('"simulation.horizon": 8.0', '"simulation.horizon": 0.2')
    has_replay = importlib.util.find_spec("rled_redundant.replay") is not None
    if not has_replay:
        code = "\n".join(line for line in code.splitlines() if "replay" not in line and "export_html" not in line)
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code, "README.md (Python API)", "exec"), namespace)
    assert namespace["results"].completed
    assert (tmp_path / "run.png").is_file()
    if has_replay:
        assert (tmp_path / "run.html").is_file()
