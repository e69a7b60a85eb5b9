"""Pinocchio's terms over a run's samples in one call (:mod:`rled_redundant.accel.samples`): the C
library's pass and the Python bindings' give Pinocchio's own numbers — M by crba, and
``M a + C(q, q̇) w + G`` which with ``w = q̇`` is Pinocchio's inverse dynamics (RNEA, another
algorithm) — and the signals derived after a run are sinusoids and friction of the plant's laws."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from rled_redundant.accel import native, samples
from rled_redundant.plant import sinusoids
from rled_redundant.scenario import build, load_scenario
from rled_redundant.unknowns import over_time

K = 40


@pytest.fixture(scope="module")
def arm(panda_position):
    """The Panda with gravity (its 7 joints: G, M and C all at work), random samples."""
    robot = panda_position
    rng = np.random.default_rng(3)
    q, v, a, w = (rng.uniform(-2, 2, size=(K, robot.n)) for _ in range(4))
    return robot, q, v, a, w


def _paths(monkeypatch):
    """The bindings' path always; the library's when it is built (``rled-redundant compile`` builds it)."""
    yield "bindings", lambda: monkeypatch.setattr(samples, "_library", lambda: None)
    if native.library_ok():
        yield "library", lambda: monkeypatch.undo()


def test_inverse_terms_with_w_the_velocity_are_pinocchios_inverse_dynamics(arm, monkeypatch):
    robot, q, v, a, _ = arm
    expected = np.array([pin.rnea(robot.model, robot.data, q[k], v[k], a[k]) for k in range(K)])
    ran = []
    for name, use in _paths(monkeypatch):
        use()
        np.testing.assert_allclose(samples.inverse_terms(robot, q, v, a, v), expected, rtol=1e-12, atol=1e-12,
                                   err_msg=name)
        ran.append(name)
    assert "bindings" in ran


def test_inverse_terms_take_the_coriolis_matrix_at_q_dot_times_w(arm, monkeypatch):
    """With w ≠ q̇ the term is C(q, q̇) w (not RNEA's C(q, w) w): M a + C w + G from the bindings' matrices."""
    robot, q, v, a, w = arm
    expected = np.array([robot.mass_matrix(q[k]) @ a[k] + robot.coriolis_matrix(q[k], v[k]) @ w[k]
                         + robot.gravity_torque(q[k]) for k in range(K)])
    for name, use in _paths(monkeypatch):
        use()
        got = samples.inverse_terms(robot, q, v, a, w)
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12, err_msg=name)
        assert np.abs(got - samples.inverse_terms(robot, q, w, a, w)).max() > 1e-3  # C's velocity is q̇'s


def test_mass_matrices_are_crbas_whole_and_symmetric(arm, monkeypatch):
    robot, q, *_ = arm
    for name, use in _paths(monkeypatch):
        use()
        M = samples.mass_matrices(robot, q)
        assert M.shape == (K, robot.n, robot.n)
        np.testing.assert_allclose(M, np.transpose(M, (0, 2, 1)), atol=0, err_msg=name)
        for k in (0, K // 2, K - 1):
            full = pin.crba(robot.model, robot.data, q[k])
            full = np.triu(full) + np.triu(full, 1).T
            np.testing.assert_allclose(M[k], full, rtol=1e-13, atol=1e-13, err_msg=name)


def test_no_samples_give_empty_arrays(arm):
    robot = arm[0]
    empty = np.zeros((0, robot.n))
    assert samples.mass_matrices(robot, empty).shape == (0, robot.n, robot.n)
    assert samples.inverse_terms(robot, empty, empty, empty, empty).shape == (0, robot.n)


def test_the_disturbance_over_time_is_the_law_at_each_sample():
    plant = build(load_scenario("paper")).system.plant.values
    t = np.linspace(0.0, 3.0, 31)
    for d in (plant.torque_disturbance, plant.voltage_disturbance):
        np.testing.assert_allclose(over_time(t, d), [sinusoids(float(tk), d) for tk in t], rtol=1e-14, atol=1e-14)
    none = plant.torque_disturbance._replace(frequencies=np.zeros(0), sine=np.zeros((3, 0)), cosine=np.zeros((3, 0)))
    np.testing.assert_array_equal(over_time(t, none), np.zeros((31, 3)))
