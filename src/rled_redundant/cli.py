"""The ``rled-redundant`` command: reproduce, run, sweep, replay, compile, scenarios."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .exceptions import RledError

__all__ = ["main"]


def _progress_bar(label: str):
    state = {"last": -1, "start": time.perf_counter()}

    def update(fraction: float) -> None:
        pct = int(100 * fraction)
        if pct // 5 != state["last"] // 5 or pct == 100:
            state["last"] = pct
            elapsed = time.perf_counter() - state["start"]
            print(f"\r{label}: {pct:3d}%  ({elapsed:.1f} s)", end="", file=sys.stderr, flush=True)

    return update


def _cmd_reproduce(args) -> int:
    from .reproduction import reproduce

    records = reproduce(args.out, horizon=args.horizon, variant=args.variant, start=args.start, jobs=args.jobs)
    print(f"\nwrote {args.out}/table3.csv, table2.csv, summary.json, fig4.png … fig9.png, runs/")
    return 0 if all(r.results.completed for r in records if r.controller == "proposed") else 1


def _cmd_run(args) -> int:
    from . import metrics
    from .scenario import load_scenario, paper_scenario

    if args.scenario in (None, "paper") and (args.case or args.controller or args.variant or args.start):
        scenario = paper_scenario(args.case or "g1", args.controller or "proposed",
                                  variant=args.variant or "reproduction", start=args.start or "on_path")
    else:
        scenario = load_scenario(args.scenario or "paper")
        changes = {}
        if args.controller:
            changes["controller.kind"] = args.controller
        if args.start:
            changes["initial.kind"] = args.start
        if changes:
            scenario = scenario.replace(**changes)
    if args.horizon is not None:
        scenario = scenario.replace(**{"simulation.horizon": float(args.horizon)})
    if args.dt is not None:
        scenario = scenario.replace(**{"simulation.dt": float(args.dt)})
    from .scenario import run

    results = run(scenario, progress=None if args.quiet else _progress_bar(scenario.name))
    if not args.quiet:
        print(file=sys.stderr)
    out = Path(args.out)
    path = results.save(out / f"{scenario.name}.npz")
    summary = metrics.summary(results)
    print(json.dumps({"scenario": scenario.name, **summary, "wall_time": results.wall_time, "results": str(path)},
                     indent=2))
    if not results.completed:
        print(f"rled-redundant: the run {results.status}; the {results.t.size} samples before that are "
              f"saved in {path}.", file=sys.stderr)
    return 0 if results.completed else 1


def _cmd_sweep(args) -> int:
    from .sweep import progress_bar, sweep

    result = sweep(args.scenario, args.runs, args.seed, horizon=args.horizon, out=args.out, workers=args.workers,
                   scheduler=args.scheduler, resume=args.resume, progress=None if args.quiet else progress_bar)
    for controller, (completed, total) in result.survival().items():
        print(f"{controller}: {completed}/{total} runs completed")
    print(f"ran {result.ran} runs in {result.wall_time:.1f} s; wrote "
          + ", ".join(str(p) for k, p in result.paths.items() if k != "metadata"))
    if result.missing:
        print(f"rled-redundant: {len(result.missing)} runs got no row (their worker was lost: "
              f"{result.missing_reason}); run the same command with --resume to finish them.", file=sys.stderr)
        return 1
    return 0


def _cmd_compile(args) -> int:
    from .ahead import compile_ahead
    from .scenario import PAPER_CASES, load_scenario, paper_scenario

    if args.scenarios:
        scenarios = [load_scenario(name) for name in args.scenarios]
    else:  # what `run` and `reproduce` run: every paper case, both controllers, the baseline on both plants
        scenarios = [s for case in PAPER_CASES for s in (
            paper_scenario(case), paper_scenario(case, "baseline"),
            paper_scenario(case, "baseline").replace(**{"controller.baseline_plant": "torque"}))]
    compile_ahead(scenarios, log=lambda line: print(f"rled-redundant compile: {line}", file=sys.stderr))
    return 0


def _cmd_scenarios(args) -> int:
    from .scenario import shipped_scenarios

    for name in shipped_scenarios():
        print(name)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rled-redundant", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("reproduce", help="run the paper's three cases for both controllers; tables and figures")
    p.add_argument("--out", default="out/reproduction", help="output folder (default: out/reproduction)")
    p.add_argument("--horizon", type=float, default=None, help="final time [s] (default: the scenario's 20 s)")
    p.add_argument("--variant", default="reproduction", choices=["reproduction", "literal"])
    p.add_argument("--start", default="on_path", choices=["on_path", "rest_offset", "rest_on_path"])
    p.add_argument("--jobs", type=int, default=None, help="parallel processes (default: all cores)")
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("run", help="run one scenario (a TOML file or a shipped name) and save its results")
    p.add_argument("scenario", nargs="?", default=None, help="scenario file or shipped name (default: paper)")
    p.add_argument("--case", choices=["g1", "g2", "g3"], help="paper case (with the paper scenario)")
    p.add_argument("--controller", choices=["proposed", "baseline"])
    p.add_argument("--variant", choices=["reproduction", "literal"])
    p.add_argument("--start", choices=["on_path", "rest_offset", "rest_on_path"])
    p.add_argument("--horizon", type=float, default=None, help="final time [s]")
    p.add_argument("--dt", type=float, default=None, help="integration step [s]")
    p.add_argument("--out", default="out", help="folder for the results file (default: out)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("sweep", help="Monte Carlo sweep: perturbed true plants, every controller on each draw")
    p.add_argument("scenario", help="scenario file or shipped name (e.g. paper); ranges from its [sweep] section")
    p.add_argument("--runs", type=int, required=True, help="number of draws")
    p.add_argument("--seed", type=int, required=True, help="seed: draw i depends on (seed, i) only")
    p.add_argument("--horizon", type=float, default=None, help="final time of every run [s] (default: the scenario's)")
    p.add_argument("--out", default="out/sweep", help="output folder (default: out/sweep)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on an existing Dask cluster (e.g. tcp://10.0.0.5:8786) instead of local processes")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: all cores)")
    p.add_argument("--resume", action="store_true", help="finish the table in --out, skipping the runs it has")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("compile", help="compile the laws scenarios call ahead of time, so that runs start "
                                       "without numba's compiler (0.8 s less per process)")
    p.add_argument("scenarios", nargs="*", help="scenario files or shipped names (default: the paper's three cases, "
                                                "with the proposed controller and the baseline on both plants)")
    p.set_defaults(func=_cmd_compile)

    p = sub.add_parser("scenarios", help="list the shipped scenarios")
    p.set_defaults(func=_cmd_scenarios)

    try:
        from .replay import add_replay_arguments, replay_command
    except ImportError:  # replay needs meshcat; the rest does not
        pass
    else:
        p = sub.add_parser("replay", help="replay a saved run in meshcat (browser), or export it as HTML")
        add_replay_arguments(p)
        p.set_defaults(func=replay_command)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except RledError as exc:
        print(f"rled-redundant: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
