"""The actuators' bounds on what tune chooses: the URDF's effort and velocity limits and the supply.

- **What the reference itself needs** (:func:`reference_needs`): the torque by inverse dynamics
  of the true arm along the path, τ = M q̈ + C q̇ + G (eq. 6 without friction and disturbance),
  the joint speeds, the voltage in steady state, U = R τ/K_m + k_v q̇ (eqs. 9, 10), and the
  joints' positions along the path; where the reference needs more than a joint's URDF limit or
  the supply, tune says how much, at which joint and when, before any check: no gain fixes that.
- **The drives** (:func:`drive_limits`): |τ| = K_m |I| (eq. 10) stays within the URDF's effort
  limit when the drive holds |I| ≤ :data:`EFFORT_SHARE` τ_max/K_m; tune sets that
  ``motors.current_limit`` where the scenario sets none.
- **The gains** (:func:`gains_cut`): a check whose actuators reach their bounds (the effort,
  a current or voltage limit, the supply commanded past, a velocity limit — unless a joint also
  left its range, a drift in the null space that the joint-limit subtask answers,
  :mod:`.rules`) while the reference needs less has the gains' budget of modes cut by
  :data:`GAIN_CUT`, said, and is checked again.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..controllers import Choice
from .path import torque_history

__all__ = ["Needs", "reference_needs", "drive_limits", "held_motors", "gains_cut", "EFFORT_SHARE", "GAIN_CUT", "ACTUATOR_CODES"]

#: The share of a joint's URDF effort limit the drive's current limit allows (RK4 overshoots a held current a little).
EFFORT_SHARE = 0.95
#: The factor on the gains' budget of modes after a check whose actuators reached their bounds.
GAIN_CUT = 0.5
#: The verdict's reasons that say the actuators reached their bounds.
ACTUATOR_CODES = ("effort", "current_saturation", "voltage_saturation", "commanded_voltage", "velocity_limit")


def _finite(values, n: int) -> np.ndarray:
    values = np.resize(np.asarray(values, dtype=float), n)
    return np.where(np.isfinite(values) & (values > 0), values, np.inf)


class Needs(NamedTuple):
    """What the reference itself needs of the arm (:func:`reference_needs`)."""

    notes: list[str]        # each need beyond a URDF limit or the supply, as a sentence
    torque: np.ndarray      # [N·m] the peak |τ| per joint
    effort: np.ndarray      # [N·m] the URDF's effort limits (inf where it has none)
    outside: set[str]       # the joints whose span along the path exceeds their whole range (no subtask holds them)


def reference_needs(setup, path: np.ndarray, step: float) -> Needs:
    """What the reference needs beyond the URDF's effort, velocity and position limits and the
    supply, each as a sentence (how much, which joint, when), with the figures."""
    model = setup.true_model
    names = list(model.joint_names)
    tau = torque_history(model, path, step)
    speed = np.abs(np.gradient(path, step, axis=0))
    times = step * np.arange(len(path))
    out = []
    effort, velocity = _finite(model.effort_limits, model.n), _finite(model.velocity_limits, model.n)
    out += _over(tau, effort, names, times, "|τ| = M q̈ + C q̇ + G", "N·m", "its URDF effort limit")
    out += _over(speed, velocity, names, times, "|q̇|", "rad/s", "its URDF velocity limit")
    outside, beyond = _outside(path, model, times)
    out += list(outside.values())
    motors = setup.system.plant.values.motors
    if motors.inductance.size:
        volts = motors.resistance * tau / motors.torque_constant + motors.back_emf_constant * speed
        out += _over(volts, _finite(motors.voltage_limit, model.n), names, times, "U = R τ/K_m + k_v |q̇|", "V",
                     "the supply (motors.voltage_limit)")
    return Needs(out, np.max(tau, axis=0), effort, beyond)


def _outside(path: np.ndarray, model, times) -> tuple[dict[str, str], set[str]]:
    """Joints the path itself (minimum-norm inverse kinematics from the start) takes past their URDF
    limits, each with its sentence; and those whose span along the path exceeds their whole range
    (a path around the joint's own axis), which no pull towards the middle keeps in."""
    from .reach import limits

    lo, hi, bounded = limits(model)
    past = np.maximum(lo - path, path - hi) * bounded
    span = np.ptp(path, axis=0)
    beyond = {model.joint_names[j] for j in np.flatnonzero(bounded & (span > hi - lo))}
    out = {}
    for j in np.flatnonzero(np.max(past, axis=0) > 1e-6):
        k = int(np.argmax(past[:, j]))
        out[model.joint_names[j]] = (f"the reference itself takes {model.joint_names[j]} to {path[k, j]:.3g} rad at t ≈ {times[k]:.3g} s "
                   f"against its URDF limits [{lo[j]:.3g}, {hi[j]:.3g}] along the path tune follows (minimum-norm "
                   "inverse kinematics from the start)" + (
                       f", a span of {span[j]:.3g} rad beyond its whole range (a path around its own axis): no "
                       "subtask keeps it in — another centre, radius or start" if model.joint_names[j] in beyond else
                       ": the joint-limit subtask may hold it on another branch (a check says)"))
    return out, beyond


def _over(need: np.ndarray, limit: np.ndarray, names, times, what: str, unit: str, against: str) -> list[str]:
    ratio = need / limit
    if not np.any(ratio > 1.0):
        return []
    k, i = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    over = [names[j] for j in np.flatnonzero(np.max(ratio, axis=0) > 1.0)]
    late = times[ratio[:, i] > 1.0]
    return [f"the reference itself needs {what} up to {need[k, i]:.3g} {unit} at {names[i]}, t ≈ {times[k]:.3g} s "
            f"({ratio[k, i]:.2f} × {against}, {limit[i]:.3g} {unit}; over it from t ≈ {late[0]:.3g} to "
            f"{late[-1]:.3g} s; joints over: {', '.join(over)}): no gain fixes that — a slower or smaller reference, "
            "or an arm that allows it"]


def _held(setup) -> bool:
    """Whether tune sets the drives' current limit: motors, no limit given, an effort limit on every joint."""
    model = setup.true_model
    return bool(setup.scenario.motors.current_limit is None and setup.system.plant.values.motors.inductance.size
                and np.all(np.isfinite(_finite(model.effort_limits, model.n))))


def held_motors(setup):
    """The true motors as the drives will hold them (:func:`drive_limits`): what the gains' rules
    see, e.g. the torque that caps the adaptive bounds."""
    motors = setup.system.plant.values.motors
    if not _held(setup):
        return motors
    if setup.scenario.motors.size_from_urdf:  # K_m = τ_r / I_p, τ_r ≤ the effort limit (motors.rated_torque)
        return motors._replace(current_limit=np.full(setup.true_model.n, EFFORT_SHARE * setup.scenario.motors.peak_current))
    return motors._replace(current_limit=EFFORT_SHARE * np.asarray(setup.true_model.effort_limits, dtype=float)
                           / motors.torque_constant)


def drive_limits(setup, peak_current: float | None) -> list[Choice]:
    """``motors.current_limit`` that keeps K_m |I| within :data:`EFFORT_SHARE` of each joint's URDF
    effort limit, where the scenario sets none (``peak_current`` the one tune chose, if it did)."""
    spec = setup.scenario.motors
    motors = setup.system.plant.values.motors
    model = setup.true_model
    effort = _finite(model.effort_limits, model.n)
    if not _held(setup):
        return []
    if spec.size_from_urdf:  # K_m = τ_max / I_p (motors.sized_from_limits)
        limit = np.full(model.n, EFFORT_SHARE * float(peak_current or spec.peak_current))
    else:
        limit = EFFORT_SHARE * effort / motors.torque_constant
    value = float(f"{limit[0]:.4g}") if np.allclose(limit, limit[0]) else [float(f"{x:.4g}") for x in limit]
    return [Choice("motors.current_limit", value,
                   f"the drive holds |I| so that |τ| = K_m |I| stays within {EFFORT_SHARE:.0%} of each joint's URDF "
                   f"effort limit ({', '.join(f'{e:.3g}' for e in effort)} N·m): the arm is not asked for more "
                   "than it allows")]


def gains_cut(verdict: dict, need: np.ndarray | None, effort: np.ndarray | None) -> str | None:
    """Why the gains' budget is cut after this check (None: its actuators stayed within their
    bounds, or the reference itself needs more than the efforts allow, which no gain fixes)."""
    reasons = verdict.get("reasons", ())
    drifting = any(r["code"] == "position_limit" for r in reasons)  # a joint spun off in the null space: the subtask's
    found = [r for r in reasons if r["code"] in ACTUATOR_CODES and not (drifting and r["code"] == "velocity_limit")]
    if not found:
        return None
    if need is not None and effort is not None and np.any(need > effort):
        return None
    what = "; ".join(r["message"].split(" (")[0].removeprefix("actuators: ").removeprefix("joints: ") for r in found)
    return (f"the check found {what}, where the reference itself needs less: the gains' budget of modes × "
            f"{GAIN_CUT:g} (gains that ask less torque and voltage for the same error)")
