"""A command stopped by SIGTERM or SIGHUP stops as Ctrl-C does (interrupts.py)."""

from __future__ import annotations

import os
import signal

import pytest

from rled_redundant.interrupts import Stopped, behind, describe, exit_status, from_status, install


@pytest.fixture
def installed():
    previous = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP)}
    install()
    yield
    for s, handler in previous.items():
        signal.signal(s, handler)


@pytest.mark.parametrize("signum, name, status", [(signal.SIGTERM, "SIGTERM", 143), (signal.SIGHUP, "SIGHUP", 129)])
def test_a_signal_raises_a_keyboard_interrupt_that_says_which(installed, signum, name, status):
    with pytest.raises(KeyboardInterrupt) as err:
        os.kill(os.getpid(), signum)
    assert isinstance(err.value, Stopped)
    assert describe(err.value) == name and exit_status(err.value) == status


def test_ctrl_c_is_described_as_such():
    assert describe(KeyboardInterrupt()) == "Ctrl-C" and exit_status(KeyboardInterrupt()) == 130


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP])
def test_what_stopped_a_run_is_read_back_from_its_status_and_never_from_an_earlier_signal(installed, signum):
    with pytest.raises(KeyboardInterrupt) as err:
        os.kill(os.getpid(), signum)
    status = f"interrupted at t = 0.412 s ({describe(err.value)})"  # as simulate writes it
    assert exit_status(from_status(status)) == 128 + signum
    # a later Ctrl-C in the same process is a Ctrl-C: the earlier signal is not remembered
    assert exit_status(from_status(f"interrupted at t = 0.1 s ({describe(KeyboardInterrupt())})")) == 130


def _raised(make):
    try:
        make()
    except BaseException as exc:  # noqa: BLE001
        return exc


def _over_a_sigterm():
    try:
        raise Stopped(signal.SIGTERM)
    finally:
        raise RuntimeError("no compiled object yet for Library 'evaluate'")  # noqa: B012


def _raised_from(cause):
    def make():
        raise ValueError("wrapped") from cause
    return make


def test_an_error_raised_over_an_interruption_is_that_interruption():
    over = _raised(_over_a_sigterm)
    assert isinstance(over, RuntimeError) and isinstance(behind(over), Stopped)
    assert describe(behind(over)) == "SIGTERM"
    assert isinstance(behind(_raised(_raised_from(KeyboardInterrupt()))), KeyboardInterrupt)
    # an error of its own, or one raised while handling another error, is no interruption
    assert behind(ValueError("a law's fault")) is None
    assert behind(_raised(_raised_from(ZeroDivisionError()))) is None
    looped = ValueError("a")
    looped.__context__ = TypeError("b")
    looped.__context__.__context__ = looped  # a cycle in the chain ends the walk
    assert behind(looped) is None
