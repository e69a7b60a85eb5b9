"""RobotModel against closed-form planar dynamics, finite differences and its error messages."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import PlanarArm, assert_rel, paper_3r_gravity, paper_3r_mass_matrix

from rled_redundant.exceptions import (
    FrameNotFoundError,
    MalformedUrdfError,
    ParameterError,
    StateSizeError,
    UnsupportedRobotError,
    UrdfNotFoundError,
)
from rled_redundant.model import (
    GRAVITY_ALONG_AXES,
    GRAVITY_IN_PLANE,
    InertialPerturbation,
    RobotModel,
    TaskKind,
    damped_least_squares_step,
)
from rled_redundant.urdf import PAPER_3R, PLANAR_4R, PlanarArmSpec, planar_arm_urdf

RTOL = 1e-9


@pytest.fixture(scope="module")
def model() -> RobotModel:
    return RobotModel.from_urdf("planar_3r", "tool", TaskKind.PLANAR, gravity=GRAVITY_IN_PLANE)


def random_states(rng: np.random.Generator, n: int, count: int = 8):
    for _ in range(count):
        yield rng.uniform(-np.pi, np.pi, n), rng.normal(scale=2.0, size=n)


def test_mass_matrix_matches_closed_form(model, paper_arm, rng):
    for q, v in random_states(rng, 3):
        expected = paper_3r_mass_matrix(paper_arm, q)
        assert_rel(model.evaluate(q, v).M, expected, RTOL, "M from evaluate")
        assert_rel(model.mass_matrix(q), expected, RTOL, "M from crba")
        assert_rel(paper_arm.mass_matrix(q), expected, 1e-12, "two closed forms")


def test_coriolis_times_velocity_matches_closed_form(model, paper_arm, rng):
    for q, v in random_states(rng, 3):
        expected = paper_arm.coriolis_matrix(q, v) @ v
        assert_rel(model.evaluate(q, v).C @ v, expected, RTOL, "C q̇")
        # the velocity terms of the recursive Newton–Euler algorithm, a separate Pinocchio path
        nle = pin.rnea(model.model, model.data, q, v, np.zeros(3)) - model.gravity_torque(q)
        assert_rel(nle, expected, RTOL, "rnea − G")


def test_coriolis_matrix_is_the_christoffel_one(model, paper_arm, rng):
    for q, v in random_states(rng, 3):
        expected = paper_arm.coriolis_matrix(q, v)
        assert_rel(model.evaluate(q, v).C, expected, RTOL, "C from evaluate")
        assert_rel(model.coriolis_matrix(q, v), expected, RTOL, "C")


def test_gravity_matches_closed_form(model, paper_arm, rng):
    for q, v in random_states(rng, 3):
        expected = paper_3r_gravity(paper_arm, q)
        assert_rel(model.evaluate(q, v).G, expected, RTOL, "G from evaluate")
        assert_rel(model.gravity_torque(q), expected, RTOL, "G")
        assert_rel(paper_arm.gravity(q), expected, 1e-12, "two closed forms")


def test_gravity_along_the_joint_axes_gives_no_torque(rng):
    horizontal = RobotModel.from_urdf("planar_3r", gravity=GRAVITY_ALONG_AXES)
    for q, v in random_states(rng, 3, count=4):
        assert np.allclose(horizontal.gravity_torque(q), 0.0, rtol=0, atol=1e-14)
        assert np.allclose(horizontal.evaluate(q, v).G, 0.0, rtol=0, atol=1e-14)


def test_energies_match_closed_form(model, paper_arm, rng):
    q0 = np.zeros(3)
    for q, v in random_states(rng, 3, count=4):
        assert model.kinetic_energy(q, v) == pytest.approx(0.5 * v @ paper_arm.mass_matrix(q) @ v, rel=RTOL)
        assert model.potential_energy(q) - model.potential_energy(q0) == pytest.approx(
            paper_arm.potential(q) - paper_arm.potential(q0), rel=RTOL, abs=1e-12
        )


def test_mass_matrix_is_symmetric_positive_definite(model, rng):
    for q, _ in random_states(rng, 3):
        M = model.mass_matrix(q)
        assert np.array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0.0


def test_mdot_minus_two_c_is_skew_symmetric(model, rng):
    h = 1e-6
    for q, v in random_states(rng, 3):
        Mdot = (model.mass_matrix(q + h * v) - model.mass_matrix(q - h * v)) / (2 * h)
        S = Mdot - 2.0 * model.coriolis_matrix(q, v)
        for eta in rng.normal(size=(5, 3)):
            assert abs(eta @ S @ eta) <= 1e-7 * np.linalg.norm(Mdot) * (eta @ eta)
        assert np.allclose(S, -S.T, atol=1e-7 * np.linalg.norm(Mdot))


def test_horizontal_arm_has_the_same_inertia(model, rng):
    horizontal = RobotModel.from_urdf("planar_3r", gravity=GRAVITY_ALONG_AXES)
    for q, v in random_states(rng, 3, count=3):
        assert np.allclose(horizontal.mass_matrix(q), model.mass_matrix(q), rtol=0, atol=1e-14)


KINEMATIC_CASES = [
    ("planar_3r", "tool", TaskKind.PLANAR),
    ("planar_4r", "tool", TaskKind.PLANAR),
    ("ur5", "tool0", TaskKind.POSITION),
    ("panda", "panda_hand", TaskKind.POSE),
]


@pytest.fixture(scope="module", params=KINEMATIC_CASES, ids=[c[0] + "-" + c[2].value for c in KINEMATIC_CASES])
def kinematic_model(request) -> RobotModel:
    name, tip, task = request.param
    return RobotModel.from_urdf(name, tip, task)


def random_configuration(model: RobotModel, rng: np.random.Generator) -> np.ndarray:
    lower = np.maximum(model.lower_limits, -np.pi)
    upper = np.minimum(model.upper_limits, np.pi)
    return lower + (upper - lower) * rng.uniform(0.1, 0.9, model.n)


def test_jacobian_matches_finite_differences_of_the_task(kinematic_model, rng):
    m = kinematic_model
    h = 1e-6
    for _ in range(3):
        q = random_configuration(m, rng)
        J = m.jacobian(q)
        assert J.shape == (m.m, m.n)
        assert np.allclose(m.evaluate(q, np.zeros(m.n), dynamics=False).J, J, rtol=0, atol=1e-14)
        for k in range(m.n):
            dq = h * np.eye(m.n)[k]
            dz = (m.task_position(q + dq) - m.task_position(q - dq)) / (2 * h)
            assert np.allclose(J[: dz.size, k], dz, atol=1e-8)
            if m.task is TaskKind.POSE:
                R_plus, R_minus = m.tip_placement(q + dq).rotation, m.tip_placement(q - dq).rotation
                omega = pin.log3(R_plus @ R_minus.T) / (2 * h)  # world angular velocity
                assert np.allclose(J[3:, k], omega, atol=1e-8)


def test_jdot_qdot_matches_finite_differences_of_j_qdot(kinematic_model, rng):
    m = kinematic_model
    h = 1e-6
    for _ in range(3):
        q = random_configuration(m, rng)
        v = rng.normal(size=m.n)
        terms = m.evaluate(q, v, dynamics=False)
        expected = (m.jacobian(q + h * v) @ v - m.jacobian(q - h * v) @ v) / (2 * h)
        assert np.allclose(terms.Jdot @ v, expected, atol=1e-7 * max(1.0, np.linalg.norm(expected)))
        # and the whole matrix, column by column
        Jdot_fd = (m.jacobian(q + h * v) - m.jacobian(q - h * v)) / (2 * h)
        assert np.allclose(terms.Jdot, Jdot_fd, atol=1e-7)


def test_evaluate_reads_the_jacobians_the_coriolis_pass_leaves(kinematic_model, rng):
    """evaluate() takes J and J̇ from the joint Jacobians computeCoriolisMatrix fills, instead
    of a computeJointJacobiansTimeVariation pass: the same arithmetic, bit for bit."""
    m = kinematic_model
    data = m.model.createData()
    for _ in range(5):
        q, v = random_configuration(m, rng), rng.normal(size=m.n)
        terms = m.evaluate(q, v)
        pin.computeJointJacobiansTimeVariation(m.model, data, q, v)
        pin.updateFramePlacement(m.model, data, m.tip_id)
        J = pin.getFrameJacobian(m.model, data, m.tip_id, pin.LOCAL_WORLD_ALIGNED)[m.task.rows]
        Jdot = pin.getFrameJacobianTimeVariation(m.model, data, m.tip_id, pin.LOCAL_WORLD_ALIGNED)[m.task.rows]
        np.testing.assert_array_equal(terms.J, J)
        np.testing.assert_array_equal(terms.Jdot, Jdot)
        np.testing.assert_array_equal(terms.z, data.oMf[m.tip_id].translation[: min(m.m, 3)])
        np.testing.assert_array_equal(terms.M, terms.M.T)
        m.frame_dynamics(q, v)  # and its joint Jacobians are computeJointJacobians' (the manipulability gradient's)
        pin.computeJointJacobians(m.model, data, q)
        np.testing.assert_array_equal(m.joint_jacobians(), data.J)


def test_jacobian_derivatives_match_finite_differences(kinematic_model, rng):
    m = kinematic_model
    h = 1e-6
    for _ in range(2):
        q = random_configuration(m, rng)
        v = rng.normal(size=m.n)
        J, H, Hdot = m.jacobian_derivatives(q, v)
        assert H.shape == Hdot.shape == (m.m, m.n, m.n)
        assert np.allclose(J, m.jacobian(q), atol=1e-14)
        for k in range(m.n):
            dq = h * np.eye(m.n)[k]
            assert np.allclose(H[:, :, k], (m.jacobian(q + dq) - m.jacobian(q - dq)) / (2 * h), atol=1e-8)
        H_fd = (m.jacobian_derivatives(q + h * v, v)[1] - m.jacobian_derivatives(q - h * v, v)[1]) / (2 * h)
        assert np.allclose(Hdot, H_fd, atol=1e-7)
        # J̇ = Σ_k ∂J/∂q_k q̇_k
        assert np.allclose(H @ v, m.evaluate(q, v, dynamics=False).Jdot, atol=1e-10)


def test_pseudo_inverse_and_null_space_projector(kinematic_model, rng):
    m = kinematic_model
    for _ in range(3):
        J = m.jacobian(random_configuration(m, rng))
        J_pinv = J.T @ np.linalg.inv(J @ J.T)
        P = np.eye(m.n) - J_pinv @ J
        assert np.allclose(J @ J_pinv, np.eye(m.m), atol=1e-10)
        assert np.allclose(P @ P, P, atol=1e-10)
        assert np.allclose(J @ P, 0.0, atol=1e-10)
        assert np.allclose(J_pinv, np.linalg.pinv(J), atol=1e-8)


def closed_form_known(
    spec: PlanarArmSpec, mass_scale=1.0, inertia_scale=1.0, payload=None
) -> PlanarArm:
    return PlanarArm.from_spec(spec, mass_scale=mass_scale, inertia_scale=inertia_scale, payload=payload)


@pytest.mark.parametrize(
    ("perturbation", "arm"),
    [
        (InertialPerturbation(mass_scale=0.8, inertia_scale=0.7, payload_mass=0.0),
         closed_form_known(PAPER_3R, 0.8, 0.7, payload=0.0)),
        (InertialPerturbation(payload_mass=2.0), closed_form_known(PAPER_3R, payload=2.0)),
        (InertialPerturbation(mass_scale={"link2": 1.5}, inertia_scale={"link1": 0.5, "link3": 2.0}),
         closed_form_known(PAPER_3R, np.array([1.0, 1.5, 1.0]), np.array([0.5, 1.0, 2.0]))),
        # a single factor is for the links: the URDF's payload stays when payload_mass is None
        (InertialPerturbation(mass_scale=0.8), closed_form_known(PAPER_3R, 0.8, payload=1.0)),
        # a mapping that names the payload link scales it
        (InertialPerturbation(mass_scale={"tool": 0.5}), closed_form_known(PAPER_3R, payload=0.5)),
        (InertialPerturbation(mass_scale=1.2, payload_mass=1.0), closed_form_known(PAPER_3R, 1.2, payload=1.0)),
    ],
    ids=["scaled-no-payload", "payload-2kg", "per-link", "scale-keeps-payload", "payload-by-name", "scale-and-payload"],
)
def test_known_model_differs_exactly_by_the_perturbation(model, perturbation, arm, rng):
    known = model.perturbed(perturbation)
    assert known.n == model.n and known.tip_frame == model.tip_frame and known.gravity == model.gravity
    for q, v in random_states(rng, 3, count=4):
        assert_rel(known.mass_matrix(q), paper_3r_mass_matrix(arm, q), RTOL, "known M")
        assert_rel(known.gravity_torque(q), paper_3r_gravity(arm, q), RTOL, "known G")
        assert_rel(known.coriolis_matrix(q, v), arm.coriolis_matrix(q, v), RTOL, "known C")
        # kinematics are untouched
        assert np.allclose(known.jacobian(q), model.jacobian(q), atol=1e-15)
    # the true model is unchanged
    q = rng.uniform(-1, 1, 3)
    assert_rel(model.mass_matrix(q), paper_3r_mass_matrix(PlanarArm.from_spec(PAPER_3R), q), RTOL, "true M")


def test_identity_perturbation_reproduces_the_model(model, rng):
    p = InertialPerturbation()
    assert p.is_identity
    assert not InertialPerturbation(mass_scale={"link1": 1.1}).is_identity
    known = model.perturbed(p)
    q, v = next(random_states(rng, 3))
    assert np.allclose(known.mass_matrix(q), model.mass_matrix(q), rtol=1e-14, atol=0)
    assert np.allclose(known.coriolis_matrix(q, v), model.coriolis_matrix(q, v), rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize(
    "kwargs",
    [dict(mass_scale=0.0), dict(inertia_scale=-1.0), dict(mass_scale={"link1": 0.0}), dict(payload_mass=-1.0)],
)
def test_invalid_perturbation_is_refused(kwargs):
    with pytest.raises(ParameterError, match="InertialPerturbation"):
        InertialPerturbation(**kwargs)


def test_the_payload_goes_to_the_link_carrying_the_tip_unless_named(model):
    assert model.payload_link() == "tool"  # the tip frame's body (a fixed joint on link3)
    assert model.payload_link(InertialPerturbation(payload_link="link2")) == "link2"


def test_unknown_payload_link_lists_the_links(model):
    with pytest.raises(FrameNotFoundError, match="Payload link 'gripper'.*link1, link2, link3, tool"):
        model.perturbed(InertialPerturbation(payload_link="gripper", payload_mass=1.0))


def test_missing_urdf_path(tmp_path):
    missing = tmp_path / "nowhere" / "arm.urdf"
    with pytest.raises(UrdfNotFoundError, match="URDF file not found") as info:
        RobotModel.from_urdf(missing)
    assert str(missing) in str(info.value)
    assert "planar_3r" in str(info.value)  # it says which names work instead
    assert isinstance(info.value, FileNotFoundError)


def test_malformed_urdf_that_is_not_xml(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text('<robot name="x"><link name="a"></robot')
    with pytest.raises(MalformedUrdfError, match="not well-formed XML") as info:
        RobotModel.from_urdf(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("text", ['<?xml version="1.0"?><html><body/></html>', '<robot name="empty"/>'])
def test_malformed_urdf_that_is_xml_but_not_a_urdf(text):
    with pytest.raises(MalformedUrdfError, match="could not read .* as a URDF"):
        RobotModel(urdf_text=text, tip_frame="tool", source="inline.urdf")


def test_unknown_tip_frame_lists_the_frames():
    with pytest.raises(FrameNotFoundError) as info:
        RobotModel.from_urdf("planar_3r", tip_frame="gripper")
    message = str(info.value)
    assert "'gripper'" in message
    for frame in ("base_link", "link1", "link2", "link3", "tool"):
        assert frame in message
    assert isinstance(info.value, KeyError)
    assert RobotModel.from_urdf("planar_3r").frame_names() == [
        "base_link", "joint1", "link1", "joint2", "link2", "joint3", "link3", "tool_joint", "tool"]


def test_wrong_state_size_is_refused(model):
    with pytest.raises(StateSizeError, match=r"q must have shape \(3,\).*joint1, joint2, joint3.*\(4,\)"):
        model.check_state(np.zeros(4))
    with pytest.raises(StateSizeError, match=r"v must have shape \(3,\).*\(3, 1\)"):
        model.check_state(np.zeros(3), np.zeros((3, 1)))
    model.check_state(np.zeros(3), np.zeros(3))


def test_no_redundancy_is_refused_unless_allowed():
    two_link = planar_arm_urdf(PlanarArmSpec(lengths=(0.5, 0.4), masses=(1.0, 1.0)))
    with pytest.raises(UnsupportedRobotError, match="m = 2 .* n = 2 .*allow_no_redundancy=True"):
        RobotModel(urdf_text=two_link, tip_frame="tool", task=TaskKind.PLANAR)
    model = RobotModel(urdf_text=two_link, tip_frame="tool", task=TaskKind.PLANAR, allow_no_redundancy=True)
    assert (model.n, model.m) == (2, 2)
    with pytest.raises(UnsupportedRobotError, match="position task has m = 3"):
        RobotModel.from_urdf("planar_3r", task=TaskKind.POSITION)


@pytest.mark.parametrize(
    ("joint_type", "expected"),
    [("continuous", "continuous joints .* not supported"), ("floating", "floating or planar base"),
     ("planar", "floating or planar base")],
)
def test_unsupported_joint_types(joint_type, expected):
    text = planar_arm_urdf(PAPER_3R).replace('type="revolute"', f'type="{joint_type}"', 1)
    with pytest.raises(UnsupportedRobotError, match=f"Joint 'joint1' .*{expected}"):
        RobotModel(urdf_text=text, tip_frame="tool")


def test_prismatic_joints_are_supported():
    text = planar_arm_urdf(PAPER_3R).replace('type="revolute"', 'type="prismatic"', 1)
    assert RobotModel(urdf_text=text, tip_frame="tool").n == 3


def test_locked_joints_reduce_the_model():
    model = RobotModel.from_urdf("planar_4r", locked_joints=["joint4"], locked_positions={"joint4": 0.5})
    assert model.n == 3 and model.joint_names == ["joint1", "joint2", "joint3"]
    full = RobotModel.from_urdf("planar_4r")
    q = np.array([0.1, -0.2, 0.3])
    assert np.allclose(model.task_position(q), full.task_position(np.append(q, 0.5)), atol=1e-14)
    with pytest.raises(FrameNotFoundError, match="Joint 'joint9' to lock.*joint1, joint2, joint3, joint4"):
        RobotModel.from_urdf("planar_4r", locked_joints=["joint9"])


def test_inverse_kinematics(model):
    q0 = np.array([0.3, 0.8, 0.6])
    target = np.array([0.45 + 0.2, 0.57])  # the start of the paper's path, eq. 46
    q = model.inverse_kinematics(target, q0)
    assert np.allclose(model.task_position(q), target, atol=1e-11)
    with pytest.raises(ParameterError, match="out of reach"):
        model.inverse_kinematics(np.array([5.0, 0.0]), q0, max_iter=20)


@pytest.mark.parametrize("J", [
    np.array([[0.3, -0.2, 0.5], [0.1, 0.4, -0.7]]),
    np.array([[0.1, 0.0, 0.0], [1.0, 1.0, 0.5]]),  # |A10| > |A00|: the elimination swaps the rows
    np.array([[0.2, 0.1, -0.3, 0.4, 0.0, 0.1], [0.0, 0.5, 0.1, -0.2, 0.3, 0.0], [1.0, 0.2, 0.0, 0.1, -0.1, 0.6],
              [0.3, 0.3, 0.3, 0.0, 0.2, -0.4]]),
])
def test_damped_least_squares_step_is_the_minimum_norm_step(J):
    """Jᵀ (J Jᵀ + λI)⁻¹ e, against NumPy's solve of the same formula."""
    e = np.linspace(-0.3, 0.4, J.shape[0])
    step = damped_least_squares_step(J, e, 1e-10)
    expected = J.T @ np.linalg.solve(J @ J.T + 1e-10 * np.eye(J.shape[0]), e)
    assert np.allclose(step, expected, rtol=1e-12, atol=1e-15)
    assert np.allclose(J @ step, e, atol=1e-8)  # it reaches e (λ small)


def test_joint_limits_come_from_the_urdf(model):
    assert np.allclose(model.lower_limits, -PAPER_3R.joint_limit)
    assert np.allclose(model.upper_limits, PAPER_3R.joint_limit)
    assert np.allclose(model.effort_limits, PAPER_3R.effort_limit)
    assert np.allclose(model.velocity_limits, PAPER_3R.velocity_limit)


def test_planar_4r_matches_the_generic_closed_form(rng):
    model = RobotModel.from_urdf("planar_4r")
    arm = PlanarArm.from_spec(PLANAR_4R)
    for q, v in random_states(rng, 4, count=4):
        terms = model.evaluate(q, v)
        assert_rel(terms.M, arm.mass_matrix(q), RTOL, "M")
        assert_rel(terms.C, arm.coriolis_matrix(q, v), RTOL, "C")
        assert_rel(terms.G, arm.gravity(q), RTOL, "G")
        assert np.allclose(terms.z, arm.tip(q), atol=1e-14)


@pytest.mark.parametrize("arm", ["planar", "panda"])
def test_frame_jacobians_from_the_kinematics_views_are_pinocchios_bit_for_bit(arm, rng):
    # The fused simulation step computes the tip's LOCAL_WORLD_ALIGNED J and J̇ from the views
    # that the known model's dynamics function leaves updated, instead of two Pinocchio calls.
    from rled_redundant.model import frame_jacobians_lwa

    if arm == "planar":
        model = RobotModel.from_urdf("planar_3r", "tool", TaskKind.PLANAR, gravity=GRAVITY_IN_PLANE)
    else:
        model = RobotModel.from_urdf("panda", "panda_hand", TaskKind.POSITION, gravity=(0, 0, -9.81),
                                     locked_joints=("panda_finger_joint1", "panda_finger_joint2"))
    dynamics, views = model.dynamics_function(), model.kinematics_views()
    support = model.chain_structure()[2]
    for _ in range(50):
        q, v = rng.uniform(-2, 2, model.n), rng.uniform(-2, 2, model.n)
        M, C, G, _ = dynamics(q, v)
        J, Jdot = frame_jacobians_lwa(*views, support)
        M0, C0, G0, J0, Jdot0, placement = model.frame_dynamics(q, v)
        np.testing.assert_array_equal(J, J0)
        np.testing.assert_array_equal(Jdot, Jdot0)
        np.testing.assert_array_equal(views[4], placement.translation)
        for a, b in ((M, M0), (C, C0), (G, G0)):
            np.testing.assert_array_equal(a, b)
    # and J, J̇ are what they claim: the tip velocity and its rate along a motion
    q, v = rng.uniform(-2, 2, model.n), rng.uniform(-2, 2, model.n)
    dynamics(q, v)
    J, Jdot = frame_jacobians_lwa(*views, support)
    h = 1e-6
    p_of = lambda s: model.tip_placement(q + s * v).translation  # noqa: E731
    np.testing.assert_allclose(J[:3] @ v, (p_of(h) - p_of(-h)) / (2 * h), atol=1e-7)
    J_of = lambda s: model.jacobian(q + s * v)  # noqa: E731
    rows = model.task.rows
    np.testing.assert_allclose(Jdot[rows], (J_of(h) - J_of(-h)) / (2 * h), atol=1e-6)
