"""Results: saved and loaded without loss; clear errors for what is not there."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rled_redundant.exceptions import RledError
from rled_redundant.results import COMPLETED, Results
from rled_redundant.scenario import run, paper_scenario


def assert_same(a: Results, b: Results) -> None:
    assert a.t.dtype == b.t.dtype
    np.testing.assert_array_equal(a.t, b.t)
    assert set(a.signals) == set(b.signals)
    for name in a.signals:
        assert a[name].dtype == b[name].dtype, name
        assert a[name].shape == b[name].shape, name
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert a.config == b.config
    assert a.status == b.status
    assert a.wall_time == b.wall_time


def test_round_trip_is_exact(tmp_path, rng):
    K = 7
    res = Results(
        t=np.linspace(0.0, 0.6, K),
        signals={"q": rng.normal(size=(K, 3)), "hit": rng.uniform(size=(K, 3)) > 0.5,
                 "count": np.arange(K), "W": rng.normal(size=(K, 5, 3)), "lyapunov": rng.normal(size=K),
                 "tiny": np.full((K, 2), 1e-300), "pi": np.full(K, np.pi)},
        config={"name": "x", "nested": {"a": [1, 2.5, None], "b": "ü"}, "flag": True, "value": 0.1 + 0.2},
        status="diverged at t = 0.600 s: the task error reached 3 m (limit 2)",
        wall_time=1.234567890123,
    )
    path = res.save(tmp_path / "deep" / "run.npz")
    assert path == tmp_path / "deep" / "run.npz" and path.is_file()
    again = Results.load(path)
    assert_same(res, again)
    assert not again.completed
    assert again.final_time == 0.6


def test_save_adds_the_npz_suffix(tmp_path):
    res = Results(t=np.zeros(1), signals={"q": np.zeros((1, 3))})
    path = res.save(tmp_path / "run")
    assert path.name == "run.npz" and path.is_file()
    assert Results.load(path).completed


def test_a_real_run_round_trips_with_its_configuration(tmp_path):
    res = run(paper_scenario("g1").replace(**{"simulation.horizon": 0.02}))
    assert res.status == COMPLETED
    again = Results.load(res.save(tmp_path / "g1.npz"))
    assert_same(res, again)
    # the configuration is plain JSON: what produced the run, all of it
    assert json.loads(json.dumps(res.config)) == res.config
    assert again.config["scenario"]["name"] == "paper-g1-proposed"
    assert again.config["simulation"]["horizon"] == 0.02
    assert again.config["controller"]["kind"] == "proposed"
    for name in ("t", "q", "v", "I", "I_d", "U", "tau", "z", "z_d", "e", "e_N", "r", "lyapunov"):
        assert name in again


def test_loading_a_missing_file_says_which(tmp_path):
    missing = tmp_path / "nope.npz"
    with pytest.raises(FileNotFoundError, match="Results file not found: .*nope.npz") as info:
        Results.load(missing)
    assert isinstance(info.value, RledError)  # so the command line reports it instead of a traceback


def test_a_missing_signal_lists_the_signals_there_are():
    res = Results(t=np.zeros(2), signals={"q": np.zeros((2, 3)), "e": np.zeros((2, 2))})
    with pytest.raises(KeyError, match="No signal 'I' in these results; they have: e, q"):
        res["I"]
    assert "q" in res and "t" in res and "I" not in res
    assert res["t"] is res.t
    assert Results(t=np.zeros(0), signals={}).final_time == 0.0
