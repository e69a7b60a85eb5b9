"""Laws compiled ahead of time (rled_redundant.ahead): the same results, without numba's compiler."""

import json
import os
import pickle
import subprocess
import sys
import warnings

import numpy as np
import pytest

from rled_redundant import ahead, native
from rled_redundant.cli import main
from rled_redundant.exceptions import RledError
from rled_redundant.scenario import paper_scenario

needs_native = pytest.mark.skipif(not native.available(), reason="the native step library is not available")

# Runs the paper's g1 and the same run stopped as diverged when its task error passes 0.1 µm (the
# stop of a run is compiled too), saves every signal, and says whether numba's compiler was set up
# in the process; then how much the resident memory grows over a 3 s run after a first one (the
# module's reference counts are plain, not atomic: this sees it free its temporaries, about a
# million of them in 3000 steps, 100 MB or more if they were kept).
_RUNS = r"""
import json, os, sys
import numpy as np
from rled_redundant import ahead
from rled_redundant.scenario import paper_scenario, run
status = {}
paper = paper_scenario("g1").replace(**{"simulation.horizon": 0.5})
for label, scenario in (("completed", paper), ("stopped", paper.replace(**{"simulation.max_task_error": 1e-7}))):
    results = run(scenario)
    np.savez(f"{sys.argv[1]}/{label}.npz", t=results.t,
             **{k: np.asarray(v) for k, v in results.signals.items()})
    status[label] = results.status
def resident():
    return int(open("/proc/self/statm").read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
longer = paper.replace(**{"simulation.horizon": 3.0, "simulation.log_every": 1000})
run(longer)
before = resident()
run(longer)
grown = (resident() - before) / 2**20
# numba imports its array lowering (numba.np.arraymath, and SciPy with it) when it sets up its
# compiler, which loading a law from its cache does too
print(json.dumps({"status": status, "installed": len(ahead.installed()),
                  "compiler_started": "numba.np.arraymath" in sys.modules, "grown_mb": grown}))
"""


def _runs(tmp_path, label, **env):
    out = tmp_path / label
    out.mkdir()
    done = subprocess.run([sys.executable, "-c", _RUNS, str(out)], capture_output=True, text=True,
                          env={**os.environ, **env}, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1]), out


@needs_native
@pytest.mark.slow
def test_ahead_module_runs_bit_for_bit_without_numba_compiler(tmp_path):
    folder = tmp_path / "module"
    env = {**os.environ, "RLED_REDUNDANT_AHEAD_DIR": str(folder)}
    # a fresh process, as a user runs it (the module only serves the calls Python makes)
    done = subprocess.run([sys.executable, "-m", "rled_redundant.cli", "compile", "paper"],
                          capture_output=True, text=True, env=env, timeout=1200)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "entry points" in done.stderr
    path = ahead.module_path(folder)
    assert path.is_file()
    entries = pickle.loads(ahead.manifest_path(folder).read_bytes())
    names = {e.name for e in entries}
    assert {"run_steps", "sinusoid_sample", "state_check"} <= names  # the loop, the reference at t = 0, the start
    assert "mv" not in names  # a law only compiled code calls is in the code of its callers

    fast, fast_out = _runs(tmp_path, "ahead", RLED_REDUNDANT_AHEAD_DIR=str(folder))
    jit, jit_out = _runs(tmp_path, "jit", RLED_REDUNDANT_AHEAD_DIR=str(folder), RLED_REDUNDANT_AHEAD="0")
    assert fast["installed"] == len(entries) and jit["installed"] == 0
    assert not fast["compiler_started"] and jit["compiler_started"]
    assert fast["status"] == jit["status"]
    assert fast["grown_mb"] < 5 and jit["grown_mb"] < 5, (fast["grown_mb"], jit["grown_mb"])
    assert fast["status"]["completed"] == "completed" and fast["status"]["stopped"].startswith("diverged")
    for label in ("completed", "stopped"):
        a, b = np.load(fast_out / f"{label}.npz"), np.load(jit_out / f"{label}.npz")
        assert sorted(a.files) == sorted(b.files) and len(a.files) > 10
        for name in a.files:
            assert np.array_equal(a[name], b[name], equal_nan=True), (label, name)


def test_activate_without_a_module_installs_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(ahead, "_installed", [])
    assert ahead.activate(tmp_path) == 0
    assert ahead.installed() == ()


@needs_native
def test_activate_reports_a_broken_module_and_keeps_the_jit(tmp_path, monkeypatch):
    monkeypatch.setattr(ahead, "_installed", [])
    module = ahead.module_path(tmp_path)
    module.write_bytes(b"not a shared library")
    ahead.manifest_path(tmp_path).write_bytes(pickle.dumps([]))
    with pytest.warns(ahead.AheadWarning, match="could not be loaded.*rled-redundant compile"):
        assert ahead.activate(tmp_path) == 0
    assert ahead.installed() == ()


def test_activate_is_off_with_the_environment_variable(tmp_path, monkeypatch):
    monkeypatch.setattr(ahead, "_installed", [])
    monkeypatch.setenv("RLED_REDUNDANT_AHEAD", "0")
    module = ahead.module_path(tmp_path)
    module.write_bytes(b"never read")
    ahead.manifest_path(tmp_path).write_bytes(b"never read")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert ahead.activate(tmp_path) == 0


def test_the_key_covers_the_sources(monkeypatch):
    from rled_redundant import _numba

    before = ahead.module_path()
    ahead._key.cache_clear()
    monkeypatch.setattr(_numba, "sources_digest", lambda: "another source tree")
    try:
        assert ahead.module_path() != before
    finally:
        ahead._key.cache_clear()


def test_compile_ahead_needs_the_native_library(monkeypatch, tmp_path):
    monkeypatch.setattr(native, "available", lambda: False)
    monkeypatch.setattr(native, "reason", lambda: "turned off by RLED_REDUNDANT_NATIVE")
    with pytest.raises(RledError, match="native step library.*turned off"):
        ahead.compile_ahead([paper_scenario("g1")], tmp_path)


def test_compile_command_names_an_unknown_scenario(capsys):
    assert main(["compile", "no_such_scenario"]) == 2
    assert "no_such_scenario" in capsys.readouterr().err


@pytest.mark.parametrize("t, ok", [("float64", True), ("bool", True), ("none", True), ("UniTuple(int64, 2)", True),
                                   ("Array(float64, 2, 'F', True, aligned=True)", True), ("unicode_type", False),
                                   ("IntegerLiteral", False)])
def test_exportable_types(t, ok):
    from numba.core import types

    value = types.IntegerLiteral(3) if t == "IntegerLiteral" else eval(t, dict(vars(types)))  # noqa: S307
    assert ahead._exportable(value) is ok


def test_compile_ahead_refuses_a_folder_it_cannot_write_before_running_anything(tmp_path, monkeypatch):
    ran = []
    monkeypatch.setattr("rled_redundant.scenario.run", lambda *a, **k: ran.append(a))
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(RledError, match="Cannot write the ahead-of-time module.*RLED_REDUNDANT_AHEAD_DIR"):
        ahead.compile_ahead([paper_scenario("g1")], blocker / "ahead")
    assert ran == []


@needs_native
def test_a_failed_build_is_a_clear_error_and_leaves_no_module(tmp_path, monkeypatch):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # numba.pycc's pending deprecation
        import numba.pycc

    def fail(self):
        raise RuntimeError("command 'gcc' failed: No such file or directory")

    monkeypatch.setattr(numba.pycc.CC, "compile", fail)
    with pytest.raises(RledError, match="could not build the module.*gcc.*C compiler"):
        ahead.compile_ahead([paper_scenario("g1")], tmp_path)
    assert list(tmp_path.iterdir()) == []
