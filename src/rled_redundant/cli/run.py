"""``rled-redundant run``: one scenario, simulated, judged, saved and summarised."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ..exceptions import RledError
from ..interrupts import describe, exit_status, from_status
from ..outputs import hold
from ..runs.lines import RunBar
from .common import ENGINE_HELP, START_HELP, STARTS, VARIANT_HELP, VARIANTS, results_folder, safe_name

__all__ = ["add_parser", "command", "scenario_for"]


def add_parser(sub) -> None:
    p = sub.add_parser(
        "run", help="run one scenario (a TOML file or a shipped name) and save its results",
        description="Run one scenario (a TOML file, or a shipped name: see 'rled-redundant scenarios') and save its "
                    "results in --out as <scenario name>.npz. Prints a progress bar (plain lines when stderr is not "
                    "a terminal), then a summary: how the run "
                    "ended (and why, when it diverged for a known reason), L²[e] per task coordinate in mm, with "
                    "and without the first second, peak currents and voltages, the wall time and the results "
                    "file. Exit status 0 when the run completed, 1 when it stopped early, 2 on an error (also a "
                    "law of yours that raised, returned a value that is not finite or tried to end the process "
                    "mid-run: the samples before it kept), 130 on Ctrl-C "
                    "(the samples up to it kept).")
    p.add_argument("scenario", nargs="?", default=None, help="scenario file or shipped name (default: paper)")
    p.add_argument("--case", choices=["g1", "g2", "g3"],
                   help="the paper's subtask case: g1 none, g2 manipulability, g3 eq. 49 (paper scenario only; "
                        "default: g1)")
    from ..controllers import CONTROLLERS  # (the parser is built inside main's Ctrl-C handler)

    p.add_argument("--controller", choices=sorted(CONTROLLERS),
                   help="; ".join(f"{name}: {kind.doc}" for name, kind in sorted(CONTROLLERS.items()))
                        + " (default: the scenario's; your own: [controller] kind = 'file.py:NAME' in a scenario)")
    p.add_argument("--variant", choices=VARIANTS, help=VARIANT_HELP.format(default="reproduction") + "; paper scenario only")
    p.add_argument("--start", choices=STARTS, help=START_HELP.format(default="the scenario's"))
    p.add_argument("--horizon", type=float, default=None, help="final time [s] (default: the scenario's)")
    p.add_argument("--dt", type=float, default=None, help="integration step [s] (default: the scenario's)")
    p.add_argument("--out", default="out", help="folder for the results file (default: %(default)s)")
    p.add_argument("--force", action="store_true", help="replace a results file of the same name")
    p.add_argument("--engine", default="auto", choices=("auto", "interpreted", "compiled"), help=ENGINE_HELP)
    p.add_argument("--check-step", action="store_true",
                   help="also rerun the first second at dt/2 (and at dt, unless the run logged every step: its own "
                        "first second is that) and put what halving the step changes in the verdict (default: off; "
                        "the local error estimate is always in it)")
    p.add_argument("--json", action="store_true",
                   help="print the summary as JSON (SI units: m, rad for a pose task's orientation, A, V, N·m, s)")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no notes; the summary only")
    p.set_defaults(func=command)


def scenario_for(args: argparse.Namespace):
    """The scenario ``run`` (and ``tune``) is asked for: the paper's case, controller, variant
    and start, or a file with the controller and start given; the horizon and step given."""
    from ..scenario import load_scenario, paper_scenario

    name = "paper" if args.scenario is None else args.scenario  # ("" is no scenario, not the paper)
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
        changes.update(_step_changes(scenario.simulation, args.dt))
    return scenario.replace(**changes) if changes else scenario


def _step_changes(sim, dt: float) -> dict:
    """``--dt``: the step, and for a sampled controller the steps between its samples, so that it
    keeps its sample rate (the controller is the scenario's; the step only the integrator's)."""
    if sim.control_period is None:
        return {"simulation.dt": dt}
    period = sim.control_period * sim.dt  # [s] between samples
    steps = period / dt
    if not (dt > 0 and abs(steps - round(steps)) <= 1e-6 * steps and round(steps) >= 1):
        raise RledError(f"--dt {dt:g}: the controller samples every {1e3 * period:g} ms (simulation.control_period = "
                        f"{sim.control_period} steps of {sim.dt:g} s), which is {steps:.4g} steps of {dt:g} s; give "
                        f"a step that divides it (e.g. {period / max(1, math.ceil(steps)):.6g} s), or change "
                        "simulation.control_period in the scenario to change the controller's rate.")
    if int(round(steps)) != sim.control_period:  # said: the file's control_period no longer reads as is
        print(f"rled-redundant: --dt {dt:g} s keeps the controller's sample period {1e3 * period:g} ms: "
              f"simulation.control_period = {int(round(steps))} steps (the scenario's {sim.control_period} of "
              f"{sim.dt:g} s)", file=sys.stderr)
    return {"simulation.dt": dt, "simulation.control_period": int(round(steps))}


def _say_before(args: argparse.Namespace, setup) -> frozenset:
    """What ``run`` says before its run: gains and step that do not fit, frequencies the step or
    the controller's rate does not resolve, and — under ``auto``
    with no compiled form ready — that it runs interpreted and compiles for the next runs. The
    verdict's codes said (its summary then refers to them, not repeats them)."""
    from .. import accel
    from ..verdict import before_run

    scenario = setup.scenario
    said = frozenset()
    if not args.quiet:  # gains, step and frequencies that do not fit: said before the run, not only after it
        for reason in before_run(setup, scenario.verdict):
            print(f"rled-redundant: {reason.severity}: {reason.message}", file=sys.stderr)
            said = said | {reason.code}
    if args.engine != "auto":
        return said
    state = accel.status(setup.composition)
    if state == "ready":
        return said
    started = accel.prepare_in_background({"scenario": scenario.to_dict(),
                                           "source": None if scenario.source is None else str(scenario.source)},
                                          setup.composition)
    if not args.quiet:
        why = ("being compiled in the background" if state == "preparing" else
               "queued for the background compile, one at a time: rled-redundant compile --status" if state == "queued"
               else "queued for the background compile for the next runs (one at a time; rled-redundant compile "
               f"--status; log: {started / 'prepare.log'})" if started is not None else state)
        print(f"rled-redundant: running {scenario.name} interpreted: the compiled form of this configuration "
              f"is not ready ({why}); the run goes on compiled if it becomes ready meanwhile.", file=sys.stderr)
    return said


def command(args: argparse.Namespace) -> int:
    from .. import metrics
    from ..engine.simulate import simulate
    from ..results import INTERRUPTED, STOPPED_BY_ERROR
    from ..scenario import build, judge_run

    scenario = scenario_for(args)
    path = Path(args.out) / f"{safe_name(scenario.name)}.npz"
    _refuse_earlier(path, args.force)  # (at once; again below, held)
    setup = build(scenario)
    results_folder(args.out)  # before the run, after the checks: a bad scenario leaves no folder behind
    with hold(path, "this run"):  # two runs of one name at once: the second is refused, never replaces the first
        _refuse_earlier(path, args.force)
        said = _say_before(args, setup)
        bar = None if args.quiet else RunBar(scenario.name)
        results = simulate(setup.system, scenario.simulation, config=setup.config, engine=args.engine, progress=bar)
        if bar is not None:
            bar.close()
        try:
            results.verdict = judge_run(setup, results, engine=results.config.get("engine", args.engine),
                                        check_step=args.check_step).to_dict()
        except KeyboardInterrupt as exc:  # (--check-step reruns the first second twice): the run kept, unjudged
            saved = results.save(path)
            print(f"\nrled-redundant: interrupted ({describe(exc)}) while judging the run; the run "
                  f"({results.status}, {results.t.size} samples) is in {saved}, without a verdict.", file=sys.stderr)
            return exit_status(exc)
        except RledError as exc:  # a user's review hook that raised: the run kept, unjudged
            unsaved = _save(results, path)
            kept = f"could not be saved ({unsaved})" if unsaved else f"is in {path}, without a verdict"
            print(f"rled-redundant: error: {exc}; the run ({results.status}, {results.t.size} samples) {kept}.",
                  file=sys.stderr)
            return 2
        unsaved = _save(results, path)
    _report(args, scenario, results, metrics.summary(results), None if unsaved else path, said)
    if unsaved:
        print(f"rled-redundant: error: {unsaved}", file=sys.stderr)
        return 2
    if results.status.startswith(INTERRUPTED):
        return exit_status(from_status(results.status))  # Ctrl-C (or SIGTERM, SIGHUP): the samples are kept
    if results.status.startswith(STOPPED_BY_ERROR):  # a law raised mid-run: an error, its samples kept
        return 2
    return 0 if results.completed else 1


def _refuse_earlier(path: Path, force: bool) -> None:
    if path.is_file() and not force:
        raise RledError(f"{path} exists (an earlier run); pass --force to replace it, or --out another folder.")


def _save(results, path: Path) -> str:
    """Save the run; "" when it was saved, else why not (a full disk: the summary is still printed,
    the earlier file of that name untouched)."""
    from ..exceptions import ResultsError

    try:
        results.save(path)
    except ResultsError as exc:
        return str(exc)
    return ""


def _report(args: argparse.Namespace, scenario, results, summary: dict, saved: Path | None, said: frozenset) -> None:
    """The run's summary on stdout (JSON with --json), and how it stopped early on stderr;
    ``saved`` the results file (None: it could not be written)."""
    from ..jsonio import dumps
    from ..report import summary_text

    cause = _known_cause(args, results.status)
    if args.json:
        print(dumps({"scenario": scenario.name, **summary, **({"cause": cause} if cause else {}),
                     "verdict": results.verdict, "results": None if saved is None else str(saved)}, indent=2))
    else:
        print(summary_text(results, scenario.name, saved, cause, said))
    if not results.completed:
        where = f"are in {saved}" if saved is not None else "could not be saved"
        print(f"rled-redundant: the run {results.status}; the {results.t.size} samples before that {where}.",
              file=sys.stderr)


def _known_cause(args: argparse.Namespace, status: str) -> str | None:
    """Why a paper run diverged, when docs/paper-fidelity.md has found it: the paper's laws as
    printed (--variant literal), or the torque-level baseline on the motors."""
    if not status.startswith("diverged") or (args.scenario or "paper") != "paper":
        return None
    from ..reproduction import LITERAL_CAUSE, stop_cause

    if (args.controller or "proposed") == "baseline":
        return stop_cause(args.case or "g1", "baseline")
    return LITERAL_CAUSE if args.variant == "literal" else None
