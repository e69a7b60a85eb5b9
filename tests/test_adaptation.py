"""The adaptive robust term of eqs. 29/33 and the adaptation laws (eqs. 35–38, δ̇ = −γδ),
with and without the robust-adaptive modifications."""

from __future__ import annotations

import numpy as np
import pytest

from rled_redundant.adaptation import (
    Modifications,
    bound_rate,
    bound_regressor,
    current_bound_regressor,
    delta_rate,
    robust_term,
    weight_rate,
)
from rled_redundant.exceptions import ParameterError
from rled_redundant.schema import resolve

NO_BOUND = float("nan")  # upper = NaN: no projection from above


def test_robust_term_is_rho_squared_s_over_rho_norm_plus_delta(rng):
    for _ in range(10):
        s = rng.normal(size=3)
        rho, delta = rng.uniform(0.1, 5.0), rng.uniform(0.01, 2.0)
        expected = rho**2 * s / (rho * np.sqrt(np.sum(s**2)) + delta)
        np.testing.assert_allclose(robust_term(rho, s, delta), expected, rtol=1e-14)


def test_robust_term_is_bounded_by_rho_and_tends_to_the_sliding_term(rng):
    for _ in range(20):
        s = rng.normal(size=4) * 10.0 ** rng.uniform(-4, 2)
        rho = rng.uniform(0.0, 10.0)
        for delta in (1e-3, 0.5, 5.0):
            assert np.linalg.norm(robust_term(rho, s, delta)) <= rho * (1 + 1e-14)
        sliding = rho * s / np.linalg.norm(s)
        deltas = (1e-2, 1e-4, 1e-6, 1e-8)
        err = [np.linalg.norm(robust_term(rho, s, d) - sliding) for d in deltas]
        # ‖ρ̂²s/(ρ̂‖s‖ + δ) − ρ̂ s/‖s‖‖ = ρ̂δ/(ρ̂‖s‖ + δ): linear in δ as δ → 0
        norm = np.linalg.norm(s)
        np.testing.assert_allclose(err, [rho * d / (rho * norm + d) for d in deltas], rtol=1e-6, atol=1e-14)
        assert all(b < a for a, b in zip(err, err[1:]))


def test_robust_term_vanishes_without_a_bound():
    s = np.array([0.3, -0.4])
    np.testing.assert_array_equal(robust_term(0.0, s, 0.0), np.zeros(2))
    np.testing.assert_array_equal(robust_term(0.0, s, 1.0), np.zeros(2))
    np.testing.assert_array_equal(robust_term(2.0, np.zeros(2), 0.0), np.zeros(2))  # 0/0 is taken as 0


def test_regressors():
    v = np.array([3.0, 0.0, -4.0])
    np.testing.assert_array_equal(bound_regressor(v), [1.0, 5.0, 1.0, 1.0])  # eq. 28
    np.testing.assert_array_equal(current_bound_regressor(v), [1.0, 5.0])


def test_weight_rate_is_gamma_xi_s_transpose_minus_sigma_gamma_w(rng):
    xi, s, W = rng.uniform(size=5), rng.normal(size=3), rng.normal(size=(5, 3))
    np.testing.assert_allclose(weight_rate(2.0, xi, s, W, 0.0), 2.0 * np.outer(xi, s), rtol=1e-15)  # eq. 35
    np.testing.assert_allclose(weight_rate(2.0, xi, s, W, 0.3), 2.0 * (np.outer(xi, s) - 0.3 * W), rtol=1e-14)
    # the caller's weights are not changed
    W0 = W.copy()
    weight_rate(2.0, xi, s, W, 0.3)
    np.testing.assert_array_equal(W, W0)


def test_bound_rate_is_eq_37_without_modifications(rng):
    B = bound_regressor(rng.normal(size=3))
    theta = rng.uniform(0.0, 3.0, 4)
    rate = bound_rate(1.5, B, 0.7, theta, np.zeros(4), 0.0, NO_BOUND)
    np.testing.assert_allclose(rate, 1.5 * B * 0.7, rtol=1e-15)
    assert np.all(rate >= 0.0)  # the literal law can only grow the bound


def test_bound_rate_sigma_modification_pulls_back_to_the_initial_value(rng):
    B = np.array([1.0, 2.0, 1.0, 1.0])
    theta, theta0 = np.array([5.0, 1.0, 0.5, 2.0]), np.array([1.0, 1.0, 1.0, 1.0])
    rate = bound_rate(2.0, B, 0.1, theta, theta0, 0.5, NO_BOUND)
    np.testing.assert_allclose(rate, 2.0 * (B * 0.1 - 0.5 * (theta - theta0)), rtol=1e-14)
    assert rate[0] < 0 < rate[2]


def test_bound_rate_projection_keeps_the_bound_in_its_box():
    B = np.ones(4)
    theta = np.array([10.0, 10.5, 3.0, 0.0])
    rate = bound_rate(1.0, B, 1.0, theta, np.zeros(4), 0.0, 10.0)
    np.testing.assert_array_equal(rate, [0.0, 0.0, 1.0, 1.0])  # at or over the upper bound: no growth
    # at zero, σ cannot push it negative; above zero it may shrink
    rate = bound_rate(1.0, B, 0.0, np.array([0.0, 2.0, 0.0, 1.0]), np.array([1.0, 1.0, 0.5, 0.0]), 1.0, NO_BOUND)
    np.testing.assert_allclose(rate, [1.0, -1.0, 0.5, -1.0])
    rate = bound_rate(1.0, B, 0.0, np.array([0.0, -0.1, 0.2, 0.0]), np.array([0.0, 0.0, 0.0, 0.0]), 1.0, NO_BOUND)
    assert np.all(rate[[0, 1]] >= 0.0)
    # a bound that is over its box may still come down
    assert bound_rate(1.0, B, 0.0, np.full(4, 12.0), np.zeros(4), 1.0, 10.0)[0] == -12.0


def test_delta_rate_decays_to_the_floor():
    assert delta_rate(2.0, 3.0, 0.0) == -6.0  # δ̇ = −γ δ
    assert delta_rate(2.0, 3.0, 1.0) == -4.0
    assert delta_rate(2.0, 0.5, 1.0) == 1.0  # below the floor it comes back up
    assert delta_rate(2.0, 1.0, 1.0) == 0.0
    # integrated exactly: δ(t) = δ_min + (δ0 − δ_min) e^{−γt}
    delta, dt = 3.0, 1e-4
    for _ in range(10000):
        delta += dt * delta_rate(2.0, delta, 1.0)
    assert delta == pytest.approx(1.0 + 2.0 * np.exp(-2.0), rel=1e-3)


def test_modifications_literal_and_validation():
    assert Modifications().is_literal
    for change in ({"sigma_weights": 0.1}, {"sigma_bounds": 0.1}, {"bound_max": 5.0},
                   {"delta_floor": 0.1}, {"delta1_floor": 0.1}):
        assert not Modifications(**change).is_literal, change
    for bad in ({"sigma_weights": -0.1}, {"sigma_bounds": -1.0}, {"delta_floor": -1.0}, {"delta1_floor": -1.0}):
        with pytest.raises(ParameterError, match=">= 0"):
            Modifications(**bad)
    with pytest.raises(ParameterError, match="bound_max"):
        Modifications(bound_max=0.0)


def test_resolved_modifications_are_what_the_laws_read():
    """The controller's laws read Modifications through resolve: no bound_max is NaN, which
    bound_rate takes as no upper bound; a bound_max projects."""
    B, theta = np.ones(4), np.array([20.0, 5.0, 0.0, 1.0])
    literal = resolve(Modifications(), {})
    assert np.isnan(literal.bound_max) and literal.sigma_weights == literal.sigma_bounds == 0.0
    rate = bound_rate(1.0, B, 2.0, theta, np.zeros(4), literal.sigma_bounds, literal.bound_max)
    np.testing.assert_array_equal(rate, np.full(4, 2.0))  # eq. 37: no projection at all
    boxed = resolve(Modifications(bound_max=10.0), {})
    rate = bound_rate(1.0, B, 2.0, theta, np.zeros(4), boxed.sigma_bounds, boxed.bound_max)
    np.testing.assert_array_equal(rate, [0.0, 2.0, 2.0, 2.0])
    assert delta_rate(1.5, 3.0, resolve(Modifications(delta_floor=1.0), {}).delta_floor) == -3.0


@pytest.mark.parametrize("key", ["sigma_weights", "sigma_bounds", "bound_max", "delta_floor", "delta1_floor"])
def test_modifications_name_the_key_in_their_errors(key):
    with pytest.raises(ParameterError, match=f"controller.modifications.{key} = -1.0"):
        Modifications.from_table({key: -1.0}, "controller.modifications")
