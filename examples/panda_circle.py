"""The Franka Panda tracks a circle with its hand: the shipped scenario ``panda_circle``.

A 3-D position task on the 7 arm joints (finger joints locked), gravity on, DC motors sized
from the URDF's effort and velocity limits, the proposed backstepping controller with a
known model 10 % light; the circle has a radius of 0.1 m and goes round at 0.25 Hz (both
changed with ``--radius`` and ``--frequency``, through ``Scenario.replace`` with the keys
of the scenario file).
Prints L²[e] (eq. 50) after the first second, saves the results (``panda_circle.npz``,
for ``rled-redundant replay``) and a plot (``panda_circle.png``) in OUT.

    python examples/panda_circle.py --out out/panda_circle [--horizon 8] [--radius 0.05]
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rled_redundant import metrics  # noqa: E402
from rled_redundant.results import Results  # noqa: E402
from rled_redundant.scenario import load_scenario, run  # noqa: E402

SETTLE = 1.0  # [s]: L²[e] is measured after this


def figure(results: Results):
    """(a) the hand's path seen from above, (b) ‖e‖ [mm], (c) currents I [A], (d) voltages U [V]."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 8))
    z, zd, t = results["z"], results["z_d"], results.t
    ax = axes[0, 0]
    ax.plot(zd[:, 0], zd[:, 1], "k--", lw=1.2, label="desired")
    ax.plot(z[:, 0], z[:, 1], "C0", lw=1.0, label="hand")
    ax.set_xlabel("x [m]"), ax.set_ylabel("y [m]"), ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("(a) path of the hand, from above"), ax.legend(fontsize=8)
    ax = axes[0, 1]
    ax.semilogy(t, 1e3 * np.linalg.norm(results["e"], axis=1) + 1e-9, "C0", lw=1.0)
    ax.set_ylim(bottom=1e-3)
    ax.axvline(SETTLE, color="0.6", lw=0.8)
    ax.set_xlabel("t [s]"), ax.set_ylabel("‖e‖ [mm]"), ax.set_title("(b) task-space error")
    for ax, name, unit, title in ((axes[1, 0], "I", "A", "(c) armature currents"),
                                  (axes[1, 1], "U", "V", "(d) motor voltages")):
        for j in range(results[name].shape[1]):
            ax.plot(t, results[name][:, j], lw=0.9, label=f"joint {j + 1}")
        ax.set_xlabel("t [s]"), ax.set_ylabel(f"{name} [{unit}]"), ax.set_title(title)
    axes[1, 0].legend(fontsize=7, ncol=2)
    ref = results.config["scenario"]["reference"]
    fig.suptitle(f"Panda, circle r = {ref['radius']:g} m at {ref['frequency']:g} Hz — {results.status}")
    fig.tight_layout()
    return fig


def main(argv: Sequence[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/panda_circle", help="output folder (default: out/panda_circle)")
    parser.add_argument("--horizon", type=float, default=8.0, help="final time [s] (default: 8)")
    parser.add_argument("--radius", type=float, default=0.1, help="the circle's radius [m] (default: 0.1)")
    parser.add_argument("--frequency", type=float, default=0.25, help="turns per second [Hz] (default: 0.25)")
    parser.add_argument("--engine", default="auto", choices=["auto", "interpreted", "compiled"],
                        help="the engine's path (default: auto: compiled if ready, else interpreted)")
    args = parser.parse_args(argv)

    # the shipped scenario, changed by the keys of its file (dotted: table.key)
    scenario = load_scenario("panda_circle").replace(**{
        "simulation.horizon": args.horizon, "reference.radius": args.radius,
        "reference.frequency": args.frequency, "reference.center": (-args.radius, 0.0, 0.0)})
    results = run(scenario, engine=args.engine)
    t0 = SETTLE if args.horizon > SETTLE else 0.0
    l2 = metrics.l2_norm(results["e"], results.t, t0=t0)
    out = Path(args.out)
    path = results.save(out / "panda_circle.npz")
    plot = out / "panda_circle.png"
    fig = figure(results)
    fig.savefig(plot, dpi=110)
    plt.close(fig)
    print(f"panda_circle: {results.status} in {results.wall_time:.1f} s; "
          f"L2[e] after {t0:g} s = {1e3 * l2:.3f} mm over {results.final_time:g} s (target <= 5 mm)")
    print(f"results in {path}, plot in {plot}")
    return {"l2_error": l2, "results": path, "plot": plot, "status": results.status}


if __name__ == "__main__":
    raise SystemExit(0 if main()["status"] == "completed" else 1)
