"""Whether a run's numbers mean anything, and whether it controls: a verdict on every run, in
two parts, with its reasons and figures.

:func:`judge` reads a run's results and the true arm's URDF limits and says ``valid``,
``valid with warnings``, ``invalid`` or ``diverged``, from two parts:

**soundness** — whether the numbers mean anything:

- **integration accuracy**: the local error estimate of every state part (the embedded
  third-order pair of RK4 the engine keeps, relative to the part's peak), and, when
  :func:`step_check` was run, how much a rerun of the first window at dt/2 moves e, I and U —
  with the step that would do;
- **gains and step** (:func:`fit`, before the run too): the fastest mode of each of the
  controller's loops (its ``loop_modes``) and of friction on the arm against RK4's stability
  limit at dt;
- (control) **the reach** (:func:`reach`, before the run too): whether z_d(t) stays where the
  arm's tip can follow it, sampled over the run (one period of a periodic reference);
- **what the step resolves** (:func:`resolution`, before the run too): every frequency the
  components declare (the reference's coordinates, the disturbances', a user law's) against
  RK4's accuracy at dt (ω·dt beyond :func:`resolved_omega_dt`), and — of a sampled controller —
  against its Nyquist frequency (the control part's ``sampling``);

**control** — how well it controls:

- **tracking**: the RMS distance from the path after the first second, ‖L²[e]‖ over the task's
  position coordinates (and a pose's orientation ones), against a tolerance (``[verdict]
  tracking_tolerance``; by default a share of the path's extent, stated with the verdict);
- **actuators**: the share of time at each motor's voltage or current limit, the commanded
  voltage against the supply, the torque against the URDF's effort limits;
- **joints**: the range of every joint against its URDF position limits, the speeds against
  its velocity limits;
- **the command**: chattering (how often it reverses);
- **the controller's own review** (its ``review``: e.g. adaptive bounds still growing).

A run is ``valid`` only when both parts are clean; a controller that does not track is never
valid. A hook the controller does not declare is said once, as a note (a note changes no level).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .controllers.base import HOOKS
from .engine.options import readable_step
from .exceptions import ResultsError
from .plant import friction_damping
from .reach import leaves
from .metrics import SETTLED
from .schema import POSITIVE, Frequency, Parameters, param

if TYPE_CHECKING:  # (the verdict reads results; results print their verdict)
    from .results import Results

__all__ = ["Reason", "Verdict", "VerdictSpec", "judge", "judge_setup", "before_run", "fit", "step_check", "tracking", "resolution", "reach",
           "declared_frequencies", "rk4_sinusoid_error", "resolved_omega_dt",
           "VALID", "WARNINGS", "INVALID", "DIVERGED", "RK4_LIMIT", "SOUNDNESS", "CONTROL", "SOUND", "TRACKS"]

VALID, WARNINGS, INVALID, DIVERGED = "valid", "valid with warnings", "invalid", "diverged"
#: The verdict's two parts, and their levels.
SOUNDNESS, CONTROL = "soundness", "control"
SOUND, SOUND_WARNINGS, NOT_SOUND = "sound", "sound with warnings", "not sound"
TRACKS, TRACKS_WARNINGS, POOR, NOT_JUDGED = "good", "good with warnings", "poor", "not judged"
#: The codes of the soundness part; every other reason is the control's.
_SOUNDNESS_CODES = {"stopped", "accuracy", "step", "fit", "hooks", "resolution"}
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
    frequency_error_warning: float = param(1e-3, check=POSITIVE,
                                           doc="relative error of RK4's integral of a declared frequency over a "
                                               "step that warns (rk4_sinusoid_error: at ω·dt = 1.29)")
    frequency_error_invalid: float = param(1e-2, check=POSITIVE,
                                           doc="… that makes a run invalid (at ω·dt = 2.23)")
    tracking_tolerance: float | None = param(None, unit="m", optional=True, check=POSITIVE,
                                             doc="the RMS distance from the path after the first second above which "
                                                 "a run does not track (none: tracking_share of the path's extent, "
                                                 "at least 1 mm)")
    orientation_tolerance: float | None = param(None, unit="rad", optional=True, check=POSITIVE,
                                                doc="… of a pose task's orientation (none: tracking_share of its swing, "
                                                    "at least 10 mrad)")
    tracking_share: float = param(0.05, check=POSITIVE,
                                  doc="the default tolerance, as a share of the path's extent (the largest peak-to-"
                                      "peak of z_d over the run, and over one period of the reference at least)")


@dataclass(frozen=True)
class Reason:
    """One finding: its code, severity ("invalid", "warning", or "note", which changes no level),
    message, figures, and the part of the verdict it belongs to."""

    code: str
    severity: str
    message: str
    figures: dict = field(default_factory=dict)
    part: str = ""

    def __post_init__(self) -> None:
        if not self.part:
            object.__setattr__(self, "part", SOUNDNESS if self.code in _SOUNDNESS_CODES else CONTROL)

    def to_dict(self) -> dict:
        return {"code": self.code, "severity": self.severity, "message": self.message, "figures": self.figures,
                "part": self.part}


@dataclass(frozen=True)
class Verdict:
    """The level, the reasons, and what tracking was measured against (``tracking``: the RMS
    distances, tolerances and how they were chosen; None when it was not judged)."""

    level: str
    reasons: tuple[Reason, ...] = ()
    tracking: dict | None = None

    def part(self, name: str) -> str:
        """The level of one part: soundness "sound", "sound with warnings" or "not sound"; control
        "good", "good with warnings", "poor" or "not judged"."""
        mine = [r for r in self.reasons if r.part == name and r.severity != "note"]
        if any(r.severity == "invalid" for r in mine):
            return NOT_SOUND if name == SOUNDNESS else POOR
        if name == CONTROL and (self.tracking is None or not self.tracking.get("judged")):
            return NOT_JUDGED
        if mine:
            return SOUND_WARNINGS if name == SOUNDNESS else TRACKS_WARNINGS
        return SOUND if name == SOUNDNESS else TRACKS

    def to_dict(self) -> dict:
        return {"level": self.level, SOUNDNESS: self.part(SOUNDNESS), CONTROL: self.part(CONTROL),
                "tracking": self.tracking, "reasons": [r.to_dict() for r in self.reasons]}

    @classmethod
    def from_dict(cls, data: dict) -> "Verdict":
        """The verdict that :meth:`to_dict` wrote; a key this version does not write (a results
        file from another version) is a :class:`~rled_redundant.exceptions.ResultsError` naming it."""
        _known_keys(data, _VERDICT_KEYS, "the verdict")
        for i, reason in enumerate(data.get("reasons", ())):
            _known_keys(reason, _REASON_KEYS, f"the verdict's reason {i + 1}")
        return cls(level=data["level"], tracking=data.get("tracking"),
                   reasons=tuple(Reason(**{k: v for k, v in r.items() if k in _REASON_KEYS})
                                 for r in data.get("reasons", ())))

    def lines(self, said: frozenset = frozenset()) -> list[str]:
        """The verdict as a person reads it: the level, then each part with its reasons (those
        whose codes are in ``said``, printed before the run, by reference only)."""
        out = [self.level]
        for name in (SOUNDNESS, CONTROL):
            level = self.part(name)
            head = f"  {name}: {level}"
            if name == CONTROL:
                head += f" — {tracking_text(self.tracking)}"
            elif level == SOUND:
                unchecked = any(r.code == "hooks" and "loop_modes" in r.figures.get("missing", ()) for r in self.reasons)
                head += " — integration accurate" + ("" if unchecked else ", the loops fit the step")
            out.append(head)
            for r in self.reasons:
                if r.part != name:
                    continue
                if r.code in said:
                    out.append(f"    {r.severity}: {r.code} (said before the run)")
                else:
                    out.append(f"    {r.severity}: {r.message}")
        return out


#: What :meth:`Verdict.to_dict` and :meth:`Reason.to_dict` write (the two parts' levels are derived again).
_VERDICT_KEYS = {"level", SOUNDNESS, CONTROL, "tracking", "reasons"}
_REASON_KEYS = {"code", "severity", "message", "figures", "part"}


def _known_keys(data, known: set, what: str) -> None:
    if not isinstance(data, dict):
        raise ResultsError(f"{what} is a {type(data).__name__}, not a table: the results file is damaged or from "
                           "another program; run the scenario again to judge it.")
    unknown = sorted(set(data) - known)
    missing = sorted({"level"} - set(data)) if known is _VERDICT_KEYS else sorted({"code", "severity", "message"} - set(data))
    if unknown or missing:
        said = (f"has {', '.join(map(repr, unknown))}, which this version does not write" if unknown else
                f"lacks {', '.join(map(repr, missing))}")
        raise ResultsError(f"{what} {said} (this version writes {', '.join(sorted(known))}): the results file is "
                           "from another version of rled-redundant; read it with that version, or run the scenario "
                           "again to judge it with this one.")


def tracking_text(tracking: dict | None) -> str:
    """What tracking was judged against, in mm (and mrad), in one phrase."""
    if tracking is None:
        return "tracking not judged (no task error in the results)"
    if not tracking.get("judged"):
        return f"tracking not judged ({tracking.get('why', '')})"
    parts = [f"{1e3 * tracking['distance']:.3g} mm from the path (tolerance {1e3 * tracking['tolerance']:.3g} mm, "
             f"{tracking['basis']})"]
    if tracking.get("orientation_distance") is not None:
        parts.append(f"{1e3 * tracking['orientation_distance']:.3g} mrad in orientation (tolerance "
                     f"{1e3 * tracking['orientation_tolerance']:.3g} mrad, {tracking['orientation_basis']})")
    return "RMS after the first second: " + "; ".join(parts)


def _finite(values) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    return np.where(np.isfinite(arr) & (arr > 0), arr, np.inf)


def _joints(names, mask) -> str:
    return ", ".join(names[i] for i in np.flatnonzero(mask))


def judge(results: Results, model=None, spec: VerdictSpec = VerdictSpec(), step: dict | None = None, *,
          kind=None, gains=None, before: Sequence[Reason] = (), extent: np.ndarray | None = None) -> Verdict:
    """The verdict on ``results`` (see the module docstring); ``model`` the true RobotModel
    (for its URDF limits and task), ``step`` what :func:`step_check` found, if it ran; ``kind``
    and ``gains`` the controller's :class:`~rled_redundant.controllers.ControllerKind` and its
    ``[controller]`` table (for its own review); ``before`` what was found before the run
    (:func:`fit`, notes); ``extent`` the reference's peak-to-peak per task coordinate (over a
    period, :func:`reference_extent`; default: over the run's samples)."""
    reasons: list[Reason] = list(before)
    if not results.completed:
        reasons.append(Reason("stopped", "invalid", f"the run {results.status}"))
    reasons += _accuracy(results, spec)
    if step is not None:
        reasons += _step(step, spec)
    found, measured = tracking(results, model, spec, extent)
    reasons += found
    reasons += _actuators(results, model, spec)
    if model is not None:
        reasons += _joint_limits(results, model)
    reasons += _chattering(results, spec)
    if kind is not None and kind.review is not None and gains is not None:
        reasons += [Reason(f.code, f.severity, f.message, dict(f.figures), CONTROL)
                    for f in kind.review(results, gains, spec)]
    problems = [r for r in reasons if r.severity != "note"]
    if not results.completed:
        level = DIVERGED if results.status.startswith("diverged") else INVALID
    elif any(r.severity == "invalid" for r in problems):
        level = INVALID
    elif problems:
        level = WARNINGS
    else:
        level = VALID
    return Verdict(level=level, reasons=tuple(reasons), tracking=measured)


def judge_setup(setup, results: Results, step: dict | None = None) -> Verdict:
    """The verdict on a run of ``setup`` (a built scenario): :func:`judge` with the true arm's
    limits, the scenario's thresholds, whether its gains and step fit (:func:`fit`), the hooks
    its controller does not declare (a note), and its controller's own review."""
    scenario = setup.scenario
    kind = scenario.controller.controller_kind()
    spec = scenario.verdict
    before = before_run(setup, spec) + hooks_note(kind, scenario.initial.kind.value == "on_path")
    period = results.config.get("reference_period")
    extent = reference_extent(setup.system.reference, max(scenario.simulation.horizon, period or 0.0))
    return judge(results, setup.true_model, spec, step, kind=kind, gains=scenario.controller.gains, before=before,
                 extent=extent)


def reference_extent(reference, span: float, samples: int = 400) -> np.ndarray:
    """The reference's peak-to-peak per task coordinate over ``span`` [s] (a period at least, so
    that the tracking tolerance does not shrink with a short run)."""
    z_d = np.array([reference.law(t, reference.values).z_d for t in np.linspace(0.0, span, samples)])
    return np.ptp(z_d, axis=0)


def hooks_note(kind, on_path: bool) -> list[Reason]:
    """The hooks ``kind`` does not declare, with what the toolkit does without each, as one note
    (its on-path start only when the run starts on the path)."""
    missing = [text for name, text in HOOKS.items() if getattr(kind, name) is None and (on_path or name != "on_path")]
    if not missing:
        return []
    return [Reason("hooks", "note", f"{kind.name} declares {'; '.join(missing)}: see docs/controllers.md",
                   {"missing": [name for name in HOOKS if getattr(kind, name) is None]}, SOUNDNESS)]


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
    # the arm's joint names (a RobotModel declares them), or their numbers when judged without the arm
    names = list(model.joint_names) if model is not None else [
        str(i + 1) for i in range(max(np.size(results.peaks.get(k, [])) for k in ("tau", "U", "at_voltage_limit")))]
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


def _chattering(results: Results, spec: VerdictSpec) -> list[Reason]:
    t = results.t
    command = "U" if "U" in results else "tau"
    late = t >= SETTLED
    if command not in results or np.count_nonzero(late) <= 10:
        return []
    u = np.asarray(results[command], dtype=float)[late]
    du = np.diff(u, axis=0)
    reversals = np.sum((du[1:] * du[:-1]) < 0, axis=0) / max(t[late][-1] - t[late][0], 1e-9)
    amplitude = np.max(np.abs(du), axis=0)
    chattering = (reversals > spec.chattering) & (amplitude > 1e-3 * np.maximum(np.max(np.abs(u), axis=0), 1e-12))
    if not np.any(chattering):
        return []
    return [Reason("chattering", "warning",
                   f"controller: the command reverses up to {np.max(reversals):.0f} times a second after the "
                   "first second (a robust term switching); its peaks and the motors' losses follow",
                   {"reversals_per_second": reversals.tolist()})]


#: [m], [rad] the least tolerances of the default: what a path of no extent (a set point) is held to
_LEAST_TOLERANCE, _LEAST_ORIENTATION_TOLERANCE = 1e-3, 1e-2


def tracking(results: Results, model=None, spec: VerdictSpec = VerdictSpec(),
             extent: np.ndarray | None = None) -> tuple[list[Reason], dict | None]:
    """Whether the run tracks: the RMS distance from the path after the first second, ‖L²[e]‖
    (eq. 50) over the position coordinates of e (and, for a pose task, over its orientation
    ones), against ``spec``'s tolerance — given, or ``tracking_share`` of the path's extent.
    The reason when it does not, and what was measured (None: no task error to judge)."""
    from .metrics import after_first_second, l2_per_coordinate

    if "e" not in results or "z_d" not in results or not results.t.size:
        return [], None
    if not after_first_second(results):
        why = f"the run ends at t = {results.final_time:.3g} s, before its first second is over"
        return [Reason("tracking", "note", f"control: tracking not judged: {why}", {}, CONTROL)],             {"judged": False, "why": why}
    pose = model is not None and model.task.value == "pose"
    l2 = np.asarray(l2_per_coordinate(results, SETTLED), dtype=float)
    extent = np.ptp(np.asarray(results["z_d"], dtype=float), axis=0) if extent is None else np.asarray(extent)
    k = 3 if pose else l2.size
    measured = {"judged": True, "l2": l2.tolist()}
    measured.update(_against(float(np.linalg.norm(l2[:k])), extent[:k], spec.tracking_tolerance,
                             spec.tracking_share, _LEAST_TOLERANCE, "m", ""))
    if pose:
        measured.update(_against(float(np.linalg.norm(l2[3:])), extent[3:], spec.orientation_tolerance,
                                 spec.tracking_share, _LEAST_ORIENTATION_TOLERANCE, "rad", "orientation_"))
    else:
        measured["orientation_distance"] = None
    out = []
    for prefix, unit, what in (("", "mm", "from the path"), ("orientation_", "mrad", "in orientation")):
        distance = measured.get(f"{prefix}distance")
        if distance is None or distance <= measured[f"{prefix}tolerance"]:
            continue
        if not math.isfinite(distance):
            distance_text = "not finite"
        else:
            distance_text = f"{1e3 * distance:.3g} {unit}"
        out.append(Reason("tracking", "invalid",
                          f"control: does not track: the RMS error {what} after the first second is {distance_text} "
                          f"(L²[e] per coordinate {', '.join(f'{1e3 * v:.3g}' for v in l2)}), against a tolerance of "
                          f"{1e3 * measured[f'{prefix}tolerance']:.3g} {unit} ({measured[f'{prefix}basis']}); stiffer "
                          "gains, a better known model, or a larger [verdict] tracking_tolerance if that is what you "
                          "need", {"distance": distance, "tolerance": measured[f"{prefix}tolerance"], "l2": l2.tolist()},
                          CONTROL))
    return out, measured


def _against(distance: float, extent: np.ndarray, given: float | None, share: float, least: float, unit: str,
             prefix: str) -> dict:
    """The distance and its tolerance: ``given``, or ``share`` of the largest ``extent`` (at least ``least``)."""
    key = "orientation_tolerance" if prefix else "tracking_tolerance"
    if given is not None:
        tolerance, basis = float(given), f"[verdict] {key}"
    else:
        size = float(np.max(extent)) if extent.size else 0.0
        tolerance = max(share * size, least)
        what = "orientation's swing" if prefix else "path's extent"
        scale = 1e3 if unit == "rad" else 1.0
        shown = f"{scale * size:.3g} {'mrad' if unit == 'rad' else 'm'}"
        basis = (f"{share:.0%} of the {what} {shown}" if share * size >= least else
                 f"the least default, the {what} being {shown}") + f"; [verdict] {key} sets it"
    return {f"{prefix}distance": distance, f"{prefix}tolerance": tolerance, f"{prefix}basis": basis}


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


_before: list[tuple[object, VerdictSpec, list]] = []  # the last few setups' reasons before the run


def before_run(setup, spec: VerdictSpec = VerdictSpec()) -> list[Reason]:
    """What is known of a built scenario before it runs: :func:`fit`, :func:`resolution` and
    :func:`reach`, found once per setup and thresholds (``run`` says them before its run and its
    verdict holds them after it: the reach alone samples the reference through inverse
    kinematics, 20–50 ms)."""
    for held, held_spec, reasons in _before:
        if held is setup and held_spec == spec:
            return list(reasons)
    reasons = fit(setup, spec) + resolution(setup, spec) + reach(setup)
    _before[:] = [*_before[-3:], (setup, spec, reasons)]
    return list(reasons)


def fit(setup, spec: VerdictSpec = VerdictSpec()) -> list[Reason]:
    """Whether a built scenario's gains and step fit its arm, before it runs: the fastest mode of
    each of the controller's loops (its ``loop_modes`` at the start, against the true arm's
    inertia) and of friction on the arm, λ_max(M⁻¹) ∂F/∂q̇, each × dt against RK4's stability
    limit (|λ dt| < 2.785). A controller that declares no loop modes has only friction's checked
    (:func:`judge_setup` says so)."""
    from .controllers import ModePoint

    dt = setup.scenario.simulation.dt
    kind = setup.scenario.controller.controller_kind()
    plant = setup.system.plant
    q0 = np.asarray(plant.initial.q, dtype=float)
    M = setup.true_model.mass_matrix(q0)  # the plant's inertia: what RK4 integrates the loop against
    modes = []
    if kind.loop_modes is not None:
        at = ModePoint(q=q0, M=M, J=setup.true_model.jacobian(q0))
        modes += [(f"{m.what} at the start", float(m.rate)) for m in kind.loop_modes(setup.system.controller.values, at)]
    modes.append(("friction on the arm (λ_max(M⁻¹) ∂F/∂q̇ at the start)", friction_damping(
        plant.initial.v, plant.values.friction) * float(np.max(np.linalg.eigvalsh(np.linalg.inv(M))))))
    out = []
    for what, rate in modes:
        if rate * dt > spec.fit_margin * RK4_LIMIT:
            severity = "invalid" if rate * dt > RK4_LIMIT else "warning"
            out.append(Reason("fit", severity,
                              f"gains and step: {what} has a mode at {rate:.3g} rad/s; × dt = {dt:g} s that is "
                              f"{rate * dt:.2f}, {'beyond' if severity == 'invalid' else 'near'} RK4's stability limit "
                              f"{RK4_LIMIT}: take dt below {spec.fit_margin * RK4_LIMIT / rate:.2g} s or smaller gains "
                              "(rled-redundant tune chooses them)", {"mode": rate, "dt": dt, "loop": what}))
    return out


def rk4_sinusoid_error(omega_dt: float) -> float:
    """The relative error of RK4's integral of a sinusoid over one step, at ω·dt = x: its stages
    evaluate a forcing at t, t + dt/2 (twice) and t + dt, which is Simpson's rule,
    S = (1 + 4 e^{ix/2} + e^{ix}) / 6 against the exact (e^{ix} − 1) / (ix) (both × dt e^{iωt});
    |S / exact − 1| ≈ x⁴/2880 for a small x, unbounded where the stages land on one phase
    (x = 2π, 4π, …: a ripple integrated as a constant)."""
    x = abs(float(omega_dt))
    if x == 0.0:
        return 0.0
    simpson = (1.0 + 4.0 * np.exp(0.5j * x) + np.exp(1j * x)) / 6.0
    exact = (np.exp(1j * x) - 1.0) / (1j * x)
    return float(abs(simpson / exact - 1.0)) if abs(exact) > 1e-9 else math.inf  # (x a multiple of 2π)


def resolved_omega_dt(tolerance: float) -> float:
    """The largest ω·dt at which :func:`rk4_sinusoid_error` is within ``tolerance`` (it grows
    monotonically up to 2π, and stays above 3.7e-2 beyond 3)."""
    low, high = 0.0, 2.0 * math.pi
    for _ in range(60):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if rk4_sinusoid_error(mid) <= tolerance else (low, mid)
    return low


def declared_frequencies(system) -> list[tuple[str, Frequency]]:
    """Every frequency the components of ``system`` declare, with the component's role."""
    out = []
    for role in ("reference", "plant", "controller", "task", "subtask", "sensor"):
        component = getattr(system, role)
        if component is not None:
            out += [(role, Frequency(*f)) for f in component.frequencies]
    return out


def _hz(omega: float) -> str:
    f = omega / (2.0 * math.pi)
    return f"{f / 1e3:.3g} kHz" if f >= 1e3 else f"{f:.3g} Hz"


def resolution(setup, spec: VerdictSpec = VerdictSpec()) -> list[Reason]:
    """Whether the step and a sampled controller's rate resolve the frequencies a built
    scenario's components declare (:func:`declared_frequencies`), before it runs: each ω × dt
    against RK4's accuracy (``resolution``: invalid beyond :func:`resolved_omega_dt` of
    ``frequency_error_invalid``, a warning beyond that of ``frequency_error_warning``), and, with
    ``simulation.control_period``, each ω against the controller's Nyquist frequency π / T_s
    (``sampling``, a warning: the controller sees it aliased). One reason per check, naming the
    fastest frequency and the dt or rate that resolves every one."""
    sim = setup.scenario.simulation
    dt = float(sim.dt)
    declared = declared_frequencies(setup.system)
    if not declared:
        return []
    out = []
    warn_x, invalid_x = resolved_omega_dt(spec.frequency_error_warning), resolved_omega_dt(spec.frequency_error_invalid)
    role, fastest = max(declared, key=lambda d: d[1].omega)
    x = fastest.omega * dt
    if x > warn_x:
        better = readable_step(warn_x / fastest.omega, float(sim.horizon))
        severity = "invalid" if x > invalid_x else "warning"
        error = rk4_sinusoid_error(x)
        seen = (f"{error:.1e}" if math.isfinite(error) else "unbounded") + (
            ", the stages seeing it aliased" if x > math.pi else "")
        sampled = "" if sim.control_period is None else (
            " with simulation.control_period scaled to keep the controller's rate (run --dt does both)")
        out.append(Reason(
            "resolution", severity,
            f"step: {fastest.what} ({role}) oscillates at {fastest.omega:.3g} rad/s ({_hz(fastest.omega)}); × dt = "
            f"{dt:g} s that is {x:.3g}, beyond {invalid_x if severity == 'invalid' else warn_x:.3g}, where RK4 "
            f"integrates it with a relative error above {spec.frequency_error_invalid if severity == 'invalid' else spec.frequency_error_warning:g} "
            f"per step (here {seen}): take dt = {better:.3g} s (ω·dt ≤ {warn_x:.3g}){sampled}",
            {"omega": fastest.omega, "what": fastest.what, "dt": dt, "omega_dt": x, "bound": warn_x,
             "dt_suggested": better}))
    if sim.control_period is not None:
        period = sim.control_period * dt
        nyquist = math.pi / period
        if fastest.omega > nyquist:
            rate = 2.0 * math.pi / period
            alias = abs(fastest.omega - rate * round(fastest.omega / rate))
            steps = math.floor(math.pi / (fastest.omega * dt))
            fix = (f"simulation.control_period ≤ {steps} steps of {dt:g} s" if steps >= 1 else
                   f"a control period below {math.pi / fastest.omega:.2g} s, and a step as small")
            out.append(Reason(
                "sampling", "warning",
                f"sampling: the controller samples every {1e3 * period:.3g} ms (Nyquist {nyquist:.3g} rad/s); "
                f"{fastest.what} ({role}) at {fastest.omega:.3g} rad/s ({_hz(fastest.omega)}) is beyond it and reaches "
                f"the controller aliased at {alias:.3g} rad/s: a control rate above {fastest.omega / math.pi:.3g} Hz "
                f"({fix}) resolves it", {"omega": fastest.omega, "what": fastest.what, "period": period,
                                         "nyquist": nyquist, "alias": alias}, CONTROL))
    return out


#: Samples of the reference per period (or per run, not periodic) at which :func:`reach` looks, at most.
REACH_SAMPLES = 60
#: … and at least one every this many seconds [s] of a run that is not periodic.
REACH_SPACING = 0.05


def reach(setup) -> list[Reason]:
    """Whether the reference stays within the arm's reach (:func:`rled_redundant.reach.leaves`),
    before the run: z_d sampled over the horizon (over one period of a periodic reference, which
    repeats), a miss said by how much, when first, and with the centre or size that fits —
    ``reach``, invalid: no controller follows a point the arm cannot reach, and a run that tries
    ends at a limit of the drives, not at the cause."""
    horizon = float(setup.scenario.simulation.horizon)
    period = setup.config.get("reference_period")
    span = min(horizon, period) if period else horizon
    count = int(min(max(REACH_SAMPLES, span / REACH_SPACING), 10 * REACH_SAMPLES)) if not period else REACH_SAMPLES
    left = leaves(setup, np.linspace(0.0, span, count + 1))
    if left is None:
        return []
    return [Reason("reach", "invalid",
                   f"reach: the reference leaves the arm's reach at t = {left.first:.3g} s: at t = {left.worst:.3g} s z_d is "
                   f"{1e3 * left.miss:.4g} mm from the nearest point the arm reaches ({left.out} of {left.samples} "
                   f"samples out of reach); {left.proposal}",
                   {"first": left.first, "worst": left.worst, "miss": left.miss, "out": left.out}, CONTROL)]
