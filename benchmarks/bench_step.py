"""Benchmark of a simulation step: wall time, real-time factor, where the time goes, and
the Pinocchio floor of the same step.

    python benchmarks/bench_step.py [--quick] [--repeat N] [--no-compile]

For each case (the paper's g1 and g2 with the proposed controller, the Panda on a 3-D
circle, a 4-link planar arm; the controllers are continuous, evaluated in each of RK4's four
stages, as in the reproduction) and each horizon it prints, measured in fresh subprocesses,
best of N (a case may also give a controller sample period, ``CASES``):

* wall and CPU time of the run, the real-time factor (simulated seconds per wall second) and
  the path the simulator took: ``compiled`` (the whole loop in compiled code, Pinocchio
  through the native library, :mod:`rled_redundant.compiled_run`) or ``python`` (the step
  that calls Pinocchio from Python: no native library, or a controller the loop does not know);
* the floor: the bare Pinocchio calls one step makes (the same calls on the same data,
  timed in a tight loop with no Python logic around them: what RobotModel.dynamics_function
  and the plant call, and the true M of the logged Lyapunov function), and the ratio step /
  floor; ``fl+J``, the floor of a step that would also take the tip's J and J̇ from
  Pinocchio's frame functions (as the step did before it computed them itself); ``C fl.``,
  the same calls made from compiled code through the native library (no Python at all: the
  floor of the compiled loop), and the ratio step / that floor;
* the peak resident memory (RSS) of the process and the size of the logs it returned;
* then, for the Python step (``RLED_REDUNDANT_NATIVE=0``), the per-step cost split from an
  instrumented run (the split adds a little overhead of its own) over the calls of its fused
  RK4 stage: ``terms``, the controller's known-model terms (Pinocchio: M̂, Ĉ, Ĝ and the
  kinematics J, J̇ are computed from); ``laws``, the compiled tip Jacobians, controller law
  and plant rate (one call, eqs. 9–10, 29, 33, 35–38); ``aba``, the plant's acceleration
  (Pinocchio's ABA, eq. 6); ``log``, logging a sample (with the true M of the Lyapunov
  function); ``other``, the rest (RK4 sums, divergence checks, the loop). In the compiled
  loop the same work is the step less its ``C fl.``.

Then the memory with ``log_every``, the `rled-redundant run paper` command after import
(with numba's JIT, and with the laws compiled ahead of time by ``rled-redundant compile paper``
in a temporary folder: :mod:`rled_redundant.ahead`), and the cost of compiling the laws
(numba) on the first run after a change of the sources. The step measurements run the laws
compiled ahead for exactly the cases measured (``--ahead build``, the default: one module, built
first in a temporary folder, about a minute), or whatever module ``rled-redundant compile`` left in
the cache (``--ahead cache``), or numba's JIT (``--ahead off``); the header says which.
A case whose scenario is not shipped in this tree is skipped with a message.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CASES = {  # label: (scenario, paper case, controller sample period in steps or None: continuous)
    "paper g1 (3R, proposed)": ("paper", "g1", None),
    "paper g2 (3R, manipulability)": ("paper", "g2", None),
    "panda 3-D circle (proposed)": ("panda_circle", None, None),
    "planar 4R (proposed)": ("planar_4r", None, None),
}
HERE = Path(__file__).resolve().parent


def _scenario(name: str, case: str | None, horizon: float, log_every: int = 1, control_period: int | None = None):
    from rled_redundant.scenario import load_scenario, paper_scenario

    s = paper_scenario(case) if name == "paper" else load_scenario(name)
    return s.replace(**{"simulation.horizon": horizon, "simulation.log_every": log_every,
                        "simulation.control_period": control_period})


def _floor_per_step(setup, frame_jacobians: bool = False) -> float:
    """Seconds per RK4 step spent in the Pinocchio calls alone: those the fused step makes
    (RobotModel.dynamics_function's, the plant's ABA, and the true M of the logged Lyapunov
    function); with ``frame_jacobians``, also Pinocchio's getFrameJacobian and
    getFrameJacobianTimeVariation, which the fused step replaces by compiled arithmetic (the
    floor of a step that takes every term from a Pinocchio function)."""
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
    gravity = known.constant_gravity is None

    def controller_calls():
        pin.crba(km, kd, q)
        if gravity:
            pin.computeGeneralizedGravity(km, kd, q)
        pin.computeCoriolisMatrix(km, kd, q, v)
        pin.updateFramePlacement(km, kd, tip)
        if frame_jacobians:
            pin.getFrameJacobian(km, kd, tip, lwa)
            pin.getFrameJacobianTimeVariation(km, kd, tip, lwa)

    def step_calls():
        for _ in range(4):  # RK4: controller and plant in every stage
            controller_calls()
            pin.aba(tm, td, q, v, tau)
        pin.crba(tm, td, q)  # logging: the true M for the Lyapunov function

    def steps(reps):
        for _ in range(reps):
            step_calls()

    return _best_per_rep(steps, 2000)


def _best_per_rep(run, reps: int) -> float:
    """Seconds per repetition of ``run(reps)`` (which repeats the same work ``reps`` times),
    best of 5, after one warm-up repetition."""
    run(1)
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        run(reps)
        best = min(best, (time.perf_counter() - t0) / reps)
    return best


def _native_floor_per_step(setup) -> float:
    """Seconds per RK4 step spent in the same Pinocchio calls as :func:`_floor_per_step`, made
    from compiled code through the native library (as the compiled loop makes them): the
    floor of a step with no Python in it at all."""
    import numpy as np
    from numba import njit

    from rled_redundant import native
    from rled_redundant.compiled_run import dynamics_terms, forward_dynamics, mass_matrix

    known, true = setup.known_model, setup.plant.model
    (km, kd), (tm, td) = native.addresses(known), native.addresses(true)
    n = true.n
    q, v = setup.x0[:n].copy(), setup.x0[n:2 * n].copy()
    M, C, G, Mp, qdd = np.empty((n, n)), np.empty((n, n)), np.empty(n), np.empty((n, n)), np.zeros(n)

    @njit
    def steps(reps, km, kd, tip, gravity, tm, td, q, v, M, C, G, Mp, qdd):
        for _ in range(reps):
            for _ in range(4):
                dynamics_terms(km, kd, tip, gravity, q.ctypes.data, v.ctypes.data, M.ctypes.data, C.ctypes.data,
                               G.ctypes.data)
                qdd[:] = 0.0
                forward_dynamics(tm, td, q.ctypes.data, v.ctypes.data, qdd.ctypes.data, qdd.ctypes.data)
            mass_matrix(tm, td, q.ctypes.data, Mp.ctypes.data)

    args = (km, kd, known.tip_id, int(known.constant_gravity is None), tm, td, q, v, M, C, G, Mp, qdd)
    return _best_per_rep(lambda reps: steps(reps, *args), 5000)


def _measure(name: str, case: str | None, horizon: float, split: bool, log_every: int = 1,
             control_period: int | None = None, floors: bool = False) -> dict:
    import resource

    from rled_redundant import native, simulator
    from rled_redundant.scenario import build
    from rled_redundant.simulator import simulate

    setup = build(_scenario(name, case, horizon, log_every, control_period))
    simulate(setup.plant, setup.controller, setup.x0, _scenario(name, case, 0.01, 1, control_period).simulation)  # load the compiled laws
    setup = build(_scenario(name, case, horizon, log_every, control_period))
    steps = setup.scenario.simulation.steps
    timers = {"terms": 0.0, "laws": 0.0, "aba": 0.0, "log": 0.0}
    if split:  # time the three calls of the simulator's fused stage (the simulator calls them from Python)
        def timed(fn, key):
            def wrapper(*args, **kwargs):
                t0 = time.perf_counter()
                out = fn(*args, **kwargs)
                timers[key] += time.perf_counter() - t0
                return out
            return wrapper
        controller, plant = setup.controller, setup.plant
        law, constants, dynamics, views = controller.fused_step
        plant_constants, forward_dynamics = plant.fused_rate
        type(controller).fused_step = property(
            lambda self: (timed(law, "laws"), constants, timed(dynamics, "terms"), views))
        type(plant).fused_rate = property(lambda self: (plant_constants, timed(forward_dynamics, "aba")))
        simulator._Log.record = timed(simulator._Log.record, "log")
    t0, c0 = time.perf_counter(), time.process_time()
    res = simulate(setup.plant, setup.controller, setup.x0, setup.scenario.simulation, config=setup.config)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    fused = setup.controller.fused_step
    compiled = control_period is None and fused is not None and simulator._compiled(fused[0])
    out = {"wall": wall, "cpu": cpu, "steps": steps, "status": res.status, "final_time": res.final_time,
           "path": "compiled" if compiled else "python",
           "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
           "logs_mb": (res.t.nbytes + sum(a.nbytes for a in res.signals.values())) / 2**20}
    if split:
        for key, value in timers.items():
            out[f"{key}_per_step"] = value / steps
        out["other_per_step"] = (wall - sum(timers.values())) / steps
    if split or floors:
        out["floor_per_step"] = _floor_per_step(setup)
        out["floor_with_frame_jacobians"] = _floor_per_step(setup, frame_jacobians=True)
    if floors and native.available():
        out["native_floor_per_step"] = _native_floor_per_step(setup)
    return out


def _python(code: str, *args: str, env: dict | None = None) -> str:
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env)
    if out.returncode:
        raise RuntimeError(out.stderr.strip().splitlines()[-1] if out.stderr.strip() else f"exit {out.returncode}")
    return out.stdout


def _in_subprocess(name, case, horizon, split, repeat, log_every=1, control_period=None, floors=False,
                   native=True) -> dict:
    code = (f"import json, sys; sys.path.insert(0, {str(HERE)!r}); import bench_step; "
            f"print(json.dumps(bench_step._measure({name!r}, {case!r}, {horizon!r}, {split!r}, {log_every!r}, "
            f"{control_period!r}, {floors!r})))")
    env = None if native else {**os.environ, "RLED_REDUNDANT_NATIVE": "0"}
    runs = [json.loads(_python(code, env=env).strip().splitlines()[-1]) for _ in range(repeat)]
    return min(runs, key=lambda r: r["wall"])


def _available(name: str) -> bool:
    from rled_redundant.scenario import shipped_scenarios

    return name == "paper" or name in shipped_scenarios()


def _cli_run_wall(horizon: float, repeat: int, env: dict | None = None) -> tuple[float, float]:
    """Wall time of `rled-redundant run paper` after importing the package, and the import."""
    imp = ("import time; t = time.perf_counter(); import rled_redundant.cli, rled_redundant.scenario; "
           "print(time.perf_counter() - t)")
    code = ("import sys, time; import rled_redundant.cli as c, rled_redundant.scenario; "
            "t1 = time.perf_counter(); "
            f"c.main(['run', 'paper', '--horizon', '{horizon}', '--quiet', '--out', sys.argv[1]]); "
            "print('WALL', time.perf_counter() - t1)")
    walls, imports = [], []
    for _ in range(repeat):
        imports.append(float(_python(imp, env=env)))
        with tempfile.TemporaryDirectory() as tmp:
            out = _python(code, tmp, env=env)
        walls.append(float([line for line in out.splitlines() if line.startswith("WALL")][-1].split()[1]))
    return min(walls), min(imports)


def _cli_run_walls(horizon: float, repeat: int) -> dict[str, tuple[float, float]]:
    """`_cli_run_wall` with numba's JIT (no module compiled ahead) and with a module that
    `rled-redundant compile paper` builds in a temporary folder (rled_redundant.ahead)."""
    walls = {"JIT (cache)": _cli_run_wall(horizon, repeat, {**os.environ, "RLED_REDUNDANT_AHEAD": "0"})}
    with tempfile.TemporaryDirectory() as tmp:
        env = {**{k: v for k, v in os.environ.items() if k != "RLED_REDUNDANT_AHEAD"}, "RLED_REDUNDANT_AHEAD_DIR": tmp}
        started = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "rled_redundant.cli", "compile", "paper"], capture_output=True,
                              text=True, env=env)
        if done.returncode:
            print(f"`rled-redundant compile paper` failed: {done.stderr.strip().splitlines()[-1:]}")
            return walls
        print(f"`rled-redundant compile paper`: {time.perf_counter() - started:.0f} s")
        walls["compiled ahead"] = _cli_run_wall(horizon, repeat, env)
    return walls


def _compile_cases() -> None:
    """Compile the laws the measured cases call ahead of time (in RLED_REDUNDANT_AHEAD_DIR)."""
    from rled_redundant.ahead import compile_ahead

    scenarios = [_scenario(name, case, 1.0, control_period=period) for name, case, period in CASES.values()
                 if _available(name) and period is None]
    compile_ahead(scenarios, log=lambda line: print(f"  {line}", flush=True))


def _ahead_module(mode: str, folder: str) -> str:
    """Set up the laws compiled ahead for the step measurements (``mode``, see ``--ahead``) in
    this process's environment, which the measuring subprocesses inherit; what it did."""
    if mode == "off":
        os.environ["RLED_REDUNDANT_AHEAD"] = "0"
        return "laws compiled ahead: none (--ahead off), numba's JIT (from its cache)"
    if mode == "build":
        started = time.perf_counter()
        env = {**os.environ, "RLED_REDUNDANT_AHEAD_DIR": folder}
        code = f"import sys; sys.path.insert(0, {str(HERE)!r}); import bench_step; bench_step._compile_cases()"
        done = subprocess.run([sys.executable, "-c", code], text=True, env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT)
        if done.returncode:
            print(done.stdout[-2000:])
            return "laws compiled ahead: the build failed (above); numba's JIT for every case"
        os.environ["RLED_REDUNDANT_AHEAD_DIR"] = folder
        elapsed = time.perf_counter() - started
    installed = _python("import rled_redundant.ahead as a; print(len(a.installed()))").strip()
    if installed == "0":
        return "laws compiled ahead: none in the cache (run `rled-redundant compile`), numba's JIT"
    where = f"built for the cases measured in {elapsed:.0f} s" if mode == "build" else "from the cache"
    return f"laws compiled ahead: {installed} entry points, {where}"


def _compile_cost() -> tuple[float, float]:
    """Seconds the first short paper run spends more than a warm one, in a copy of the sources
    without compiled laws (cold), and in a second process on the same copy (warm cache)."""
    import rled_redundant

    code = ("import time; import rled_redundant.scenario as sc, rled_redundant.simulator as sim; "
            "t = time.perf_counter(); s = sc.paper_scenario('g1').replace(**{'simulation.horizon': 0.01}); "
            "u = sc.build(s); sim.simulate(u.plant, u.controller, u.x0, s.simulation); print(time.perf_counter() - t)")
    with tempfile.TemporaryDirectory() as tmp:
        shutil.copytree(Path(rled_redundant.__file__).parent, Path(tmp) / "rled_redundant",
                        ignore=shutil.ignore_patterns("__pycache__"))
        env = {**os.environ, "PYTHONPATH": tmp}
        cold = float(_python(code, env=env))
        warm = min(float(_python(code, env=env)) for _ in range(3))
    return cold, warm


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter horizons (2 s), one repetition, for a smoke test")
    parser.add_argument("--repeat", type=int, default=3, help="repetitions of each measurement, best kept (default 3)")
    parser.add_argument("--no-compile", action="store_true", help="skip measuring the compile cost of the laws")
    parser.add_argument("--ahead", choices=("build", "cache", "off"), default="build",
                        help="the laws the step measurements run: compiled ahead for the cases measured, in a "
                             "temporary folder (build, the default), the module in the cache (cache), or numba's "
                             "JIT (off)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        return _run(args, folder)


def _run(args, folder: str) -> int:
    horizons = (2.0,) if args.quick else (10.0, 20.0, 40.0)
    main_horizon = 2.0 if args.quick else 20.0
    repeat = 1 if args.quick else args.repeat
    us = 1e6
    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f} on {os.cpu_count()} cores; "
          f"best of {repeat}")
    print(_ahead_module(args.ahead, folder), flush=True)
    print(f"{'case':31s} {'T [s]':>5s} {'wall [s]':>8s} {'CPU [s]':>7s} {'×RT':>5s} {'step [µs]':>9s} {'path':>8s} "
          f"{'floor':>6s} {'ratio':>5s} {'fl+J':>5s} {'C fl.':>6s} {'ratio':>5s} {'RSS MB':>6s} {'logs MB':>7s}  status")
    splits = []
    for label, (name, case, period) in CASES.items():
        if not _available(name):
            print(f"{label:31s} skipped: scenario '{name}' is not shipped in this tree")
            continue
        case_horizons = (main_horizon,) if case == "g2" or period else horizons
        for horizon in case_horizons:
            main_run = horizon == main_horizon and period is None
            r = _in_subprocess(name, case, horizon, False, repeat, 1, period, floors=main_run)
            step = r["wall"] / r["steps"]
            line = (f"{label:31s} {horizon:5.0f} {r['wall']:8.2f} {r['cpu']:7.2f} {r['final_time'] / r['wall']:5.1f} "
                    f"{step * us:9.1f} {r['path']:>8s}")
            if main_run:
                line += (f" {r['floor_per_step'] * us:6.1f} {step / r['floor_per_step']:5.1f} "
                         f"{r['floor_with_frame_jacobians'] * us:5.1f}")
                if "native_floor_per_step" in r:
                    line += f" {r['native_floor_per_step'] * us:6.1f} {step / r['native_floor_per_step']:5.1f}"
                else:
                    line += " " * 13
                # the step that calls Pinocchio from Python (the fallback), split over its calls
                splits.append((label, _in_subprocess(name, case, horizon, True, repeat, native=False)))
            else:
                line += " " * 31
            print(line + f" {r['rss_mb']:6.0f} {r['logs_mb']:7.1f}  {r['status']}", flush=True)
    print(f"\nthe Python step (RLED_REDUNDANT_NATIVE=0), T = {main_horizon:g} s, instrumented, per step [µs]:")
    print(f"{'case':31s} {'step':>6s} {'terms':>6s} {'aba':>6s} {'laws':>6s} {'log':>5s} {'other':>6s} {'floor':>6s} {'ratio':>5s}")
    for label, p in splits:
        print(f"{label:31s} {p['wall'] / p['steps'] * us:6.1f} {p['terms_per_step'] * us:6.1f} {p['aba_per_step'] * us:6.1f} "
              f"{p['laws_per_step'] * us:6.1f} {p['log_per_step'] * us:5.1f} {p['other_per_step'] * us:6.1f} "
              f"{p['floor_per_step'] * us:6.1f} {p['wall'] / p['steps'] / p['floor_per_step']:5.1f}", flush=True)
    if not args.quick:
        print("\nmemory, paper g1, 40 s:")
        for log_every in (1, 10):
            r = _in_subprocess("paper", "g1", 40.0, False, 1, log_every)
            print(f"  log_every = {log_every:2d}: peak RSS {r['rss_mb']:5.0f} MB, logs {r['logs_mb']:5.1f} MB")
    print()
    for label, (wall, t_import) in _cli_run_walls(main_horizon, repeat).items():
        print(f"`rled-redundant run paper --horizon {main_horizon:g} --quiet`, {label}: {wall:.2f} s after import "
              f"(import {t_import:.2f} s); target ≤ 1.0 s for 20 s", flush=True)
    if not (args.quick or args.no_compile):
        cold, warm = _compile_cost()
        print(f"compiled laws: a short paper run takes {cold:.1f} s on the first run after a change of the laws "
              f"(numba compiles them, cache on), {warm:.2f} s in later processes (loading the cache)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
