"""The ``rled-redundant`` parser: each command's own, put together."""

from __future__ import annotations

import argparse
import importlib

__all__ = ["build_parser", "DESCRIPTION"]

DESCRIPTION = (
    "Simulate and control rigid-link electrically driven redundant arms: reproduce the paper's "
    "section 7 (reproduce), run any scenario (run) of those shipped (scenarios) or your own, sweep "
    "perturbed plants (sweep), set the scheme beside a PI cascade at sample rates with real sensors "
    "(compare), size gains and step for a new arm (tune), replay a run in the browser "
    "(replay), set saved runs side by side (show), and compile configurations ahead of their runs (compile). "
    "'rled-redundant COMMAND --help' "
    "gives each command's options.")


def _add_tune(sub) -> None:
    from ..tune import add_tune_arguments, tune_command

    p = sub.add_parser(
        "tune", help="size gains and step for an arm: write a scenario that extends the input, checked by a run",
        description="Choose K1, alpha, the current loop's gains, the robust terms' floors, the motors (when sized "
                    "from the URDF) and dt from the arm's inertia along its reference, friction and the motors' "
                    "time constants, so that the closed loop's fastest modes fit the step; print each choice with "
                    "its reason; check the result by a short run with its verdict (halving dt until it is valid "
                    "and within --target); write a scenario file that extends the input. Exit status 0 when the "
                    "check passed, 1 when it did not (the file then holds the best tried), 2 on an error.")
    add_tune_arguments(p)
    p.set_defaults(func=tune_command)


def _add_compare(sub) -> None:
    from ..compare import add_compare_arguments, compare_command

    p = sub.add_parser(
        "compare", help="the proposed controller beside the baseline and a PI cascade, sampled at each rate, "
                        "with and without real sensors and a supply; table and figures",
        description="Run the proposed controller, the paper's torque-level baseline and a classical cascade "
                    "(computed torque with PI current loops) on the same plant, disturbances and known-model "
                    "error: the cascade with the proposed controller's K1 and alpha, and with every gain from "
                    "'tune' (cascade_tuned). Each runs in continuous time and sampled at each rate of a grid "
                    "with a zero-order hold, without and with encoders, noisy current sensors, one sample of "
                    "delay and a supply; the lowest rate at which each stays valid is found by bisection within "
                    "10%; the known model's mass scale is swept at one rate. Prints a line every few seconds; "
                    "writes compare.csv (a row per run, with its verdict), thresholds.csv, compare.json and "
                    "three figures in --out. A few minutes on the compiled path (the first time, 1-4 minutes "
                    "more to compile). Exit status 0 when every run ran, 1 when one failed with an error, 2 on "
                    "an error.")
    add_compare_arguments(p)
    p.set_defaults(func=compare_command)


def _add_replay(sub) -> None:
    from ..replay import add_replay_arguments, replay_command

    p = sub.add_parser("replay", help="replay a saved run in meshcat (browser), or export it as HTML",
                       description="Replay a saved run (a .npz of 'rled-redundant run') in the browser: the arm and "
                                   "its desired and actual paths, live through meshcat or as one self-contained "
                                   "HTML file (--html).")
    add_replay_arguments(p)
    p.set_defaults(func=replay_command)


def _add_show(sub) -> None:
    from ..show import add_show_arguments, show_command

    p = sub.add_parser("show", help="saved runs side by side: their summaries in columns and one overlay figure",
                       description="Print the summaries of saved runs (.npz) side by side — how each ended, its "
                                   "verdict's two parts, L²[e], the peaks — or one run's whole summary, and write one "
                                   "figure that overlays their paths, errors, currents and voltages (--figure).")
    add_show_arguments(p)
    p.set_defaults(func=show_command)


#: Each command and what adds its parser: a function here, or ``module:function`` of this package
#: (imported only when its command is built).
_COMMANDS = {"reproduce": "cli.reproduce:add_parser", "run": "cli.run:add_parser", "tune": _add_tune,
             "sweep": "cli.sweep:add_parser", "compare": _add_compare, "compile": "cli.compile:add_parser",
             "scenarios": "cli.scenarios:add_parser", "replay": _add_replay, "show": _add_show}


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The whole parser; given ``argv`` that names a command, that command's parser whole and the
    others by name only, so that a run does not import the modules of the other commands (the
    sweeps', tune's, compare's, replay's: about a fifth of a second of its start-up)."""
    parser = argparse.ArgumentParser(prog="rled-redundant", description=DESCRIPTION)
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error (for a bug report)")
    parser.set_defaults(engine=None, quiet=False)  # (what a command without --engine or --quiet has)
    sub = parser.add_subparsers(dest="command", required=True)
    chosen = _named(argv)
    for name, add in _COMMANDS.items():
        if chosen is not None and name != chosen:
            sub.add_parser(name)  # (never shown: the parse goes to the chosen command)
        elif callable(add):
            add(sub)
        else:
            module, function = add.split(":")
            getattr(importlib.import_module(f"rled_redundant.{module}"), function)(sub)
    return parser


def _named(argv: list[str] | None) -> str | None:
    """The command ``argv`` names (its first word, after the options of the whole command), or None
    (no argv, a request for the whole help, or no command: the whole parser says what is wrong)."""
    for word in argv or ():
        if word == "--debug":
            continue
        return word if word in _COMMANDS else None
    return None
