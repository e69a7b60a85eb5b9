"""Metrics: pure functions of :class:`~rled_redundant.results.Results`."""

from __future__ import annotations

import numpy as np

from .results import Results

__all__ = ["l2_norm", "rmse_per_coordinate", "rmse_subtask", "peak_abs", "summary"]


def _trapezoid(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def l2_norm(signal: np.ndarray, t: np.ndarray, t0: float | None = None, tf: float | None = None) -> float:
    """Eq. 50: ``L²[s] = sqrt( 1/(t_f − t_0) ∫ ‖s(t)‖² dt )`` by the trapezoidal rule."""
    t0 = t[0] if t0 is None else t0
    tf = t[-1] if tf is None else tf
    keep = (t >= t0 - 1e-12) & (t <= tf + 1e-12)
    tt, ss = t[keep], signal[keep]
    if tt.size < 2:
        return float("nan")
    sq = ss * ss if ss.ndim == 1 else np.sum(ss * ss, axis=tuple(range(1, ss.ndim)))
    return float(np.sqrt(_trapezoid(sq, tt) / (tt[-1] - tt[0])))


def rmse_per_coordinate(results: Results, t0: float | None = None, signal: str = "e") -> list[float]:
    """Eq. 50 for each task coordinate of e (Table 3's L²[e(1)], L²[e(2)])."""
    e = results[signal]
    return [l2_norm(e[:, i], results.t, t0) for i in range(e.shape[1])]


def rmse_subtask(results: Results, t0: float | None = None) -> float:
    """Eq. 50 of the subtask error e_N (eq. 12)."""
    return l2_norm(results["e_N"], results.t, t0)


def peak_abs(results: Results, signal: str, t0: float | None = None) -> list[float]:
    """Peak |s_i| per joint (Table 2's peak currents and voltages), from ``t0`` on."""
    if signal not in results:
        return []
    values = results[signal]
    if t0 is not None:
        values = values[results.t >= t0 - 1e-12]
    if values.shape[0] == 0:
        return []
    return np.max(np.abs(values), axis=0).tolist()


def summary(results: Results) -> dict:
    return {
        "rmse": rmse_per_coordinate(results),
        "rmse_subtask": rmse_subtask(results),
        "peak_current": peak_abs(results, "I"),
        "peak_voltage": peak_abs(results, "U"),
        "peak_current_after_1s": peak_abs(results, "I", 1.0),
        "peak_voltage_after_1s": peak_abs(results, "U", 1.0),
        "status": results.status,
        "final_time": results.final_time,
    }
