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


@pytest.mark.slow  # (default run under 5 min on 2 cores: CI runs it with -m slow)
def test_the_local_error_warns_at_a_coarse_step_and_not_at_a_fine_one():
    coarse = short(paper_scenario("g1"), 0.3)
    fine = short(paper_scenario("g1"), 0.3, **{"simulation.dt": 2.5e-4})
    assert codes(coarse).get("accuracy") == "warning"
    assert "accuracy" not in codes(fine)
    reason = next(r for r in coarse.verdict["reasons"] if r["code"] == "accuracy")
    assert reason["figures"]["dt_suggested"] < 1e-3


@pytest.mark.slow  # (default run under 5 min on 2 cores: CI runs it with -m slow)
def test_the_step_check_measures_what_halving_dt_does():
    s = paper_scenario("g1").replace(**{"simulation.horizon": 0.3})
    coarse = run(s, engine="interpreted", check_step=True)
    fine = run(s.replace(**{"simulation.dt": 5e-4}), engine="interpreted", check_step=True)
    step = next(r for r in coarse.verdict["reasons"] if r["code"] == "step")
    assert step["severity"] == "warning" and step["figures"]["signal"] == "U"
    assert 0.02 < step["figures"]["change"] < 0.1
    assert "step" not in codes(fine)


@pytest.mark.slow  # (the default run under 5 minutes on 2 cores; CI runs it with -m slow)
def test_the_drives_at_their_voltage_limit_make_a_run_invalid():
    s = load_scenario("panda_circle")
    tight = short(s, 0.3, **{"motors.voltage_limit": 0.5})
    assert codes(tight)["voltage_saturation"] == "invalid"
    assert codes(tight)["commanded_voltage"] == "warning"
    given = codes(short(s, 0.3))
    assert "voltage_saturation" not in given and "commanded_voltage" not in given and "stopped" not in given


@pytest.mark.slow  # (the default run under 5 minutes on 2 cores; CI runs it with -m slow)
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


@pytest.mark.slow  # (the default run under 5 minutes on 2 cores; CI runs it with -m slow)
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


def test_an_adaptive_bound_still_growing_in_the_second_half_warns_with_advice_that_knows_the_gains():
    """The controller's own review: no leak → σ-modification advised; σ on → it says so; a cap → nothing."""
    from rled_redundant.controllers import PROPOSED, ProposedGains

    t = np.arange(0.0, 10.0, 1e-2)
    u = np.zeros((t.size, 1))
    growing = _fake(t, u, rho=0.2 * t, rho1=np.full(t.size, 1.0))
    held = _fake(t, u, rho=1.0 - np.exp(-t), rho1=np.full(t.size, 1.0))
    plain = ProposedGains()
    verdict = judge(growing, kind=PROPOSED, gains=plain)
    assert [r.code for r in verdict.reasons if r.severity != "note"] == ["bound_growth"]
    assert verdict.level == WARNINGS and "sigma_bounds, e.g. 0.05) holds it" in verdict.reasons[-1].message
    leaky = plain.replace(modifications=plain.modifications.replace(sigma_bounds=0.05))
    message = next(r.message for r in judge(growing, kind=PROPOSED, gains=leaky).reasons if r.code == "bound_growth")
    assert "σ-modification is on" in message and "sigma_bounds = 0.05" in message and "without limit" not in message
    capped = plain.replace(modifications=plain.modifications.replace(bound_max=3.0))
    assert not [r for r in judge(growing, kind=PROPOSED, gains=capped).reasons if r.code == "bound_growth"]
    assert not [r for r in judge(held, kind=PROPOSED, gains=plain).reasons if r.code == "bound_growth"]
    assert judge(held, kind=PROPOSED, gains=plain).level == VALID
    assert judge(growing).level == VALID  # (without the controller, nobody reviews its bounds)


def _tracked(t, offset, z_d=None, **config):
    z_d = np.stack([0.45 + 0.2 * np.cos(0.5 * t), 0.57 + 0.2 * np.sin(t)], axis=1) if z_d is None else z_d
    e = np.tile(np.asarray(offset, dtype=float), (t.size, 1))
    return Results(t=t, signals={"e": e, "z_d": z_d, "z": z_d - e, "U": np.zeros((t.size, 3))},
                   config={"simulation": {"dt": float(t[1] - t[0])}}, peaks={"U": np.zeros(3)})


def test_a_run_half_a_metre_off_the_path_does_not_track_and_is_never_valid():
    t = np.arange(0.0, 5.0, 1e-3)
    off = judge(_tracked(t, [0.4, 0.3]))
    assert off.level == INVALID and off.part("control") == "poor" and off.part("soundness") == "sound"
    reason = next(r for r in off.reasons if r.code == "tracking")
    assert reason.severity == "invalid" and "does not track" in reason.message and "500 mm" in reason.message
    assert off.tracking["tolerance"] == pytest.approx(0.05 * 0.4, rel=1e-3)  # 5 % of the path's 0.4 m extent
    assert "5% of the path's extent 0.4 m" in off.tracking["basis"]
    on = judge(_tracked(t, [2e-3, 1e-3]))
    assert on.level == VALID and on.part("control") == "good" and not on.reasons
    assert on.to_dict()["control"] == "good" and on.to_dict()["soundness"] == "sound"
    assert "RMS after the first second: 2.24 mm from the path (tolerance 20 mm" in "\n".join(on.lines())


def test_the_tracking_tolerance_is_the_scenarios_when_given_and_a_short_run_is_not_judged():
    t = np.arange(0.0, 5.0, 1e-3)
    loose = judge(_tracked(t, [0.4, 0.3]), spec=VerdictSpec(tracking_tolerance=1.0))
    assert loose.level == VALID and loose.tracking["basis"] == "[verdict] tracking_tolerance"
    still = np.full((t.size, 2), 0.5)  # a set point: no extent, the least tolerance (1 mm)
    assert judge(_tracked(t, [2e-3, 0.0], z_d=still)).level == INVALID
    brief = judge(_tracked(np.arange(0.0, 0.5, 1e-3), [0.4, 0.3]))
    assert brief.level == VALID and brief.part("control") == "not judged"
    assert "before its first second is over" in brief.reasons[0].message and brief.reasons[0].severity == "note"


def test_a_controller_that_declares_no_hooks_is_told_which_once(planar5):
    from rled_redundant.controllers import CONTROLLERS
    from rled_redundant.verdict import hooks_note

    bare = dataclasses.replace(CONTROLLERS["cascade"], loop_modes=None, tuning=None, on_path=None, lyapunov=None)
    (note,) = hooks_note(bare, on_path=True)
    assert note.severity == "note" and note.message.count("declares") == 1
    for text in ("no loop modes (the step fit is not checked)", "no on-path start", "no tuning rules",
                 "no Lyapunov function"):
        assert text in note.message
    assert "on-path" not in hooks_note(bare, on_path=False)[0].message
    assert hooks_note(CONTROLLERS["proposed"], on_path=True) == []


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


def test_a_verdict_from_another_version_is_refused_by_its_key_and_ours_reads_back():
    from rled_redundant.exceptions import ResultsError
    from rled_redundant.verdict import Verdict

    t = np.arange(0.0, 5.0, 1e-3)
    written = judge(_tracked(t, [0.4, 0.3])).to_dict()
    back = Verdict.from_dict(written)
    assert back.to_dict() == written and back.level == INVALID
    with pytest.raises(ResultsError, match=r"'confidence', which this version does not write.*another version"):
        Verdict.from_dict({**written, "confidence": 0.9})
    changed = {**written, "reasons": [{**written["reasons"][0], "weight": 2}]}
    with pytest.raises(ResultsError, match=r"reason 1 has 'weight'"):
        Verdict.from_dict(changed)
    with pytest.raises(ResultsError, match=r"lacks 'level'"):
        Verdict.from_dict({"reasons": []})


def test_the_actuators_are_named_by_the_arm_and_by_number_without_it(tmp_path):
    t = np.arange(0.0, 2.0, 1e-3)
    saturated = Results(t=t, signals={"U": np.zeros((t.size, 3))}, config={"simulation": {"dt": 1e-3}},
                        peaks={"U": np.zeros(3), "tau": np.zeros(3)}, means={"at_voltage_limit": np.array([0.0, 0.5, 0.0])})
    (alone,) = [r for r in judge(saturated).reasons if r.code == "voltage_saturation"]
    assert "(joint 2)" in alone.message
    model = build(load_scenario("paper")).true_model
    (named,) = [r for r in judge(saturated, model).reasons if r.code == "voltage_saturation"]
    assert f"(joint {model.joint_names[1]})" in named.message


def _rk4_one_step_error(omega: float, dt: float) -> float:
    """RK4's relative error over one step of ẋ = e^{iωt}, integrated by its stages (independent of
    the closed form in ``rk4_sinusoid_error``)."""
    f = lambda t: np.exp(1j * omega * t)  # noqa: E731
    k1, k2, k3, k4 = f(0.0), f(0.5 * dt), f(0.5 * dt), f(dt)
    step = dt * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0
    exact = (np.exp(1j * omega * dt) - 1.0) / (1j * omega)
    return abs(step / exact - 1.0)


@pytest.mark.parametrize("x", [0.05, 0.5, 1.0, 2.0, 3.0, 5.0])
def test_rk4s_error_on_a_sinusoid_is_its_stages_and_small_steps_go_as_x4(x):
    from rled_redundant.verdict import rk4_sinusoid_error

    assert rk4_sinusoid_error(x) == pytest.approx(_rk4_one_step_error(x / 1e-3, 1e-3), rel=1e-9)
    if x <= 0.5:
        assert rk4_sinusoid_error(x) == pytest.approx(x**4 / 2880.0, rel=0.02)


def test_the_resolved_step_is_where_the_error_reaches_its_tolerance():
    from rled_redundant.verdict import resolved_omega_dt, rk4_sinusoid_error

    for tolerance in (1e-4, 1e-3, 1e-2):
        x = resolved_omega_dt(tolerance)
        assert rk4_sinusoid_error(x) == pytest.approx(tolerance, rel=1e-6)
        assert rk4_sinusoid_error(0.99 * x) < tolerance < rk4_sinusoid_error(1.01 * x)


def _rippled(s, omega):
    from rled_redundant.plant import DisturbanceSpec

    n = build(s).true_model.n
    ripple = DisturbanceSpec(frequencies=(1.0, omega), sine=[[0.5, 0.2]] * n, cosine=[[0.0, 0.0]] * n)
    return s.replace(**{"plant.torque_disturbance": ripple})


def test_a_ripple_the_step_lands_on_one_phase_of_is_invalid_before_the_run_and_names_the_fix():
    """A 4 kHz torque ripple at dt = 1 ms: ω·dt = 8π, every RK4 stage at the same phase — the ripple
    integrated as a constant; the halving of --check-step keeps that alias, so only a declared
    frequency shows it."""
    from rled_redundant.verdict import resolution

    s = _rippled(paper_scenario("g1"), 2.0 * np.pi * 4000.0)
    (reason,) = resolution(build(s))
    assert reason.code == "resolution" and reason.severity == "invalid"
    assert "T_d" in reason.message and "4 kHz" in reason.message and "take dt = 5e-05 s" in reason.message and "unbounded" in reason.message
    assert reason.figures["omega_dt"] == pytest.approx(8.0 * np.pi)
    fixed = build(s.replace(**{"simulation.dt": reason.figures["dt_suggested"]}))
    assert resolution(fixed) == []


def test_a_ripple_the_step_resolves_says_nothing_and_a_coarse_one_warns():
    from rled_redundant.verdict import resolution, resolved_omega_dt

    assert resolution(build(paper_scenario("g1"))) == []  # the paper's 1 and 2 rad/s at 1 ms
    assert resolution(build(_rippled(paper_scenario("g1"), 0.9 * resolved_omega_dt(1e-3) / 1e-3))) == []
    (warned,) = resolution(build(_rippled(paper_scenario("g1"), 1.5e3)))  # ω·dt = 1.5
    assert warned.severity == "warning" and warned.part == "soundness"


def test_a_frequency_beyond_the_controllers_nyquist_is_said_with_its_alias_and_the_rate_that_resolves_it():
    from rled_redundant.verdict import resolution

    s = _rippled(paper_scenario("g1"), 2.0 * np.pi * 90.0).replace(**{"simulation.control_period": 10})  # 100 Hz
    (sampled,) = [r for r in resolution(build(s)) if r.code == "sampling"]
    assert sampled.part == "control" and sampled.severity == "warning"
    assert sampled.figures["alias"] == pytest.approx(2.0 * np.pi * 10.0)
    assert "180 Hz" in sampled.message and "control_period ≤ 5 steps" in sampled.message
    assert not [r for r in resolution(build(s.replace(**{"simulation.control_period": 5}))) if r.code == "sampling"]


def test_a_run_with_an_unresolved_ripple_is_not_valid_and_says_so_in_its_verdict():
    res = short(_rippled(paper_scenario("g1"), 2.0 * np.pi * 4000.0), 0.05)
    assert codes(res)["resolution"] == "invalid" and res.verdict["level"] in (INVALID, DIVERGED)


def test_a_user_laws_frequencies_are_checked_and_a_bad_declaration_is_refused_by_name():
    from rled_redundant.controllers import CONTROLLERS
    from rled_redundant.exceptions import ControllerKindError
    from rled_redundant.schema import Frequency

    kind = CONTROLLERS["proposed"]
    dithered = dataclasses.replace(kind, frequencies=lambda p: [Frequency("a dither", 3e4)])
    assert dithered.declared_frequencies(None) == (Frequency("a dither", 3e4),)
    assert kind.declared_frequencies(None) == ()
    for bad in ([("a dither", -1.0)], [("a dither", float("nan"))], 3.0, [("only a name",)]):
        wrong = dataclasses.replace(kind, frequencies=lambda p, bad=bad: bad)
        with pytest.raises(ControllerKindError, match=r"'proposed': its frequencies hook returned .*schema.Frequency"):
            wrong.declared_frequencies(None)


def test_a_cli_run_finds_the_reasons_before_the_run_once(monkeypatch, tmp_path, capsys):
    """`run` says the before-run reasons (fit, resolution, reach) and its verdict holds them: found
    once per setup (the reach samples the reference through inverse kinematics)."""
    from rled_redundant import verdict
    from rled_redundant.cli import main

    calls = []
    real = verdict.reach
    monkeypatch.setattr(verdict, "reach", lambda setup: calls.append(setup) or real(setup))
    assert main(["run", "paper", "--horizon", "0.05", "--out", str(tmp_path), "--engine", "interpreted"]) == 0
    assert len(calls) == 1
    saved = Results.load(tmp_path / "paper-g1-proposed.npz")
    assert saved.verdict["level"] in (VALID, WARNINGS)
    # another setup (or other thresholds) is found anew
    setup = build(paper_scenario("g1"))
    first = verdict.before_run(setup)
    assert verdict.before_run(setup) == first and len(calls) == 2
    verdict.before_run(setup, VerdictSpec(frequency_error_warning=1e-6))
    assert len(calls) == 3
