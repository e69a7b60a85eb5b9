"""Metrics: eq. 50 against integrals done by hand, Table 2's peaks, the summary."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rled_redundant.metrics import l2_norm, peak_abs, rmse_per_coordinate, rmse_subtask, summary
from rled_redundant.results import Results


def test_l2_norm_of_a_sine_over_whole_periods_is_its_rms():
    t = np.linspace(0.0, 4 * math.pi, 20001)  # two periods of sin t
    assert l2_norm(3.0 * np.sin(t), t) == pytest.approx(3.0 / math.sqrt(2.0), rel=1e-7)
    # vector signal: ‖s‖² = A² sin² + B² cos² → sqrt((A² + B²)/2)
    s = np.stack([3.0 * np.sin(t), 4.0 * np.cos(2 * t)], axis=1)
    assert l2_norm(s, t) == pytest.approx(math.sqrt((9.0 + 16.0) / 2.0), rel=1e-7)


def test_l2_norm_of_a_ramp_and_a_constant():
    t = np.linspace(1.0, 3.0, 4001)
    assert l2_norm(np.full(t.size, -2.5), t) == pytest.approx(2.5, rel=1e-14)
    # ∫₁³ t² dt / 2 = 13/3
    assert l2_norm(t, t) == pytest.approx(math.sqrt(13.0 / 3.0), rel=1e-6)


def test_l2_norm_window():
    t = np.linspace(0.0, 10.0, 10001)
    s = np.where(t < 5.0, 10.0, 1.0)
    assert l2_norm(s, t, t0=6.0) == pytest.approx(1.0, rel=1e-12)
    assert l2_norm(s, t, t0=1.0, tf=4.0) == pytest.approx(10.0, rel=1e-12)
    assert math.isnan(l2_norm(s, t, t0=20.0))  # nothing to integrate


def make_results() -> Results:
    t = np.linspace(0.0, 2 * math.pi, 6001)
    e = np.stack([0.1 * np.sin(t), 0.02 * np.ones_like(t)], axis=1)
    eN = np.stack([0.3 * np.cos(t), np.zeros_like(t), 0.4 * np.cos(t)], axis=1)
    current = np.stack([5.9 * np.sin(t), -1.8 * np.cos(t), 2.0 * np.sin(3 * t)], axis=1)
    voltage = np.stack([-70.0 * np.sin(t), 60.0 * np.cos(t), 65.0 * np.sin(2 * t)], axis=1)
    return Results(t=t, signals={"e": e, "e_N": eN, "I": current, "U": voltage}, status="completed")


def test_per_coordinate_and_subtask_rmse():
    res = make_results()
    rmse = rmse_per_coordinate(res)
    assert rmse == pytest.approx([0.1 / math.sqrt(2.0), 0.02], rel=1e-6)
    assert rmse_per_coordinate(res, t0=math.pi) == pytest.approx([0.1 / math.sqrt(2.0), 0.02], rel=1e-6)
    assert rmse_subtask(res) == pytest.approx(0.5 / math.sqrt(2.0), rel=1e-6)  # ‖e_N‖ = 0.5 |cos t|
    assert rmse_per_coordinate(res, signal="e_N")[1] == 0.0


def test_peaks_per_joint():
    res = make_results()
    assert peak_abs(res, "I") == pytest.approx([5.9, 1.8, 2.0], rel=1e-6)
    assert peak_abs(res, "U") == pytest.approx([70.0, 60.0, 65.0], rel=1e-6)
    assert peak_abs(res, "no such signal") == []
    # from t0 = 7π/4 on: |sin t| ≤ sin(π/4), |cos t| still reaches 1 at 2π, |sin 2t| reaches 1 at 7π/4
    late = peak_abs(res, "U", t0=1.75 * math.pi)
    assert late == pytest.approx([70.0 * math.sin(0.25 * math.pi), 60.0, 65.0], rel=1e-3)
    assert peak_abs(res, "I", t0=10.0) == []  # nothing after the end


def test_summary_collects_everything():
    res = make_results()
    s = summary(res)
    assert {"rmse", "rmse_subtask", "peak_current", "peak_voltage", "status", "final_time"} <= set(s)
    assert s["rmse"] == rmse_per_coordinate(res)
    assert s["rmse_subtask"] == rmse_subtask(res)
    assert s["peak_current"] == peak_abs(res, "I")
    assert s["status"] == "completed"
    assert s["final_time"] == pytest.approx(2 * math.pi)
    torque_only = Results(t=res.t, signals={"e": res["e"], "e_N": res["e_N"]})
    assert summary(torque_only)["peak_current"] == []
