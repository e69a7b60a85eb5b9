"""The paper's electrically driven 3R arm, open loop: constant motor voltages, no controller.

The RLED plant (eqs. 6, 9, 10) with the paper's motors (L = 5 H, R = 1 Ω, K_m = 2 N·m/A,
k_v = 0.2 V·s/rad), no friction and no disturbance, driven by a constant voltage on each
motor: the engine's closed loop with :func:`~rled_redundant.controllers.constant_controller`
in the controller's place, integrated by the same fixed-step RK4 as every run. Early on the
currents follow the R–L step response ``I = (U/R)(1 − e^{−Rt/L})``; back-EMF and the arm's
motion take over as it speeds up. Saves a plot of the joint angles q and the currents I to
``OUT/open_loop.png``.

    python examples/open_loop.py --out out/ --horizon 5 [--vertical]
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rled_redundant.controllers import ConstantGains, Context, constant_controller, position_task  # noqa: E402
from rled_redundant.controllers.task_space import TaskTerms  # noqa: E402
from rled_redundant.engine import Component, SimulationOptions, System, simulate  # noqa: E402
from rled_redundant.model import GRAVITY_ALONG_AXES, GRAVITY_IN_PLANE, RobotModel  # noqa: E402
from rled_redundant.motors import MotorSpec, motor_values  # noqa: E402
from rled_redundant.plant import PlantSpec, RLEDSignals, RLEDState, plant_values, rled_measure, rled_plant  # noqa: E402
from rled_redundant.redundancy import SUBTASKS, Subtask  # noqa: E402
from rled_redundant.reference import REFERENCES, SinusoidSpec  # noqa: E402
from rled_redundant.results import Results  # noqa: E402

#: The paper's motors (section 7), the same on every joint.
PAPER_MOTORS = MotorSpec(inductance=5.0, resistance=1.0, torque_constant=2.0, back_emf_constant=0.2)
#: Elbow bent, so that the arm starts away from its singularities [rad].
START = (0.0, np.pi / 2, -np.pi / 2)


def open_loop_system(voltage: Sequence[float], *, vertical: bool = False, q0: Sequence[float] = START,
                     motors: MotorSpec = PAPER_MOTORS) -> System:
    """The 3R arm at rest at ``q0`` with no current, each motor held at ``voltage`` [V].

    The engine composes every closed loop of a plant, a controller, a reference, a task and a
    subtask; here the controller is a constant command and the reference (eq. 46) is only
    there so that the task error is logged beside the tip's path z."""
    gravity = GRAVITY_IN_PLANE if vertical else GRAVITY_ALONG_AXES
    model = RobotModel.from_urdf("planar_3r", "tool", gravity=gravity)
    n, m = model.n, model.m
    dims = {"n": n, "m": m}
    zeros = np.zeros(n)
    plant = Component(law=rled_plant, measure=rled_measure, state=RLEDState, signals=RLEDSignals,
                      values=plant_values(PlantSpec(), model, motor_values(motors, model)),
                      initial=RLEDState(q=np.asarray(q0, dtype=float), v=zeros, I=zeros), name="rled")
    kind = constant_controller("voltage")
    gains = ConstantGains(command=tuple(float(u) for u in voltage))
    values = kind.values(gains, Context(known=model, known_motors=None, dims=dims))
    controller = Component(law=kind.law, values=values, state=kind.state, signals=kind.signals,
                           initial=kind.initial(gains, values, dims), name=kind.name)
    sinusoid = REFERENCES["sinusoid"]
    reference = Component(law=sinusoid.law, values=sinusoid.values(SinusoidSpec(), m), name="sinusoid")
    task = Component(law=position_task, signals=TaskTerms, values=None, name="planar")
    none = SUBTASKS["none"]
    subtask = Component(law=none.law, values=none.law_values(none.params(), model), signals=Subtask, name="none")
    return System(plant=plant, controller=controller, reference=reference, task=task, subtask=subtask,
                  known=model, dims=dims)


def open_loop_run(voltage: Sequence[float], horizon: float, dt: float, *, vertical: bool = False,
                  engine: str = "auto") -> Results:
    """:func:`open_loop_system` simulated for ``horizon`` [s] with RK4 steps of ``dt`` [s]."""
    system = open_loop_system(voltage, vertical=vertical)
    robot = {"urdf": "planar_3r", "tip_frame": "tool", "task": "planar",
             "gravity": list(GRAVITY_IN_PLANE if vertical else GRAVITY_ALONG_AXES), "locked_joints": []}
    return simulate(system, SimulationOptions(horizon=horizon, dt=dt), engine=engine,
                    config={"robot": robot, "voltage": [float(u) for u in voltage]})


def plot(results: Results, voltage: Sequence[float], title: str):
    fig, (ax_q, ax_i) = plt.subplots(2, 1, sharex=True, figsize=(7, 6), constrained_layout=True)
    t, q, current = results.t, results["q"], results["I"]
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
    parser.add_argument("--out", type=Path, default=Path("out"), help="folder for open_loop.png (default: out)")
    parser.add_argument("--horizon", type=float, default=5.0, help="simulated time [s] (default: 5)")
    parser.add_argument("--dt", type=float, default=1e-3, help="RK4 step [s] (default: 1e-3)")
    parser.add_argument("--voltage", type=float, nargs=3, default=[2.0, -1.0, 0.5], metavar=("U1", "U2", "U3"),
                        help="constant motor voltages [V] (default: 2 -1 0.5)")
    parser.add_argument("--vertical", action="store_true",
                        help="gravity in the plane of motion (default: a horizontal arm, G = 0)")
    parser.add_argument("--engine", default="auto", choices=["auto", "interpreted", "compiled"],
                        help="the engine's path (default: auto)")
    args = parser.parse_args(argv)

    results = open_loop_run(args.voltage, args.horizon, args.dt, vertical=args.vertical, engine=args.engine)
    arm = "vertical" if args.vertical else "horizontal"
    fig = plot(results, args.voltage, f"planar 3R, {arm} arm, open loop under constant voltages")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "open_loop.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    q, current = results["q"][-1], results["I"][-1]
    print(f"{results.status} at t = {results.final_time:.3g} s: q = {np.round(q, 3)} rad, "
          f"I = {np.round(current, 3)} A; plot in {path}")
    return path


if __name__ == "__main__":
    main()
