"""Figures from :class:`~rled_redundant.results.Results`; each function returns a figure
(never shows it). The paper's Figures 4–6 are :func:`tracking_figure`, 7–9
:func:`actuator_figure`."""

from __future__ import annotations

from typing import Sequence

import matplotlib

matplotlib.use("Agg", force=False)
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from .results import Results  # noqa: E402

__all__ = ["tracking_figure", "actuator_figure", "comparison_figure"]


def _title(results: Results, label: str) -> str:
    status = "" if results.completed else f"  [{results.status}]"
    return f"{label}{status}"


def tracking_figure(results: Results, label: str = "", baseline: Results | None = None) -> Figure:
    """(a) trajectory tracking, (b) task-space error e(t), (c) subtask error e_N(t)."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    ax = axes[0]
    z, zd = results["z"], results["z_d"]
    ax.plot(zd[:, 0], zd[:, 1], "k--", lw=1.2, label="desired $z_d$ (eq. 46)")
    ax.plot(z[:, 0], z[:, 1], "C0", lw=1.0, label="proposed")
    if baseline is not None:
        ax.plot(baseline["z"][:, 0], baseline["z"][:, 1], "C3", lw=0.8, alpha=0.7, label="baseline (Rani & Kumar)")
    ax.set_xlabel("x [m]"), ax.set_ylabel("y [m]"), ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("(a) trajectory tracking"), ax.legend(fontsize=8)
    ax = axes[1]
    e = results["e"]
    for i in range(e.shape[1]):
        ax.plot(results.t, e[:, i], lw=1.0, label=f"$e_{i + 1}$")
    ax.set_xlabel("t [s]"), ax.set_ylabel("e [m]"), ax.set_title("(b) task-space tracking error"), ax.legend(fontsize=8)
    ax = axes[2]
    eN = results["e_N"]
    for i in range(eN.shape[1]):
        ax.plot(results.t, eN[:, i], lw=1.0, label=f"$e_{{N,{i + 1}}}$")
    ax.set_xlabel("t [s]"), ax.set_ylabel("$e_N$ [rad/s]"), ax.set_title("(c) subtask tracking error"), ax.legend(fontsize=8)
    fig.suptitle(_title(results, label))
    fig.tight_layout()
    return fig


def actuator_figure(results: Results, label: str = "") -> Figure:
    """(a) armature currents I(t) (with I_d dashed), (b) joint torques τ, (c) voltages U(t)."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    t = results.t
    for i in range(results["I"].shape[1]):
        axes[0].plot(t, results["I"][:, i], f"C{i}", lw=1.0, label=f"$I_{i + 1}$")
        if "I_d" in results:
            axes[0].plot(t, results["I_d"][:, i], f"C{i}--", lw=0.7)
        axes[1].plot(t, results["tau"][:, i], f"C{i}", lw=1.0, label=f"$\\tau_{i + 1}$")
        axes[2].plot(t, results["U"][:, i], f"C{i}", lw=1.0, label=f"$U_{i + 1}$")
    for ax, title, unit in zip(axes, ("(a) armature current I(t) (dashed: $I_d$)", "(b) control torque input",
                                      "(c) input voltage U(t)"), ("I [A]", "τ [N·m]", "U [V]")):
        ax.set_xlabel("t [s]"), ax.set_ylabel(unit), ax.set_title(title), ax.legend(fontsize=8)
    fig.suptitle(_title(results, label))
    fig.tight_layout()
    return fig


def comparison_figure(runs: Sequence[tuple[str, Results]], signal: str = "e") -> Figure:
    """‖signal‖ over time for several runs on one log axis."""
    import numpy as np

    fig, ax = plt.subplots(figsize=(8, 4))
    for label, res in runs:
        ax.semilogy(res.t, np.linalg.norm(res[signal], axis=1) + 1e-12, lw=1.0, label=label)
    ax.set_xlabel("t [s]"), ax.set_ylabel(f"‖{signal}‖"), ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
