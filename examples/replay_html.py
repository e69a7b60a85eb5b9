"""A run as one self-contained HTML page that plays the robot's motion in any web browser.

With ``--results FILE`` it replays a ``.npz`` saved by ``Results.save`` (for instance by
``rled-redundant run``). Without it, it first simulates the paper's electrically driven 3R
arm open loop (constant motor voltages, no controller, so only the actual end-effector path
is drawn) and saves that run to ``OUT/open_loop_run.npz`` too. The page is ``OUT/replay.html``;
open it as ``replay.html?t=1.5`` to hold the robot at t = 1.5 s.

    python examples/replay_html.py --out out/ --horizon 3
    python examples/replay_html.py --results out/run.npz --out out/ --speed 0.5
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Sequence

import numpy as np

from rled_redundant.controllers import ConstantInput
from rled_redundant.model import GRAVITY_ALONG_AXES, RobotModel
from rled_redundant.motors import MotorParameters
from rled_redundant.plant import RLEDPlant
from rled_redundant.replay import export_html
from rled_redundant.results import Results
from rled_redundant.simulator import SimulationOptions, simulate

ROBOT = {"urdf": "planar_3r", "tip_frame": "tool", "task": "planar",
         "gravity": list(GRAVITY_ALONG_AXES), "locked_joints": []}


def open_loop_run(horizon: float, dt: float, voltage: Sequence[float]) -> Results:
    """The 3R arm under constant voltages ``voltage`` [V], fixed-step RK4 of step ``dt`` [s]."""
    model = RobotModel.from_urdf(**ROBOT)
    motors = MotorParameters.uniform(3, inductance=5.0, resistance=1.0, torque_constant=2.0, back_emf_constant=0.2)
    plant = RLEDPlant(model, motors)
    u = np.asarray(voltage, dtype=float)
    x0 = plant.initial_state(q0=[0.0, np.pi / 2, -np.pi / 2])
    res = simulate(plant, ConstantInput(u), x0, SimulationOptions(horizon=horizon, dt=dt))
    res.signals["z"] = np.array([model.task_position(qk) for qk in res["q"]])
    res.config.update(robot=ROBOT, voltage=u.tolist())
    return res


def main(argv: Sequence[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, help="a .npz saved by Results.save (default: simulate one)")
    parser.add_argument("--out", type=Path, default=Path("out"), help="folder for replay.html")
    parser.add_argument("--horizon", type=float, default=3.0, help="simulated time T without --results [s]")
    parser.add_argument("--dt", type=float, default=2e-3, help="RK4 step without --results [s]")
    parser.add_argument("--voltage", type=float, nargs=3, default=[2.0, -1.0, 0.5], metavar=("U1", "U2", "U3"),
                        help="constant motor voltages without --results [V]")
    parser.add_argument("--speed", type=float, default=1.0, help="playback speed, × real time")
    parser.add_argument("--fps", type=float, default=30.0, help="frames per second of the page")
    args = parser.parse_args(argv)

    if args.results is not None:
        results = Results.load(args.results)
    else:
        results = open_loop_run(args.horizon, args.dt, args.voltage)
        saved = results.save(args.out / "open_loop_run.npz")
        print(f"simulated {results.final_time:.3g} s open loop; run saved to {saved}")
    path = export_html(results, args.out / "replay.html", fps=args.fps, speed=args.speed)
    print(f"replay of {results.final_time:.3g} s in {path} ({path.stat().st_size / 1e6:.2f} MB)")
    return path


if __name__ == "__main__":
    main()
