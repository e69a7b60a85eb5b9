"""The engine: RK4 of the plant and controller states together, against an independent
integration of the closed-form dynamics; the sampled mode; decimated logs with exact peaks;
the local error estimate; and runs that stop with a reason and keep what they had. A user's
own controller (a PD law with a decaying state, written here against the schema) runs through
the same engine as the shipped ones."""

from __future__ import annotations

import dataclasses
import math
import re
import signal
from dataclasses import replace
from typing import NamedTuple

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from support import massless_tip_urdf

from rled_redundant.controllers.base import ControllerKind
from rled_redundant.engine import Component, SimulationOptions, compose, simulate
from rled_redundant.exceptions import ParameterError, SimulationDiverged, SingularConfigurationError
from rled_redundant.model import RobotModel
from rled_redundant.plant import friction, sinusoids
from rled_redundant.scenario import build, paper_scenario
from rled_redundant.schema import Parameters, Part, param, resolve

HORIZON = 0.05
SEED = 11
ENGINE = "interpreted"

class PDState(NamedTuple):
    z: Part((), "-", "a state that decays, ż = −λ z")


class PDSignals(NamedTuple):
    tau_cmd: Part(("n",), "N·m", "the commanded torque")
    z_seen: Part((), "-", "z as the law saw it")


@dataclasses.dataclass(frozen=True, kw_only=True)
class PDGains(Parameters):
    kp: float = param(20.0, unit="N·m/rad")
    kd: float = param(5.0, unit="N·m·s/rad")
    lam: float = param(3.0, unit="1/s")
    bad_after: float = param(np.inf, unit="s", check="any")


def pd_law(t, y, known, task, sub, x, p):
    """τ = −k_p q − k_d q̇ (NaN after ``bad_after``), ż = −λ z."""
    tau = -p.kp * y.q - p.kd * y.v
    if t > p.bad_after:
        tau = tau * np.nan
    return tau, PDState(z=-p.lam * x.z), PDSignals(tau_cmd=tau, z_seen=x.z)


PD = ControllerKind(name="pd", law=pd_law, gains=PDGains, state=PDState, signals=PDSignals, output="torque",
                    values=lambda gains, context: resolve(gains, context.dims, "controller"),
                    initial=lambda gains, p, dims: PDState(z=2.0))


def torque_arm_setup(gravity=(0.0, -9.81, 0.0), **gains):
    """The paper's 3R arm, torque-driven in a vertical plane with viscous friction and T_d, under
    the PD law from q0. (Coulomb friction is left out: smoothed over 0.01 rad/s it is stiff at
    rest, and the comparison with the independent integration would measure that, not the engine.)"""
    s = paper_scenario("g1", "baseline_torque").replace(**{"robot.gravity": gravity,
                                                    "initial.kind": "rest_on_path", "plant.coulomb_friction": 0.0})
    setup = build(s)
    g = PDGains(**gains)
    values = PD.values(g, type("C", (), {"dims": setup.system.dims})())
    controller = Component(law=PD.law, values=values, state=PD.state, signals=PD.signals, initial=PDState(z=2.0),
                           name="pd")
    system = dataclasses.replace(setup.system, controller=controller)
    return setup, system


def reference_solution(setup, system, horizon, q0, v0):
    """The same closed loop by scipy's solve_ivp (an adaptive 8th-order method) on eq. 6 with
    Pinocchio's M, C, G of the same model (test_model.py checks those against closed forms)."""
    model, pv, p = setup.true_model, system.plant.values, system.controller.values

    def rate(t, x):
        q, v = x[:3], x[3:6]
        tau = -p.kp * q - p.kd * v
        rhs = tau - model.coriolis_matrix(q, v) @ v - model.gravity_torque(q) - friction(v, pv.friction) - sinusoids(
            t, pv.torque_disturbance)
        return np.concatenate([v, np.linalg.solve(model.mass_matrix(q), rhs), [-p.lam * x[6]]])

    sol = solve_ivp(rate, (0.0, horizon), np.concatenate([q0, v0, [2.0]]), rtol=1e-11, atol=1e-12,
                    dense_output=True, method="DOP853")
    return sol


def test_a_run_matches_an_independent_integration_of_the_closed_form_dynamics():
    setup, system = torque_arm_setup()
    x0 = system.plant.initial
    res = simulate(system, SimulationOptions(horizon=0.5, dt=1e-3), engine="interpreted")
    assert res.completed, res.status
    sol = reference_solution(setup, system, 0.5, x0.q, x0.v)
    expect = sol.sol(res.t)
    err_q = np.max(np.abs(res["q"] - expect[:3].T))
    err_v = np.max(np.abs(res["v"] - expect[3:6].T))
    # RK4's own error at 1 ms (its order is the next test): a few 1e-8 rad, a few 1e-6 rad/s
    assert err_q < 1e-7 and err_v < 1e-5, f"RK4 at 1 ms vs DOP853: |Δq| {err_q:.2g} rad, |Δq̇| {err_v:.2g} rad/s"
    # the controller's state, integrated by the same RK4: z(t) = 2 e^{−3t}
    np.testing.assert_allclose(res["z_seen"], 2.0 * np.exp(-3.0 * res.t), rtol=1e-9)
    np.testing.assert_allclose(res.final_state[-1], 2.0 * np.exp(-1.5), rtol=1e-9)


def test_rk4_error_falls_with_the_fourth_power_of_the_step():
    setup, system = torque_arm_setup()
    x0 = system.plant.initial
    sol = reference_solution(setup, system, 0.4, x0.q, x0.v)
    errors = []
    for dt in (8e-3, 4e-3):
        res = simulate(system, SimulationOptions(horizon=0.4, dt=dt), engine="interpreted")
        errors.append(np.max(np.abs(res["q"][-1] - sol.sol(0.4)[:3])))
    ratio = errors[0] / errors[1]
    assert 10 < ratio < 24, f"halving dt divides the error by {ratio:.1f} (RK4: about 16)"


def test_the_local_error_estimate_is_of_fourth_order_and_bounds_the_true_step_error():
    setup, system = torque_arm_setup()
    estimates = [np.max(simulate(system, SimulationOptions(horizon=0.2, dt=dt), engine="interpreted")
                        .local_errors["v"]) for dt in (4e-3, 2e-3)]
    ratio = estimates[0] / estimates[1]
    # (dt/6)(k4 − k1'): the local error of the embedded third-order pair, O(dt^4)
    assert 11 < ratio < 22, f"the estimate falls by {ratio:.1f} when dt halves (expected about 16)"


def test_log_every_decimates_the_logs_but_peaks_are_exact():
    setup, system = torque_arm_setup()
    full = simulate(system, SimulationOptions(horizon=0.3, dt=1e-3), engine="interpreted")
    sparse = simulate(system, SimulationOptions(horizon=0.3, dt=1e-3, log_every=7), engine="interpreted")
    # every 7th step, and the last (300 is no multiple of 7): the run's end is always a sample
    kept = np.r_[np.arange(0, 301, 7), 300]
    np.testing.assert_allclose(sparse.t, full.t[kept], atol=1e-12)
    assert sparse.final_time == full.final_time == pytest.approx(0.3)
    np.testing.assert_allclose(sparse["q"], full["q"][kept], rtol=1e-12, atol=1e-15)
    # peaks over every step, whatever is logged; here the largest |τ| is at t = 0
    np.testing.assert_allclose(sparse.peaks["tau_cmd"], np.max(np.abs(full["tau_cmd"]), axis=0), rtol=1e-12)
    assert np.all(sparse.peaks["tau_cmd"] >= np.max(np.abs(sparse["tau_cmd"]), axis=0))
    np.testing.assert_allclose(full.means["tau_cmd"], np.mean(full["tau_cmd"], axis=0), rtol=1e-12)


def test_a_sampled_controller_holds_its_command_and_its_state_rate():
    setup, system = torque_arm_setup()
    res = simulate(system, SimulationOptions(horizon=0.1, dt=1e-3, control_period=10), engine="interpreted")
    tau = res["tau"]
    for k in range(0, 100, 10):  # τ held over each period of 10 steps
        np.testing.assert_array_equal(tau[k:k + 10], np.broadcast_to(tau[k], tau[k:k + 10].shape))
    assert not np.allclose(tau[0], tau[10])
    # ż held between samples: forward Euler over each period, z_{k+1} = z_k (1 − λ T)
    z = res["z_seen"][::10]
    np.testing.assert_allclose(z[1:] / z[:-1], 1.0 - 3.0 * 0.01, rtol=1e-12)


def test_a_non_finite_command_stops_the_run_and_keeps_the_samples_before():
    setup, system = torque_arm_setup(bad_after=0.05)
    res = simulate(system, SimulationOptions(horizon=0.5, dt=1e-3), engine="interpreted")
    # the law is this file's, a user's: its NaN from a finite state is an error, as one it raised
    assert res.status.startswith("stopped by an error at t = 0.05")
    assert "the controller 'pd' in " in res.status and "its command is not finite" in res.status
    assert "no longer finite" in res.status and "plant state" in res.status
    assert 0.049 < res.final_time < 0.0515 and np.all(np.isfinite(res["q"]))


def test_raise_on_divergence_attaches_the_results():
    setup, system = torque_arm_setup(bad_after=0.02)
    with pytest.raises(SimulationDiverged) as err:
        simulate(system, SimulationOptions(horizon=0.2, dt=1e-3, raise_on_divergence=True), engine="interpreted")
    assert err.value.results.final_time > 0.019


def test_a_bound_names_the_part_its_value_and_the_option():
    s = paper_scenario("g1", "proposed").replace(**{"simulation.max_current": 1.0, "simulation.horizon": 0.2})
    setup = build(s)
    res = simulate(setup.system, s.simulation, engine="interpreted")
    assert res.status.startswith("diverged at t = ")
    assert "of I (I" in res.status and "limit 1 A: simulation.max_current" in res.status
    # every sample before is kept; the one past the bound is not (the status gives its value)
    assert res.t.size > 1 and np.max(np.abs(res["I"])) <= 1.0
    assert float(res.status.split("reached ")[1].split(" ")[0]) > 1.0


class StopAt(NamedTuple):
    t_stop: float
    inner: object


def reference_that_fails(t, p):
    """The paper's reference, until the law finds the arm singular at ``t_stop`` (a law's error)."""
    from rled_redundant.reference import sinusoid

    if t > p.t_stop:
        raise SingularConfigurationError("the task Jacobian is singular here (a test)")
    return sinusoid(t, p.inner)


def reference_interrupted(t, p):
    from rled_redundant.reference import sinusoid

    if t > p.t_stop:
        raise KeyboardInterrupt
    return sinusoid(t, p.inner)


def reference_unwound_badly(t, p):
    """Interrupted, and a library's error raised over the interruption while it unwinds (numba
    loading a compiled form when SIGTERM comes: "no compiled object yet for Library …")."""
    from rled_redundant.interrupts import Stopped
    from rled_redundant.reference import sinusoid

    if t > p.t_stop:
        try:
            raise Stopped(signal.SIGTERM)
        finally:
            raise RuntimeError("no compiled object yet for Library 'evaluate'")  # noqa: B012
    return sinusoid(t, p.inner)


@pytest.mark.parametrize("law, status", [(reference_that_fails, "stopped at t = 0.030 s"),
                                         (reference_interrupted, "interrupted at t = 0.030 s (Ctrl-C)"),
                                         (reference_unwound_badly, "interrupted at t = 0.030 s (SIGTERM)")])
def test_a_law_that_stops_the_run_leaves_every_sample_before(law, status):
    setup = build(paper_scenario("g1", "proposed"))
    ref = setup.system.reference
    system = dataclasses.replace(setup.system, reference=dataclasses.replace(
        ref, law=law, values=StopAt(t_stop=0.0305, inner=ref.values)))
    res = simulate(system, SimulationOptions(horizon=0.2, dt=1e-3), engine="interpreted")
    assert res.status.startswith(status), res.status
    if law is reference_that_fails:
        assert "the task Jacobian is singular here (a test)" in res.status
    assert res.final_time == pytest.approx(0.030) and res.t.size == 31  # every step before it, and its start


def test_progress_reports_rising_fractions_to_one():
    setup, system = torque_arm_setup()
    seen = []
    simulate(system, SimulationOptions(horizon=1.0, dt=1e-3), engine="interpreted", progress=seen.append)
    assert seen == sorted(seen) and seen[-1] == 1.0 and len(seen) >= 3


@pytest.mark.parametrize("kwargs, match", [
    ({"dt": 0.0}, "simulation.dt|SimulationOptions.dt"),
    ({"horizon": -1.0}, "horizon"),
    ({"dt": 2.0, "horizon": 1.0}, "longer than the horizon"),
    ({"horizon": 1e15}, "steps"),
    ({"log_every": 2.5}, "whole number"),
    ({"control_period": 0}, "control_period"),
])
def test_invalid_options_are_refused(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        SimulationOptions(**kwargs)


def test_options_steps():
    assert SimulationOptions(horizon=2.0, dt=1e-3).steps == 2000
    assert SimulationOptions(horizon=0.3, dt=0.1).steps == 3  # 2.9999999999999996: whole to rounding


def test_an_unknown_engine_is_refused():
    setup, system = torque_arm_setup()
    with pytest.raises(ParameterError, match="engine"):
        simulate(system, SimulationOptions(horizon=0.01), engine="fast")


def test_signal_names_must_not_clash():
    class Clash(NamedTuple):
        q: Part(("n",), "rad", "a signal named like the plant state")

    setup, system = torque_arm_setup()
    bad = dataclasses.replace(system, controller=dataclasses.replace(system.controller, signals=Clash))
    with pytest.raises(ParameterError, match="its signal 'q' has the name of the plant's state part 'q'; rename it"):
        compose(bad)


def test_the_composition_knows_no_controller_by_name():
    """The loop's text is the same for every configuration but for the glue its schemas make."""
    a = compose(build(paper_scenario("g1", "proposed")).system)
    b = compose(build(paper_scenario("g2", "baseline")).system)
    loop_a, loop_b = a.source.split("# ---- the glue")[0], b.source.split("# ---- the glue")[0]
    assert loop_a == loop_b
    assert "proposed" not in loop_a and "baseline" not in loop_a
    assert a.key() != b.key()


def swapped_models(setup, robot: RobotModel):
    """``setup``'s system with ``robot`` as the plant's arm and as the controller's known model."""
    plant = setup.system.plant
    return replace(setup.system, known=robot, plant=replace(plant, values=plant.values._replace(robot=robot)))


def test_a_run_stopped_by_a_massless_link_says_the_mass_matrix_is_singular(tmp_path):
    setup = build(paper_scenario("g1").replace(**{"simulation.horizon": 0.02}))
    robot = RobotModel.from_urdf(massless_tip_urdf(tmp_path), "tool", "planar")
    with np.errstate(all="ignore"):
        results = simulate(swapped_models(setup, robot), setup.scenario.simulation, engine=ENGINE)
    status = results.status
    assert status.startswith("stopped at t = 0.000 s: the task Jacobian is singular: J Jᵀ has no inverse, so J⁺ "
                             "(eq. 4) does not exist. At the state where it stopped (q = [")  # the law's own words
    assert re.search(r"rad\), the task Jacobian is regular \(det\(J Jᵀ\) = 0\.\d+, smallest singular value 0\.\d+\), "
                     "but", status)
    assert ("but the mass matrices M (the plant's) and M̂ (the controller's known model) are singular: joint3 moves "
            "no inertia (M[joint3, joint3] = 0") in status
    assert status.endswith("Give every moving link a mass and an inertia in the URDF.")


def test_a_run_stopped_at_a_singular_jacobian_says_so_with_its_numbers():
    setup = build(paper_scenario("g1").replace(**{"simulation.horizon": 0.02}))
    plant = setup.system.plant
    stretched = plant.initial._replace(q=np.zeros(3), v=np.zeros(3))  # every link along x: rank 1
    system = replace(setup.system, plant=replace(plant, initial=stretched))
    status = simulate(system, setup.scenario.simulation, engine=ENGINE).status
    assert re.fullmatch(r"stopped at t = 0\.000 s: the task Jacobian is singular: J Jᵀ has no inverse, so J⁺ "
                        r"\(eq\. 4\) does not exist\. At the state where it stopped \(q = \[0\. 0\. 0\.\] rad\), "
                        r"the task Jacobian is singular \(det\(J Jᵀ\) = -?0, smallest singular value [0-9.e-]+\); "
                        r"the mass matrices M \(the plant's\) and M̂ \(the controller's known model\) are regular\.",
                        status), status


def test_a_horizon_that_is_not_a_whole_number_of_steps_is_refused_naming_the_nearest():
    """A run ends at its horizon or is refused: never a part-step, never a stretched one."""
    with pytest.raises(ParameterError, match=r"horizon = 1\.5 s is 1\.5 steps of .*dt = 1 s, not a whole number: "
                                             r"give 1 s \(1 step\) or 2 s \(2 steps\), or a step that divides it"):
        SimulationOptions(horizon=1.5, dt=1.0)
    with pytest.raises(ParameterError, match=r"give 0\.0015 s \(1 step\) or 0\.003 s \(2 steps\)"):
        SimulationOptions(horizon=0.00225, dt=0.0015)


def test_the_toolkits_own_horizons_are_whole_numbers_of_steps():
    """What the commands make of a horizon — a comparison's rates and laps, tune's steps, the
    step check's window — is a whole number of steps, so that none of them trips the rule."""
    from rled_redundant.compare.design import run_data
    from rled_redundant.engine.options import dividing_step, whole_steps

    base = paper_scenario("g1")
    period = 4 * np.pi  # the paper reference's
    for rate, horizon in ((2734.375, 4.0), (700.0, 4.0), (math.inf, 10 * period), (3000.0, 10 * period)):
        data = run_data(base, rate=rate, realism=None, mass=1.0, horizon=horizon, seed=1, n=3)["simulation"]
        options = SimulationOptions(**data)  # (refused if not whole)
        assert abs(options.horizon - horizon) <= 0.5 * options.dt + 1e-12
    assert whole_steps(0.0004, 1e-3) == 1e-3 and whole_steps(1.0, 3e-3) == pytest.approx(0.999)
    assert dividing_step(1.0, 3e-3) == pytest.approx(1.0 / 334) and dividing_step(2.0, 5e-4) == 5e-4
    SimulationOptions(horizon=20.0, dt=dividing_step(20.0, 3e-4))


@pytest.mark.slow  # (default run under 5 min on 2 cores: CI runs it with -m slow)
@pytest.mark.parametrize("log_every", [1, 2])
def test_the_step_check_window_is_whole_when_the_step_does_not_divide_a_second(monkeypatch, log_every):
    from rled_redundant.scenario import judge_run, judging

    # 1 s is 666.7 steps of 1.5 ms: the window is 667 steps (1.0005 s), and 1334 of dt/2; a run logged at
    # every step is its own window at dt (no rerun at dt)
    s = paper_scenario("g1").replace(**{"simulation.horizon": 1.2, "simulation.dt": 1.5e-3,
                                        "simulation.log_every": log_every})
    setup = build(s)
    res = simulate(setup.system, s.simulation, engine=ENGINE, config=setup.config)
    assert res.completed and res.final_time == pytest.approx(1.2)
    windows = []

    def recorded(system, options, **kwargs):
        windows.append((options.horizon, options.steps))
        return simulate(system, options, **kwargs)

    monkeypatch.setattr(judging, "simulate", recorded)
    judge_run(setup, res, engine=ENGINE, check_step=True)
    at_dt = [] if log_every == 1 else [(pytest.approx(1.0005), 667)]
    assert windows == [*at_dt, (pytest.approx(1.0005), 1334)]


@pytest.mark.parametrize("state, which", [
    ([1.0, 2.0, 3.0], None),
    ([1e308, 1e308, -5.0], None),     # finite entries whose sum overflows: no stop
    ([1e308, 1e308, np.nan], 2),      # the same with a NaN: the entry named
    ([0.0, -np.inf, 1.0], 1),
])
def test_the_step_check_stops_at_the_first_entry_that_is_not_finite(state, which):
    from rled_redundant.engine import loop

    s, status, value = np.array(state), np.zeros(loop.STATUS_SIZE, dtype=np.int64), np.zeros(1)
    with np.errstate(over="ignore"):  # as the loop runs (simulate: the state's overflow is said by the check)
        ok = loop.check(s, np.zeros(2), np.zeros((0, 4)), status, value)
    assert ok == (which is None)
    if which is not None:
        assert status[loop.STOP] == loop.NOT_FINITE and status[loop.WHICH] == which
        assert not np.isfinite(value[0])
