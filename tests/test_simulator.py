"""The simulator: RK4 of plant and controller states together, the sampled (zero-order
hold) mode, decimated logs, and runs that stop with a reason and keep what they had."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rled_redundant.controllers import ControlOutput, StateLayout
from rled_redundant.exceptions import ParameterError, SimulationDiverged
from rled_redundant.model import RobotModel
from rled_redundant.plant import RLEDPlant
from rled_redundant.scenario import build, paper_scenario
from rled_redundant.simulator import SimulationOptions, simulate


@pytest.fixture(scope="module")
def arm() -> RobotModel:
    return RobotModel.from_urdf("planar_3r", gravity=(0.0, 0.0, -9.81))


class DecayingPD:
    """A torque-level PD controller with one state z, ż = −λ z, and a command that can go bad."""

    output_kind = "torque"

    def __init__(self, kp=20.0, kd=5.0, lam=3.0, bad_after=math.inf):
        self.kp, self.kd, self.lam, self.bad_after = kp, kd, lam, bad_after
        self.layout = StateLayout(z=(1,))
        self.calls = []

    def initial_state(self, t=0.0, q=None, v=None, current=None):
        return np.array([2.0])

    def evaluate(self, t, q, v, current, zc, want_signals=False):
        self.calls.append(t)
        tau = -self.kp * q - self.kd * v
        if t > self.bad_after:
            tau = tau * np.nan
        signals = {"z": zc.copy(), "t_eval": t} if want_signals else None
        return ControlOutput(tau, np.array([-self.lam * zc[0]]), signals)

    def lyapunov(self, signals, M, inductance, zc):
        return float(zc[0] ** 2)

    def to_dict(self):
        return {"kind": "pd"}


def test_controller_states_are_integrated_by_rk4_with_the_plant(arm):
    plant = RLEDPlant(arm)
    ctrl = DecayingPD()
    x0 = plant.initial_state([0.3, -0.2, 0.5])
    res = simulate(plant, ctrl, x0, SimulationOptions(horizon=1.0, dt=0.01))
    assert res.completed
    assert res.t.shape == (101,)
    np.testing.assert_allclose(res.t, np.arange(101) * 0.01, atol=1e-12)
    # ż = −3z from z(0) = 2: RK4's relative error at λ dt = 0.03 stays below 1e-7 over 1 s
    np.testing.assert_allclose(res["z"][:, 0], 2.0 * np.exp(-3.0 * res.t), rtol=1e-7)
    np.testing.assert_allclose(res["lyapunov"], res["z"][:, 0] ** 2, rtol=1e-14)
    np.testing.assert_allclose(res["tau"], -20.0 * res["q"] - 5.0 * res["v"], atol=1e-12)
    assert np.abs(res["q"][-1]).max() < 0.2 * np.abs(res["q"][0]).max()  # the PD brings the arm home (0.08)
    assert res.config["simulation"]["dt"] == 0.01


def test_a_run_matches_our_own_rk4_of_the_plant(arm):
    plant = RLEDPlant(arm)
    ctrl = DecayingPD()
    x0 = plant.initial_state([0.3, -0.2, 0.5], [0.1, 0.0, -0.2])
    res = simulate(plant, ctrl, x0, SimulationOptions(horizon=0.2, dt=0.01))

    def f(t, s):
        x, z = s[:6], s[6:]
        tau = -20.0 * x[:3] - 5.0 * x[3:]
        return np.concatenate([plant.derivative(t, x, tau), -3.0 * z])

    s = np.concatenate([x0, [2.0]])
    for k in range(20):
        t, dt = 0.01 * k, 0.01
        k1 = f(t, s)
        k2 = f(t + dt / 2, s + dt / 2 * k1)
        k3 = f(t + dt / 2, s + dt / 2 * k2)
        k4 = f(t + dt, s + dt * k3)
        s = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(res["q"][-1], s[:3], atol=1e-13)
    np.testing.assert_allclose(res["v"][-1], s[3:6], atol=1e-12)


def test_sampled_controller_holds_its_command(arm):
    plant = RLEDPlant(arm)
    ctrl = DecayingPD(kp=2.0, kd=0.3)
    x0 = plant.initial_state([0.3, -0.2, 0.5])
    period, dt = 5, 0.002
    res = simulate(plant, ctrl, x0, SimulationOptions(horizon=0.5, dt=dt, control_period=period))
    assert res.completed, res.status
    # evaluated once per period, and the logged command is the one of the last sample
    assert len(ctrl.calls) == 250 // period + 1
    for k in range(res.t.size):
        ks = k - k % period
        np.testing.assert_allclose(res["tau"][k], -2.0 * res["q"][ks] - 0.3 * res["v"][ks], atol=1e-12)
        assert res["t_eval"][k] == pytest.approx(res.t[ks])
    # its state advances by forward Euler over each period: z_j = (1 − λ P dt)^j z(0)
    samples = res["z"][::period, 0]
    np.testing.assert_allclose(samples, 2.0 * (1 - 3.0 * period * dt) ** np.arange(samples.size), rtol=1e-12)


def test_log_every_decimates_without_changing_the_run(arm):
    plant = RLEDPlant(arm)
    x0 = plant.initial_state([0.3, -0.2, 0.5])
    full = simulate(plant, DecayingPD(), x0, SimulationOptions(horizon=0.5, dt=0.01))
    every = simulate(plant, DecayingPD(), x0, SimulationOptions(horizon=0.5, dt=0.01, log_every=7))
    assert every.t.size == 50 // 7 + 1
    np.testing.assert_allclose(every.t, full.t[::7], atol=1e-12)
    for name in ("q", "v", "tau", "z"):
        np.testing.assert_array_equal(every[name], full[name][::7])


def test_a_non_finite_command_stops_the_run_and_keeps_the_samples_before(arm):
    plant = RLEDPlant(arm)
    x0 = plant.initial_state([0.3, -0.2, 0.5])
    res = simulate(plant, DecayingPD(bad_after=0.1), x0, SimulationOptions(horizon=1.0, dt=0.01))
    assert not res.completed
    assert res.status.startswith("diverged at t = ")
    assert "plant state is no longer finite" in res.status
    assert 0.1 <= res.final_time < 0.2
    for name, values in res.signals.items():
        assert values.shape[0] == res.t.size, name
    good = res.t <= 0.1 + 1e-12
    assert np.all(np.isfinite(res["q"][good]))


def test_progress_reports_fractions(arm):
    plant = RLEDPlant(arm)
    seen = []
    simulate(plant, DecayingPD(), plant.initial_state([0.3, -0.2, 0.5]), SimulationOptions(horizon=0.5, dt=0.01),
             progress=seen.append)
    assert seen and all(0.0 <= a < b <= 1.0 for a, b in zip(seen, seen[1:]))
    assert seen[-1] > 0.95


@pytest.fixture(scope="module")
def offset_scenario():
    """The paper's g1 case from rest, 5 cm off the path: ‖e‖ rises to 7.5 cm and the current
    to about 4 A within 0.2 s (test_controllers.py)."""
    return paper_scenario("g1", start="rest_offset").replace(**{"simulation.horizon": 1.0})


@pytest.mark.parametrize(
    ("limit", "reason", "bad"),
    [
        ({"max_task_error": 0.06}, "the task error reached", lambda r: np.linalg.norm(r["e"], axis=1) > 0.06),
        ({"max_current": 1.0}, "a motor current reached", lambda r: np.abs(r["I"]).max(axis=1) > 1.0),
        ({"max_joint_velocity": 0.1}, "a joint velocity reached", lambda r: np.abs(r["v"]).max(axis=1) > 0.1),
    ],
)
def test_a_run_leaving_its_bounds_stops_with_the_reason(offset_scenario, limit, reason, bad):
    s = offset_scenario.replace(**{f"simulation.{k}": v for k, v in limit.items()})
    setup = build(s)
    res = simulate(setup.plant, setup.controller, setup.x0, s.simulation, config=setup.config)
    assert reason in res.status, res.status
    assert f"(limit {next(iter(limit.values())):g})" in res.status
    assert 0.0 < res.final_time < 1.0
    assert f"diverged at t = {res.final_time:.3f} s" in res.status
    for name, values in res.signals.items():
        assert values.shape[0] == res.t.size, name
    over = bad(res)
    assert over[-1] and not over[:-1].any()  # it stops at the first sample past the bound
    assert res.config["simulation"] == {**res.config["simulation"], **limit}


def test_raise_on_divergence_attaches_the_results(offset_scenario):
    s = offset_scenario.replace(**{"simulation.max_task_error": 0.06, "simulation.raise_on_divergence": True})
    setup = build(s)
    with pytest.raises(SimulationDiverged, match="the task error reached") as info:
        simulate(setup.plant, setup.controller, setup.x0, s.simulation)
    res = info.value.results
    assert not res.completed and res.t.size > 1
    assert np.linalg.norm(res["e"][-1]) > 0.06


def test_the_paper_scenario_runs_sampled(offset_scenario):
    # The command filter's state is updated by forward Euler once per period: stable only for
    # P dt < 2 τ, so τ = 10 ms here (paper.toml's 1 ms allows P = 1 only at dt = 1 ms).
    s = offset_scenario.replace(**{"simulation.horizon": 0.1, "controller.feedforward": "filter",
                                   "controller.filter_time_constant": 0.01})
    setup = build(s)
    cont = simulate(setup.plant, setup.controller, setup.x0, s.simulation)
    sampled = simulate(setup.plant, setup.controller, setup.x0, SimulationOptions(horizon=0.1, control_period=2))
    assert cont.completed and sampled.completed, sampled.status
    assert np.all(sampled["U"][1::2] == sampled["U"][0:-1:2])  # held over each period of two steps
    assert np.abs(sampled["q"][-1] - cont["q"][-1]).max() < 1e-4  # a 2 ms hold barely changes 0.1 s


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"horizon": 0.0}, "must be positive"),
        ({"dt": -1e-3}, "must be positive"),
        ({"horizon": 1e-3, "dt": 1e-2}, "longer than the horizon"),
        ({"log_every": 0}, ">= 1 step"),
        ({"control_period": 0}, ">= 1 step"),
    ],
)
def test_invalid_options_are_refused(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        SimulationOptions(**kwargs)


def test_steps():
    assert SimulationOptions(horizon=2.0, dt=1e-3).steps == 2000
    assert SimulationOptions(horizon=0.3, dt=0.1).steps == 3


def test_controller_and_plant_must_agree_on_what_drives_the_arm(arm):
    setup = build(paper_scenario("g1").replace(**{"simulation.horizon": 0.01}))
    torque_plant = RLEDPlant(arm)
    with pytest.raises(ParameterError, match="outputs motor voltages but the plant has no motors"):
        simulate(torque_plant, setup.controller, torque_plant.initial_state(setup.x0[:3]))
    with pytest.raises(ParameterError, match="outputs torques but the plant is driven by voltages"):
        simulate(setup.plant, DecayingPD(), setup.x0)


def test_a_sampled_controller_too_slow_for_its_command_filter_is_refused():
    """Forward Euler of the filter state between samples diverges for T ≥ 2τ_f (it did: 2.4 kA
    at 26 ms with period 2 ms and τ_f = 1 ms); the simulator says so before running."""
    from rled_redundant.exceptions import ParameterError
    from rled_redundant.scenario import build, paper_scenario
    from rled_redundant.simulator import SimulationOptions, simulate

    setup = build(paper_scenario("g1").replace(**{"simulation.horizon": 0.01}))
    assert setup.controller.max_sample_period == pytest.approx(2e-3)
    with pytest.raises(ParameterError, match="twice the command filter"):
        simulate(setup.plant, setup.controller, setup.x0,
                 SimulationOptions(horizon=0.01, dt=1e-3, control_period=2))
    res = simulate(setup.plant, setup.controller, setup.x0, SimulationOptions(horizon=0.01, dt=1e-3, control_period=1))
    assert res.completed


class _Unfused:
    """The same controller seen without its fused step: the simulator then calls evaluate()
    and the plant's derivative() from Python, as for any controller."""

    fused_step = None

    def __init__(self, controller):
        self._controller = controller

    def __getattr__(self, name):
        return getattr(self._controller, name)


@pytest.mark.parametrize(("case", "controller"), [("g1", "proposed"), ("g2", "proposed"), ("g3", "baseline")])
def test_the_fused_stage_is_evaluate_and_derivative_exactly(case, controller):
    # The fused stage calls the same compiled laws (the controller's step, the plant's rate, ABA)
    # without the Python wrappers; the runs agree bit for bit, signals and Lyapunov function included.
    s = paper_scenario(case, controller).replace(**{"simulation.horizon": 0.05})
    setup = build(s)
    assert setup.controller.fused_step is not None
    fused = simulate(setup.plant, setup.controller, setup.x0, s.simulation)
    plain = simulate(setup.plant, _Unfused(setup.controller), setup.x0, s.simulation)
    assert fused.completed and plain.completed
    assert set(fused.signals) == set(plain.signals)
    for name in fused.signals:
        np.testing.assert_array_equal(fused[name], plain[name], err_msg=name)
