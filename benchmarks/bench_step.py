"""Benchmark of a simulation step: wall time, real-time factor, where the time goes, and
the Pinocchio floor of the same step.

    python benchmarks/bench_step.py [--quick]

For each case (the paper's g1 with the proposed controller, the Panda on a 3-D circle, a
4-link planar arm) and each horizon it prints, each measured in a fresh subprocess:

* wall time of the run and the real-time factor (simulated seconds per wall second);
* the per-step cost split into plant derivative, controller and logging/bookkeeping
  (from an instrumented run, so the split adds a little overhead of its own);
* the floor: the bare Pinocchio calls one step makes (the same calls on the same data,
  timed in a tight loop with no Python logic around them), and the ratio step / floor;
* the peak resident memory (RSS) of the process.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

CASES = {
    "paper g1 (3R, proposed)": ("paper", {}),
    "panda 3-D circle (proposed)": ("panda_circle", {}),
    "planar 4R (proposed)": ("planar_4r", {}),
}


def _scenario(name: str, horizon: float):
    from rled_redundant.scenario import load_scenario, paper_scenario

    s = paper_scenario("g1") if name == "paper" else load_scenario(name)
    return s.replace(**{"simulation.horizon": horizon})


def _floor_per_step(setup) -> float:
    """Seconds per RK4 step spent in the Pinocchio calls alone."""
    import numpy as np
    import pinocchio as pin

    known, true = setup.known_model, setup.plant.model
    km, kd, tip = known.model, known.data, known.tip_id
    tm, td = true.model, true.data
    n = true.n
    q = setup.x0[:n].copy()
    v = setup.x0[n:2 * n].copy()
    tau = np.zeros(n)
    lwa = pin.LOCAL_WORLD_ALIGNED
    gravity = known._has_gravity
    manip = setup.scenario.subtask.kind == "manipulability"

    def controller_calls():
        pin.crba(km, kd, q)
        pin.computeCoriolisMatrix(km, kd, q, v)
        if gravity:
            pin.computeGeneralizedGravity(km, kd, q)
        pin.computeJointJacobiansTimeVariation(km, kd, q, v)
        pin.updateFramePlacement(km, kd, tip)
        pin.getFrameJacobian(km, kd, tip, lwa)
        pin.getFrameJacobianTimeVariation(km, kd, tip, lwa)
        if manip:
            pin.computeJointJacobians(km, kd, q)
            pin.updateFramePlacement(km, kd, tip)

    def step_calls():
        for _ in range(4):  # RK4: controller and plant in every stage
            controller_calls()
            pin.aba(tm, td, q, v, tau)
        pin.crba(tm, td, q)  # logging: the true M for the Lyapunov function

    reps = 2000
    step_calls()
    t0 = time.perf_counter()
    for _ in range(reps):
        step_calls()
    return (time.perf_counter() - t0) / reps


def _measure(name: str, horizon: float, split: bool) -> dict:
    import resource

    from rled_redundant.scenario import build
    from rled_redundant.simulator import simulate

    setup = build(_scenario(name, horizon))
    steps = setup.scenario.simulation.steps
    timers = {"plant": 0.0, "controller": 0.0}
    if split:
        def timed(fn, key):
            def wrapper(*args, **kwargs):
                t0 = time.perf_counter()
                out = fn(*args, **kwargs)
                timers[key] += time.perf_counter() - t0
                return out
            return wrapper
        setup.plant.derivative = timed(setup.plant.derivative, "plant")
        setup.controller.evaluate = timed(setup.controller.evaluate, "controller")
    t0 = time.perf_counter()
    res = simulate(setup.plant, setup.controller, setup.x0, setup.scenario.simulation, config=setup.config)
    wall = time.perf_counter() - t0
    out = {"wall": wall, "steps": steps, "status": res.status, "final_time": res.final_time,
           "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}
    if split:
        out["plant_per_step"] = timers["plant"] / steps
        out["controller_per_step"] = timers["controller"] / steps
        out["other_per_step"] = (wall - timers["plant"] - timers["controller"]) / steps
        out["floor_per_step"] = _floor_per_step(setup)
    return out


def _in_subprocess(name: str, horizon: float, split: bool) -> dict:
    code = (f"import json, sys; sys.path.insert(0, {str(__file__.rsplit('/', 1)[0])!r}); "
            f"import bench_step; print(json.dumps(bench_step._measure({name!r}, {horizon!r}, {split!r})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _cli_run_wall(horizon: float) -> tuple[float, float]:
    """Wall time of `rled-redundant run paper` minus the time to import the package."""
    imp = ("import time; t = time.perf_counter(); import rled_redundant.cli, rled_redundant.scenario; "
           "print(time.perf_counter() - t)")
    t_import = float(subprocess.run([sys.executable, "-c", imp], capture_output=True, text=True, check=True).stdout)
    code = ("import sys, time; t = time.perf_counter(); import rled_redundant.cli as c, rled_redundant.scenario; "
            "t1 = time.perf_counter(); "
            f"c.main(['run', 'paper', '--horizon', '{horizon}', '--quiet', '--out', sys.argv[1]]); "
            "print('WALL', time.perf_counter() - t1)")
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run([sys.executable, "-c", code, tmp], capture_output=True, text=True, check=True)
    wall = float([line for line in out.stdout.splitlines() if line.startswith("WALL")][-1].split()[1])
    return wall, t_import


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter horizons (2 s), for a smoke test")
    args = parser.parse_args(argv)
    horizons = (2.0,) if args.quick else (10.0, 20.0, 40.0)
    main_horizon = 2.0 if args.quick else 20.0
    us = 1e6
    print(f"{'case':30s} {'T [s]':>6s} {'wall [s]':>9s} {'×RT':>6s} {'step [µs]':>10s} {'plant':>7s} "
          f"{'ctrl':>7s} {'other':>7s} {'floor':>7s} {'step/floor':>10s} {'RSS [MB]':>9s}  status")
    for label, (name, _) in CASES.items():
        for k, horizon in enumerate(horizons):
            split = k == 0 or horizon == main_horizon
            r = _in_subprocess(name, horizon, split=False)
            line = (f"{label:30s} {horizon:6.0f} {r['wall']:9.2f} {r['final_time'] / r['wall']:6.1f} "
                    f"{r['wall'] / r['steps'] * us:10.1f}")
            if split:
                s = _in_subprocess(name, horizon, split=True)
                step = s["plant_per_step"] + s["controller_per_step"] + s["other_per_step"]
                line += (f" {s['plant_per_step'] * us:7.1f} {s['controller_per_step'] * us:7.1f} "
                         f"{s['other_per_step'] * us:7.1f} {s['floor_per_step'] * us:7.1f} "
                         f"{step / s['floor_per_step']:10.1f}")
            else:
                line += " " * 42
            line += f" {r['rss_mb']:9.0f}  {r['status']}"
            print(line, flush=True)
    wall, t_import = _cli_run_wall(main_horizon)
    print(f"\n`rled-redundant run paper --horizon {main_horizon:g}`: {wall:.2f} s after import "
          f"(import {t_import:.2f} s); target ≤ 1.0 s for 20 s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
