"""The task-space quantities of section 3 on the paper scenario (case g2): e (eq. 11), ė
(eq. 13), r (eq. 15), e_N (eqs. 12 and 17), the identity ė = −αe + Jr (eq. 16), v̇_r
against finite differences along a trajectory, and X̂ (eq. 21) from the known model."""

from __future__ import annotations

import numpy as np
import pytest

from rled_redundant.controllers.task_space import network_input, network_input_dim, task_space_terms
from rled_redundant.scenario import build, paper_scenario


@pytest.fixture(scope="module")
def setup():
    # the known model made explicitly different from the true one (the paper.toml choice may change)
    return build(paper_scenario("g2").replace(**{"known_model.mass_scale": 0.8, "known_model.payload_mass": 0.0}))


def terms_at(setup, t, q, v):
    stage = setup.controller.stage
    return task_space_terms(stage.known, stage.reference, stage.subtask, stage.gains.alpha, t, q, v)


def random_states(setup, rng, count=6):
    """States around the scenario's start, elbow up, away from singularities."""
    n = setup.known_model.n
    q0 = setup.x0[:n]
    for _ in range(count):
        yield rng.uniform(0.0, 12.0), q0 + rng.uniform(-0.3, 0.3, n), rng.normal(size=n)


def paper_alpha():
    return np.array([5.0, 10.0])  # α = diag(5, 10), section 7


def test_the_paper_scenario_uses_alpha_and_the_manipulability_subtask(setup):
    stage = setup.controller.stage
    np.testing.assert_array_equal(stage.gains.alpha, paper_alpha())
    assert stage.subtask.to_dict()["kind"] == "manipulability"


def test_errors_are_eqs_11_13_15_and_12(setup, rng):
    model = setup.known_model
    for t, q, v in random_states(setup, rng):
        terms = terms_at(setup, t, q, v)
        zd = np.array([0.45 + 0.2 * np.cos(0.5 * t), 0.57 + 0.2 * np.sin(t)])  # eq. 46
        dzd = np.array([-0.1 * np.sin(0.5 * t), 0.2 * np.cos(t)])
        z = model.task_position(q)
        J = model.jacobian(q)
        np.testing.assert_allclose(terms.zd, zd, atol=1e-15)
        np.testing.assert_allclose(terms.z, z, atol=1e-15)
        np.testing.assert_allclose(terms.e, zd - z, atol=1e-15)                         # eq. 11
        np.testing.assert_allclose(terms.edot, dzd - J @ v, atol=1e-13)                 # eq. 13
        Jp = np.linalg.pinv(J)
        N = np.eye(3) - Jp @ J
        g, gdot = setup.controller.stage.subtask.evaluate(model, q, v)
        np.testing.assert_allclose(terms.g, g, atol=1e-15)
        np.testing.assert_allclose(terms.gdot, gdot, atol=1e-15)
        r = Jp @ (dzd + paper_alpha() * (zd - z)) + N @ g - v                           # eq. 15
        np.testing.assert_allclose(terms.r, r, atol=1e-12)
        np.testing.assert_allclose(terms.eN, N @ (g - v), atol=1e-12)                  # eq. 12
        np.testing.assert_allclose(terms.eN, N @ terms.r, atol=1e-12)                  # eq. 17
        np.testing.assert_allclose(terms.edot, -paper_alpha() * terms.e + J @ terms.r, atol=1e-12)  # eq. 16
        np.testing.assert_allclose(terms.vr - v, terms.r, atol=1e-15)
        np.testing.assert_allclose(terms.Jpinv, Jp, atol=1e-12)


def test_edot_is_the_time_derivative_of_e_along_a_motion(setup, rng):
    n = setup.known_model.n
    for t0, q0, v0 in random_states(setup, rng, 3):
        a = rng.normal(size=n)
        q_of = lambda t: q0 + v0 * (t - t0) + 0.5 * a * (t - t0) ** 2  # noqa: E731
        h = 1e-6
        fd = (terms_at(setup, t0 + h, q_of(t0 + h), v0).e - terms_at(setup, t0 - h, q_of(t0 - h), v0).e) / (2 * h)
        np.testing.assert_allclose(terms_at(setup, t0, q0, v0).edot, fd, atol=1e-8)


def test_vr_depends_on_time_and_configuration_only(setup, rng):
    """With g = g(q) (all the paper's cases), v_r = J⁺(ż_d + αe) + (I − J⁺J)g has no q̇ in it:
    that is what makes its closed-form rate exact whatever q̈ is."""
    for t, q, v in random_states(setup, rng, 3):
        np.testing.assert_allclose(terms_at(setup, t, q, v).vr, terms_at(setup, t, q, 3.0 * v + 1.0).vr, atol=1e-15)


def test_vr_dot_matches_finite_differences_for_any_acceleration(setup, rng):
    """d/dt v_r(t, q(t)) along q(t) = q0 + q̇0 (t − t0) + ½ a (t − t0)², q̇(t) = q̇0 + a (t − t0):
    the finite difference matches v̇_r(t0, q0, q̇0) for every a (v̇_r never sees q̈)."""
    n = setup.known_model.n
    h = 1e-5
    for t0, q0, v0 in random_states(setup, rng, 4):
        exact = terms_at(setup, t0, q0, v0).vr_dot
        for a in (np.zeros(n), 5.0 * rng.normal(size=n)):
            def vr(t):
                dt = t - t0
                return terms_at(setup, t, q0 + v0 * dt + 0.5 * a * dt * dt, v0 + a * dt).vr
            fd = (-vr(t0 + 2 * h) + 8 * vr(t0 + h) - 8 * vr(t0 - h) + vr(t0 - 2 * h)) / (12 * h)
            np.testing.assert_allclose(exact, fd, atol=1e-8 * max(1.0, np.abs(fd).max()))


def test_x_hat_is_eq_21_with_the_known_model(setup, rng):
    known, true = setup.known_model, setup.plant.model
    for t, q, v in random_states(setup, rng, 4):
        terms = terms_at(setup, t, q, v)
        M, C, G = known.mass_matrix(q), known.coriolis_matrix(q, v), known.gravity_torque(q)
        np.testing.assert_allclose(terms.M, M, atol=1e-12)
        np.testing.assert_allclose(terms.X, M @ terms.vr_dot + C @ terms.vr + G, atol=1e-10)
        # the controller's model is not the plant's: X̂ is the known part only (NOTES.md, eq. 29)
        assert np.linalg.norm(M - true.mass_matrix(q)) > 0.1 * np.linalg.norm(M)


def test_network_input_is_y_in_the_papers_order(setup, rng):
    t, q, v = next(random_states(setup, rng, 1))
    terms = terms_at(setup, t, q, v)
    y = network_input(terms, q, v)
    m, n = setup.known_model.m, setup.known_model.n
    assert y.shape == (network_input_dim(m, n),) == (4 * m + 4 * n,)
    parts = np.split(y, np.cumsum([m, m, m, m, n, n, n])[:])
    for part, expected in zip(parts, [terms.ddzd, terms.dzd, terms.zd, terms.edot, q, v, terms.g, terms.gdot]):
        np.testing.assert_array_equal(part, expected)
