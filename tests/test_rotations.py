"""The rotations of the full-pose task (rled_redundant.rotations): log and exp of SO(3), the left
Jacobian's inverse, the URDF's roll-pitch-yaw."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from support import central_difference

from rled_redundant.rotations import cross, exp_so3, left_jacobian_inverse, log_so3, rpy_matrix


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


@pytest.mark.parametrize("shapes", [((3,), (3,)), ((6, 3), (6, 3)), ((1, 6, 3), (6, 1, 3)), ((6, 6, 3), (6, 1, 3)),
                                    ((2, 1, 3), (3,))])
def test_cross_is_numpys_cross_with_its_broadcasting(shapes):
    rng = np.random.default_rng(7)
    a, b = rng.normal(size=shapes[0]), rng.normal(size=shapes[1])
    got = cross(a, b)
    assert got.shape == np.cross(a, b).shape
    np.testing.assert_allclose(got, np.cross(a, b), rtol=0, atol=1e-15)
    # the defining properties, independently of NumPy's: orthogonal to both, |a × b|² = |a|²|b|² − (a·b)²
    np.testing.assert_allclose(np.sum(got * a, axis=-1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.sum(got * b, axis=-1), 0.0, atol=1e-12)
    lhs = np.sum(got * got, axis=-1)
    rhs = np.sum(a * a, axis=-1) * np.sum(b * b, axis=-1) - np.sum(a * b, axis=-1) ** 2
    np.testing.assert_allclose(lhs, rhs, rtol=1e-12, atol=1e-12)


@pytest.mark.slow
def test_cross_compiles_with_numba_to_the_same_numbers():
    numba = pytest.importorskip("numba")
    rng = np.random.default_rng(8)
    a, b = rng.normal(size=(1, 6, 3)), rng.normal(size=(6, 1, 3))
    np.testing.assert_allclose(numba.njit(cross)(a, b), np.cross(a, b), rtol=0, atol=1e-15)
