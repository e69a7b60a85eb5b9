"""Metrics: pure functions of :class:`~rled_redundant.results.Results`.

The paper's measure of tracking is ``L²[e]`` of eq. 50, the RMS of the error over the run,
per task coordinate (Table 3's ``L²[e(1)]``, ``L²[e(2)]``); it is called L²[e] everywhere
here. Over the run and after its first second (:data:`SETTLED`) it is exact whatever
``log_every`` is: the integrals of the squares the engine summed at every step
(:attr:`Results.squares`, the trapezoidal rule over every step); from any other time, and for
results that hold samples only, it integrates the logged samples. Peaks are exact over the
whole run, and from the logged samples after a given time.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np


if TYPE_CHECKING:  # (results print their summary with these)
    from .results import Results

#: [s] where a run's figures "after the first second" start (its L²[e] past the transient): the
#: engine integrates the squares from its first step at or after it
SETTLED = 1.0

__all__ = ["l2_norm", "l2_per_coordinate", "l2_subtask", "peak", "l2_per_lap", "networks", "summary", "after_first_second",
           "SETTLED"]


def _trapezoid(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def l2_norm(signal: np.ndarray, t: np.ndarray, t0: float | None = None, tf: float | None = None) -> float:
    """Eq. 50: ``L²[s] = sqrt( 1/(t_f − t_0) ∫ ‖s(t)‖² dt )`` by the trapezoidal rule."""
    if t.size == 0:
        return float("nan")
    t0 = t[0] if t0 is None else t0
    tf = t[-1] if tf is None else tf
    keep = (t >= t0 - 1e-12) & (t <= tf + 1e-12)
    tt, ss = t[keep], signal[keep]
    if tt.size < 2:
        return float("nan")
    sq = ss * ss if ss.ndim == 1 else np.sum(ss * ss, axis=tuple(range(1, ss.ndim)))
    return float(np.sqrt(_trapezoid(sq, tt) / (tt[-1] - tt[0])))


def _summed(results: Results, signal: str, t0: float | None) -> np.ndarray | None:
    """Eq. 50 per entry of ``signal`` from the engine's integrals of its square — over the run
    (``t0`` None) or after the first second (``t0`` = :data:`SETTLED`) — or None when the results
    have no such integral (then the samples are integrated)."""
    if signal not in results.squares or not results.spans or (t0 is not None and t0 != SETTLED):
        return None
    which, span = (0, results.spans["run"]) if t0 is None else (1, results.spans["after"])
    if not span > 0:
        return np.full(np.shape(results.squares[signal])[1:], np.nan)
    return np.sqrt(np.asarray(results.squares[signal][which], dtype=float) / span)


def l2_per_coordinate(results: Results, t0: float | None = None, signal: str = "e") -> list[float]:
    """Eq. 50 for each task coordinate of e (Table 3's L²[e(1)], L²[e(2)]) [m, rad], from ``t0``
    (over every step for the run and after its first second, see the module docstring)."""
    summed = _summed(results, signal, t0)
    if summed is not None:
        return summed.tolist()
    e = results[signal]
    return [l2_norm(e[:, i], results.t, t0) for i in range(e.shape[1])]


def l2_subtask(results: Results, t0: float | None = None) -> float:
    """Eq. 50 of the subtask error e_N (eq. 12) [rad/s]: of ‖e_N‖, every entry together."""
    if "e_N" not in results:
        return float("nan")
    summed = _summed(results, "e_N", t0)
    if summed is not None:
        return float(np.sqrt(np.sum(summed * summed)))
    return l2_norm(results["e_N"], results.t, t0)


def peak(results: Results, signal: str, t0: float | None = None) -> list[float]:
    """Peak |s_i| per joint (Table 2's peak currents and voltages): over every step of the run
    (exact), or from the logged samples at and after ``t0``."""
    if t0 is None and signal in results.peaks:
        return np.atleast_1d(results.peaks[signal]).tolist()
    if signal not in results:
        return []
    values = results[signal]
    if t0 is not None:
        values = values[results.t >= t0 - 1e-12]
    if values.shape[0] == 0:
        return []
    return np.atleast_1d(np.max(np.abs(values), axis=0)).tolist()


def l2_per_lap(results: Results, period: float | None = None) -> list[float]:
    """Eq. 50 of ‖e‖ over each whole period of the reference [m]: lap k is
    ``[kT, (k+1)T]``; ``period`` T defaults to the one the run's configuration records
    (none: the reference never repeats, and there are no laps)."""
    T = results.config.get("reference_period") if period is None else period
    if not T or results.t.size == 0:
        return []
    step = float(np.median(np.diff(results.t))) if results.t.size > 1 else 0.0
    count = int(np.floor((results.t[-1] - results.t[0] + step) / T))   # the last lap may end between samples
    return [l2_norm(results["e"], results.t, results.t[0] + k * T, results.t[0] + (k + 1) * T) for k in range(count)]


def _share(results: Results, output: str, target: str, t0: float) -> float:
    """1 − RMS(target − output) / RMS(target) from ``t0``: how much of ``target`` ``output`` supplies."""
    keep = results.t >= t0 - 1e-12
    miss, whole = results[target][keep] - results[output][keep], results[target][keep]
    return float(1.0 - np.sqrt(np.mean(miss * miss)) / np.sqrt(np.mean(whole * whole)))


def networks(results: Results) -> dict:
    """What the RBF networks did (empty for a controller without them): the smallest over the
    run of the largest basis value (``xi_max``, ``xi1_max`` for the second network: 1 means a
    node sits on the input, 0 that none sees it), ‖Ŵ‖ and ‖Ŵ₁‖ at the end, and over the last
    lap (or the last fifth of a run that has no laps) how much of what its stage must supply
    each network supplies (``share``, ``share1``: 1 − RMS(miss)/RMS(unknown), with the true
    plant's unknowns of :mod:`~rled_redundant.unknowns`; 0 for a network at zero, negative for
    one that adds error). A controller with one network (the baseline) has the first's only."""
    if "xi_max" not in results or results.t.size < 2:
        return {}
    T = results.config.get("reference_period")
    span = results.t[-1] - results.t[0]
    t0 = results.t[-1] - (T if T and span >= T else 0.2 * span)
    out = {"xi_max_min": float(results["xi_max"].min()), "W_norm": float(results["W_norm"][-1]), "since": float(t0)}
    if "unknown_torque" in results:
        out["share"] = _share(results, "nn", "unknown_torque", t0)
    if "xi1_max" in results:
        out.update(xi1_max_min=float(results["xi1_max"].min()), W1_norm=float(results["W1_norm"][-1]))
        if "unknown_voltage" in results:
            out["share1"] = _share(results, "nn1", "unknown_voltage", t0)
    return out


def after_first_second(results: Results) -> bool:
    """Whether the run goes on past its first second (a step beyond it summed, else a sample)."""
    if results.spans:
        return results.spans["after"] > 0
    return results.final_time > SETTLED


def summary(results: Results) -> dict:
    """The figures a user reads of a run, as plain data (the CLI's ``--json``)."""
    current = "I" if "I" in results else None
    return {
        "l2_e": l2_per_coordinate(results),
        "l2_e_after_1s": l2_per_coordinate(results, SETTLED) if after_first_second(results) else [],
        "l2_e_N": l2_subtask(results),
        "peak_current": peak(results, current) if current else [],
        "peak_voltage": peak(results, "U") if "U" in results else [],
        "peak_current_after_1s": peak(results, current, SETTLED) if current else [],
        "peak_voltage_after_1s": peak(results, "U", SETTLED) if "U" in results else [],
        "peak_torque": peak(results, "tau"),
        "l2_e_per_lap": l2_per_lap(results),
        "networks": networks(results),
        "status": results.status,
        "final_time": results.final_time,
        "wall_time": results.wall_time,
        "engine": results.config.get("engine", ""),
        "compiled_from": results.config.get("compiled_from"),  # [s] a run under auto that went on compiled
    }
