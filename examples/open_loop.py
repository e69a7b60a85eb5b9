"""The paper's electrically driven 3R arm, open loop: constant motor voltages, no controller.

Simulates the RLED plant (eqs. 6, 9, 10) with the paper's motors (L = 5 H, R = 1 Ω,
K_m = 2 N·m/A, k_v = 0.2 V·s/rad) by fixed-step RK4 and saves a plot of the joint
angles q and motor currents I to ``OUT/open_loop.png``.

    python examples/open_loop.py --out out/ --horizon 5
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rled_redundant.model import GRAVITY_ALONG_AXES, GRAVITY_IN_PLANE, RobotModel  # noqa: E402
from rled_redundant.motors import MotorParameters  # noqa: E402
from rled_redundant.controllers import ConstantInput  # noqa: E402
from rled_redundant.plant import RLEDPlant  # noqa: E402
from rled_redundant.simulator import SimulationOptions, simulate  # noqa: E402


def plot(t: np.ndarray, q: np.ndarray, current: np.ndarray, voltage: np.ndarray, title: str) -> plt.Figure:
    fig, (ax_q, ax_i) = plt.subplots(2, 1, sharex=True, figsize=(7, 6), constrained_layout=True)
    for j in range(q.shape[1]):
        ax_q.plot(t, q[:, j], label=f"$q_{j + 1}$")
        ax_i.plot(t, current[:, j], label=f"$I_{j + 1}$ ($U_{j + 1}$ = {voltage[j]:g} V)")
    ax_q.set_ylabel("joint angle [rad]")
    ax_i.set_ylabel("motor current [A]")
    ax_i.set_xlabel("time [s]")
    for ax in (ax_q, ax_i):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best")
    ax_q.set_title(title)
    return fig


def main(argv: Sequence[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"), help="folder for open_loop.png")
    parser.add_argument("--horizon", type=float, default=5.0, help="simulated time T [s]")
    parser.add_argument("--dt", type=float, default=1e-3, help="RK4 step [s]")
    parser.add_argument("--voltage", type=float, nargs=3, default=[2.0, -1.0, 0.5], metavar=("U1", "U2", "U3"),
                        help="constant motor voltages [V]")
    parser.add_argument("--vertical", action="store_true",
                        help="gravity in the plane of motion (default: a horizontal arm, G = 0)")
    args = parser.parse_args(argv)

    gravity = GRAVITY_IN_PLANE if args.vertical else GRAVITY_ALONG_AXES
    model = RobotModel.from_urdf("planar_3r", "tool", gravity=gravity)
    motors = MotorParameters.uniform(3, inductance=5.0, resistance=1.0, torque_constant=2.0, back_emf_constant=0.2)
    plant = RLEDPlant(model, motors)
    voltage = np.asarray(args.voltage, dtype=float)
    x0 = plant.initial_state(q0=[0.0, np.pi / 2, -np.pi / 2])
    res = simulate(plant, ConstantInput(voltage), x0, SimulationOptions(horizon=args.horizon, dt=args.dt))
    t, q, current = res.t, res["q"], res["I"]

    arm = "vertical" if args.vertical else "horizontal"
    fig = plot(t, q, current, voltage, f"planar 3R, {arm} arm, open loop under constant voltages")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "open_loop.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    print(f"t = {t[-1]:.3g} s: q = {np.round(q[-1], 3)} rad, I = {np.round(current[-1], 3)} A; plot in {path}")
    return path


if __name__ == "__main__":
    main()
