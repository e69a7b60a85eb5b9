"""Whether a run's numbers mean anything: a verdict on every run, with its reasons and figures.

:func:`judge` reads a run's results and the true arm's URDF limits and says ``valid``,
``valid with warnings``, ``invalid`` or ``diverged``, each reason with its figures:

- **integration accuracy**: the local error estimate of every state part (the embedded
  third-order pair of RK4 the engine keeps, relative to the part's peak), and, when
  :func:`step_check` was run, how much a rerun of the first window at dt/2 moves e, I and U —
  with the step that would do;
- **actuators**: the share of time at each motor's voltage or current limit, the commanded
  voltage against the supply, the torque against the URDF's effort limits;
- **joints**: the range of every joint against its URDF position limits, the speeds against
  its velocity limits;
- **the controller**: chattering of the command (how often it reverses), growth of the
  adaptive bounds ρ̂, ρ̂₁ in the second half of the run.

:func:`fit` says the same of a scenario before it runs: whether its gains and step fit the arm
(the fastest mode of the outer loop, of the current loop and of the command filter against
RK4's stability limit at dt).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .plant import friction_damping
from .results import Results
from .schema import POSITIVE, Parameters, param

__all__ = ["Reason", "Verdict", "VerdictSpec", "judge", "fit", "step_check", "VALID", "WARNINGS", "INVALID",
           "DIVERGED", "RK4_LIMIT"]

VALID, WARNINGS, INVALID, DIVERGED = "valid", "valid with warnings", "invalid", "diverged"
#: |λ dt| beyond which RK4 is unstable for a real negative λ (the stability region's edge, 2.785).
RK4_LIMIT = 2.785


@dataclass(frozen=True, kw_only=True)
class VerdictSpec(Parameters):
    """The thresholds of a verdict (the ``[verdict]`` table of a scenario)."""

    local_error_warning: float = param(1e-3, check=POSITIVE,
                                       doc="local error of a step of q, q̇ or I, relative to its peak, that warns (on "
                                           "the paper's arm at 1 ms it is 2.6e-3, where halving dt moves U by 2 %)")
    local_error_invalid: float = param(3e-2, check=POSITIVE, doc="… that makes a run invalid")
    step_change_invalid: float = param(0.1, check=POSITIVE,
                                       doc="relative change of e, I or U when dt halves that makes a run invalid")
    step_change_warning: float = param(0.02, check=POSITIVE, doc="… that warns")
    saturation_warning: float = param(0.01, check=POSITIVE, doc="share of the time at a voltage or current limit that warns")
    saturation_invalid: float = param(0.2, check=POSITIVE, doc="… that makes a run invalid")
    command_ratio: float = param(2.0, check=POSITIVE, doc="commanded |U| over the supply that warns")
    effort_ratio: float = param(1.0, check=POSITIVE, doc="|τ| over the URDF's effort limit that warns")
    chattering: float = param(100.0, unit="Hz", check=POSITIVE,
                              doc="reversals of the command per second (after the first second) that warn")
    bound_growth: float = param(0.25, check=POSITIVE,
                                doc="growth of ρ̂, ρ̂₁ over the second half of the run, relative, that warns")
    fit_margin: float = param(0.5, check=POSITIVE,
                              doc="the fastest mode × dt, as a share of RK4's limit 2.785, that warns")


@dataclass(frozen=True)
class Reason:
    code: str
    severity: str  # "warning" or "invalid"
    message: str
    figures: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"code": self.code, "severity": self.severity, "message": self.message, "figures": self.figures}


@dataclass(frozen=True)
class Verdict:
    level: str
    reasons: tuple[Reason, ...] = ()

    def to_dict(self) -> dict:
        return {"level": self.level, "reasons": [r.to_dict() for r in self.reasons]}

    @classmethod
    def from_dict(cls, data: dict) -> "Verdict":
        return cls(level=data["level"], reasons=tuple(Reason(**r) for r in data.get("reasons", ())))

    def lines(self) -> list[str]:
        return [f"{self.level}"] + [f"  {r.severity}: {r.message}" for r in self.reasons]


def _finite(values) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    return np.where(np.isfinite(arr) & (arr > 0), arr, np.inf)


def _joints(names, mask) -> str:
    return ", ".join(names[i] for i in np.flatnonzero(mask))


def judge(results: Results, model=None, spec: VerdictSpec = VerdictSpec(), step: dict | None = None) -> Verdict:
    """The verdict on ``results`` (see the module docstring); ``model`` the true RobotModel
    (for its URDF limits), ``step`` what :func:`step_check` found, if it ran."""
    reasons: list[Reason] = []
    if not results.completed:
        reasons.append(Reason("stopped", "invalid", f"the run {results.status}"))
    reasons += _accuracy(results, spec)
    if step is not None:
        reasons += _step(step, spec)
    reasons += _actuators(results, model, spec)
    if model is not None:
        reasons += _joint_limits(results, model)
    reasons += _controller(results, spec)
    if not results.completed:
        level = DIVERGED if results.status.startswith("diverged") else INVALID
    elif any(r.severity == "invalid" for r in reasons):
        level = INVALID
    elif reasons:
        level = WARNINGS
    else:
        level = VALID
    return Verdict(level=level, reasons=tuple(reasons))


def _accuracy(results: Results, spec: VerdictSpec) -> list[Reason]:
    worst, where = 0.0, ""
    for name, err in results.local_errors.items():
        if name.startswith("controller."):
            continue  # the plant's parts carry what the controller's errors do to the motion
        peak = np.asarray(results.peaks.get(name, np.zeros_like(err)), dtype=float)
        rel = np.asarray(err, dtype=float) / np.maximum(peak, 1e-9)
        if rel.size and np.max(rel) > worst:
            worst, where = float(np.max(rel)), name
    if worst <= spec.local_error_warning:
        return []
    dt = results.config.get("simulation", {}).get("dt", float("nan"))
    # the estimate is O(dt⁴): the step at which it would be at the warning level
    better = dt * (0.5 * spec.local_error_warning / worst) ** 0.25
    severity = "invalid" if worst > spec.local_error_invalid else "warning"
    return [Reason("accuracy", severity,
                   f"integration: a step's local error reaches {worst:.1e} of the peak of {where} at dt = {dt:g} s; "
                   f"about dt = {better:.2g} s would keep it below {spec.local_error_warning:g} "
                   "(rled-redundant tune sizes the gains and the step)",
                   {"local_error": worst, "part": where, "dt": dt, "dt_suggested": better})]


def _step(step: dict, spec: VerdictSpec) -> list[Reason]:
    change = step["change"]
    if change <= spec.step_change_warning:
        return []
    severity = "invalid" if change > spec.step_change_invalid else "warning"
    return [Reason("step", severity,
                   f"integration: halving dt over the first {step['window']:g} s moves {step['signal']} by "
                   f"{100 * change:.1f} % of its scale; about dt = {step['dt_suggested']:.2g} s would move it less "
                   f"than {100 * spec.step_change_warning:g} %", dict(step))]


def _actuators(results: Results, model, spec: VerdictSpec) -> list[Reason]:
    out = []
    motors = (results.config.get("motors") or {})
    names = list(getattr(model, "joint_names", [])) or [str(i + 1) for i in range(np.size(results.peaks.get("tau", [])))]
    for signal, what in (("at_voltage_limit", "voltage"), ("at_current_limit", "current")):
        share = np.asarray(results.means.get(signal, []), dtype=float)
        if share.size and np.max(share) > spec.saturation_warning:
            severity = "invalid" if np.max(share) > spec.saturation_invalid else "warning"
            out.append(Reason(f"{what}_saturation", severity,
                              f"actuators: the drives sit at their {what} limit {100 * np.max(share):.0f} % of the time "
                              f"(joint {_joints(names, share > spec.saturation_warning)}); the command is not what "
                              "reaches the motors", {"share": share.tolist()}))
    supply = motors.get("voltage_limit")
    if supply is not None and "U" in results.peaks:
        ratio = np.asarray(results.peaks["U"], dtype=float) / np.asarray(supply, dtype=float)
        if np.max(ratio) > spec.command_ratio:
            out.append(Reason("commanded_voltage", "warning",
                              f"actuators: the controller commands up to {np.max(results.peaks['U']):.3g} V against a "
                              f"{np.max(supply):g} V supply", {"peak_U": np.asarray(results.peaks["U"]).tolist()}))
    if model is not None and "tau" in results.peaks:
        effort = _finite(model.effort_limits)
        tau = np.asarray(results.peaks["tau"], dtype=float)
        over = tau > spec.effort_ratio * effort
        if np.any(over):
            i = int(np.argmax(tau / effort))
            out.append(Reason("effort", "warning",
                              f"actuators: |τ| reaches {tau[i]:.3g} N·m at {names[i]} against its URDF effort limit "
                              f"{effort[i]:g} (joints over: {_joints(names, over)})",
                              {"peak_tau": tau.tolist(), "effort_limit": np.where(np.isinf(effort), None, effort).tolist()}))
    return out


def _joint_limits(results: Results, model) -> list[Reason]:
    out, names = [], model.joint_names
    if "q" in results.ranges:
        low, high = np.asarray(results.ranges["q"], dtype=float)
        lo, hi = np.asarray(model.lower_limits, dtype=float), np.asarray(model.upper_limits, dtype=float)
        bounded = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
        outside = bounded & ((low < lo - 1e-9) | (high > hi + 1e-9))
        if np.any(outside):
            i = int(np.flatnonzero(outside)[0])
            out.append(Reason("position_limit", "invalid",
                              f"joints: {names[i]} goes to [{low[i]:.3g}, {high[i]:.3g}] against its URDF limits "
                              f"[{lo[i]:.3g}, {hi[i]:.3g}] (joints outside: {_joints(names, outside)}); a joint-limit "
                              "subtask (subtask.kind = 'joint_limits') keeps them in", {"joint": names[i]}))
    if "v" in results.peaks:
        speed, limit = np.asarray(results.peaks["v"], dtype=float), _finite(model.velocity_limits)
        over = speed > limit
        if np.any(over):
            i = int(np.argmax(speed / limit))
            out.append(Reason("velocity_limit", "warning",
                              f"joints: {names[i]} reaches {speed[i]:.3g} rad/s against its URDF velocity limit "
                              f"{limit[i]:g} (joints over: {_joints(names, over)})", {"peak_v": speed.tolist()}))
    return out


def _controller(results: Results, spec: VerdictSpec) -> list[Reason]:
    out = []
    t = results.t
    command = "U" if "U" in results else "tau"
    late = t >= 1.0
    if command in results and np.count_nonzero(late) > 10:
        u = np.asarray(results[command], dtype=float)[late]
        du = np.diff(u, axis=0)
        reversals = np.sum((du[1:] * du[:-1]) < 0, axis=0) / max(t[late][-1] - t[late][0], 1e-9)
        amplitude = np.max(np.abs(du), axis=0)
        chattering = (reversals > spec.chattering) & (amplitude > 1e-3 * np.maximum(np.max(np.abs(u), axis=0), 1e-12))
        if np.any(chattering):
            out.append(Reason("chattering", "warning",
                              f"controller: the command reverses up to {np.max(reversals):.0f} times a second after the "
                              "first second (a robust term switching); its peaks and the motors' losses follow",
                              {"reversals_per_second": reversals.tolist()}))
    half = t >= t[-1] / 2 if t.size else t
    for name, what in (("rho", "ρ̂"), ("rho1", "ρ̂₁")):
        if name in results and np.count_nonzero(half) > 2 and t[-1] > 2.0:
            values = np.asarray(results[name], dtype=float)[half]
            start, end = values[0], values[-1]
            if end > 1e-9 and (end - start) / end > spec.bound_growth:
                out.append(Reason("bound_growth", "warning",
                                  f"controller: the adaptive bound {what} still grows, {start:.3g} → {end:.3g} over the "
                                  "second half of the run; over long runs its robust term's gain grows without limit "
                                  "(σ-modification, controller.modifications.sigma_bounds, holds it)",
                                  {"name": name, "from": float(start), "to": float(end)}))
    return out


def step_check(run_window, results: Results, window: float = 1.0) -> dict:
    """How much halving dt moves the run over its first ``window`` seconds: ``run_window(dt)``
    runs that window at a given step and returns its results (logged every step); the change
    is the largest difference of e, I or U at the common times, relative to the signal's
    scale. With RK4's fourth order, the step at which the change would be 1 %."""
    dt = results.config["simulation"]["dt"]
    coarse, fine = run_window(dt), run_window(dt / 2)
    worst, signal = 0.0, "e"
    for name in ("e", "I", "U"):
        if name not in coarse or name not in fine:
            continue
        a, b = np.asarray(coarse[name]), np.asarray(fine[name])[::2][: len(coarse[name])]
        k = min(len(a), len(b))
        scale = max(float(np.max(np.abs(b[:k]))), 1e-12) if k else 1.0
        change = float(np.max(np.abs(a[:k] - b[:k]))) / scale if k else math.inf
        if not (coarse.completed and fine.completed):
            change = math.inf if coarse.completed != fine.completed else change
        if change > worst:
            worst, signal = change, name
    suggested = dt * (0.01 / worst) ** 0.25 if worst > 0 and math.isfinite(worst) else dt / 4
    return {"window": window, "change": worst, "signal": signal, "dt": dt, "dt_suggested": min(suggested, dt)}


def fit(setup, spec: VerdictSpec = VerdictSpec()) -> list[Reason]:
    """Whether a built scenario's gains and step fit its arm, before it runs: the fastest mode of
    the outer loop, λ_max(M⁻¹ K₁) at the start, of friction on the arm, λ_max(M⁻¹) ∂F/∂q̇, of
    the current loop, (R̂ + K_d1)/L̂ (K_d1/L̂ with the feedforward), and of the command filter,
    1/τ_f, each × dt against RK4's stability limit (|λ dt| < 2.785)."""
    out = []
    dt = setup.scenario.simulation.dt
    gains = setup.system.controller.values
    g = getattr(gains, "gains", None)
    if g is None or not hasattr(g, "K1"):
        return out
    q0 = setup.system.plant.initial.q
    M = setup.true_model.mass_matrix(q0)  # the plant's inertia: what RK4 integrates the loop against
    outer = float(np.max(np.real(np.linalg.eigvals(np.linalg.solve(M, np.diag(g.K1))))))
    modes = {"the outer loop (λ_max(M⁻¹K₁) at the start)": outer}
    plant = setup.system.plant
    modes["friction on the arm (λ_max(M⁻¹) ∂F/∂q̇ at the start)"] = friction_damping(
        plant.initial.v, plant.values.friction) * float(np.max(np.linalg.eigvalsh(np.linalg.inv(M))))
    motors = getattr(gains, "motors", None)
    if motors is not None and getattr(g, "Kd1", None) is not None and motors.inductance.size:
        if getattr(g, "feedforward", "none") == "filter":  # the feedforward's R̂ I cancels the motor's own R
            modes["the current loop (K_d1/L̂)"] = float(np.max(g.Kd1 / motors.inductance))
        else:
            modes["the current loop ((R̂ + K_d1)/L̂)"] = float(np.max((motors.resistance + g.Kd1) / motors.inductance))
    if getattr(g, "feedforward", "none") == "filter":
        modes["the command filter (1/τ_f)"] = 1.0 / g.filter_time_constant
    for what, rate in modes.items():
        if rate * dt > spec.fit_margin * RK4_LIMIT:
            severity = "invalid" if rate * dt > RK4_LIMIT else "warning"
            out.append(Reason("fit", severity,
                              f"gains and step: {what} has a mode at {rate:.3g} rad/s; × dt = {dt:g} s that is "
                              f"{rate * dt:.2f}, {'beyond' if severity == 'invalid' else 'near'} RK4's stability limit "
                              f"{RK4_LIMIT}: take dt below {spec.fit_margin * RK4_LIMIT / rate:.2g} s or smaller gains "
                              "(rled-redundant tune chooses them)", {"mode": rate, "dt": dt}))
    return out
