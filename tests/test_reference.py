"""References: eq. 46 against the paper's formula, circles and ellipses by their geometry,
and every first and second derivative against finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rled_redundant.exceptions import ParameterError
from rled_redundant.reference import PAPER_REFERENCE, CircleReference, SinusoidReference

TIMES = (0.0, 0.37, 1.0, 2.5, 7.9, 13.2)


def central_difference(f, t: float, h: float = 1e-5) -> np.ndarray:
    """Fourth-order central difference of ``f`` at ``t``."""
    return (-f(t + 2 * h) + 8 * f(t + h) - 8 * f(t - h) + f(t - 2 * h)) / (12 * h)


def assert_derivatives_match_finite_differences(ref, times=TIMES) -> None:
    position = lambda t: ref.sample(t)[0]  # noqa: E731
    velocity = lambda t: ref.sample(t)[1]  # noqa: E731
    for t in times:
        _, dz, ddz = ref.sample(t)
        np.testing.assert_allclose(dz, central_difference(position, t), atol=1e-9, err_msg=f"ż_d at t = {t}")
        np.testing.assert_allclose(ddz, central_difference(velocity, t), atol=1e-9, err_msg=f"z̈_d at t = {t}")


@pytest.mark.parametrize("t", TIMES)
def test_paper_reference_is_eq_46(t):
    z, dz, ddz = PAPER_REFERENCE.sample(t)
    np.testing.assert_allclose(z, [0.45 + 0.2 * math.cos(0.5 * t), 0.57 + 0.2 * math.sin(t)], atol=1e-15)
    np.testing.assert_allclose(dz, [-0.1 * math.sin(0.5 * t), 0.2 * math.cos(t)], atol=1e-15)
    np.testing.assert_allclose(ddz, [-0.05 * math.cos(0.5 * t), -0.2 * math.sin(t)], atol=1e-15)


def test_paper_reference_derivatives_match_finite_differences():
    assert PAPER_REFERENCE.dimension == 2
    assert_derivatives_match_finite_differences(PAPER_REFERENCE)


def test_sinusoid_broadcasts_scalars_and_round_trips_through_to_dict():
    ref = SinusoidReference(center=(0.1, -0.2, 0.3), amplitude=0.05, frequency=2.0, phase=(0.0, 1.0, 2.0))
    assert ref.dimension == 3
    np.testing.assert_array_equal(ref.amplitude, [0.05] * 3)
    np.testing.assert_array_equal(ref.frequency, [2.0] * 3)
    d = ref.to_dict()
    assert d.pop("kind") == "sinusoid"
    again = SinusoidReference(**d)
    for t in TIMES:
        for a, b in zip(ref.sample(t), again.sample(t)):
            np.testing.assert_array_equal(a, b)
    assert_derivatives_match_finite_differences(ref)


def test_sinusoid_arrays_are_read_only():
    with pytest.raises(ValueError):
        PAPER_REFERENCE.center[0] = 1.0


def test_sinusoid_rejects_a_size_mismatch_naming_the_field():
    with pytest.raises(ParameterError, match="amplitude needs 2 entries"):
        SinusoidReference(center=(0.0, 0.0), amplitude=(0.1, 0.1, 0.1), frequency=1.0, phase=0.0)


@pytest.mark.parametrize("normal", [(0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (1.0, -2.0, 0.5), (0.0, 0.0, 3.0)])
def test_circle_has_its_radius_and_lies_in_the_plane(normal):
    center = np.array([0.4, -0.1, 0.6])
    ref = CircleReference(center=center, radius=0.15, frequency=0.25, normal=normal, phase=0.3)
    unit = np.asarray(normal) / np.linalg.norm(normal)
    np.testing.assert_allclose(ref.normal, unit, atol=1e-15)
    for t in np.linspace(0.0, 4.0, 17):
        z, dz, ddz = ref.sample(t)
        assert np.linalg.norm(z - center) == pytest.approx(0.15, abs=1e-14)
        assert (z - center) @ unit == pytest.approx(0.0, abs=1e-14)
        assert dz @ unit == pytest.approx(0.0, abs=1e-14)
        assert ddz @ unit == pytest.approx(0.0, abs=1e-14)
        # uniform motion on a circle: speed 2πfa, centripetal acceleration (2πf)²a towards c
        om = 2 * math.pi * 0.25
        assert np.linalg.norm(dz) == pytest.approx(om * 0.15, rel=1e-12)
        np.testing.assert_allclose(ddz, -om * om * (z - center), atol=1e-14)
    assert_derivatives_match_finite_differences(ref)


def test_circle_frequency_is_in_hertz():
    f = 0.4
    ref = CircleReference(center=(0.0, 0.0, 0.0), radius=0.1, frequency=f)
    z0 = ref.sample(0.0)[0]
    np.testing.assert_allclose(ref.sample(1.0 / f)[0], z0, atol=1e-14)  # one period is 1/f s
    np.testing.assert_allclose(ref.sample(0.5 / f)[0], -z0, atol=1e-14)  # half a turn
    t = 0.3
    zt = ref.sample(t)[0]
    angle = math.atan2(np.cross(z0, zt) @ ref.normal, z0 @ zt)
    assert angle == pytest.approx(2 * math.pi * f * t, abs=1e-12)


def test_circle_starts_along_the_given_axis():
    ref = CircleReference(center=(1.0, 2.0, 3.0), radius=0.2, frequency=1.0, normal=(0.0, 0.0, 1.0),
                          axis=(1.0, 1.0, 5.0))  # its out-of-plane part is projected away
    z0 = ref.sample(0.0)[0]
    expected = 0.2 * np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    np.testing.assert_allclose(z0 - np.array([1.0, 2.0, 3.0]), expected, atol=1e-15)


def test_ellipse_has_semi_axes_radius_and_radius2():
    center = np.array([0.0, 0.5, 0.2])
    ref = CircleReference(center=center, radius=0.3, radius2=0.1, frequency=0.5, normal=(0.0, 1.0, 0.0))
    ts = np.linspace(0.0, 2.0, 2001)  # one period
    dist = np.array([np.linalg.norm(ref.sample(t)[0] - center) for t in ts])
    assert dist.max() == pytest.approx(0.3, abs=1e-6)
    assert dist.min() == pytest.approx(0.1, abs=1e-6)
    start = ref.sample(0.0)[0] - center
    quarter = ref.sample(0.5)[0] - center  # a quarter period later
    assert np.linalg.norm(start) == pytest.approx(0.3, abs=1e-15)  # t = 0 on the major axis
    assert np.linalg.norm(quarter) == pytest.approx(0.1, abs=1e-15)  # then on the minor one
    assert start @ quarter == pytest.approx(0.0, abs=1e-15)
    assert_derivatives_match_finite_differences(ref)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"center": (0.0, 0.0)}, "center must have 3 entries"),
        ({"normal": (0.0, 0.0, 0.0)}, "non-zero 3-vector"),
        ({"normal": (0.0, 1.0)}, "non-zero 3-vector"),
        ({"radius": 0.0}, "radii must be positive"),
        ({"radius": -0.1}, "radii must be positive"),
        ({"radius2": 0.0}, "radii must be positive"),
        ({"axis": (0.0, 0.0, 2.0)}, "must not be parallel"),
    ],
)
def test_circle_rejects_bad_input(kwargs, match):
    args = {"center": (0.0, 0.0, 0.0), "radius": 0.1, "frequency": 1.0, "normal": (0.0, 0.0, 1.0), **kwargs}
    with pytest.raises(ParameterError, match=match):
        CircleReference(**args)
