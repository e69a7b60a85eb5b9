"""The command: ``rled-redundant tune SCENARIO --out FILE``."""

from __future__ import annotations

import time
from pathlib import Path

from ..exceptions import RledError
from ..outputs import hold
from .budget import DEFAULT_BUDGET
from .check import predicted_tuning, tune_and_check
from .choose import prepare
from .files import base_for, write

__all__ = ["add_tune_arguments", "tune_command", "RESERVE"]

#: [s] of ``--budget`` kept for what comes after the checks (the file, the lines said) and the start before them.
RESERVE = 5.0


def add_tune_arguments(p) -> None:
    p.add_argument("scenario", help="scenario file or shipped name to tune")
    p.add_argument("--out", default=None, help="the scenario file to write (default: <scenario name>-tuned.toml in "
                                               "the current folder); it extends the input")
    p.add_argument("--force", action="store_true", help="replace --out if it exists")
    p.add_argument("--target", type=float, default=5.0,
                   help="the L²[e] after the first second to reach in every task coordinate [mm; mrad for a pose "
                        "task's orientation] (default: %(default)s)")
    p.add_argument("--horizon", type=float, default=None,
                   help="the check runs' final time [s] (default: the scenario's horizon or two periods of the "
                        "reference, whichever is longer, within --budget)")
    p.add_argument("--halvings", type=int, default=3,
                   help="how many times the step may be halved until the check passes (default: %(default)s)")
    p.add_argument("--budget", type=float, default=DEFAULT_BUDGET, metavar="SECONDS",
                   help="the wall time tune may take [s], from its start to the file written: the checks' estimate "
                        "is said before they run, a check that does not fit is shortened or not run, and the best "
                        "file found is written with what was not checked (default: %(default)s)")
    p.add_argument("--no-check", action="store_true", help="choose and write, without the check runs")
    p.add_argument("--engine", default="auto", choices=("auto", "interpreted", "compiled"),
                   help="the check runs' engine: auto the compiled path when its form is ready, else "
                        "interpreted; interpreted plain Python and NumPy; compiled the compiled form, which must "
                        "be ready ('rled-redundant compile') (default: %(default)s)")


def _out(args, scenario) -> Path:
    """--out, refused at once when it cannot be written."""
    out = Path(args.out or f"{scenario.name}-tuned.toml")
    if out.is_dir():
        raise RledError(f"--out {out} is a folder; give the scenario file to write, e.g. {out / 'tuned.toml'}.")
    if out.exists() and not args.force:
        raise RledError(f"{out} exists; pass --force to replace it, or --out another file.")
    if not out.parent.is_dir():
        raise RledError(f"--out {out}: the folder {out.parent} does not exist; make it, or give another path.")
    return out


def tune_command(args) -> int:
    """``rled-redundant tune``: the choices with their reasons, the check runs, the file (held
    while tune runs: a second tune into the same file is refused at once)."""
    from ..scenario import load_scenario

    if args.target <= 0 or (args.horizon is not None and args.horizon <= 0) or args.halvings < 0 \
            or not args.budget > 0:
        raise RledError("--target, --horizon and --budget must be positive and --halvings 0 or more.")
    started = time.perf_counter()  # the budget holds the whole command from here
    scenario = load_scenario(args.scenario)
    out = _out(args, scenario)
    with hold(out, "this tune"):
        return _tune_into(args, scenario, out, started)


def _tune_into(args, scenario, out: Path, started: float) -> int:
    say = lambda line: print(line, flush=True)  # noqa: E731
    prepared = prepare(scenario)
    for line in prepared.said():  # before anything else: what the scenario brings to the arm
        say(line)
    unchecked = []
    if args.no_check:
        tuning, said = predicted_tuning(scenario, prepared, args.target * 1e-3, args.halvings)
        for line in said:
            say(line)
        verdict, good = None, True
    else:
        say(f"tune {scenario.name}: choosing, then checking each choice by a run "
            + ("over the scenario's horizon or two periods of the reference" if args.horizon is None
               else f"of {args.horizon:g} s") + " (with the step check)")
        checked = tune_and_check(scenario, target=args.target * 1e-3, horizon=args.horizon, halvings=args.halvings,
                                 engine=args.engine, log=lambda line: say("  " + line), prepared=prepared,
                                 budget=args.budget, started=started, reserve=RESERVE)
        tuning, verdict, unchecked = checked.tuning, checked.verdict, checked.unchecked
        good = checked.good(args.target * 1e-3)
    for note in tuning.notes:
        say(f"note: {note}")
    say("choices:" if tuning.choices else "choices: none (the scenario's gains and step fit)")
    for line in tuning.lines():
        say("  " + line)
    said = [*(f"not checked: {u}" for u in unchecked)]
    if verdict is not None:
        said.insert(0, f"verdict of the check: {verdict['level']}" + ("" if good else
                    f" — not valid with L²[e] ≤ {args.target:g} mm after 1 s at any step tried; the file holds the "
                    "best found"))
    written = write(tuning, base_for(args.scenario, scenario.source, out), out, said)
    for line in said:
        say(line)
    say(f"wrote {written}; run it with: rled-redundant run {written}")
    return 0 if good else 1
