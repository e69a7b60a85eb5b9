"""Redundancy resolution: J⁺ (eqs. 4–5) against NumPy, d(J⁺)/dt and the subtask vectors
g1, g2 (eq. 48), g3 (eq. 49) with their rates against finite differences."""

from __future__ import annotations

import types

import numpy as np
import pytest

from rled_redundant.exceptions import ParameterError, SingularConfigurationError
from rled_redundant.model import RobotModel
from rled_redundant.redundancy import (
    CallableSubtask,
    Case3Variant,
    JointLimitAvoidance,
    LinearSubtask,
    ManipulabilityGradient,
    NoSubtask,
    gram_inverse,
    manipulability,
    null_projector,
    paper_case3,
    pseudo_inverse,
    pseudo_inverse_rate,
    small_symmetric_inverse,
)

FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]


@pytest.fixture(scope="module")
def planar() -> RobotModel:
    return RobotModel.from_urdf("planar_3r")


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return RobotModel.from_urdf("panda", "panda_hand", "position", locked_joints=FINGERS)


@pytest.fixture(scope="module")
def panda_pose() -> RobotModel:
    return RobotModel.from_urdf("panda", "panda_hand", "pose", locked_joints=FINGERS)


def panda_configuration(rng) -> np.ndarray:
    """A random configuration inside the Panda's joint ranges, away from its limits."""
    lo = np.array([-2.8, -1.7, -2.8, -3.0, -2.8, 0.0, -2.8])
    hi = np.array([2.8, 1.7, 2.8, -0.1, 2.8, 3.7, 2.8])
    return lo + (hi - lo) * rng.uniform(0.15, 0.85, 7)


def planar_configuration(rng) -> np.ndarray:
    """Elbow-up configurations well away from the stretched-out singularity."""
    return np.array([rng.uniform(-1.0, 1.0), rng.uniform(0.4, 1.6), rng.uniform(0.4, 1.6)])


def gradient_fd(f, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    out = np.empty(q.size)
    for k in range(q.size):
        dq = np.zeros(q.size)
        dq[k] = h
        out[k] = (f(q + dq) - f(q - dq)) / (2 * h)
    return out


def det_jjt(model: RobotModel):
    return lambda q: float(np.linalg.det(model.jacobian(q) @ model.jacobian(q).T))


@pytest.mark.parametrize("shape", [(2, 3), (3, 7), (6, 7), (4, 9)])
def test_pseudo_inverse_is_a_right_inverse_and_equals_numpy_pinv(shape, rng):
    for _ in range(5):
        J = rng.normal(size=shape)
        Jp = pseudo_inverse(J)
        np.testing.assert_allclose(J @ Jp, np.eye(shape[0]), atol=1e-12)  # eq. 5
        np.testing.assert_allclose(Jp, np.linalg.pinv(J), atol=1e-12)
        np.testing.assert_allclose(pseudo_inverse(J, gram_inverse(J)), Jp, atol=1e-15)


@pytest.mark.parametrize("m", [2, 3, 6])
def test_gram_inverse_matches_numpy(m, rng):
    for _ in range(5):
        J = rng.normal(size=(m, 7))
        np.testing.assert_allclose(gram_inverse(J), np.linalg.inv(J @ J.T), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("m", [2, 3])
def test_small_symmetric_inverse_matches_lapack(m, rng):
    """The closed form the gram inverse and the manipulability gradient use for m ≤ 3."""
    for _ in range(5):
        J = rng.normal(size=(m, 4))
        A = J @ J.T
        inv, det = small_symmetric_inverse(A)
        np.testing.assert_allclose(inv, np.linalg.inv(A), rtol=1e-12, atol=1e-12)
        assert det == pytest.approx(np.linalg.det(A), rel=1e-12)
        np.testing.assert_allclose(inv @ A, np.eye(m), atol=1e-12)


def test_singular_planar_arm_raises_a_helpful_error(planar):
    J = planar.jacobian(np.zeros(3))  # stretched out along x: the x row of J vanishes
    with pytest.raises(SingularConfigurationError, match=r"det\(J Jᵀ\) = 0.*singular.*J⁺ \(eq. 4\)") as info:
        pseudo_inverse(J)
    assert "singular configurations" in str(info.value)


@pytest.mark.parametrize("m", [2, 3, 6])
def test_rank_deficient_jacobian_raises_singular_configuration(m, rng):
    J = rng.normal(size=(m, 7))
    J[-1] = 0.0
    with pytest.raises(SingularConfigurationError, match="singular"):
        gram_inverse(J)


@pytest.mark.parametrize("m", [2, 3])
def test_nearly_dependent_rows_count_as_singular_relative_to_the_arms_size(m, rng):
    # rows dependent up to rounding: det(J Jᵀ) comes out tiny and positive, and its inverse would
    # carry no correct digits; the tolerance is relative, so scaling J (a bigger arm) changes nothing
    J = rng.normal(size=(m, 7))
    J[-1] = J[0] * (1 + 1e-15)
    for scale in (1e-3, 1.0, 1e3):
        with pytest.raises(SingularConfigurationError, match="singular"):
            gram_inverse(scale * J)
    # a well-conditioned J of any size is regular, and its inverse right
    J = rng.normal(size=(m, 7))
    for scale in (1e-3, 1.0, 1e3):
        A = (scale * J) @ (scale * J).T
        np.testing.assert_allclose(gram_inverse(scale * J) @ A, np.eye(m), atol=1e-10)


def _trajectory(q0, v0, a):
    return (lambda t: q0 + v0 * t + a * t * t), (lambda t: v0 + 2 * a * t)


@pytest.mark.parametrize("which", ["planar", "panda", "panda_pose"])
def test_pseudo_inverse_rate_matches_finite_differences_along_a_trajectory(which, request, rng):
    model = request.getfixturevalue(which)
    q0 = planar_configuration(rng) if model.n == 3 else panda_configuration(rng)
    q_of, v_of = _trajectory(q0, rng.normal(size=model.n), 0.5 * rng.normal(size=model.n))
    h = 1e-6
    for t in (0.0, 0.2, 0.45):
        q, v = q_of(t), v_of(t)
        terms = model.evaluate(q, v, dynamics=False)
        J, Jdot = terms.J, terms.Jdot
        Jp = pseudo_inverse(J)
        fd = (pseudo_inverse(model.jacobian(q_of(t + h))) - pseudo_inverse(model.jacobian(q_of(t - h)))) / (2 * h)
        rate = pseudo_inverse_rate(J, Jdot, Jp)
        np.testing.assert_allclose(rate, fd, atol=1e-6 * max(1.0, np.abs(fd).max()))
        np.testing.assert_allclose(pseudo_inverse_rate(J, Jdot, Jp, gram_inverse(J)), rate, atol=1e-14)


def test_null_projector_properties(panda, rng):
    for _ in range(5):
        J = panda.jacobian(panda_configuration(rng))
        Jp = pseudo_inverse(J)
        N = null_projector(J, Jp)
        np.testing.assert_allclose(N @ N, N, atol=1e-12)        # a projector
        np.testing.assert_allclose(N, N.T, atol=1e-12)          # orthogonal
        np.testing.assert_allclose(J @ N, 0.0, atol=1e-12)      # onto the null space of J
        np.testing.assert_allclose(N @ Jp, 0.0, atol=1e-12)
        assert np.trace(N) == pytest.approx(panda.n - panda.m, abs=1e-12)
        assert np.linalg.matrix_rank(N, tol=1e-9) == panda.n - panda.m


def test_manipulability_is_det_jjt(rng):
    J = rng.normal(size=(3, 7))
    assert manipulability(J) == pytest.approx(np.linalg.det(J @ J.T), rel=1e-13)


def test_no_subtask_is_zero(planar, rng):
    q, v = planar_configuration(rng), rng.normal(size=3)
    g, gdot = NoSubtask().evaluate(planar, q, v)
    assert g.shape == gdot.shape == (3,)
    assert not g.any() and not gdot.any()
    assert NoSubtask().to_dict() == {"kind": "none"}


@pytest.mark.parametrize("which", ["planar", "panda"])
def test_manipulability_gradient_is_the_gradient_of_det_jjt(which, request, rng):
    model = request.getfixturevalue(which)
    det = det_jjt(model)
    for gain in (1.0, 2.5):
        sub = ManipulabilityGradient(gain=gain)
        for _ in range(4):
            q = planar_configuration(rng) if model.n == 3 else panda_configuration(rng)
            g, _ = sub.evaluate(model, q, rng.normal(size=model.n))
            fd = gain * gradient_fd(det, q)
            np.testing.assert_allclose(g, fd, atol=1e-7 * max(1.0, np.abs(fd).max()))
            # eq. 48 ascends det(JJᵀ): a small step along g increases it
            assert det(q + 1e-3 * g / np.linalg.norm(g)) > det(q)


@pytest.mark.parametrize("which", ["planar", "panda"])
def test_manipulability_gradient_rate_matches_finite_differences_along_qdot(which, request, rng):
    model = request.getfixturevalue(which)
    sub = ManipulabilityGradient(gain=1.0)
    h = 1e-6
    for _ in range(4):
        q = planar_configuration(rng) if model.n == 3 else panda_configuration(rng)
        v = rng.normal(size=model.n)
        _, gdot = sub.evaluate(model, q, v)
        fd = (sub.evaluate(model, q + h * v, v)[0] - sub.evaluate(model, q - h * v, v)[0]) / (2 * h)
        np.testing.assert_allclose(gdot, fd, atol=1e-6 * max(1.0, np.abs(fd).max()))


def test_manipulability_gradient_refuses_a_singularity(planar):
    with pytest.raises(SingularConfigurationError, match="singularity"):
        ManipulabilityGradient().evaluate(planar, np.zeros(3), np.zeros(3))


def eq49(q: np.ndarray) -> float:
    """Eq. 49 as printed: f = ((q3 − 0.5 q2) − 0.5 (q2 − q1))²."""
    return float(((q[2] - 0.5 * q[1]) - 0.5 * (q[1] - q[0])) ** 2)


def test_case3_text_is_the_printed_vector(planar, rng):
    sub = paper_case3(Case3Variant.TEXT)
    for _ in range(5):
        q, v = rng.normal(size=3), rng.normal(size=3)
        g, gdot = sub.evaluate(planar, q, v)
        np.testing.assert_allclose(g, -2 * (q[2] - q[1] + 0.5 * q[0]) * np.array([1.0, -1.0, 1.0]), atol=1e-14)
        np.testing.assert_allclose(gdot, -2 * (v[2] - v[1] + 0.5 * v[0]) * np.array([1.0, -1.0, 1.0]), atol=1e-14)
    assert sub.to_dict()["label"] == "case3_text"
    assert paper_case3().to_dict()["label"] == "case3_text"  # the default is the text as printed


def test_case3_gradient_is_minus_the_gradient_of_eq_49(planar, rng):
    sub = paper_case3(Case3Variant.GRADIENT)
    for _ in range(5):
        q, v = rng.normal(size=3), rng.normal(size=3)
        g, gdot = sub.evaluate(planar, q, v)
        np.testing.assert_allclose(g, -gradient_fd(eq49, q), atol=1e-8)
        h = 1e-6
        fd_rate = (sub.evaluate(planar, q + h * v, v)[0] - sub.evaluate(planar, q - h * v, v)[0]) / (2 * h)
        np.testing.assert_allclose(gdot, fd_rate, atol=1e-8)
        assert eq49(q + 1e-4 * g) < eq49(q)  # it descends f


def test_case3_text_is_not_the_gradient_of_eq_49(planar, rng):
    """The paper's text and its eq. 49 disagree (NOTES.md): the first component differs by 2×."""
    q = rng.normal(size=3)
    text = paper_case3(Case3Variant.TEXT).evaluate(planar, q, q)[0]
    grad = -gradient_fd(eq49, q)
    assert text[0] == pytest.approx(2.0 * grad[0], rel=1e-6)
    np.testing.assert_allclose(text[1:], grad[1:], atol=1e-8)


def test_linear_subtask_rejects_a_non_square_matrix():
    with pytest.raises(ParameterError, match="square"):
        LinearSubtask(matrix=np.ones((2, 3)))


def range_cost(model, q):
    lo, hi = model.lower_limits, model.upper_limits
    return float(np.sum(((q - 0.5 * (lo + hi)) / (hi - lo)) ** 2) / (2 * q.size))


def test_joint_limit_avoidance_descends_the_range_cost(panda, rng):
    sub = JointLimitAvoidance(gain=3.0)
    for _ in range(5):
        q, v = panda_configuration(rng), rng.normal(size=7)
        g, gdot = sub.evaluate(panda, q, v)
        np.testing.assert_allclose(g, -3.0 * gradient_fd(lambda x: range_cost(panda, x), q), atol=1e-9)
        h = 1e-6
        fd_rate = (sub.evaluate(panda, q + h * v, v)[0] - sub.evaluate(panda, q - h * v, v)[0]) / (2 * h)
        np.testing.assert_allclose(gdot, fd_rate, atol=1e-9)
        assert range_cost(panda, q + 0.05 * g / np.linalg.norm(g)) < range_cost(panda, q)


def test_joint_limit_avoidance_needs_finite_limits():
    model = types.SimpleNamespace(lower_limits=np.array([-1.0, -np.inf]), upper_limits=np.array([1.0, np.inf]))
    with pytest.raises(ParameterError, match="finite joint limits"):
        JointLimitAvoidance().evaluate(model, np.zeros(2), np.zeros(2))


def test_callable_subtask_passes_its_arguments_and_returns_float_arrays(planar):
    seen = {}

    def fn(model, q, v):
        seen.update(model=model, q=q, v=v)
        return [1, 2, 3], (0, 0, 1)

    sub = CallableSubtask(fn, label="mine")
    q, v = np.array([0.1, 0.2, 0.3]), np.array([1.0, 0.0, -1.0])
    g, gdot = sub.evaluate(planar, q, v)
    assert seen["model"] is planar and seen["q"] is q and seen["v"] is v
    assert g.dtype == gdot.dtype == np.float64
    np.testing.assert_array_equal(g, [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(gdot, [0.0, 0.0, 1.0])
    assert sub.to_dict() == {"kind": "callable", "label": "mine"}
