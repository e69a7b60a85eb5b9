"""Controllers: the state layout, the proposed controller's laws (eqs. 29, 33, 35–38, E of
eq. 39) and the baseline's, each against the formula written out from its parts; then
short closed-loop runs of the paper scenario, asserting that e and e_N converge."""

from __future__ import annotations

import numpy as np
import pytest

from rled_redundant import metrics
from rled_redundant.adaptation import Modifications
from rled_redundant.controllers import (
    CurrentLoopGains,
    ProposedController,
    StateLayout,
    TaskSpaceGains,
    TaskSpaceStage,
)
from rled_redundant.controllers.task_space import task_space_terms
from rled_redundant.exceptions import ParameterError
from rled_redundant.reference import CircleReference
from rled_redundant.scenario import build, paper_scenario, run

MODS = Modifications(sigma_weights=0.1, sigma_bounds=0.2, bound_max=50.0, delta_floor=0.5, delta1_floor=0.3)

#: gains made distinct from one another (and from 1) so that a swapped gain shows
GAINS = {
    "controller.gamma_W": 2.0, "controller.gamma_W1": 3.0, "controller.gamma_phi": 1.5,
    "controller.gamma_psi": 0.7, "controller.gamma_delta": 1.2, "controller.gamma_delta1": 0.8,
    "controller.phi0": (0.1, 0.2, 0.3, 0.4), "controller.psi0": (0.5, 0.6),
    "controller.delta0": 1.3, "controller.delta1_0": 0.9,
}
#: networks that see their inputs (the paper's raw σ = 0.2 ones are ≈ 0 everywhere, test_rbf.py)
SCALED_NETWORKS = {
    "controller.network.input_scale": 0.1, "controller.network.width": 1.0,
    "controller.current_network.input_scale": 0.1, "controller.current_network.width": 1.0,
}


def make_setup(case="g1", controller="proposed", **changes):
    s = paper_scenario(case, controller).replace(
        **{"simulation.horizon": 0.01, "controller.modifications": MODS, **GAINS, **SCALED_NETWORKS, **changes})
    return build(s)


def random_plant_state(setup, rng):
    n = setup.known_model.n
    q = setup.x0[:n] + rng.uniform(-0.2, 0.2, n)
    return q, rng.normal(size=n), 2.0 * rng.normal(size=n)


def random_controller_state(controller, rng):
    L = controller.layout
    parts = {"W": rng.normal(size=L.shapes["W"]), "phi": rng.uniform(0.5, 3.0, 4), "delta": 1.7}
    if "W1" in L.shapes:
        parts.update(W1=rng.normal(size=L.shapes["W1"]), psi=rng.uniform(0.5, 3.0, 2), delta1=0.4)
    if "zeta" in L.shapes:
        parts["zeta"] = rng.normal(size=L.shapes["zeta"])
    return L.pack(**parts), parts


def robust(rho, s, delta):
    return rho**2 * s / (rho * np.linalg.norm(s) + delta)


def expected_force(controller, t, q, v, parts):
    """Eq. 29 from its parts: X̂ + K₁ r + Jᵀ e + Ŵᵀ ξ(y) + ρ̂² r/(ρ̂‖r‖ + δ), ρ̂ = Bᵀφ̂ (eq. 28)."""
    stage = controller.stage
    terms = task_space_terms(stage.known, stage.reference, stage.subtask, stage.gains.alpha, t, q, v)
    y = np.concatenate([terms.ddzd, terms.dzd, terms.zd, terms.edot, q, v, terms.g, terms.gdot])
    xi = stage.network.basis(y)
    rho = np.array([1.0, np.linalg.norm(v), 1.0, 1.0]) @ parts["phi"]
    K1 = 100.0  # K₁ = diag(100, 100, 100), section 7
    force = terms.X + K1 * terms.r + terms.J.T @ terms.e + parts["W"].T @ xi + robust(rho, terms.r, parts["delta"])
    return force, terms, xi


def test_state_layout_packs_and_views_round_trip(rng):
    L = StateLayout(W=(5, 3), phi=(4,), delta=(), zeta=(3,))
    assert L.size == 15 + 4 + 1 + 3
    W, phi, zeta = rng.normal(size=(5, 3)), rng.normal(size=4), rng.normal(size=3)
    z = L.pack(W=W, phi=phi, delta=0.25, zeta=zeta)
    assert z.shape == (23,)
    np.testing.assert_array_equal(L.view(z, "W"), W)
    np.testing.assert_array_equal(L.view(z, "phi"), phi)
    np.testing.assert_array_equal(L.view(z, "zeta"), zeta)
    assert L.view(z, "delta") == 0.25 and isinstance(L.view(z, "delta"), float)
    # the slices tile the vector in order
    starts = [L.slices[k].start for k in ("W", "phi", "delta", "zeta")]
    assert starts == [0, 15, 19, 20]


def test_proposed_state_size_and_initial_state():
    setup = make_setup(**{"controller.feedforward": "none"})
    c = setup.controller
    n, N, N1 = 3, c.stage.network.nodes, c.current_network.nodes
    assert (N, N1) == (5, 5)
    assert c.layout.size == N * n + N1 * n + 4 + 2 + 1 + 1
    z0 = c.initial_state()
    L = c.layout
    assert not L.view(z0, "W").any() and not L.view(z0, "W1").any()
    np.testing.assert_array_equal(L.view(z0, "phi"), [0.1, 0.2, 0.3, 0.4])   # φ̂(0)
    np.testing.assert_array_equal(L.view(z0, "psi"), [0.5, 0.6])             # ψ̂(0)
    assert L.view(z0, "delta") == 1.3 and L.view(z0, "delta1") == 0.9      # δ(0), δ₁(0)


def test_command_filter_starts_at_the_desired_current(rng):
    setup = make_setup(**{"controller.feedforward": "filter"})
    c = setup.controller
    assert c.layout.size == 5 * 3 * 2 + 8 + 3
    q, v, current = random_plant_state(setup, rng)
    z0 = c.initial_state(0.0, q, v, current)
    out = c.evaluate(0.0, q, v, current, z0, want_signals=True)
    np.testing.assert_allclose(c.layout.view(z0, "zeta"), out.signals["I_d"], rtol=1e-13)
    np.testing.assert_allclose(c.layout.view(out.state_rate, "zeta"), 0.0, atol=1e-9)  # no step at t = 0
    assert not c.layout.view(c.initial_state(), "zeta").any()  # without measurements: zero


@pytest.mark.parametrize("feedforward", ["none", "filter"])
def test_desired_current_is_eq_29(feedforward, rng):
    setup = make_setup(**{"controller.feedforward": feedforward})
    c = setup.controller
    for _ in range(3):
        t = rng.uniform(0.0, 10.0)
        q, v, current = random_plant_state(setup, rng)
        zc, parts = random_controller_state(c, rng)
        out = c.evaluate(t, q, v, current, zc, want_signals=True)
        force, _, xi = expected_force(c, t, q, v, parts)
        np.testing.assert_allclose(out.signals["tau_d"], force, rtol=1e-12, atol=1e-10)
        np.testing.assert_allclose(out.signals["I_d"], force / c.motors.torque_constant, rtol=1e-12, atol=1e-10)
        assert np.linalg.norm(parts["W"].T @ xi) > 0.1  # the network term is really in it


def expected_voltage(c, t, q, v, current, parts, I_d):
    """Eq. 33 from its parts: Ŵ₁ᵀ ξ₁(y₁) + K_d1 e₁ + ρ̂₁² e₁/(ρ̂₁‖e₁‖ + δ₁), y₁ = [q, q̇, r, I]."""
    stage = c.stage
    e1 = I_d - current
    r = task_space_terms(stage.known, stage.reference, stage.subtask, stage.gains.alpha, t, q, v).r
    xi1 = c.current_network.basis(np.concatenate([q, v, r, current]))
    rho1 = np.array([1.0, np.linalg.norm(v)]) @ parts["psi"]
    Kd1 = 0.5  # K_d1 = diag(0.5, 0.5, 0.5), section 7
    return parts["W1"].T @ xi1 + Kd1 * e1 + robust(rho1, e1, parts["delta1"]), xi1, e1


def test_voltage_is_eq_33_without_feedforward(rng):
    setup = make_setup(**{"controller.feedforward": "none"})
    c = setup.controller
    for _ in range(3):
        q, v, current = random_plant_state(setup, rng)
        zc, parts = random_controller_state(c, rng)
        t = rng.uniform(0.0, 10.0)
        out = c.evaluate(t, q, v, current, zc, want_signals=True)
        U, xi1, _ = expected_voltage(c, t, q, v, current, parts, out.signals["I_d"])
        np.testing.assert_allclose(out.command, U, rtol=1e-12, atol=1e-10)
        assert np.linalg.norm(parts["W1"].T @ xi1) > 0.1


def test_voltage_with_the_command_filter_adds_the_known_motor_model(rng):
    setup = make_setup(**{"controller.feedforward": "filter", "controller.filter_time_constant": 0.01})
    c = setup.controller
    m = c.motors
    for _ in range(3):
        q, v, current = random_plant_state(setup, rng)
        zc, parts = random_controller_state(c, rng)
        t = rng.uniform(0.0, 10.0)
        out = c.evaluate(t, q, v, current, zc, want_signals=True)
        I_d = out.signals["I_d"]
        U, _, _ = expected_voltage(c, t, q, v, current, parts, I_d)
        Id_rate = (I_d - parts["zeta"]) / 0.01
        H_hat = m.resistance * current + m.back_emf_constant * v + m.inductance * Id_rate  # Ĥ, eq. 24
        np.testing.assert_allclose(out.command, U + H_hat, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(c.layout.view(out.state_rate, "zeta"), Id_rate, rtol=1e-12, atol=1e-9)


def test_voltage_with_model_feedforward_uses_the_rate_of_i_d_along_the_predicted_motion(rng):
    setup = make_setup(**{"controller.feedforward": "model"})
    c = setup.controller
    m, known = c.motors, setup.known_model
    t = 1.1
    q, v, current = random_plant_state(setup, rng)
    zc, parts = random_controller_state(c, rng)
    out = c.evaluate(t, q, v, current, zc, want_signals=True)
    U, _, _ = expected_voltage(c, t, q, v, current, parts, out.signals["I_d"])
    # İ_d by a central difference of our own, along q̈ = M̂⁻¹(K̂_m I − Ĉq̇ − Ĝ) and ż_c = its rate
    a = np.linalg.solve(known.mass_matrix(q), m.torque_constant * current
                        - known.coriolis_matrix(q, v) @ v - known.gravity_torque(q))
    h = 3e-6  # not the controller's own step (1e-5)

    def I_d(s):
        state = (t + s, q + s * v + 0.5 * s * s * a, v + s * a, current, zc + s * out.state_rate)
        return c.evaluate(*state, want_signals=True).signals["I_d"]

    Id_rate = (I_d(h) - I_d(-h)) / (2 * h)
    H_hat = m.resistance * current + m.back_emf_constant * v + m.inductance * Id_rate
    np.testing.assert_allclose(out.command, U + H_hat, rtol=1e-8, atol=1e-6)


@pytest.mark.parametrize("mods", [Modifications(), MODS], ids=["literal", "modified"])
def test_adaptation_rates_are_eqs_35_to_38(mods, rng):
    setup = make_setup(**{"controller.feedforward": "none", "controller.modifications": mods})
    c = setup.controller
    L = c.layout
    for _ in range(3):
        t = rng.uniform(0.0, 10.0)
        q, v, current = random_plant_state(setup, rng)
        zc, p = random_controller_state(c, rng)
        out = c.evaluate(t, q, v, current, zc, want_signals=True)
        force, terms, xi = expected_force(c, t, q, v, p)
        _, xi1, e1 = expected_voltage(c, t, q, v, current, p, out.signals["I_d"])
        r, sw, sb = terms.r, mods.sigma_weights, mods.sigma_bounds
        B, D = np.array([1.0, np.linalg.norm(v), 1.0, 1.0]), np.array([1.0, np.linalg.norm(v)])
        expected = {
            "W": 2.0 * (np.outer(xi, r) - sw * p["W"]),                                     # eq. 35
            "W1": 3.0 * (np.outer(xi1, e1) - sw * p["W1"]),                                 # eq. 36
            "phi": 1.5 * (B * np.linalg.norm(r) - sb * (p["phi"] - [0.1, 0.2, 0.3, 0.4])),  # eq. 37
            "psi": 0.7 * (D * np.linalg.norm(e1) - sb * (p["psi"] - [0.5, 0.6])),            # eq. 38
            "delta": -1.2 * (p["delta"] - mods.delta_floor),                                 # δ̇ = −γδ
            "delta1": -0.8 * (p["delta1"] - mods.delta1_floor),                              # δ̇₁ = −γ₁δ₁
        }
        for name, value in expected.items():
            np.testing.assert_allclose(L.view(out.state_rate, name), value, rtol=1e-11, atol=1e-10, err_msg=name)


def test_proposed_lyapunov_is_eq_39_with_zero_ideal_parameters(rng):
    setup = make_setup(**{"controller.feedforward": "none"})
    c = setup.controller
    q, v, current = random_plant_state(setup, rng)
    zc, p = random_controller_state(c, rng)
    s = c.evaluate(0.3, q, v, current, zc, want_signals=True).signals
    M = setup.plant.model.mass_matrix(q)
    Lm = setup.plant.motors.inductance
    e, r, e1 = s["e"], s["r"], s["e1"]
    expected = (0.5 * e @ e + 0.5 * r @ M @ r + 0.5 * e1 @ (Lm * e1)
                + 0.5 * np.sum(p["W"] ** 2) / 2.0 + 0.5 * np.sum(p["W1"] ** 2) / 3.0
                + 0.5 * p["phi"] @ p["phi"] / 1.5 + 0.5 * p["psi"] @ p["psi"] / 0.7
                + p["delta"] / 1.2 + p["delta1"] / 0.8)
    assert c.lyapunov(s, M, Lm, zc) == pytest.approx(expected, rel=1e-13)


def test_baseline_on_the_rled_plant_sends_the_static_motor_model_voltage(rng):
    setup = make_setup(controller="baseline")
    c = setup.controller
    assert c.output_kind == "voltage" and setup.plant.electric
    m = c.motor_model
    for _ in range(3):
        t = rng.uniform(0.0, 10.0)
        q, v, current = random_plant_state(setup, rng)
        zc, p = random_controller_state(c, rng)
        out = c.evaluate(t, q, v, current, zc, want_signals=True)
        tau, _, _ = expected_force(c, t, q, v, p)
        np.testing.assert_allclose(out.signals["tau_d"], tau, rtol=1e-12, atol=1e-10)
        np.testing.assert_allclose(out.command, m.resistance * tau / m.torque_constant + m.back_emf_constant * v,
                                   rtol=1e-12, atol=1e-10)
        np.testing.assert_allclose(out.signals["e1"], tau / m.torque_constant - current, rtol=1e-12, atol=1e-10)


def test_baseline_on_the_torque_plant_outputs_eq_29_as_a_torque(rng):
    setup = make_setup(controller="baseline", **{"controller.baseline_plant": "torque"})
    c = setup.controller
    assert c.output_kind == "torque" and not setup.plant.electric
    assert c.layout.size == 5 * 3 + 4 + 1
    for _ in range(3):
        t = rng.uniform(0.0, 10.0)
        q, v, _ = random_plant_state(setup, rng)
        zc, p = random_controller_state(c, rng)
        out = c.evaluate(t, q, v, None, zc, want_signals=True)
        tau, terms, xi = expected_force(c, t, q, v, p)
        np.testing.assert_allclose(out.command, tau, rtol=1e-12, atol=1e-10)
        L = c.layout
        np.testing.assert_allclose(L.view(out.state_rate, "W"), 2.0 * (np.outer(xi, terms.r) - 0.1 * p["W"]),
                                   rtol=1e-11, atol=1e-12)


def test_gains_and_networks_are_validated():
    with pytest.raises(ParameterError, match="alpha must be positive definite"):
        TaskSpaceGains(alpha=(5.0, -1.0), K1=100.0)
    with pytest.raises(ParameterError, match="phi0"):
        TaskSpaceGains(alpha=5.0, K1=100.0, phi0=(1.0, 2.0))
    with pytest.raises(ParameterError, match="alpha needs 1 or m = 2"):
        TaskSpaceGains(alpha=(1.0, 2.0, 3.0), K1=100.0).sized(2, 3)
    with pytest.raises(ParameterError, match="K_d1 must be positive definite"):
        CurrentLoopGains(Kd1=0.0)
    with pytest.raises(ParameterError, match="psi0"):
        CurrentLoopGains(Kd1=0.5, psi0=(1.0,))
    setup = make_setup()
    c = setup.controller
    circle = CircleReference(center=(0.4, 0.5, 0.0), radius=0.1, frequency=0.2)
    with pytest.raises(ParameterError, match="reference has 3 coordinates"):
        TaskSpaceStage(setup.known_model, circle, c.stage.subtask, c.stage.gains, c.stage.network)
    with pytest.raises(ParameterError, match="second network takes"):
        ProposedController(setup.known_model, c.motors, c.stage.reference, c.stage.subtask, c.stage.gains,
                           c.current_gains, c.stage.network, c.stage.network)
    with pytest.raises(ParameterError, match="filter_time_constant"):
        ProposedController(setup.known_model, c.motors, c.stage.reference, c.stage.subtask, c.stage.gains,
                           c.current_gains, c.stage.network, c.current_network, filter_time_constant=0.0)


# Closed loop. Horizons of 2–3 s (2–5 s of wall time each); the thresholds are the measured
# values (noted beside them) with a margin of about 3.


def closed_loop(case, controller="proposed", start="on_path", horizon=2.0, log_every=1):
    return run(paper_scenario(case, controller, start=start).replace(
        **{"simulation.horizon": horizon, "simulation.log_every": log_every}))


@pytest.fixture(scope="module")
def g1_on_path():
    return closed_loop("g1")


@pytest.mark.slow
@pytest.mark.parametrize("case", ["g1", "g3"])
def test_proposed_tracks_from_the_path(case, g1_on_path):
    res = g1_on_path if case == "g1" else closed_loop(case)
    assert res.completed, res.status
    assert res.final_time == pytest.approx(2.0)
    t, e, eN = res.t, res["e"], res["e_N"]
    # below the paper's Table 3 (0.035 / 0.032 for g1, 0.030 / 0.028 for g3) on every coordinate
    rmse = metrics.rmse_per_coordinate(res)
    assert rmse[0] < 0.0298 and rmse[1] < 0.0279, rmse
    assert metrics.l2_norm(e, t, t0=1.0) < 0.01          # measured 0.0034 (g1), 0.0034 (g3)
    assert metrics.l2_norm(eN, t, t0=1.0) < 0.02         # measured 0.0068, 0.0071
    assert np.linalg.norm(e, axis=1).max() < 0.015       # it never leaves the path by more than 1.5 cm
    assert np.all(np.isfinite(res["lyapunov"]))


@pytest.mark.slow
@pytest.mark.parametrize("case", ["g1", "g3"])
def test_proposed_converges_from_rest_off_the_path(case):
    res = closed_loop(case, start="rest_offset", horizon=3.0, log_every=5)
    assert res.completed, res.status
    t, e, eN = res.t, np.linalg.norm(res["e"], axis=1), np.linalg.norm(res["e_N"], axis=1)
    assert e[0] == pytest.approx(0.05, abs=1e-9)  # 5 cm off the path, at rest
    # the arm lags while its current builds up (L/(R + K_d1) ≈ 3 s), then closes in steadily
    assert e.max() < 0.1                                     # measured 0.075 at t ≈ 0.3 s
    assert np.all(np.diff(e[t >= 0.5]) < 0.0)
    assert e[-1] < 0.4 * e[0]                                # measured 0.0103 / 0.05 (both cases)
    late, early = t >= 2.5, t <= 1.0
    assert e[late].max() < 0.5 * e[early].max()              # measured 0.023 vs 0.075
    assert eN[late].max() < 0.02                             # measured 0.0072 (g1), 0.0069 (g3)
    if case == "g3":  # g3's subtask starts unsatisfied: e_N(0) = 0.043 rad/s
        assert eN[late].max() < 0.35 * eN[0]
    E = res["lyapunov"]
    assert np.all(np.isfinite(E)) and E[-1] < 0.8 * E[0]     # measured 7327 vs 11412


@pytest.mark.slow
def test_baseline_on_the_rled_plant_is_much_worse(g1_on_path):
    base = closed_loop("g1", "baseline")
    assert base.completed, base.status
    ours, theirs = metrics.rmse_per_coordinate(g1_on_path), metrics.rmse_per_coordinate(base)
    ratios = [b / p for p, b in zip(ours, theirs)]
    assert min(ratios) > 10.0, ratios                        # measured 71 (x) and 41 (y) over 2 s
    assert metrics.rmse_subtask(base) > 10.0 * metrics.rmse_subtask(g1_on_path)  # measured 0.44 vs 0.0065
