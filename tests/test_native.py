"""The compiled step library (rled_redundant.native) and the compiled loop (compiled_run).

The library's C functions call Pinocchio's own instantiations on the Python objects' Model
and Data: every result must be what the bindings return, bit for bit. The compiled loop
makes the Python loop's calls in the same order: every logged signal of a run must be the
same, bit for bit, and a run that stops must stop at the same step with the same message.
"""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys
import textwrap

import numpy as np
import pinocchio as pin
import pytest

from rled_redundant import native
from rled_redundant import simulator
from rled_redundant.model import RobotModel
from rled_redundant.scenario import build, load_scenario, paper_scenario
from rled_redundant.simulator import simulate

pytestmark = pytest.mark.skipif(not native.available(), reason=f"no native library: {native.reason()}")


def _pointer(a: np.ndarray) -> ctypes.c_void_p:
    return a.ctypes.data_as(ctypes.c_void_p)


@pytest.mark.parametrize(("robot", "tip", "task"), [("planar_3r", "tool", "planar"), ("panda", "panda_hand", "position")])
def test_the_c_functions_return_what_the_bindings_return_bit_for_bit(robot, tip, task):
    model = RobotModel.from_urdf(robot, tip, task, gravity=(0.0, -9.81, 0.0))
    lib = native.library()
    model_address, data_address = (ctypes.c_void_p(a) for a in native.addresses(model))
    n = model.n
    M, C, G, M2, qdd = np.empty((n, n)), np.empty((n, n)), np.empty(n), np.empty((n, n)), np.empty(n)
    reference = model.model.createData()
    rng = np.random.default_rng(1)
    for _ in range(30):
        q, v, tau = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
        lib.rled_dynamics_terms(model_address, data_address, ctypes.c_long(model.tip_id), ctypes.c_long(1),
                                _pointer(q), _pointer(v), _pointer(M), _pointer(C), _pointer(G))
        M_ref = pin.crba(model.model, reference, q)
        M_ref[np.tril_indices(n, -1)] = M_ref.T[np.tril_indices(n, -1)]
        np.testing.assert_array_equal(M, M_ref)
        np.testing.assert_array_equal(G, pin.computeGeneralizedGravity(model.model, reference, q))
        np.testing.assert_array_equal(C, pin.computeCoriolisMatrix(model.model, reference, q, v))
        pin.updateFramePlacement(model.model, reference, model.tip_id)
        # what the step reads from the shared Data through RobotModel.kinematics_views
        for mine, theirs in zip(model.kinematics_views(), (reference.J, reference.dJ,
                                                          reference.ov[model.model.frames[model.tip_id].parentJoint].linear,
                                                          reference.ov[model.model.frames[model.tip_id].parentJoint].angular,
                                                          reference.oMf[model.tip_id].translation)):
            np.testing.assert_array_equal(mine, theirs)
        lib.rled_mass_matrix(model_address, data_address, _pointer(q), _pointer(M2))
        np.testing.assert_array_equal(M2, model.mass_matrix(q))
        lib.rled_forward_dynamics(model_address, data_address, _pointer(q), _pointer(v), _pointer(tau), _pointer(qdd))
        np.testing.assert_array_equal(qdd, pin.aba(model.model, reference, q, v, tau))
        # tau and qdd may be one array (the fused stage holds the net torque in q̈'s place)
        both = tau.copy()
        lib.rled_forward_dynamics(model_address, data_address, _pointer(q), _pointer(v), _pointer(both), _pointer(both))
        np.testing.assert_array_equal(both, qdd)
    assert not np.array_equal(G, 0.0)  # gravity acted: the comparison covered it


def test_addresses_refuse_objects_that_are_not_pinocchio_models():
    lib = native.library()
    assert not lib.rled_model_address([1, 2])
    assert not lib.rled_data_address(pin.Model())  # a Model is not a Data


def _python_loop(monkeypatch):
    monkeypatch.setattr(simulator, "_compiled", lambda law: False)


def _both_loops(monkeypatch, s):
    """The run of scenario ``s`` by the compiled loop, then by the Python loop (each from its
    own build, so that neither sees the other's state)."""
    setup = build(s)
    assert simulator._compiled(setup.controller.fused_step[0])
    compiled = simulate(setup.plant, setup.controller, setup.x0, s.simulation)
    with monkeypatch.context() as m:
        _python_loop(m)
        setup = build(s)
        python = simulate(setup.plant, setup.controller, setup.x0, s.simulation)
    return setup, compiled, python


def _assert_same(a, b):
    assert a.status == b.status
    np.testing.assert_array_equal(a.t, b.t)
    assert set(a.signals) == set(b.signals)
    for name in a.signals:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


@pytest.mark.parametrize(("case", "controller", "changes"), [
    ("g1", "proposed", {}),
    ("g2", "proposed", {"simulation.log_every": 7}),
    ("g3", "baseline", {}),
    ("g1", "proposed", {"motors.current_limit": 0.9}),  # the current is clipped, and hits the limit
])
def test_the_compiled_loop_is_the_python_loop_bit_for_bit(monkeypatch, case, controller, changes):
    s = paper_scenario(case, controller).replace(**{"simulation.horizon": 0.3, **changes})
    _, compiled, python = _both_loops(monkeypatch, s)
    assert compiled.completed
    _assert_same(compiled, python)
    if "motors.current_limit" in changes:
        assert compiled["current_limit_hit"].any()


def test_the_compiled_loop_runs_the_baseline_on_a_torque_driven_arm(monkeypatch):
    s = paper_scenario("g1", "baseline").replace(**{"controller.baseline_plant": "torque",
                                                     "simulation.horizon": 0.3})
    setup, compiled, python = _both_loops(monkeypatch, s)
    assert not setup.plant.electric and compiled.completed
    _assert_same(compiled, python)


@pytest.mark.parametrize("bound", ["max_task_error", "max_joint_velocity", "max_current"])
def test_a_run_that_diverges_stops_at_the_same_step_with_the_same_message(monkeypatch, bound):
    # bounds so tight that the run stops early; both loops keep every sample up to then
    value = {"max_task_error": 0.06, "max_joint_velocity": 0.1, "max_current": 2.0}[bound]
    s = paper_scenario("g1").replace(**{"simulation.horizon": 1.0, f"simulation.{bound}": value,
                                        "initial.kind": "rest_offset"})
    _, compiled, python = _both_loops(monkeypatch, s)
    word = {"max_task_error": "task error", "max_joint_velocity": "joint velocity", "max_current": "motor current"}
    assert not compiled.completed and compiled.status.startswith("diverged at t = ")
    assert word[bound] in compiled.status
    assert 0 < compiled.t.size < s.simulation.steps
    _assert_same(compiled, python)


def test_progress_is_reported_chunk_by_chunk():
    s = paper_scenario("g1").replace(**{"simulation.horizon": 5.0})
    setup = build(s)
    seen = []
    simulate(setup.plant, setup.controller, setup.x0, s.simulation, progress=seen.append)
    assert seen == sorted(seen) and len(seen) >= 2 and 0 < seen[0] < seen[-1] <= 1.0


def test_a_fused_step_the_loop_does_not_know_runs_in_python():
    s = load_scenario("panda_pose").replace(**{"simulation.horizon": 0.01})
    setup = build(s)
    assert setup.controller.fused_step is None  # the pose task: evaluate() and derivative() from Python
    assert simulate(setup.plant, setup.controller, setup.x0, s.simulation).completed


def _python(code: str, **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          env={**os.environ, **env}, timeout=600)


def test_without_a_compiler_the_simulator_says_why_once_and_uses_the_python_step(tmp_path):
    done = _python("""
        import warnings
        warnings.simplefilter("always")
        from rled_redundant import native, simulator
        from rled_redundant.scenario import paper_scenario, run
        print("available", native.available())
        print("reason", native.reason())
        res = run(paper_scenario("g1").replace(**{"simulation.horizon": 0.01}))
        print("completed", res.completed)
        """, CXX=str(tmp_path / "no-such-compiler"), RLED_REDUNDANT_CACHE=str(tmp_path / "cache"))
    assert done.returncode == 0, done.stderr
    assert "available False" in done.stdout and "completed True" in done.stdout
    assert "reason the C++ compiler failed" in done.stdout or "No such file" in done.stdout
    assert done.stderr.count("NativeUnavailableWarning") == 1
    assert "RLED_REDUNDANT_NATIVE=0" in done.stderr


def test_the_library_can_be_turned_off():
    done = _python("""
        import warnings
        warnings.simplefilter("error")
        from rled_redundant import native
        print(native.available(), native.reason())
        """, RLED_REDUNDANT_NATIVE="0")
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "False turned off by RLED_REDUNDANT_NATIVE"


def test_objects_the_library_cannot_reach_fall_back_to_the_python_step(monkeypatch):
    # (a pinocchio whose Model is not the C++ type the library was built against)
    monkeypatch.setattr(native.library(), "rled_model_address", lambda model: None)
    native._mismatch.cache_clear()
    s = paper_scenario("g1").replace(**{"simulation.horizon": 0.05})
    setup = build(s)
    with pytest.warns(native.NativeUnavailableWarning, match="not the C\\+\\+ types"):
        fallback = simulate(setup.plant, setup.controller, setup.x0, s.simulation)
    monkeypatch.undo()
    setup = build(s)
    _assert_same(fallback, simulate(setup.plant, setup.controller, setup.x0, s.simulation))


def test_a_singular_configuration_is_refused_by_both_loops_with_the_same_message(monkeypatch):
    from rled_redundant.exceptions import SingularConfigurationError

    s = paper_scenario("g1").replace(**{"simulation.horizon": 0.05})
    setup = build(s)
    x0 = setup.x0.copy()
    x0[:3] = 0.0  # the arm stretched out: J Jᵀ of the planar task is singular
    z0 = setup.controller.initial_state(0.0, *setup.plant.split(setup.x0))  # (from a regular state)
    calls = []
    with monkeypatch.context() as m:  # the compiled loop finds it (its first stage returns SINGULAR)
        m.setattr(simulator, "_run_compiled", lambda *a, run=simulator._run_compiled: calls.append(1) or run(*a))
        with pytest.raises(SingularConfigurationError) as compiled:
            simulate(setup.plant, setup.controller, x0, s.simulation, z0=z0)
    assert calls and any(entry.name == "_run_compiled" for entry in compiled.traceback)
    with monkeypatch.context() as m:
        _python_loop(m)
        with pytest.raises(SingularConfigurationError) as python:
            simulate(setup.plant, setup.controller, x0, s.simulation, z0=z0)
    assert str(compiled.value) == str(python.value) and "singular" in str(compiled.value).lower()
