"""A command stopped from outside — Ctrl-C, SIGTERM (a scheduler, ``kill``), SIGHUP (a closed
terminal) — stops the same way: what it computed is kept and said, and it exits with the
signal's conventional status (128 + its number).

:func:`install` turns SIGTERM and SIGHUP into :class:`Stopped`, a ``KeyboardInterrupt``: every
place that keeps a run's samples on Ctrl-C (the engine's chunked loop, the pools' shutdown,
the commands' last lines) keeps them on these too. :func:`describe` and :func:`exit_status`
say which it was.
"""

from __future__ import annotations

import signal

__all__ = ["Stopped", "install", "reset_in_worker", "describe", "exit_status", "from_status", "behind", "SIGNALS"]

#: The signals that stop a command as Ctrl-C does.
SIGNALS = (signal.SIGTERM, signal.SIGHUP)


class Stopped(KeyboardInterrupt):
    """A command stopped by a signal other than Ctrl-C (its number in :attr:`signum`)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _raise(signum, frame) -> None:
    raise Stopped(signum)


def from_status(status: str) -> "Stopped | KeyboardInterrupt":
    """What stopped a run whose status says it was interrupted (``"interrupted at t = 0.4 s
    (SIGTERM)"``, as :func:`describe` wrote it): a :class:`Stopped`, or a plain Ctrl-C."""
    for signum in SIGNALS:
        if f"({signal.Signals(signum).name})" in status:
            return Stopped(signum)
    return KeyboardInterrupt()


def install() -> None:
    """In the command's main thread: SIGTERM and SIGHUP raise :class:`Stopped`."""
    for signum in SIGNALS:
        signal.signal(signum, _raise)


def reset_in_worker() -> None:
    """In a worker process forked from a command: the signals back at their defaults, so that
    stopping the worker (SIGTERM) ends it at once."""
    for signum in SIGNALS:
        signal.signal(signum, signal.SIG_DFL)


def behind(exc: BaseException) -> KeyboardInterrupt | None:
    """The Ctrl-C or signal that ``exc`` was raised while handling, if any: a library caught
    unwinding (numba loading a compiled form, a ``finally`` clause) raises its own error over the
    interruption (``RuntimeError: no compiled object yet for Library …``), which is still the
    interruption, not a fault. Follows the chain of ``__context__`` and ``__cause__``."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def describe(exc: BaseException) -> str:
    """``"Ctrl-C"``, or the signal's name (``"SIGTERM"``)."""
    return signal.Signals(exc.signum).name if isinstance(exc, Stopped) else "Ctrl-C"


def exit_status(exc: BaseException) -> int:
    """128 + the signal's number: 130 for Ctrl-C, 143 for SIGTERM, 129 for SIGHUP."""
    return 128 + (exc.signum if isinstance(exc, Stopped) else signal.SIGINT)
