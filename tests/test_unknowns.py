"""The truth beside the networks (:mod:`rled_redundant.unknowns`): what the true plant says the
controller's stages must supply, checked against the closed loop's own error dynamics — the
logged r, e, e₁ and the controller's terms must satisfy eq. 30 with it."""

from __future__ import annotations

import numpy as np
import pytest

from rled_redundant.scenario import build, load_scenario, run


@pytest.fixture(scope="module")
def learning_run():
    s = load_scenario("paper_learning").replace(**{"simulation.horizon": 0.4, "simulation.log_every": 1})
    return build(s), run(s, engine="interpreted")


def test_the_unknown_torque_closes_the_error_dynamics_of_eq_30(learning_run):
    """M ṙ + (V + K₁) r + Jᵀe + Ŵᵀξ + ρ̂²r/(ρ̂‖r‖ + δ) − K_m e₁ = X − X̂ + F + T_d + (K̂_m − K_m) I_d
    along the run: the left side from the logs and the true M, V (ṙ by finite differences),
    the right side the module's ``unknown_torque``."""
    setup, res = learning_run
    true, known = setup.true_model, setup.known_model
    t, q, v, r, e = res.t, res["q"], res["v"], res["r"], res["e"]
    r_dot = np.gradient(r, t, axis=0)
    km = setup.system.plant.values.motors.torque_constant
    K1 = setup.system.controller.values.gains.K1
    left = []
    for k in range(len(t)):
        robust = res["rho"][k] ** 2 * r[k] / (res["rho"][k] * np.linalg.norm(r[k]) + res["delta"][k])
        left.append(true.mass_matrix(q[k]) @ r_dot[k] + (true.coriolis_matrix(q[k], v[k]) + np.diag(K1)) @ r[k]
                    + known.jacobian(q[k]).T @ e[k] + res["nn"][k] + robust - km * res["e1"][k])
    inner = slice(5, -5)
    scale = np.abs(res["unknown_torque"][inner]).max()
    assert scale > 0.5  # a 50 % light model, T_d and friction: there is much to supply [N·m]
    np.testing.assert_allclose(np.array(left)[inner], res["unknown_torque"][inner], atol=2e-3 * scale)


def test_the_networks_share_is_part_of_the_whole(learning_run):
    """X̃ is the inertial part of the unknown torque; without friction, T_d and a K_m error they
    are one (checked on a run with those off), and H − Ĥ carries the motor model's error."""
    _, res = learning_run
    assert np.abs(res["X_tilde"]).max() > 0.1 and np.abs(res["H_tilde"]).max() > 0.1
    s = load_scenario("paper_learning").replace(**{
        "simulation.horizon": 0.2, "plant.coulomb_friction": 0.0, "plant.viscous_friction": 0.0,
        "plant.torque_disturbance": {"frequencies": [1.0], "sine": [[0.0]] * 3, "cosine": [[0.0]] * 3},
        "plant.voltage_disturbance": {"frequencies": [1.0], "sine": [[0.0]] * 3, "cosine": [[0.0]] * 3},
        "motors.known_scale": {"inductance": 1.0, "resistance": 1.0, "torque_constant": 1.0,
                               "back_emf_constant": 1.0}})
    clean = run(s, engine="interpreted")
    np.testing.assert_allclose(clean["unknown_torque"], clean["X_tilde"], atol=1e-12)
    np.testing.assert_allclose(clean["H_tilde"], 0.0, atol=1e-12)   # Ĥ = H: the motors known exactly
    np.testing.assert_allclose(clean["unknown_voltage"], 0.0, atol=1e-12)


def test_a_run_that_reads_no_derived_signal_skips_them_and_keeps_the_rest():
    """``simulate(derive=False)`` (a sweep's row) leaves out the Lyapunov function and the truth,
    nothing else: every other signal and figure as with them."""
    from rled_redundant.engine import simulate
    from rled_redundant.unknowns import UNKNOWNS

    s = load_scenario("paper").replace(**{"simulation.horizon": 0.05})
    setup = build(s)
    whole = simulate(setup.system, s.simulation, engine="interpreted")
    bare = simulate(setup.system, s.simulation, engine="interpreted", derive=False)
    derived = {"lyapunov", *UNKNOWNS}
    assert derived <= set(whole.signals) and not derived & set(bare.signals)
    assert set(whole.signals) - derived == set(bare.signals)
    for name, value in bare.signals.items():
        np.testing.assert_array_equal(value, whole.signals[name], err_msg=name)
    assert bare.status == whole.status and bare.peaks.keys() == whole.peaks.keys()
