"""The ``rled-redundant`` command: reproduce the paper, run a scenario, sweep, replay, compile.

Every error is one line that says what was wrong and what to do (exit 2); ``--debug`` shows
the traceback. Ctrl-C stops with one line (exit 130), keeping what a run had.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import time
from pathlib import Path

from .exceptions import RledError

__all__ = ["main", "build_parser"]

DESCRIPTION = (
    "Simulate and control rigid-link electrically driven redundant arms: reproduce the paper's "
    "section 7 (reproduce), run any scenario (run), sweep perturbed plants (sweep), replay a run "
    "in the browser (replay), and compile configurations ahead of their runs (compile).")


def _progress_bar(label: str, quiet: bool):
    if quiet:
        return None
    state = {"last": -1, "start": time.perf_counter()}

    def update(fraction: float) -> None:
        pct = int(100 * fraction)
        if pct // 5 != state["last"] // 5 or pct == 100:
            state["last"] = pct
            elapsed = time.perf_counter() - state["start"]
            left = elapsed * (1 - fraction) / fraction if fraction > 0.01 else float("nan")
            eta = f", ~{left:.0f} s left" if fraction < 1 and left == left else ""
            print(f"\r{label}: {pct:3d}%  ({elapsed:.1f} s{eta})   ", end="", file=sys.stderr, flush=True)

    return update


def _safe_name(name: str) -> str:
    """A file name from a scenario's name: no folders, no leading dots, never empty."""
    cleaned = re.sub(r"[^A-Za-z0-9._+-]+", "_", name).strip("._")
    return cleaned or "run"


def _output_folder(out: str) -> Path:
    """``--out`` checked before anything runs: a folder we can write (made if needed)."""
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise RledError(f"--out {out}: is a file, not a folder; give a folder for the results.")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RledError(f"--out {out}: cannot make the folder ({exc.strerror}); give a folder you can write.") from None
    if not os.access(path, os.W_OK):
        raise RledError(f"--out {out}: the folder is not writable; give a folder you can write.")
    return path


def _scenario_for(args):
    from .scenario import load_scenario, paper_scenario

    name = args.scenario or "paper"
    is_paper = name == "paper"
    if not is_paper:
        for flag, value in (("--case", args.case), ("--variant", args.variant)):
            if value:
                raise RledError(f"{flag} applies to the paper scenario only (it picks one of the paper's runs); "
                                f"{name} is another scenario: leave {flag} out, or change the scenario file.")
    if is_paper:
        scenario = paper_scenario(args.case or "g1", args.controller or "proposed",
                                  variant=args.variant or "reproduction", start=args.start or "on_path")
    else:
        scenario = load_scenario(name)
        changes = {}
        if args.controller:
            changes["controller.kind"] = args.controller
        if args.start:
            changes["initial.kind"] = args.start
        if changes:
            scenario = scenario.replace(**changes)
    changes = {}
    if args.horizon is not None:
        changes["simulation.horizon"] = args.horizon
    if args.dt is not None:
        changes["simulation.dt"] = args.dt
    return scenario.replace(**changes) if changes else scenario


def _cmd_run(args) -> int:
    from . import accel, metrics
    from .scenario import build
    from .engine.simulate import simulate

    out = _output_folder(args.out)
    scenario = _scenario_for(args)
    path = out / f"{_safe_name(scenario.name)}.npz"
    if path.exists() and not args.force:
        raise RledError(f"{path} exists (an earlier run); pass --force to replace it, or --out another folder.")
    setup = build(scenario)
    engine = args.engine
    if engine == "auto":
        state = accel.status(setup.composition)
        if state != "ready":
            started = accel.prepare_in_background({"scenario": scenario.to_dict(),
                                                   "source": None if scenario.source is None else str(scenario.source)},
                                                  setup.composition)
            if not args.quiet:
                why = ("being compiled by another process" if state == "preparing" else
                       "compiled in the background for the next runs (about a minute; log: "
                       f"{started / 'prepare.log'})" if started is not None else state)
                print(f"rled-redundant: running {scenario.name} interpreted: the compiled form of this configuration "
                      f"is not ready ({why}).", file=sys.stderr)
    results = simulate(setup.system, scenario.simulation, config=setup.config, engine=engine,
                       progress=_progress_bar(scenario.name, args.quiet))
    if not args.quiet:
        print(file=sys.stderr)
    saved = results.save(path)
    summary = metrics.summary(results)
    if args.json:
        print(json.dumps({"scenario": scenario.name, **summary, "results": str(saved)}, indent=2))
    else:
        print(_human_summary(scenario.name, summary, saved))
    if not results.completed:
        print(f"rled-redundant: the run {results.status}; the {results.t.size} samples before that are in {saved}.",
              file=sys.stderr)
    return 0 if results.completed else 1


def _human_summary(name: str, s: dict, saved: Path) -> str:
    def mm(values):
        return ", ".join(f"{1e3 * v:.2f}" for v in values)

    lines = [f"{name}: {s['status']} at t = {s['final_time']:.3f} s ({s['engine']} engine, {s['wall_time']:.1f} s)",
             f"  L²[e] per task coordinate (eq. 50): {mm(s['l2_e'])} mm"]
    if s["l2_e_after_1s"]:
        lines.append(f"  L²[e] after the first second:       {mm(s['l2_e_after_1s'])} mm")
    if s["peak_current"]:
        lines.append(f"  peak |I| per motor: {', '.join(f'{v:.2f}' for v in s['peak_current'])} A"
                     + (f" (after 1 s: {', '.join(f'{v:.2f}' for v in s['peak_current_after_1s'])} A)"
                        if s["peak_current_after_1s"] else ""))
        lines.append(f"  peak |U| per motor: {', '.join(f'{v:.1f}' for v in s['peak_voltage'])} V"
                     + (f" (after 1 s: {', '.join(f'{v:.1f}' for v in s['peak_voltage_after_1s'])} V)"
                        if s["peak_voltage_after_1s"] else ""))
    else:
        lines.append(f"  peak |τ| per joint: {', '.join(f'{v:.2f}' for v in s['peak_torque'])} N·m")
    lines.append(f"  results: {saved}")
    return "\n".join(lines)


def _cmd_reproduce(args) -> int:
    from .reproduction import reproduce

    _output_folder(args.out)
    records = reproduce(args.out, horizon=args.horizon, variant=args.variant, start=args.start, jobs=args.jobs,
                        engine=args.engine)
    print(f"\nwrote {args.out}/table3.csv, table2.csv, summary.json, fig4.png … fig9.png, runs/")
    return 0 if all(r.results.completed for r in records if r.controller == "proposed") else 1


def _cmd_sweep(args) -> int:
    from .sweep import progress_bar, sweep

    if args.runs < 0:
        raise RledError(f"--runs {args.runs}: give the number of draws (0 or more).")
    if args.seed < 0:
        raise RledError(f"--seed {args.seed}: give a seed of 0 or more.")
    if args.workers is not None and args.workers < 1:
        raise RledError(f"--workers {args.workers}: give 1 or more processes (or leave it out: every core).")
    result = sweep(args.scenario, args.runs, args.seed, horizon=args.horizon, out=args.out, workers=args.workers,
                   scheduler=args.scheduler, resume=args.resume, progress=None if args.quiet else progress_bar,
                   engine=args.engine, log=lambda line: print(f"rled-redundant: {line}", file=sys.stderr))
    for controller, (completed, total) in result.survival().items():
        print(f"{controller}: {completed}/{total} runs completed")
    print(f"ran {result.ran} runs ({result.engine} engine) in {result.wall_time:.1f} s; wrote "
          + ", ".join(str(p) for k, p in result.paths.items() if k != "metadata"))
    if result.missing:
        print(f"rled-redundant: {len(result.missing)} runs got no row (their worker was lost: "
              f"{result.missing_reason}); run the same command with --resume to finish them.", file=sys.stderr)
        return 1
    return 0


def _cmd_compile(args) -> int:
    from . import accel
    from .reproduction import scenarios_for, TORQUE_PLANT_BASELINE
    from .scenario import build, load_scenario

    if args.scenarios:
        scenarios = [load_scenario(name) for name in args.scenarios]
    else:  # what `run` and `reproduce` run: every paper case, both controllers, the baseline on both plants
        scenarios = [s for _, _, s in scenarios_for()] + [
            s for _, _, s in scenarios_for(controllers=(TORQUE_PLANT_BASELINE,))]
    ok, why = accel.available()
    if not ok:
        raise RledError(f"the compiled path is not available: {why}.")
    for i, scenario in enumerate(scenarios, start=1):
        comp = build(scenario).composition
        state = accel.status(comp)
        if state == "ready":
            print(f"[{i}/{len(scenarios)}] {scenario.name}: ready ({accel.folder(comp)})", file=sys.stderr)
            continue
        print(f"[{i}/{len(scenarios)}] {scenario.name}: compiling (the first about 1–2 minutes, the next faster: "
              "they share the compiled laws)", file=sys.stderr, flush=True)
        accel.compile(comp, scenario.simulation, log=lambda line: print(f"    {line}", file=sys.stderr, flush=True))
    return 0


def _cmd_scenarios(args) -> int:
    from .scenario import scenario_descriptions

    descriptions = scenario_descriptions()
    width = max(map(len, descriptions))
    for name, text in descriptions.items():
        print(f"{name:{width}s}  {text}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rled-redundant", description=DESCRIPTION)
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    sub = parser.add_subparsers(dest="command", required=True)
    engines = ["auto", "interpreted", "compiled"]
    engine_help = ("auto: the compiled form if ready, else interpreted (and the compiled form made in the "
                   "background); interpreted: plain Python, no compiler; compiled: the compiled form, which "
                   "`rled-redundant compile` makes (default: %(default)s)")
    variant_help = ("reproduction: scenarios/paper.toml, the paper with its two documented departures; literal: "
                    "the laws as printed (no δ floors, no current feedforward), which diverge (default: %(default)s)")
    start_help = ("on_path: on z_d(0), moving with it, drives at I_d(0); rest_on_path: on z_d(0) at rest; "
                  "rest_offset: at rest 5 cm off the path (default: %(default)s)")

    p = sub.add_parser("reproduce", help="run the paper's three cases for both controllers; tables and figures",
                       description="Reproduce section 7 of the paper: the cases g1, g2, g3 for the proposed controller "
                                   "and the torque-level baseline, Tables 2 and 3 beside the paper's, Figures 4–9.")
    p.add_argument("--out", default="out/reproduction", help="output folder (default: %(default)s)")
    p.add_argument("--horizon", type=float, default=None, help="final time [s] (default: the scenario's 20 s)")
    p.add_argument("--variant", default="reproduction", choices=["reproduction", "literal"], help=variant_help)
    p.add_argument("--start", default="on_path", choices=["on_path", "rest_offset", "rest_on_path"], help=start_help)
    p.add_argument("--jobs", type=int, default=None, help="parallel processes (default: every core)")
    p.add_argument("--engine", default="auto", choices=engines, help=engine_help)
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("run", help="run one scenario (a TOML file or a shipped name) and save its results",
                       description="Run one scenario and save its results (.npz) in --out, named after the scenario.")
    p.add_argument("scenario", nargs="?", default=None, help="scenario file or shipped name (default: paper)")
    p.add_argument("--case", choices=["g1", "g2", "g3"], help="the paper's subtask case (paper scenario only; default g1)")
    p.add_argument("--controller", choices=["proposed", "baseline"], help="the controller (default: the scenario's)")
    p.add_argument("--variant", choices=["reproduction", "literal"], help=variant_help.replace("%(default)s", "reproduction"))
    p.add_argument("--start", choices=["on_path", "rest_offset", "rest_on_path"],
                   help=start_help.replace("%(default)s", "the scenario's"))
    p.add_argument("--horizon", type=float, default=None, help="final time [s] (default: the scenario's)")
    p.add_argument("--dt", type=float, default=None, help="integration step [s] (default: the scenario's)")
    p.add_argument("--out", default="out", help="folder for the results file (default: %(default)s)")
    p.add_argument("--force", action="store_true", help="replace a results file of the same name")
    p.add_argument("--engine", default="auto", choices=engines, help=engine_help)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress, no notes")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("sweep", help="Monte Carlo sweep: perturbed true plants, every controller on each draw")
    p.add_argument("scenario", help="scenario file or shipped name (e.g. paper); ranges from its [sweep] section")
    p.add_argument("--runs", type=int, required=True, help="number of draws")
    p.add_argument("--seed", type=int, required=True, help="seed: draw i depends on (seed, i) only")
    p.add_argument("--horizon", type=float, default=None, help="final time of every run [s] (default: the scenario's)")
    p.add_argument("--out", default="out/sweep", help="output folder (default: %(default)s)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on an existing Dask cluster (e.g. tcp://10.0.0.5:8786) instead of local processes")
    p.add_argument("--workers", type=int, default=None, help="local processes (default: every core)")
    p.add_argument("--resume", action="store_true", help="finish the table in --out, skipping the runs it has")
    p.add_argument("--engine", default="auto", choices=engines,
                   help="as for run; every row runs on the same engine (auto compiles first when that is faster)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("compile", help="make the compiled forms of scenarios now, so that their runs take the "
                                       "compiled path from the start")
    p.add_argument("scenarios", nargs="*", help="scenario files or shipped names (default: the paper's three cases, "
                                                "with the proposed controller and the baseline on both plants)")
    p.set_defaults(func=_cmd_compile)

    p = sub.add_parser("scenarios", help="list the shipped scenarios, one line each")
    p.set_defaults(func=_cmd_scenarios)

    from .replay import add_replay_arguments, replay_command

    p = sub.add_parser("replay", help="replay a saved run in meshcat (browser), or export it as HTML")
    add_replay_arguments(p)
    p.set_defaults(func=replay_command)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("\nrled-redundant: interrupted (Ctrl-C).", file=sys.stderr)
        return 130
    except RledError as exc:
        if args.debug:
            raise
        print(f"rled-redundant: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 — never a raw traceback at the user
        if args.debug:
            raise
        print(f"rled-redundant: internal error: {type(exc).__name__}: {exc} (run again with --debug for the "
              "traceback, and please report it)", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
