"""The DC motor bank of eqs. 9–10: its electrical response, limits and parameter checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import rk4_step

from rled_redundant.exceptions import ParameterError, StateSizeError
from rled_redundant.motors import (
    MotorParameters,
    apply_voltage_limit,
    current_rate,
    steady_state_voltage,
)


@pytest.fixture
def motors() -> MotorParameters:
    return MotorParameters(
        inductance=np.array([5.0, 0.5, 0.05]),
        resistance=np.array([1.0, 2.0, 0.5]),
        torque_constant=np.array([2.0, 1.0, 0.5]),
        back_emf_constant=np.array([0.2, 0.5, 0.1]),
    )


def integrate_current(p, current0, joint_velocity, voltage, disturbance, t_end, steps):
    dt = t_end / steps
    current = np.array(current0, dtype=float)
    f = lambda t, i: current_rate(p, i, joint_velocity, voltage, disturbance)  # noqa: E731
    for k in range(steps):
        current = rk4_step(f, k * dt, current, dt)
    return current


@pytest.mark.parametrize("joint_velocity", [np.zeros(3), np.array([1.5, -3.0, 10.0])])
@pytest.mark.parametrize("disturbance", [0.0, np.array([0.3, -0.2, 0.1])])
def test_steady_state_current(motors, joint_velocity, disturbance):
    voltage = np.array([12.0, -6.0, 3.0])
    expected = (voltage - motors.back_emf_constant * joint_velocity - disturbance) / motors.resistance
    tau_e = motors.inductance / motors.resistance
    current = integrate_current(motors, np.zeros(3), joint_velocity, voltage, disturbance,
                                t_end=40.0 * tau_e.max(), steps=3000)
    assert np.allclose(current, expected, rtol=1e-9, atol=1e-12)
    assert np.allclose(current_rate(motors, expected, joint_velocity, voltage, disturbance), 0.0, atol=1e-12)


def test_current_step_response_has_time_constant_l_over_r():
    p = MotorParameters.uniform(3, inductance=5.0, resistance=1.0, torque_constant=2.0, back_emf_constant=0.2)
    voltage = np.array([2.0, -1.0, 0.5])
    steady = voltage / p.resistance
    tau_e = float(p.inductance[0] / p.resistance[0])
    current = integrate_current(p, np.zeros(3), np.zeros(3), voltage, 0.0, t_end=tau_e, steps=2000)
    assert np.allclose(current, (1.0 - math.exp(-1.0)) * steady, rtol=1e-10)
    # and the same per motor when the time constants differ
    p2 = MotorParameters(inductance=np.array([0.2, 2.0]), resistance=np.array([4.0, 0.5]),
                         torque_constant=1.0, back_emf_constant=0.0)
    for j, tau_j in enumerate(p2.inductance / p2.resistance):
        current = integrate_current(p2, np.zeros(2), np.zeros(2), np.array([1.0, 1.0]), 0.0, t_end=tau_j, steps=2000)
        assert current[j] == pytest.approx((1.0 - math.exp(-1.0)) / p2.resistance[j], rel=1e-10)


def test_steady_state_voltage_is_the_inverse_of_eq_9(motors, rng):
    current, velocity = rng.normal(size=3), rng.normal(size=3)
    voltage = steady_state_voltage(motors, current, velocity)
    assert np.allclose(current_rate(motors, current, velocity, voltage), 0.0, atol=1e-14)


def test_voltage_limit_clips_and_reports():
    p = MotorParameters.uniform(3, inductance=1.0, resistance=1.0, torque_constant=1.0,
                                back_emf_constant=0.1, voltage_limit=24.0)
    applied, hit = apply_voltage_limit(p, np.array([30.0, -50.0, 10.0]))
    assert np.array_equal(applied, [24.0, -24.0, 10.0])
    assert hit.tolist() == [True, True, False]
    free = MotorParameters.uniform(3, inductance=1.0, resistance=1.0, torque_constant=1.0, back_emf_constant=0.1)
    applied, hit = apply_voltage_limit(free, np.array([300.0, -500.0, 10.0]))
    assert np.array_equal(applied, [300.0, -500.0, 10.0]) and not hit.any()


@pytest.mark.parametrize(
    ("label", "value", "message"),
    [
        ("inductance", [5.0, 0.0, 5.0], r"inductance L \[H\] must be positive, got \[5.0, 0.0, 5.0\]"),
        ("inductance", [5.0, -1.0, 5.0], r"inductance L \[H\] must be positive"),
        ("inductance", [5.0, np.nan, 5.0], r"inductance L \[H\] must be positive"),
        ("resistance", [1.0, 1.0, 0.0], r"resistance R \[Ω\] must be positive"),
        ("resistance", [-1.0, 1.0, 1.0], r"resistance R \[Ω\] must be positive"),
        ("torque_constant", [0.0, 1.0, 1.0], r"torque constant K_m \[N·m/A\] must be positive"),
        ("back_emf_constant", [-0.1, 0.0, 0.0], r"back-EMF constant k_v \[V·s/rad\] must be >= 0"),
        ("voltage_limit", [0.0, 1.0, 1.0], r"voltage_limit must be positive \(or None\)"),
        ("current_limit", [-1.0, 1.0, 1.0], r"current_limit must be positive \(or None\)"),
    ],
)
def test_invalid_parameters_are_refused(label, value, message):
    kwargs = dict(inductance=[5.0] * 3, resistance=[1.0] * 3, torque_constant=[2.0] * 3, back_emf_constant=[0.2] * 3)
    kwargs[label] = value
    with pytest.raises(ParameterError, match=message):
        MotorParameters(**kwargs)


def test_uniform_refuses_non_positive_values():
    with pytest.raises(ParameterError, match="inductance L"):
        MotorParameters.uniform(3, inductance=0.0, resistance=1.0, torque_constant=2.0, back_emf_constant=0.2)
    with pytest.raises(ParameterError, match="resistance R"):
        MotorParameters.uniform(3, inductance=5.0, resistance=-1.0, torque_constant=2.0, back_emf_constant=0.2)


def test_sizes_are_checked():
    with pytest.raises(ParameterError, match=r"resistance must be a scalar or have one entry per motor \(3\)"):
        MotorParameters(inductance=[1.0, 1.0, 1.0], resistance=[1.0, 1.0], torque_constant=1.0, back_emf_constant=0.0)
    with pytest.raises(ParameterError, match="at least one parameter as a vector"):
        MotorParameters(inductance=1.0, resistance=1.0, torque_constant=1.0, back_emf_constant=0.0)
    p = MotorParameters(inductance=1.0, resistance=[1.0, 2.0], torque_constant=1.0, back_emf_constant=0.0)
    assert p.n == 2 and np.array_equal(p.inductance, [1.0, 1.0])
    with pytest.raises(StateSizeError, match="2 motors but the arm has 3 joints"):
        p.check_size(3)


def test_parameters_are_frozen_and_comparable(motors):
    with pytest.raises(ValueError):
        motors.inductance[0] = 1.0  # read-only array
    same = MotorParameters(**{k: np.array(v) for k, v in motors.to_dict().items() if v is not None})
    assert same == motors
    hotter = motors.scaled(resistance=1.1)
    assert np.allclose(hotter.resistance, 1.1 * motors.resistance) and hotter != motors
    limited = motors.with_limits(voltage_limit=48.0, current_limit=[5.0, 5.0, 5.0])
    assert np.array_equal(limited.voltage_limit, [48.0] * 3) and np.array_equal(limited.current_limit, [5.0] * 3)


def test_motors_sized_from_limits_reach_them():
    effort, velocity = np.array([40.0, 20.0, 10.0]), np.array([4.0, 4.0, 8.0])
    p = MotorParameters.sized_from_limits(effort, velocity, supply_voltage=48.0, peak_current=10.0,
                                          electrical_time_constant=0.002)
    assert np.allclose(p.torque_constant * 10.0, effort)
    # the peak current is reachable at full speed from the supply
    assert np.allclose(steady_state_voltage(p, np.full(3, 10.0), velocity), 48.0)
    assert np.allclose(p.inductance / p.resistance, 0.002)
    with pytest.raises(ParameterError, match="positive effort and velocity"):
        MotorParameters.sized_from_limits([40.0, 0.0], [1.0, 1.0])
