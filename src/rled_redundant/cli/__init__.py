"""The ``rled-redundant`` command: reproduce the paper, run a scenario, sweep, compare, tune,
replay, compile.

Every error is one line that says what was wrong and what to do (exit 2); ``--debug`` shows
the traceback. Ctrl-C stops with one line (exit 130), keeping what a run had.

One module a command, each with its parser in one function (``add_parser``) and its command
(``command``): :mod:`.run`, :mod:`.reproduce`, :mod:`.sweep`, :mod:`.compile`,
:mod:`.scenarios`; tune, compare and replay define theirs in their own modules
(:mod:`rled_redundant.tune`, :mod:`rled_redundant.compare`, :mod:`rled_redundant.replay`).
:mod:`.parser` puts them together; :mod:`.common` holds what several commands share.
"""

from __future__ import annotations

import contextlib
import os
import sys

from ..exceptions import RledError, SweepInterrupted
from ..interrupts import describe, exit_status, install
from .common import compile_cache_checked
from .parser import build_parser

__all__ = ["main", "build_parser"]


def main(argv: list[str] | None = None) -> int:
    install()  # SIGTERM and SIGHUP stop a command as Ctrl-C does: what it computed is kept and said
    try:
        args = build_parser(sys.argv[1:] if argv is None else argv).parse_args(argv)  # (the named command's)
    except KeyboardInterrupt as exc:
        print(f"\nrled-redundant: interrupted ({describe(exc)}).", file=sys.stderr)
        return exit_status(exc)
    try:
        compile_cache_checked(args)
        return int(args.func(args) or 0)
    except KeyboardInterrupt as exc:
        print(f"\nrled-redundant: interrupted ({describe(exc)}).", file=sys.stderr)
        return exit_status(exc)
    except BrokenPipeError:  # the output's reader has gone (`rled-redundant scenarios | head -1`): not an error
        with contextlib.suppress(OSError):  # and no second complaint when Python flushes stdout at exit
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except SweepInterrupted as exc:  # Ctrl-C in a sweep: one line with the --resume hint, exit 130 as any Ctrl-C
        print(f"\nrled-redundant: {exc}", file=sys.stderr)
        return exit_status(exc.stop)
    except RledError as exc:
        if args.debug:
            raise
        print(f"rled-redundant: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 — never a raw traceback at the user
        if args.debug:
            raise
        print(f"rled-redundant: {_unexpected(exc)}", file=sys.stderr)
        return 2


def _unexpected(exc: Exception) -> str:
    """An exception no check turned into an error: the user's, with its file and line, when it
    was raised in a user's file; else the toolkit's, a bug to report."""
    from ..engine.checks import user_frame

    text = str(exc).strip().splitlines()
    what = f"{type(exc).__name__}{f': {text[0]}' if text else ''}"
    where = user_frame(exc)
    if where is not None:
        return f"error: your code raised at {where}: {what}"
    return f"internal error: {what} (run again with --debug for the traceback, and please report it)"
