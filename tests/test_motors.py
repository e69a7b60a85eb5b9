"""The DC motor bank of eqs. 9–10: its electrical response (eq. 9 integrated), the motors a
MotorSpec makes for an arm (limits, known model, sizing from the URDF) and its checks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import rk4_step

from rled_redundant.exceptions import ParameterError, ScenarioError
from rled_redundant.model import RobotModel
from rled_redundant.motors import (
    KNOWN_SCALE_KEYS,
    Motors,
    MotorSpec,
    current_rate,
    known_motor_values,
    motor_values,
    sized_from_limits,
    static_voltage,
)
from rled_redundant.urdf import PAPER_3R


@pytest.fixture(scope="module")
def arm() -> RobotModel:
    return RobotModel.from_urdf("planar_3r")


def bank(inductance, resistance, torque_constant, back_emf_constant, n=None) -> Motors:
    """Motors as the laws read them, without limits."""
    n = n or np.size(inductance)
    full = lambda x: np.broadcast_to(np.asarray(x, dtype=float), (n,)).copy()  # noqa: E731
    return Motors(full(inductance), full(resistance), full(torque_constant), full(back_emf_constant),
                  np.full(n, math.inf), np.full(n, math.inf))


@pytest.fixture
def motors() -> Motors:
    return bank([5.0, 0.5, 0.05], [1.0, 2.0, 0.5], [2.0, 1.0, 0.5], [0.2, 0.5, 0.1])


def integrate_current(m, current0, joint_velocity, voltage, disturbance, t_end, steps):
    dt = t_end / steps
    current = np.array(current0, dtype=float)
    disturbance = np.broadcast_to(np.asarray(disturbance, dtype=float), current.shape)
    f = lambda t, i: current_rate(m, i, joint_velocity, voltage, disturbance)  # noqa: E731
    for k in range(steps):
        current = rk4_step(f, k * dt, current, dt)
    return current


def test_current_rate_is_eq_9(motors, rng):
    """L İ = U − R I − k_v q̇ − K_d, written out."""
    for _ in range(5):
        current, velocity, voltage, K_d = (rng.normal(size=3) for _ in range(4))
        expected = (voltage - motors.resistance * current - motors.back_emf_constant * velocity - K_d) \
            / motors.inductance
        np.testing.assert_allclose(current_rate(motors, current, velocity, voltage, K_d), expected, rtol=1e-14)


@pytest.mark.parametrize("joint_velocity", [np.zeros(3), np.array([1.5, -3.0, 10.0])])
@pytest.mark.parametrize("disturbance", [0.0, np.array([0.3, -0.2, 0.1])])
def test_steady_state_current(motors, joint_velocity, disturbance):
    voltage = np.array([12.0, -6.0, 3.0])
    expected = (voltage - motors.back_emf_constant * joint_velocity - disturbance) / motors.resistance
    tau_e = motors.inductance / motors.resistance
    current = integrate_current(motors, np.zeros(3), joint_velocity, voltage, disturbance,
                                t_end=40.0 * tau_e.max(), steps=3000)
    assert np.allclose(current, expected, rtol=1e-9, atol=1e-12), "I after 40 L/R vs (U − k_v q̇ − K_d)/R"
    rest = current_rate(motors, expected, joint_velocity, voltage, np.broadcast_to(disturbance, (3,)))
    assert np.allclose(rest, 0.0, atol=1e-12)


def test_current_step_response_has_time_constant_l_over_r():
    m = bank(5.0, 1.0, 2.0, 0.2, n=3)
    voltage = np.array([2.0, -1.0, 0.5])
    steady = voltage / m.resistance
    tau_e = float(m.inductance[0] / m.resistance[0])
    current = integrate_current(m, np.zeros(3), np.zeros(3), voltage, 0.0, t_end=tau_e, steps=2000)
    assert np.allclose(current, (1.0 - math.exp(-1.0)) * steady, rtol=1e-10), "I(L/R) = (1 − 1/e) U/R"
    # and the same per motor when the time constants differ
    m2 = bank([0.2, 2.0], [4.0, 0.5], 1.0, 0.0)
    for j, tau_j in enumerate(m2.inductance / m2.resistance):
        current = integrate_current(m2, np.zeros(2), np.zeros(2), np.array([1.0, 1.0]), 0.0, t_end=tau_j, steps=2000)
        assert current[j] == pytest.approx((1.0 - math.exp(-1.0)) / m2.resistance[j], rel=1e-10)


def test_static_voltage_is_the_inverse_of_eq_9(motors, rng):
    current, velocity = rng.normal(size=3), rng.normal(size=3)
    voltage = static_voltage(motors, current, velocity)
    np.testing.assert_allclose(voltage, motors.resistance * current + motors.back_emf_constant * velocity, rtol=1e-15)
    assert np.allclose(current_rate(motors, current, velocity, voltage, np.zeros(3)), 0.0, atol=1e-14)


def test_motor_values_for_the_arm(arm):
    """One number for all, or one per joint; limits infinite when off."""
    m = motor_values(MotorSpec(inductance=[5.0, 4.0, 3.0], resistance=1.5), arm)
    assert isinstance(m, Motors)
    np.testing.assert_array_equal(m.inductance, [5.0, 4.0, 3.0])
    np.testing.assert_array_equal(m.resistance, [1.5] * 3)
    np.testing.assert_array_equal(m.torque_constant, [2.0] * 3)   # the defaults: the paper's motors
    np.testing.assert_array_equal(m.back_emf_constant, [0.2] * 3)
    np.testing.assert_array_equal(m.voltage_limit, [math.inf] * 3)
    np.testing.assert_array_equal(m.current_limit, [math.inf] * 3)
    limited = motor_values(MotorSpec(voltage_limit=48.0, current_limit=[5.0, 6.0, 7.0]), arm)
    np.testing.assert_array_equal(limited.voltage_limit, [48.0] * 3)
    np.testing.assert_array_equal(limited.current_limit, [5.0, 6.0, 7.0])


def test_known_motors_are_the_true_ones_times_known_scale(arm):
    spec = MotorSpec(inductance=[5.0, 4.0, 3.0], voltage_limit=24.0,
                     known_scale={"inductance": 0.9, "resistance": [1.1, 1.2, 1.3], "back_emf_constant": 1.05})
    true, known = motor_values(spec, arm), known_motor_values(spec, arm)
    np.testing.assert_allclose(known.inductance, 0.9 * true.inductance, rtol=1e-15)
    np.testing.assert_allclose(known.resistance, [1.1, 1.2, 1.3] * true.resistance, rtol=1e-15)
    np.testing.assert_array_equal(known.torque_constant, true.torque_constant)  # not scaled: 1
    np.testing.assert_allclose(known.back_emf_constant, 1.05 * true.back_emf_constant, rtol=1e-15)
    # the controller's model has no drive limits
    np.testing.assert_array_equal(known.voltage_limit, [math.inf] * 3)
    np.testing.assert_array_equal(true.voltage_limit, [24.0] * 3)
    assert set(KNOWN_SCALE_KEYS) == {"inductance", "resistance", "torque_constant", "back_emf_constant"}


@pytest.mark.parametrize(
    ("label", "value", "message"),
    [
        ("inductance", [5.0, 0.0, 5.0], r"motors.inductance = \[5.0, 0.0, 5.0\] \[H\]: every entry must be positive"),
        ("inductance", [5.0, -1.0, 5.0], r"motors.inductance = .* \[H\]"),
        ("inductance", [5.0, math.nan, 5.0], r"motors.inductance = .* must be positive and finite"),
        ("resistance", [1.0, 1.0, 0.0], r"motors.resistance = .* \[Ω\]: every entry must be positive"),
        ("resistance", -1.0, r"motors.resistance = -1.0 \[Ω\]"),
        ("torque_constant", [0.0, 1.0, 1.0], r"motors.torque_constant = .* \[N·m/A\]"),
        ("back_emf_constant", [-0.1, 0.0, 0.0], r"motors.back_emf_constant = .* \[V·s/rad\]: every entry must be >= 0"),
        ("voltage_limit", [0.0, 1.0, 1.0], r"motors.voltage_limit = .* \[V\]: every entry must be positive"),
        ("current_limit", [-1.0, 1.0, 1.0], r"motors.current_limit = .* \[A\]"),
        ("supply_voltage", 0.0, r"motors.supply_voltage = 0.0 \[V\]"),
        ("inductance", "5 H", r"motors.inductance = '5 H': a string is not a number"),
        ("size_from_urdf", 1, "motors.size_from_urdf = 1: give true or false"),
        ("known_scale", {"inductance": 0.0}, r"motors.known_scale.inductance = 0.0: every entry must be positive"),
        ("known_scale", {"friction": 1.0}, r"motors.known_scale has unknown keys \['friction'\]"),
        ("known_scale", 0.9, r"motors.known_scale must be a table"),
    ],
)
def test_invalid_parameters_are_refused_naming_the_key(label, value, message):
    with pytest.raises(ParameterError, match=message):
        MotorSpec.from_table({label: value}, "motors")


def test_unknown_keys_are_refused_listing_those_it_takes():
    with pytest.raises(ScenarioError, match=r"Unknown key\(s\) motors.inductanse; \[motors\] takes: .*inductance"):
        MotorSpec.from_table({"inductanse": 5.0}, "motors")


def test_sizes_are_checked_against_the_arm(arm):
    with pytest.raises(ParameterError, match=r"motors.resistance has shape \(2,\) but needs \(3,\)"):
        motor_values(MotorSpec(resistance=[1.0, 1.0]), arm)
    with pytest.raises(ParameterError, match=r"motors.current_limit has shape \(4,\) but needs \(3,\)"):
        motor_values(MotorSpec(current_limit=[1.0] * 4), arm)
    with pytest.raises(ParameterError, match=r"motors.known_scale.resistance has shape \(2,\)"):
        known_motor_values(MotorSpec(known_scale={"resistance": [1.0, 1.1]}), arm)


def test_parameters_are_frozen_and_comparable():
    spec = MotorSpec(inductance=[5.0, 4.0, 3.0])
    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.inductance = 1.0
    assert MotorSpec(inductance=(5.0, 4.0, 3.0)) == spec
    hotter = spec.replace(resistance=1.1)
    assert hotter.resistance == 1.1 and hotter != spec
    with pytest.raises(ParameterError, match="resistance"):
        spec.replace(resistance=0.0)  # checked again


def test_motors_sized_from_limits_reach_them():
    effort, velocity = np.array([40.0, 20.0, 10.0]), np.array([4.0, 4.0, 8.0])
    c = sized_from_limits(effort, velocity, supply_voltage=48.0, peak_current=10.0, electrical_time_constant=0.002)
    m = bank(c["inductance"], c["resistance"], c["torque_constant"], c["back_emf_constant"])
    np.testing.assert_allclose(m.torque_constant * 10.0, effort, rtol=1e-15)  # the peak current gives the effort
    # the peak current is reachable at full speed from the supply
    np.testing.assert_allclose(static_voltage(m, np.full(3, 10.0), velocity), 48.0, rtol=1e-14)
    np.testing.assert_allclose(m.inductance / m.resistance, 0.002, rtol=1e-14)
    assert np.all(m.back_emf_constant * velocity <= 24.0 + 1e-12)  # k_v q̇_max ≤ U_s / 2
    np.testing.assert_allclose(m.back_emf_constant, np.minimum(m.torque_constant, 24.0 / velocity), rtol=1e-15)
    with pytest.raises(ParameterError, match="positive effort and velocity"):
        sized_from_limits([40.0, 0.0], [1.0, 1.0], supply_voltage=48.0, peak_current=10.0,
                          electrical_time_constant=0.002)


def test_size_from_urdf_uses_the_arms_limits(arm):
    spec = MotorSpec(size_from_urdf=True, supply_voltage=24.0, peak_current=8.0, inductance=123.0)
    m = motor_values(spec, arm)
    np.testing.assert_allclose(m.torque_constant, PAPER_3R.effort_limit / 8.0, rtol=1e-15)
    np.testing.assert_allclose(static_voltage(m, np.full(3, 8.0), np.full(3, PAPER_3R.velocity_limit)), 24.0,
                               rtol=1e-14)
    assert not np.any(m.inductance == 123.0)  # the constants given are not used
    known = known_motor_values(spec.replace(known_scale={"torque_constant": 0.5}), arm)
    np.testing.assert_allclose(known.torque_constant, 0.5 * m.torque_constant, rtol=1e-15)
