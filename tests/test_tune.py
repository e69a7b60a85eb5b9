"""Gains and step for a new arm: the choices fit the step, the written scenario is the tuned one,
and the tuned arm tracks within the issue's target (slow)."""

from __future__ import annotations

import numpy as np
import pytest

from rled_redundant.scenario import build, load_scenario
from rled_redundant.plant import friction
from rled_redundant.controllers.loops import outer_mode
from rled_redundant.tune import (ROBUST_SHARE, SHARE, friction_mode, path_configurations, path_step, tune,
                                  tune_and_check, write)
from rled_redundant.verdict import RK4_LIMIT, fit
from rled_redundant.tune.actuators import EFFORT_SHARE


def test_tuned_gains_put_the_fastest_mode_inside_the_step(planar5):
    assert fit(build(planar5))  # K₁ = 100 on this arm: far beyond RK4's limit at 1 ms
    tuning = tune(planar5)
    setup = build(tuning.scenario)
    assert fit(setup) == []
    K1 = np.asarray(setup.system.controller.values.gains.K1)
    mode = max(outer_mode(setup.known_model.mass_matrix(q), K1) for q in path_configurations(setup))
    # K₁ takes its share of the budget (the robust terms the rest); the gains keep four figures
    budget = (1 - ROBUST_SHARE) * SHARE * RK4_LIMIT / setup.scenario.simulation.dt
    assert mode * 1.25 == pytest.approx(budget, rel=1e-3)
    assert np.all(np.diff(K1) < 0)  # the heavy base joints get the large gains
    keys = {c.key for c in tuning.choices}
    assert {"controller.K1", "controller.alpha", "controller.Kd1"} <= keys
    assert all(c.reason for c in tuning.choices)


@pytest.fixture
def own_friction(planar5):
    """planar5 with the paper's friction in its own file: the user's, which tune resolves by the step
    (inherited, it would be questioned as sized for the paper's heavier arm: test_tune_inherited)."""
    own = planar5.source.parent / "planar5_own_friction.toml"
    own.write_text('extends = "planar5.toml"\n[plant]\ncoulomb_friction = 0.5\nviscous_friction = 0.5\n')
    return load_scenario(own)


def test_the_step_fits_friction_on_the_lightest_joint(own_friction):
    """dt from friction's damping: the tune's mode against ∂F/∂q̇ by central differences."""
    planar5 = own_friction
    setup = build(planar5)
    path = path_configurations(setup)
    p = setup.system.plant.values.friction
    mode, _ = friction_mode(setup.true_model, p, path, path_step(setup, path))
    speeds = np.gradient(path, path_step(setup, path), axis=0)
    worst = 0.0
    for q, v in zip(path, speeds):
        h = 1e-6
        jac = np.column_stack([(friction(v + h * e, p) - friction(v - h * e, p)) / (2 * h) for e in np.eye(v.size)])
        m_inv = np.linalg.inv(setup.true_model.mass_matrix(q))
        worst = max(worst, float(np.max(np.linalg.eigvalsh(0.5 * (jac + jac.T)))) *
                    float(np.max(np.linalg.eigvalsh(m_inv))))
    assert mode == pytest.approx(worst, rel=1e-4)
    dt = tune(planar5).scenario.simulation.dt
    assert mode * dt <= SHARE * RK4_LIMIT < mode * 2.5 * dt  # within the budget, and not far inside it


def test_the_robust_terms_gain_fits_the_rest_of_the_budget(planar5):
    tuned = tune(planar5).scenario
    setup = build(tuned)
    g = setup.system.controller.values.gains
    mods = g.modifications
    path = path_configurations(setup)
    speed = 2.0 * np.max(np.linalg.norm(np.gradient(path, path_step(setup, path), axis=0), axis=1))
    rho_max = mods.bound_max * (3.0 + speed)          # ρ̂ = φ̂ᵀ[1, ‖q̇‖, 1, 1], every entry at its cap
    inv_mass = max(np.max(np.linalg.eigvalsh(np.linalg.inv(setup.known_model.mass_matrix(q)))) for q in path)
    omega = ROBUST_SHARE * SHARE * RK4_LIMIT / tuned.simulation.dt
    assert rho_max ** 2 / mods.delta_floor * inv_mass * 1.25 == pytest.approx(omega, rel=1e-3)
    assert g.delta0 >= mods.delta_floor * 0.999       # δ starts at its floor, not below it
    # the cap: the torque the drives make, K_m × the current limit tune set from the URDF's efforts
    motors, effort = setup.system.plant.values.motors, np.asarray(setup.true_model.effort_limits)
    np.testing.assert_allclose(motors.torque_constant * motors.current_limit, EFFORT_SHARE * effort, rtol=1e-3)
    assert rho_max == pytest.approx(EFFORT_SHARE * np.min(effort), rel=1e-3)


def test_a_scenario_whose_gains_fit_keeps_its_gains(planar5):
    fitting = planar5.replace(**{"controller.K1": [2.0, 0.5, 0.2, 0.1, 0.03]})
    assert "controller.K1" not in {c.key for c in tune(fitting).choices}


def test_the_written_scenario_extends_the_input_and_is_the_tuned_one(planar5, tmp_path):
    tuning = tune(planar5)
    out = tmp_path / "sub" / "tuned.toml"
    out.parent.mkdir()
    base = "../" + planar5.source.name
    (tmp_path / planar5.source.name).write_text(planar5.source.read_text())
    (tmp_path / "planar_5r.urdf").write_text((planar5.source.parent / "planar_5r.urdf").read_text())
    write(tuning, base, out)
    text = out.read_text()
    assert f'extends = "{base}"' in text and "controller" in text and "#" in text
    again = load_scenario(out)
    np.testing.assert_allclose(again.controller.gains.K1, tuning.scenario.controller.gains.K1, rtol=1e-3)


@pytest.mark.slow
def test_the_tuned_five_link_arm_tracks_within_five_millimetres(planar5):
    checked = tune_and_check(planar5, horizon=2.0, target=5e-3)
    assert checked.verdict["level"] == "valid", checked.verdict
    assert max(checked.l2_after_1s) <= 5e-3


def _tune_args(*argv):
    import argparse

    from rled_redundant.tune import add_tune_arguments

    p = argparse.ArgumentParser()
    add_tune_arguments(p)
    return p.parse_args(list(argv))


def test_the_tune_command_prints_each_choice_and_writes_a_file_that_extends_the_input(own_friction, tmp_path, capsys):
    from rled_redundant.exceptions import RledError
    from rled_redundant.tune import tune_command

    planar5 = own_friction

    out = tmp_path / "tuned.toml"
    assert tune_command(_tune_args(str(planar5.source), "--no-check", "--out", str(out))) == 0
    printed = capsys.readouterr().out
    assert "controller.K1 = [" in printed and "simulation.dt = " in printed and f"wrote {out}" in printed
    text = out.read_text()
    assert "extends = \"" in text and planar5.source.name in text
    tuned = load_scenario(out)  # the relative extends resolves from the written file's folder
    assert tuned.simulation.dt == tune(planar5).scenario.simulation.dt
    with pytest.raises(RledError, match="exists; pass --force"):
        tune_command(_tune_args(str(planar5.source), "--no-check", "--out", str(out)))
    with pytest.raises(RledError, match="is a folder"):
        tune_command(_tune_args(str(planar5.source), "--no-check", "--out", str(tmp_path)))


@pytest.mark.slow  # (the default run under 5 minutes on 2 cores; CI runs it with -m slow)
def test_each_check_says_what_runs_before_it_and_what_its_l2_is_over():
    # a check run (and its step check) takes seconds to minutes: said before it starts; a run no longer than
    # the first second gives L²[e] over the run, not "after 1 s"
    lines = []
    checked = tune_and_check(load_scenario("paper"), horizon=0.1, halvings=0, engine="interpreted",
                             log=lines.append)
    first, second = [line for line in lines if line.startswith("dt = ")][:2]
    dt = checked.tuning.scenario.simulation.dt
    again = "dt/2" if checked.tuning.scenario.simulation.log_every == 1 else "dt and dt/2"  # (the run's own is at dt)
    assert first == f"dt = {dt:g} s: checking by a 0.1 s run and the step check (its first second again at {again}) …"
    assert second.startswith(f"dt = {dt:g} s: {checked.verdict['level']}, L²[e] over the run ")
    assert second.endswith(" s, interpreted)") and "after 1 s" not in second  # (its time, the engine path its run took)
