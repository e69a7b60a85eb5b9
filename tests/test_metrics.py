"""Metrics: eq. 50 against integrals done by hand, Table 2's peaks (exact over every step, or
from the logged samples after a time), the summary of a run."""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np
import pytest

from rled_redundant.engine import Component, simulate
from rled_redundant.metrics import l2_norm, l2_per_coordinate, l2_per_lap, l2_subtask, networks, peak, summary
from rled_redundant.plant import DisturbanceSpec
from rled_redundant.results import Results
from rled_redundant.scenario import build, paper_scenario, run
from rled_redundant.schema import Part

ENGINE = "interpreted"


def test_l2_norm_of_a_sine_over_whole_periods_is_its_rms():
    t = np.linspace(0.0, 4 * math.pi, 20001)  # two periods of sin t
    assert l2_norm(3.0 * np.sin(t), t) == pytest.approx(3.0 / math.sqrt(2.0), rel=1e-7)
    # vector signal: ‖s‖² = A² sin² + B² cos² → sqrt((A² + B²)/2)
    s = np.stack([3.0 * np.sin(t), 4.0 * np.cos(2 * t)], axis=1)
    assert l2_norm(s, t) == pytest.approx(math.sqrt((9.0 + 16.0) / 2.0), rel=1e-7)


def test_l2_norm_of_a_ramp_and_a_constant():
    t = np.linspace(1.0, 3.0, 4001)
    assert l2_norm(np.full(t.size, -2.5), t) == pytest.approx(2.5, rel=1e-14)
    assert l2_norm(t, t) == pytest.approx(math.sqrt(13.0 / 3.0), rel=1e-6)  # ∫₁³ t² dt / 2 = 13/3


def test_l2_norm_of_uneven_samples_is_the_trapezoidal_rule():
    t = np.array([0.0, 0.1, 0.5, 2.0])
    s = np.array([1.0, 2.0, -1.0, 3.0])
    integral = 0.1 * (1 + 4) / 2 + 0.4 * (4 + 1) / 2 + 1.5 * (1 + 9) / 2
    assert l2_norm(s, t) == pytest.approx(math.sqrt(integral / 2.0), rel=1e-14)


def test_l2_norm_window():
    t = np.linspace(0.0, 10.0, 10001)
    s = np.where(t < 5.0, 10.0, 1.0)
    assert l2_norm(s, t, t0=6.0) == pytest.approx(1.0, rel=1e-12)
    assert l2_norm(s, t, t0=1.0, tf=4.0) == pytest.approx(10.0, rel=1e-12)
    assert math.isnan(l2_norm(s, t, t0=20.0))  # nothing to integrate
    assert math.isnan(l2_norm(np.zeros(0), np.zeros(0)))


def make_results(**extra) -> Results:
    t = np.linspace(0.0, 2 * math.pi, 6001)
    e = np.stack([0.1 * np.sin(t), 0.02 * np.ones_like(t)], axis=1)
    eN = np.stack([0.3 * np.cos(t), np.zeros_like(t), 0.4 * np.cos(t)], axis=1)
    current = np.stack([5.9 * np.sin(t), -1.8 * np.cos(t), 2.0 * np.sin(3 * t)], axis=1)
    voltage = np.stack([-70.0 * np.sin(t), 60.0 * np.cos(t), 65.0 * np.sin(2 * t)], axis=1)
    torque = 2.0 * current
    return Results(t=t, signals={"e": e, "e_N": eN, "I": current, "U": voltage, "tau": torque,
                                 "rho": 1.0 + np.sin(t)}, status="completed", **extra)


def test_per_coordinate_and_subtask_l2():
    res = make_results()
    assert l2_per_coordinate(res) == pytest.approx([0.1 / math.sqrt(2.0), 0.02], rel=1e-6)
    assert l2_per_coordinate(res, t0=math.pi) == pytest.approx([0.1 / math.sqrt(2.0), 0.02], rel=1e-6)
    assert l2_subtask(res) == pytest.approx(0.5 / math.sqrt(2.0), rel=1e-6)  # ‖e_N‖ = 0.5 |cos t|
    assert l2_per_coordinate(res, signal="e_N")[1] == 0.0
    assert math.isnan(l2_subtask(Results(t=res.t, signals={"e": res["e"]})))  # no subtask logged


def test_peaks_per_joint_from_the_samples():
    res = make_results()
    assert peak(res, "I") == pytest.approx([5.9, 1.8, 2.0], rel=1e-6)
    assert peak(res, "U") == pytest.approx([70.0, 60.0, 65.0], rel=1e-6)
    assert peak(res, "no such signal") == []
    # from t0 = 7π/4 on: |sin t| ≤ sin(π/4), |cos t| still reaches 1 at 2π, |sin 2t| reaches 1 at 7π/4
    late = peak(res, "U", t0=1.75 * math.pi)
    assert late == pytest.approx([70.0 * math.sin(0.25 * math.pi), 60.0, 65.0], rel=1e-3)
    assert peak(res, "I", t0=10.0) == []  # nothing after the end


def test_the_whole_runs_peak_is_the_exact_one_the_run_kept():
    """A run keeps the peak of every step, whatever it logs: peak() without t0 reads it."""
    res = make_results(peaks={"I": np.array([6.5, 1.8, 2.2])})
    assert peak(res, "I") == [6.5, 1.8, 2.2]                                # over every step
    assert peak(res, "I", t0=0.0) == pytest.approx([5.9, 1.8, 2.0], rel=1e-6)  # over the samples


def test_a_decimated_log_keeps_the_exact_peaks_and_means():
    base = paper_scenario("g1").replace(**{"simulation.horizon": 0.06})
    every = run(base, engine=ENGINE)
    sparse = run(base.replace(**{"simulation.log_every": 7}), engine=ENGINE)
    assert sparse.t.size == 60 // 7 + 2 and every.t.size == 61             # every 7th step, and the last
    np.testing.assert_array_equal(sparse["U"], every["U"][np.r_[0:61:7, 60]])  # the same run, fewer samples
    assert set(sparse.peaks) == set(every.peaks)
    for name in every.peaks:                                                # the same arithmetic: exact
        np.testing.assert_array_equal(sparse.peaks[name], every.peaks[name], err_msg=name)
    for name in every.means:
        np.testing.assert_array_equal(sparse.means[name], every.means[name], err_msg=name)
    # U peaks in the first steps (measured 370 V at 2–5 ms), between the samples the sparse log keeps
    assert np.abs(sparse["U"]).max(axis=0)[0] < 0.95 * sparse.peaks["U"][0]
    assert peak(sparse, "U") == every.peaks["U"].tolist() == np.abs(every["U"]).max(axis=0).tolist()
    np.testing.assert_allclose(every.means["e"], every["e"].mean(axis=0), rtol=1e-12, atol=1e-18)
    assert summary(sparse)["peak_voltage"] == summary(every)["peak_voltage"]


def test_the_peak_of_a_scalar_signal_is_a_one_entry_list_either_way():
    res = make_results(peaks={"rho": np.array(2.0)})
    assert peak(res, "rho") == [2.0]
    assert peak(res, "rho", t0=0.0) == pytest.approx([2.0], rel=1e-6)
    assert peak(make_results(), "rho") == pytest.approx([2.0], rel=1e-6)


def test_summary_collects_everything():
    res = make_results(config={"engine": "interpreted"})
    s = summary(res)
    assert set(s) == {"l2_e", "l2_e_after_1s", "l2_e_N", "peak_current", "peak_voltage", "peak_current_after_1s",
                      "peak_voltage_after_1s", "peak_torque", "l2_e_per_lap", "networks", "status", "final_time",
                      "wall_time", "engine", "compiled_from"}
    assert s["compiled_from"] is None  # the run did not switch paths
    assert s["l2_e_per_lap"] == [] and s["networks"] == {}   # no period recorded, no networks
    assert s["l2_e"] == l2_per_coordinate(res)
    assert s["l2_e_after_1s"] == l2_per_coordinate(res, 1.0) != s["l2_e"]
    assert s["l2_e_N"] == l2_subtask(res)
    assert s["peak_current"] == peak(res, "I") and s["peak_voltage"] == peak(res, "U")
    assert s["peak_current_after_1s"] == peak(res, "I", 1.0) and s["peak_torque"] == peak(res, "tau")
    assert (s["status"], s["engine"]) == ("completed", "interpreted")
    assert s["final_time"] == pytest.approx(2 * math.pi)


def test_summary_of_a_short_run_and_of_a_torque_driven_one():
    short = Results(t=np.linspace(0.0, 0.5, 51), signals={"e": np.ones((51, 2)), "I": np.ones((51, 3)),
                                                            "U": np.ones((51, 3)), "tau": np.ones((51, 3))})
    s = summary(short)
    assert s["l2_e_after_1s"] == [] and s["peak_current"] == [1.0] * 3   # no second to skip
    assert s["engine"] == "" and math.isnan(s["l2_e_N"])
    torque = Results(t=short.t, signals={"e": short["e"], "tau": 3.0 * short["tau"]})
    s = summary(torque)
    assert s["peak_current"] == [] and s["peak_voltage"] == [] and s["peak_torque"] == [3.0] * 3


def test_l2_per_lap_is_eq_50_over_each_period():
    """e = (a_k, 0) constant on lap k of T = 2 s (the last sample a whisker short of 3T, as a
    log that does not fall on the final step): L²[e] lap by lap is a_k."""
    t = np.linspace(0.0, 6.0 - 1e-3, 6000)
    level = np.array([3.0, 2.0, 1.0])[np.minimum((t // 2.0).astype(int), 2)]
    res = Results(t=t, signals={"e": np.stack([level, 0 * t], axis=1)}, config={"reference_period": 2.0})
    assert l2_per_lap(res) == pytest.approx([3.0, 2.0, 1.0], rel=2e-3)   # a lap's edge sample is shared
    # laps of 3 s: 3 over 2 s then 2 over 1 s; 2 over 1 s then 1 over 2 s
    assert l2_per_lap(res, period=3.0) == pytest.approx([math.sqrt(22.0 / 3.0), math.sqrt(2.0)], rel=2e-3)
    assert l2_per_lap(Results(t=t, signals=res.signals)) == []   # no period: no laps


def test_networks_says_what_each_network_supplies_over_the_last_lap():
    t = np.linspace(0.0, 4.0, 401)
    unknown = np.stack([np.sin(t), np.cos(t)], axis=1)
    signals = {"xi_max": 0.5 + 0.1 * np.cos(t), "xi1_max": np.full_like(t, 0.2), "W_norm": t, "W1_norm": 2 * t,
               "nn": 0.75 * unknown, "unknown_torque": unknown, "nn1": 0 * unknown, "unknown_voltage": unknown}
    out = networks(Results(t=t, signals=signals, config={"reference_period": 2.0}))
    assert out["xi_max_min"] == pytest.approx(0.4, rel=1e-3) and out["xi1_max_min"] == 0.2
    assert (out["W_norm"], out["W1_norm"], out["since"]) == (4.0, 8.0, 2.0)
    assert out["share"] == pytest.approx(0.75) and out["share1"] == pytest.approx(0.0)   # a quarter missed; nothing
    assert networks(Results(t=t, signals={"e": unknown})) == {}
    one = networks(Results(t=t, signals={k: signals[k] for k in ("xi_max", "W_norm", "nn", "unknown_torque")}))
    assert set(one) == {"xi_max_min", "W_norm", "since", "share"}   # one network (the baseline's), no laps: the last fifth
    assert one["since"] == pytest.approx(3.2)


class _Idle(NamedTuple):
    idle: Part((), "-", "a state that stays at zero")


def _idle_law(t, y, known, task, sub, x, p):
    """τ = 0."""
    return 0.0 * y.q, _Idle(idle=0.0), _Idle(idle=x.idle)


def _still_arm(log_every: int, horizon: float = 1.3, dt: float = 1e-3):
    """The paper's 3R arm, torque-driven, with no gravity, friction or disturbance and a zero
    torque: it stays at rest where it starts (on the path), so that its task error is the
    reference's motion in closed form, e(t) = z_d(t) − z_d(0), from eq. 46:
    e₁ = 0.2 (cos(t/2) − 1), e₂ = 0.2 sin t [m] (up to the sign, which no square sees)."""
    s = paper_scenario("g1", "baseline_torque").replace(**{
        "robot.gravity": (0.0, 0.0, 0.0), "initial.kind": "rest_on_path", "plant.coulomb_friction": 0.0,
        "plant.viscous_friction": 0.0, "plant.torque_disturbance": DisturbanceSpec(),
        "simulation.horizon": horizon, "simulation.dt": dt, "simulation.log_every": log_every})
    setup = build(s)
    idle = Component(law=_idle_law, values=0.0, state=_Idle, signals=_Idle, initial=_Idle(idle=0.0), name="idle")
    system = dataclasses.replace(setup.system, controller=idle)
    return simulate(system, setup.scenario.simulation, engine=ENGINE)


@pytest.mark.slow  # (default run under 5 min on 2 cores: CI runs it with -m slow)
def test_l2_over_the_run_and_after_1s_is_from_every_step_whatever_is_logged():
    """L²[e] and its value after 1 s come from the engine's integrals over every step: the same
    run logged every step and every 7th gives them to 1e-12 (the same sums), and they are the
    trapezoidal rule over every step of the closed-form error (to 1e-9) and its exact integral
    (to 1e-6: the rule's O(dt²) error)."""
    every, sparse = _still_arm(1), _still_arm(7)
    assert every.completed and sparse.completed, (every.status, sparse.status)
    assert sparse.t.size == 1300 // 7 + 2 and sparse.final_time == pytest.approx(1.3)  # the last step logged
    z = every["z"]
    assert np.max(np.abs(z - z[0])) < 1e-12, "the arm was to stay still"
    for t0 in (None, 1.0):
        np.testing.assert_allclose(l2_per_coordinate(sparse, t0), l2_per_coordinate(every, t0), rtol=1e-12)
    assert summary(sparse)["l2_e_after_1s"] == pytest.approx(summary(every)["l2_e_after_1s"], rel=1e-12)

    t = np.arange(1301) * 1e-3
    z_d = np.stack([0.45 + 0.2 * np.cos(0.5 * t), 0.57 + 0.2 * np.sin(t)], axis=1)
    e = z_d - z[0]
    for t0, keep in ((None, t >= 0.0), (1.0, t >= 1.0 - 1e-12)):
        tt, ee = t[keep], e[keep]
        rule = np.sum(0.5 * (ee[1:] ** 2 + ee[:-1] ** 2) * np.diff(tt)[:, None], axis=0) / (tt[-1] - tt[0])
        np.testing.assert_allclose(l2_per_coordinate(sparse, t0), np.sqrt(rule), rtol=1e-9)

    def exact(a, b):  # ∫ₐᵇ e² dt of the closed form
        f1 = lambda x: 0.04 * (1.5 * x + 0.5 * math.sin(x) - 4.0 * math.sin(0.5 * x))  # noqa: E731
        f2 = lambda x: 0.04 * (0.5 * x - 0.25 * math.sin(2.0 * x))  # noqa: E731
        return np.sqrt(np.array([f1(b) - f1(a), f2(b) - f2(a)]) / (b - a))

    np.testing.assert_allclose(l2_per_coordinate(sparse), exact(0.0, 1.3), rtol=1e-6)
    np.testing.assert_allclose(l2_per_coordinate(sparse, 1.0), exact(1.0, 1.3), rtol=1e-6)


def test_after_1s_starts_at_the_first_step_past_it_when_the_step_does_not_divide_1s():
    """dt = 3 ms: 1 s is 333.3 steps; the integral after it starts at step 334 (1.002 s), where
    the samples' rule would start, and the run's figures do not depend on log_every."""
    every, sparse = _still_arm(1, horizon=1.2, dt=3e-3), _still_arm(11, horizon=1.2, dt=3e-3)
    assert every.spans["from"] == pytest.approx(1.002) and every.spans["after"] == pytest.approx(0.198)
    np.testing.assert_allclose(l2_per_coordinate(sparse, 1.0), l2_per_coordinate(every, 1.0), rtol=1e-12)
    samples = Results(t=every.t, signals=every.signals)  # the samples alone: the rule over them
    np.testing.assert_allclose(l2_per_coordinate(every, 1.0), l2_per_coordinate(samples, 1.0), rtol=1e-12)
    np.testing.assert_allclose(l2_per_coordinate(every), l2_per_coordinate(samples), rtol=1e-12)
