"""A run as a person reads it: the summary ``rled-redundant run`` prints and ``print(results)``
gives — how it ended, L²[e] per task coordinate in mm (mrad for a pose's orientation), the
peaks, and the verdict with its two parts — and several runs side by side in columns
(``rled-redundant show``)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from . import metrics
from .verdict import Verdict

if TYPE_CHECKING:  # (results print themselves with this module)
    from .results import Results

__all__ = ["summary_text", "columns_text", "is_pose", "learning_lines"]


def is_pose(results: Results) -> bool:
    """Whether the run's task is a full pose (its e(4)–e(6) are orientation, in rad)."""
    robot = results.config.get("robot") or (results.config.get("scenario") or {}).get("robot") or {}
    return robot.get("task") == "pose"


def _lengths(values: Sequence[float], pose: bool) -> str:
    shown = [1e3 * v for v in values]
    if pose and len(shown) == 6:
        return f"{', '.join(f'{v:.2f}' for v in shown[:3])} mm; {', '.join(f'{v:.2f}' for v in shown[3:])} mrad"
    return f"{', '.join(f'{v:.2f}' for v in shown)} mm"


def summary_text(results: Results, name: str | None = None, saved: str | Path | None = None,
                 cause: str | None = None, said: frozenset = frozenset()) -> str:
    """The summary of one run (see the module docstring); ``said`` the verdict's reason codes
    already printed before the run (referred to, not repeated)."""
    s = metrics.summary(results)
    pose = is_pose(results)
    name = name or (results.config.get("scenario") or {}).get("name") or "run"
    ended = f"{s['status']} at t = {s['final_time']:.3f} s" if s["status"] == "completed" else s["status"]
    lines = [f"{name}: {ended} ({_engine(s)}, {s['wall_time']:.1f} s wall time)",
             f"  L²[e] per task coordinate (eq. 50): {_lengths(s['l2_e'], pose)}"]
    if s["l2_e_after_1s"]:
        lines.append(f"  L²[e] after the first second:       {_lengths(s['l2_e_after_1s'], pose)}")
    if s["peak_current"]:
        after = s["peak_current_after_1s"]
        lines.append(f"  peak |I| per motor: {', '.join(f'{v:.2f}' for v in s['peak_current'])} A"
                     + (f" (after 1 s: {', '.join(f'{v:.2f}' for v in after)} A)" if after else ""))
        after = s["peak_voltage_after_1s"]
        lines.append(f"  peak |U| per motor: {', '.join(f'{v:.1f}' for v in s['peak_voltage'])} V"
                     + (f" (after 1 s: {', '.join(f'{v:.1f}' for v in after)} V)" if after else ""))
    elif s["peak_torque"]:
        lines.append(f"  peak |τ| per joint: {', '.join(f'{v:.2f}' for v in s['peak_torque'])} N·m")
    lines += learning_lines(s)
    if cause:
        lines.append(f"  why: {cause[0].upper()}{cause[1:]}.")
    if results.verdict is not None:
        first, *rest = Verdict.from_dict(results.verdict).lines(said)
        lines.append(f"  verdict: {first}")
        lines += ["  " + line for line in rest]
    else:
        lines.append("  verdict: none (the run was not judged)")
    if saved is not None:
        lines.append(f"  results: {saved}")
    return "\n".join(lines)


def learning_lines(s: dict) -> list[str]:
    """L²[e] lap by lap (two laps or more) and what the RBF networks did (metrics.networks)."""
    lines, laps, net = [], s["l2_e_per_lap"], s["networks"]
    if len(laps) >= 2:
        shown = laps if len(laps) <= 6 else [*laps[:3], None, *laps[-2:]]
        lines.append(f"  L²[e] lap by lap ({len(laps)} laps): "
                     + ", ".join("…" if v is None else f"{1e3 * v:.3g}" for v in shown) + " mm")
    if net:
        second = "xi1_max_min" in net
        lines.append(f"  networks: largest basis value ≥ {net['xi_max_min']:.2g} (first)"
                     + (f", ≥ {net['xi1_max_min']:.2g} (second)" if second else "") + f" all along; ‖Ŵ‖ = "
                     f"{net['W_norm']:.3g}" + (f", ‖Ŵ₁‖ = {net['W1_norm']:.3g}" if second else "") + " at the end")
        if "share" in net:
            lines.append(f"  from t = {net['since']:.1f} s they supply {100 * net['share']:.0f} % of the unknown torque"
                         + (f" and {100 * net['share1']:.0f} % of the unknown voltage" if "share1" in net else "")
                         + " (the true plant's, after the run)")
    return lines


def _row(results: Results) -> dict[str, str]:
    s = metrics.summary(results)
    pose = is_pose(results)
    verdict = Verdict.from_dict(results.verdict) if results.verdict is not None else None
    controller = results.config.get("controller") or {}
    row = {
        "controller": str(controller.get("label") or controller.get("kind") or "?"),
        "ended": "completed" if results.completed else results.status.split(":")[0],
        "verdict": verdict.level if verdict else "not judged",
        "soundness": verdict.part("soundness") if verdict else "",
        "control": verdict.part("control") if verdict else "",
        "L²[e] [mm]": _lengths(s["l2_e"], pose).removesuffix(" mm"),
        "L²[e] after 1 s [mm]": _lengths(s["l2_e_after_1s"], pose).removesuffix(" mm") if s["l2_e_after_1s"] else "—",
        "peak |I| [A]": ", ".join(f"{v:.2f}" for v in s["peak_current"]) or "—",
        "peak |U| [V]": ", ".join(f"{v:.1f}" for v in s["peak_voltage"]) or "—",
        "peak |τ| [N·m]": ", ".join(f"{v:.2f}" for v in s["peak_torque"]) or "—",
        "engine, wall [s]": f"{_engine(s).removesuffix(' engine')}, {s['wall_time']:.1f}",
    }
    if verdict is not None and verdict.tracking and verdict.tracking.get("judged"):
        row["RMS from the path / tolerance [mm]"] = (f"{1e3 * verdict.tracking['distance']:.3g} / "
                                                     f"{1e3 * verdict.tracking['tolerance']:.3g}")
    return row


def columns_text(runs: Sequence[tuple[str, Results]]) -> str:
    """Several runs side by side: a column each, a row per figure (those of :func:`summary_text`)."""
    rows = [_row(r) for _, r in runs]
    keys = list(dict.fromkeys(k for row in rows for k in row))
    table = [["", *[label for label, _ in runs]]] + [[k, *[row.get(k, "—") for row in rows]] for k in keys]
    widths = [max(len(line[i]) for line in table) for i in range(len(table[0]))]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(line, widths)).rstrip() for line in table)


def _engine(s: dict) -> str:
    """The path that ran, as the summary says it: "compiled engine", or "interpreted engine, then
    compiled from t = 31.0 s" for a run whose compiled form became ready while it ran."""
    if s.get("compiled_from") is not None:
        return f"interpreted engine, then compiled from t = {s['compiled_from']:.1f} s"
    return f"{s['engine'] or '?'} engine"
