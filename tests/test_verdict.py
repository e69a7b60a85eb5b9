"""The verdict on a run: each reason with a case that triggers it and a case that does not."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rled_redundant.results import Results
from rled_redundant.scenario import build, load_scenario, paper_scenario, run
from rled_redundant.urdf import PlanarArmSpec, write_planar_arm
from rled_redundant.verdict import DIVERGED, INVALID, VALID, WARNINGS, VerdictSpec, fit, judge


def codes(results) -> dict[str, str]:
    return {r["code"]: r["severity"] for r in results.verdict["reasons"]}


def short(s, horizon=0.4, **changes):
    return run(s.replace(**{"simulation.horizon": horizon, **changes}), engine="interpreted")


def test_a_run_that_diverges_is_diverged_and_says_why_before_it_starts(planar5):
    res = short(planar5, 0.05)
    assert res.verdict["level"] == DIVERGED
    c = codes(res)
    assert c["stopped"] == "invalid" and c["fit"] == "invalid"
    message = next(r["message"] for r in res.verdict["reasons"] if r["code"] == "fit")
    assert "outer loop" in message and "rled-redundant tune" in message


def test_gains_and_step_that_fit_say_nothing(planar5):
    fine = planar5.replace(**{"controller.K1": [20.0, 5.0, 2.0, 1.0, 0.3], "simulation.dt": 2.5e-4})
    assert fit(build(fine)) == []


def test_stiff_friction_on_the_arm_is_a_mode_the_step_must_fit():
    """Coulomb friction of 50 N·m on the paper's arm: λ_max(M⁻¹) f(s) is far beyond RK4 at 1 ms."""
    from rled_redundant.plant import friction_damping

    stiff = build(paper_scenario("g1").replace(**{"plant.coulomb_friction": 50.0}))
    reasons = [r for r in fit(stiff) if "friction" in r.message]
    assert reasons and reasons[0].severity == "invalid"
    p, x0 = stiff.system.plant.values.friction, stiff.system.plant.initial
    M = stiff.true_model.mass_matrix(x0.q)
    expected = friction_damping(x0.v, p) * np.max(np.linalg.eigvalsh(np.linalg.inv(M)))
    assert reasons[0].figures["mode"] == pytest.approx(expected)
    assert not [r for r in fit(build(paper_scenario("g1"))) if "friction" in r.message]


def test_the_local_error_warns_at_a_coarse_step_and_not_at_a_fine_one():
    coarse = short(paper_scenario("g1"), 0.3)
    fine = short(paper_scenario("g1"), 0.3, **{"simulation.dt": 2.5e-4})
    assert codes(coarse).get("accuracy") == "warning"
    assert "accuracy" not in codes(fine)
    reason = next(r for r in coarse.verdict["reasons"] if r["code"] == "accuracy")
    assert reason["figures"]["dt_suggested"] < 1e-3


def test_the_step_check_measures_what_halving_dt_does():
    s = paper_scenario("g1").replace(**{"simulation.horizon": 0.3})
    coarse = run(s, engine="interpreted", check_step=True)
    fine = run(s.replace(**{"simulation.dt": 5e-4}), engine="interpreted", check_step=True)
    step = next(r for r in coarse.verdict["reasons"] if r["code"] == "step")
    assert step["severity"] == "warning" and step["figures"]["signal"] == "U"
    assert 0.02 < step["figures"]["change"] < 0.1
    assert "step" not in codes(fine)


def test_the_drives_at_their_voltage_limit_make_a_run_invalid():
    s = load_scenario("panda_circle")
    tight = short(s, 0.3, **{"motors.voltage_limit": 0.5})
    assert codes(tight)["voltage_saturation"] == "invalid"
    assert codes(tight)["commanded_voltage"] == "warning"
    given = codes(short(s, 0.3))
    assert "voltage_saturation" not in given and "commanded_voltage" not in given and "stopped" not in given


def test_the_current_limit_warns_when_the_drive_holds_the_current():
    s = load_scenario("panda_circle")
    held = short(s, 0.3, **{"motors.current_limit": 1.0})
    assert "current_saturation" in codes(held)
    assert "current_saturation" not in codes(short(s, 0.3))


def _planar(tmp_path, **spec):
    write_planar_arm(dataclasses.replace(PlanarArmSpec(lengths=(0.6, 0.4, 0.35), masses=(3.6, 2.6, 2.0),
                                                       payload_mass=1.0, name="planar_3r"), **spec),
                     tmp_path / "arm.urdf")
    (tmp_path / "arm.toml").write_text('extends = "paper"\n[robot]\nurdf = "arm.urdf"\n')
    return load_scenario(tmp_path / "arm.toml")


def test_urdf_limits_of_effort_position_and_speed(tmp_path):
    res = short(_planar(tmp_path, effort_limit=1.0, joint_limit=1.05, velocity_limit=0.1), 0.3)
    c = codes(res)
    assert c["effort"] == "warning" and c["position_limit"] == "invalid" and c["velocity_limit"] == "warning"
    ok = codes(short(paper_scenario("g1"), 0.3))
    assert not {"effort", "position_limit", "velocity_limit"} & set(ok)


def _fake(t, u, **extra):
    return Results(t=t, signals={"U": u, **extra}, config={"simulation": {"dt": float(t[1] - t[0])}},
                   peaks={"U": np.max(np.abs(u), axis=0)})


def test_a_command_that_reverses_at_every_sample_is_chattering():
    t = np.arange(0.0, 3.0, 1e-3)
    smooth = np.stack([np.sin(t), np.cos(2 * t)], axis=1)
    relay = smooth + 0.3 * np.sign(np.sin(2 * np.pi * 400 * t))[:, None]
    assert any(r.code == "chattering" for r in judge(_fake(t, relay)).reasons)
    assert not any(r.code == "chattering" for r in judge(_fake(t, smooth)).reasons)


def test_an_adaptive_bound_still_growing_in_the_second_half_warns():
    t = np.arange(0.0, 10.0, 1e-2)
    u = np.zeros((t.size, 1))
    growing = judge(_fake(t, u, rho=0.2 * t, rho1=np.full(t.size, 1.0)))
    held = judge(_fake(t, u, rho=1.0 - np.exp(-t), rho1=np.full(t.size, 1.0)))
    assert [r.code for r in growing.reasons] == ["bound_growth"] and growing.level == WARNINGS
    assert held.reasons == () and held.level == VALID


def test_the_levels():
    t = np.arange(0.0, 2.0, 1e-3)
    ok = _fake(t, np.zeros((t.size, 1)))
    assert judge(ok).level == VALID
    stopped = dataclasses.replace(ok, status="stopped at t = 1.000 s: the task Jacobian is singular")
    assert judge(stopped).level == INVALID
    diverged = dataclasses.replace(ok, status="diverged at t = 1.000 s: …")
    assert judge(diverged).level == DIVERGED


def test_thresholds_come_from_the_scenario():
    s = paper_scenario("g1").replace(**{"verdict.local_error_warning": 1.0, "simulation.horizon": 0.2})
    assert "accuracy" not in codes(run(s, engine="interpreted"))
    assert VerdictSpec().local_error_warning == 1e-3


def test_the_verdict_is_saved_with_the_results(tmp_path):
    res = short(paper_scenario("g1"), 0.1)
    back = Results.load(res.save(tmp_path / "r.npz"))
    assert back.verdict == res.verdict and back.verdict["level"] in (VALID, WARNINGS, INVALID)
