"""tune's gains never slow a given loop that fits the step: a current loop faster than the outer
loop kept (only a motor too fast for the step brought down to it, one slower than half the
outer loop raised to it), a given α between a twentieth and a tenth of the outer loop's mode kept
(ur5_circle tuned with its K_d1 = 2 lowered to the outer loop's mode and α = 10 to 7.1 ran
18 mm over 5 s where the file as given ran 1.9 mm)."""

from __future__ import annotations

import numpy as np
import pytest

from rled_redundant.controllers.loops import outer_mode
from rled_redundant.scenario import build, load_scenario
from rled_redundant.tune import MODEL_MARGIN, ROBUST_SHARE, SHARE, path_configurations, tune
from rled_redundant.verdict import RK4_LIMIT


def _choice(tuning, key):
    return next((c for c in tuning.choices if c.key == key), None)


def _outer_mode(setup) -> float:
    """[rad/s] max over the path of λ_max(M̂⁻¹K₁), the known model, the gains as the file has them."""
    K1 = np.asarray(setup.system.controller.values.gains.K1, dtype=float)
    return max(outer_mode(setup.known_model.mass_matrix(q), K1) for q in path_configurations(setup))


@pytest.fixture(scope="module")
def ur5():
    scenario = load_scenario("ur5_circle")
    return scenario, build(scenario), tune(scenario)


def test_a_current_loop_faster_than_the_outer_loop_is_kept_where_it_fits_the_step(ur5):
    scenario, setup, tuning = ur5
    L = np.asarray(setup.system.controller.values.motors.inductance, dtype=float)
    dt = tuning.scenario.simulation.dt
    ceiling = (1 - ROBUST_SHARE) * SHARE * RK4_LIMIT / dt / MODEL_MARGIN  # [rad/s] the step's budget, less the margin
    given = np.broadcast_to(np.asarray(scenario.controller.gains.Kd1, dtype=float), L.shape)
    mode = given / L  # (the filtered feedforward cancels R: the mode is K_d1/L̂)
    fits = mode <= ceiling
    assert fits.any() and (~fits).any()  # (ur5_circle has both: its wrist's motors fit, its base's do not)
    assert mode.min() > _outer_mode(setup)  # every given current loop faster than the outer loop
    chosen = np.asarray(_choice(tuning, "controller.Kd1").value, dtype=float)
    np.testing.assert_array_equal(chosen[fits], given[fits])
    np.testing.assert_allclose(chosen[~fits] / L[~fits], ceiling, rtol=1e-3)


def test_a_current_loop_slower_than_half_the_outer_loop_is_raised_to_it(ur5, tmp_path):
    slow = tmp_path / "slow.toml"
    slow.write_text('extends = "ur5_circle"\nname = "slow"\n[controller]\nKd1 = 0.05\n')
    scenario = load_scenario(slow)
    setup = build(scenario)
    L = np.asarray(setup.system.controller.values.motors.inductance, dtype=float)
    assert np.all(0.05 / L < 0.5 * _outer_mode(setup))
    chosen = np.asarray(_choice(tune(scenario), "controller.Kd1").value, dtype=float)
    np.testing.assert_allclose(chosen / L, _outer_mode(setup), rtol=1e-3)


def test_a_given_alpha_between_a_twentieth_and_a_tenth_of_the_outer_loop_is_kept(ur5, tmp_path):
    scenario, setup, tuning = ur5
    omega = _outer_mode(setup)  # (K₁ is the file's: it fits the step)
    assert _choice(tuning, "controller.K1") is None
    assert omega / 20 <= 10.0 <= omega / 10 and _choice(tuning, "controller.alpha") is None
    outside = tmp_path / "fast_alpha.toml"
    outside.write_text('extends = "ur5_circle"\nname = "fast_alpha"\n[controller]\nalpha = 40.0\n')
    alpha = _choice(tune(load_scenario(outside)), "controller.alpha")
    np.testing.assert_allclose(alpha.value, omega / 20, rtol=1e-3)
