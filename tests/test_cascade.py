"""The cascade: its PI current loops against their design (a first-order lag of bandwidth ω_c,
by an independent integration of eq. 9), their anti-windup at the supply, and the whole
controller tracking on the paper's arm."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rled_redundant.controllers.cascade import CascadeParams, current_loops
from rled_redundant.metrics import l2_per_coordinate
from rled_redundant.motors import Motors
from rled_redundant.scenario import load_scenario, run

L, R, KV = 0.05, 2.0, 0.3          # one motor [H, Ω, V·s/rad]


def loop_params(omega_c, supply=math.inf, scale=1.0):
    """The PI loop of one motor, designed on a known motor ``scale`` × the true one."""
    km = Motors(inductance=np.array([scale * L]), resistance=np.array([scale * R]),
                torque_constant=np.array([1.0]), back_emf_constant=np.array([scale * KV]),
                voltage_limit=np.array([math.inf]), current_limit=np.array([math.inf]))
    return CascadeParams(gains=None, motors=km, Kp=km.inductance * omega_c, Ki=km.resistance * omega_c,
                         supply=np.array([supply]))


def step_response(p, I_d, horizon, speed=0.0, clip=math.inf):
    """I(t) of eq. 9, L İ = clip(U) − R I − k_v q̇, under the PI loop, by solve_ivp."""
    def f(t, x):
        I, integral = x[:1], x[1:]
        U, integral_rate, _ = current_loops(np.array([I_d]), I, np.array([speed]), integral, p)
        applied = np.clip(U, -clip, clip)
        return np.concatenate(((applied - R * I - KV * speed) / L, integral_rate))
    t = np.linspace(0.0, horizon, 2001)
    sol = solve_ivp(f, (0.0, horizon), [0.0, 0.0], t_eval=t, rtol=1e-9, atol=1e-12, max_step=horizon / 2000)
    return t, sol.y[0]


@pytest.mark.parametrize("omega_c", [200.0, 1000.0])
def test_the_current_follows_a_step_as_a_first_order_lag_of_the_design_bandwidth(omega_c):
    t, I = step_response(loop_params(omega_c), I_d=2.0, horizon=5.0 / omega_c, speed=1.5)
    np.testing.assert_allclose(I, 2.0 * (1.0 - np.exp(-omega_c * t)), atol=2e-3)  # the PI zero cancels R/L
    rise = np.interp(1.0 - math.exp(-1.0), I / 2.0, t)
    assert rise == pytest.approx(1.0 / omega_c, rel=0.01)


def test_a_ten_percent_model_error_moves_the_bandwidth_by_about_as_much():
    t, I = step_response(loop_params(500.0, scale=0.9), I_d=1.0, horizon=0.02)
    rise = np.interp(1.0 - math.exp(-1.0), I, t)
    assert 1.0 / 500.0 < rise < 1.25 / 500.0  # K_p = L̂ω_c with L̂ = 0.9 L: about 10 % slower
    assert I[-1] == pytest.approx(1.0, abs=1e-3)  # the integrator removes the offset


def test_anti_windup_keeps_a_saturated_step_from_overshooting():
    """A step the supply cannot follow at once: with the anti-windup the current settles without
    overshoot; the integrator left free (the loop not told of the supply) winds up and overshoots."""
    clip = 15.0  # [V]: the step needs R·I_d = 10 V held, and much more to rise at ω_c
    _, held = step_response(loop_params(1000.0, supply=clip), I_d=5.0, horizon=0.3, clip=clip)
    _, free = step_response(loop_params(1000.0), I_d=5.0, horizon=0.3, clip=clip)
    assert held.max() <= 5.0 * 1.01 and held[-1] == pytest.approx(5.0, rel=1e-3)
    assert free.max() > 5.0 * 1.2  # the wound-up integrator's overshoot


def test_the_cascade_tracks_on_the_papers_arm():
    """With the paper's K₁ = 100 (its disturbances need that stiffness: computed torque has no
    other defence) and ω_c = 300 rad/s, within 6 mm over the first second, currents followed."""
    s = load_scenario("paper").replace(**{"controller.kind": "cascade", "controller.K1": 100.0,
                                          "controller.current_bandwidth": 300.0, "simulation.horizon": 1.0})
    res = run(s, engine="interpreted")
    assert res.completed and res.verdict["level"] in ("valid", "valid with warnings")
    assert max(l2_per_coordinate(res)) < 5e-3 and np.max(np.linalg.norm(res["e"], axis=1)) < 6e-3
    assert np.max(np.abs(res["e1"][100:])) < 0.1 * np.max(np.abs(res["I_d"]))  # the PI loops hold I near I_d
    assert not res["windup"].any()  # no supply here: the integrators never held
