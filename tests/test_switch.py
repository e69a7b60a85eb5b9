"""A run under ``auto`` that began interpreted goes on compiled once its compiled form is ready
(the background compile finished while it ran): the same state, work and logs go on, so the run
is the one it would have been to the paths' tolerance, and its summary says where it switched."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from rled_redundant import accel, metrics, report
from rled_redundant.engine.compose import interpreted
from rled_redundant.engine.simulate import simulate
from rled_redundant.scenario import build, paper_scenario

simulate_module = sys.modules["rled_redundant.engine.simulate"]  # (the package's name simulate is the function)

#: as tests/test_accel.py: numba's and NumPy's kernels round differently, amplified by the voltage loop
RTOL = 1e-7


class _HandOver:
    """A stand-in for the compiled form becoming ready after ``after`` looks: the interpreted
    module handed over as if it were the compiled one, so that the hand-over itself is tested
    without a compiler."""

    def __init__(self, comp, after: int = 1) -> None:
        self.comp, self.looks = comp, after

    def ready(self):
        self.looks -= 1
        if self.looks > 0:
            return None
        self.looks = 10**9  # once
        return interpreted(self.comp), self.comp.system.known, self.comp.system.plant.values.robot


def test_a_run_handed_to_another_loader_mid_run_goes_on_from_where_it_was(monkeypatch):
    setup = build(paper_scenario("g1").replace(**{"simulation.horizon": 0.3}))
    whole = simulate(setup.system, setup.scenario.simulation, engine="interpreted")
    monkeypatch.setattr(simulate_module, "_Switch", lambda comp: _HandOver(comp, after=2))
    monkeypatch.setattr(simulate_module, "_runner", lambda comp, engine: (
        interpreted(comp), comp.system.known, comp.system.plant.values.robot, "interpreted"))
    switched = simulate(setup.system, setup.scenario.simulation, engine="auto")
    assert switched.completed and switched.config["engine"] == "compiled"
    # the second look, between the first and the second chunk of 250 steps
    assert switched.config["compiled_from"] == pytest.approx(0.25)
    for name in ("q", "I", "U", "e", "W_norm"):
        np.testing.assert_array_equal(switched[name], whole[name])
    assert switched.steps == whole.steps
    for name in ("I", "U", "e"):
        np.testing.assert_array_equal(switched.peaks[name], whole.peaks[name])
    assert metrics.summary(switched)["compiled_from"] == pytest.approx(0.25)
    first = report.summary_text(switched, name="paper").splitlines()[0]
    assert "(interpreted engine, then compiled from t = 0.2 s," in first, first
    plain = report.summary_text(whole, name="paper").splitlines()[0]
    assert "(interpreted engine," in plain and "then compiled" not in plain


def test_a_run_named_interpreted_never_switches(monkeypatch):
    looked = []
    monkeypatch.setattr(simulate_module, "_Switch", lambda comp: looked.append(comp) or _HandOver(comp))
    setup = build(paper_scenario("g1").replace(**{"simulation.horizon": 0.3}))
    res = simulate(setup.system, setup.scenario.simulation, engine="interpreted")
    assert res.config["engine"] == "interpreted" and "compiled_from" not in res.config and not looked


@pytest.mark.slow
def test_a_run_whose_compiled_form_becomes_ready_goes_on_compiled(monkeypatch):
    setup = build(paper_scenario("g1").replace(**{"simulation.horizon": 0.6}))
    accel.compile(setup.composition, setup.scenario.simulation)
    interpreted_run = simulate(setup.system, setup.scenario.simulation, engine="interpreted")
    real_load = accel.load
    calls = []

    def not_yet(comp, required=False):  # the form "not ready" when the run starts, ready from then on
        calls.append(comp)
        return None if len(calls) == 1 else real_load(comp, required)

    real_status, looks = accel.status, []

    def preparing_at_first(comp):  # the run's first look finds it still being made
        looks.append(comp)
        return "preparing" if len(looks) == 1 else real_status(comp)

    monkeypatch.setattr(accel, "load", not_yet)
    monkeypatch.setattr(accel, "status", preparing_at_first)
    monkeypatch.setattr(simulate_module._Switch, "EVERY", 0.0)
    res = simulate(setup.system, setup.scenario.simulation, engine="auto")
    assert res.completed and res.config["engine"] == "compiled"
    assert 0 < res.config["compiled_from"] < 0.6
    for name in ("q", "v", "I", "U", "e"):
        scale = np.max(np.abs(interpreted_run[name]))
        assert np.max(np.abs(res[name] - interpreted_run[name])) <= RTOL * scale, name
