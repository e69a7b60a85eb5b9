"""The RLED plant: eqs. 6, 9, 10 against closed form, energy balances, drive limits, friction, disturbances."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import paper_3r_gravity, paper_3r_mass_matrix, rk4_step

from rled_redundant.exceptions import ParameterError, StateSizeError
from rled_redundant.model import GRAVITY_ALONG_AXES, GRAVITY_IN_PLANE, RobotModel
from rled_redundant.motors import MotorParameters
from rled_redundant.plant import (
    PAPER_TORQUE_DISTURBANCE,
    Disturbance,
    Friction,
    FrictionKind,
    RLEDPlant,
)


@pytest.fixture(scope="module")
def vertical() -> RobotModel:
    return RobotModel.from_urdf("planar_3r", gravity=GRAVITY_IN_PLANE)


@pytest.fixture(scope="module")
def horizontal() -> RobotModel:
    return RobotModel.from_urdf("planar_3r", gravity=GRAVITY_ALONG_AXES)


def paper_motors(**limits) -> MotorParameters:
    return MotorParameters.uniform(3, inductance=5.0, resistance=1.0, torque_constant=2.0,
                                   back_emf_constant=0.2, **limits)


def simulate(plant: RLEDPlant, x0: np.ndarray, u_of_t, t_end: float, dt: float):
    steps = int(round(t_end / dt))
    xs = np.empty((steps + 1, x0.size))
    xs[0] = x0
    f = lambda t, x: plant.derivative(t, x, u_of_t(t))  # noqa: E731
    for k in range(steps):
        xs[k + 1] = rk4_step(f, k * dt, xs[k], dt)
    return np.arange(steps + 1) * dt, xs


def time_derivative(series: np.ndarray, dt: float) -> np.ndarray:
    """Fourth-order central differences at the interior samples ``series[2:-2]``."""
    return (-series[4:] + 8 * series[3:-1] - 8 * series[1:-3] + series[:-4]) / (12 * dt)


def test_derivative_matches_eqs_6_9_10_in_closed_form(vertical, paper_arm, rng):
    friction = Friction(coulomb=0.5, viscous=0.3)
    voltage_disturbance = Disturbance(frequencies=[3.0], sine=[[0.1], [0.2], [0.0]], cosine=[[0.0], [0.05], [0.3]])
    motors = paper_motors()
    plant = RLEDPlant(vertical, motors, friction=friction, torque_disturbance=PAPER_TORQUE_DISTURBANCE,
                      voltage_disturbance=voltage_disturbance)
    for _ in range(5):
        q, v, current = rng.uniform(-np.pi, np.pi, 3), rng.normal(size=3), rng.normal(size=3)
        u = 10 * rng.normal(size=3)
        t = rng.uniform(0, 10)
        xdot = plant.derivative(t, plant.initial_state(q, v, current), u)
        b1, b2 = 0.5, 0.3
        F = (b1 + b2 * np.linalg.norm(v)) * v / np.sqrt(v @ v + friction.smoothing**2)
        Td = np.array([4 * np.cos(2 * t), np.sin(t) + np.cos(2 * t), 2 * np.sin(t)])  # eq. 47
        Kd = np.array([0.1 * np.sin(3 * t), 0.2 * np.sin(3 * t) + 0.05 * np.cos(3 * t), 0.3 * np.cos(3 * t)])
        rhs = 2.0 * current - paper_arm.coriolis_matrix(q, v) @ v - paper_3r_gravity(paper_arm, q) - F - Td
        qdd = np.linalg.solve(paper_3r_mass_matrix(paper_arm, q), rhs)
        idot = (u - 1.0 * current - 0.2 * v - Kd) / 5.0
        assert np.allclose(xdot[:3], v, rtol=0, atol=0)
        assert np.allclose(xdot[3:6], qdd, rtol=1e-9, atol=1e-9)
        assert np.allclose(xdot[6:], idot, rtol=1e-12, atol=1e-12)
        assert np.allclose(plant.torque(plant.initial_state(q, v, current)), 2.0 * current)


def test_torque_driven_plant_is_the_same_arm_without_motors(vertical, paper_arm, rng):
    plant = RLEDPlant(vertical, None)
    assert not plant.electric and plant.nx == 6
    q, v, tau = rng.uniform(-1, 1, 3), rng.normal(size=3), rng.normal(size=3)
    xdot = plant.derivative(0.0, plant.initial_state(q, v), tau)
    rhs = tau - paper_arm.coriolis_matrix(q, v) @ v - paper_3r_gravity(paper_arm, q)
    assert np.allclose(xdot, np.concatenate([v, np.linalg.solve(paper_3r_mass_matrix(paper_arm, q), rhs)]), rtol=1e-9)


def test_power_balance_without_gravity_friction_or_disturbance(horizontal, paper_arm):
    """d/dt(½ q̇ᵀMq̇) = q̇ᵀτ along a trajectory driven by a varying torque."""
    plant = RLEDPlant(horizontal, None)
    torque = lambda t: np.array([2.0 * np.sin(3 * t), np.cos(2 * t) - 0.5, 0.8 * np.sin(t + 1)])  # noqa: E731
    dt = 1e-3
    t, xs = simulate(plant, plant.initial_state([0.3, -0.4, 0.9], [0.5, -1.0, 2.0]), torque, 1.0, dt)
    q, v = xs[:, :3], xs[:, 3:]
    kinetic = np.array([0.5 * vk @ paper_arm.mass_matrix(qk) @ vk for qk, vk in zip(q, v)])
    power = np.array([vk @ torque(tk) for tk, vk in zip(t, v)])
    scale = np.abs(power).max()
    assert scale > 1.0  # the test means something
    assert np.abs(time_derivative(kinetic, dt) - power[2:-2]).max() < 1e-8 * scale
    # and in integral form, ΔT = ∫ q̇ᵀτ dt (Simpson's rule over the 1000 steps)
    work = dt / 3 * (power[0] + 4 * power[1:-1:2].sum() + 2 * power[2:-1:2].sum() + power[-1])
    assert kinetic[-1] - kinetic[0] == pytest.approx(work, rel=1e-9)


def test_electromechanical_power_balance(horizontal, paper_arm):
    """d/dt(½ q̇ᵀMq̇ + ½ IᵀLI) = IᵀU − IᵀRI + q̇ᵀ(K_m − k_v)I.

    Eqs. 6, 9 and 10 exchange power correctly between the arm and the motors.
    """
    motors = paper_motors()
    plant = RLEDPlant(horizontal, motors)
    voltage = lambda t: np.array([2.0 + np.sin(5 * t), -1.0, 0.5 * np.cos(3 * t)])  # noqa: E731
    dt = 1e-3
    t, xs = simulate(plant, plant.initial_state([0.3, -0.4, 0.9], [0.2, 0.0, -0.3], [0.5, -0.2, 0.1]), voltage, 1.0, dt)
    q, v, current = xs[:, :3], xs[:, 3:6], xs[:, 6:]
    L, R, Km, kv = motors.inductance, motors.resistance, motors.torque_constant, motors.back_emf_constant
    energy = np.array([0.5 * vk @ paper_arm.mass_matrix(qk) @ vk + 0.5 * ik @ (L * ik)
                       for qk, vk, ik in zip(q, v, current)])
    power = np.array([ik @ voltage(tk) - ik @ (R * ik) + vk @ ((Km - kv) * ik)
                      for tk, vk, ik in zip(t, v, current)])
    assert np.abs(time_derivative(energy, dt) - power[2:-2]).max() < 1e-8 * np.abs(power).max()


def test_energy_is_conserved_under_gravity_without_torque(vertical, paper_arm):
    """T + V stays constant up to the integrator's error, which shrinks as dt⁴ (RK4)."""
    plant = RLEDPlant(vertical, None)
    x0 = plant.initial_state([0.2, 0.5, -0.3], [0.0, 1.0, -1.0])
    drift = []
    for dt in (2e-3, 1e-3):
        _, xs = simulate(plant, x0, lambda t: np.zeros(3), 1.0, dt)
        q, v = xs[:, :3], xs[:, 3:]
        kinetic = np.array([0.5 * vk @ paper_arm.mass_matrix(qk) @ vk for qk, vk in zip(q, v)])
        energy = kinetic + np.array([paper_arm.potential(qk) for qk in q])
        assert kinetic.max() > 50.0  # the arm really falls
        drift.append(np.abs(energy - energy[0]).max() / kinetic.max())
    assert drift[1] < 1e-7
    assert drift[0] / drift[1] > 10.0  # fourth order: 16 in the limit


def test_friction_dissipates_energy(horizontal, paper_arm):
    plant = RLEDPlant(horizontal, None, friction=Friction(coulomb=0.2, viscous=0.5))
    _, xs = simulate(plant, plant.initial_state([0.2, 0.5, -0.3], [1.0, 1.0, -1.0]), lambda t: np.zeros(3), 1.0, 2e-3)
    kinetic = np.array([0.5 * x[3:] @ paper_arm.mass_matrix(x[:3]) @ x[3:] for x in xs])
    assert np.all(np.diff(kinetic) < 0.0)


def test_current_does_not_grow_past_its_limit(horizontal):
    limit = 1.0
    plant = RLEDPlant(horizontal, paper_motors(current_limit=limit))
    voltage = np.array([20.0, -20.0, 0.5])
    dt = 1e-3
    _, xs = simulate(plant, plant.initial_state(np.zeros(3)), lambda t: voltage, 0.6, dt)
    current = xs[:, 6:]
    max_rate = np.abs(voltage).max() / 5.0  # |İ| ≤ |U| / L while the back-EMF is small
    assert np.abs(current).max() <= limit + dt * max_rate  # at most one step past the limit
    hit = np.abs(current[:, :2]) >= limit
    first = np.argmax(hit.all(axis=1))
    assert first > 0 and hit[first:].all()
    assert np.array_equal(current[first:, :2], np.broadcast_to(current[first, :2], current[first:, :2].shape))
    assert np.abs(current[:, 2]).max() < 0.5 * limit
    v_hit, c_hit = plant.limits_hit(xs[-1], voltage)
    assert c_hit.tolist() == [True, True, False] and not v_hit.any()
    # the limit only stops growth: a reversed voltage brings the current back
    back = plant.derivative(0.0, xs[-1], -voltage)
    assert back[6] < 0.0 and back[7] > 0.0


def test_voltage_is_clipped_to_the_supply(horizontal, rng):
    plant = RLEDPlant(horizontal, paper_motors(voltage_limit=24.0))
    x = plant.initial_state(rng.uniform(-1, 1, 3), rng.normal(size=3), rng.normal(size=3))
    asked = np.array([100.0, -30.0, 10.0])
    clipped = np.array([24.0, -24.0, 10.0])
    assert np.array_equal(plant.applied_voltage(asked), clipped)
    assert np.array_equal(plant.derivative(0.0, x, asked), plant.derivative(0.0, x, clipped))
    v_hit, c_hit = plant.limits_hit(x, asked)
    assert v_hit.tolist() == [True, True, False] and not c_hit.any()
    # steady state at the limit: I = U_max / R at rest
    fixed = RLEDPlant(horizontal, paper_motors(voltage_limit=24.0))
    assert np.allclose(fixed.derivative(0.0, fixed.initial_state(np.zeros(3), None, clipped / 1.0), asked)[6:], 0.0)


def test_no_limits_means_no_limit_hits(horizontal):
    plant = RLEDPlant(horizontal, paper_motors())
    v_hit, c_hit = plant.limits_hit(plant.initial_state(np.zeros(3), None, [1e3, 1e3, 1e3]), np.full(3, 1e4))
    assert not v_hit.any() and not c_hit.any()
    assert np.array_equal(plant.applied_voltage(np.full(3, 1e4)), np.full(3, 1e4))
    torque_driven = RLEDPlant(horizontal, None)
    assert [h.any() for h in torque_driven.limits_hit(np.zeros(6), np.full(3, 1e4))] == [False, False]


@pytest.mark.parametrize("kind", list(FrictionKind))
@pytest.mark.parametrize("n", [1, 3, 6])
def test_friction_is_bounded_and_dissipative(kind, n, rng):
    b1, b2 = 0.7, 0.4
    friction = Friction(coulomb=b1, viscous=b2, smoothing=0.05, kind=kind)
    for scale in (1e-4, 1e-2, 0.1, 1.0, 10.0, 1e3):
        for v in scale * rng.normal(size=(20, n)):
            F = friction(v)
            assert F.shape == (n,)
            assert np.linalg.norm(F) <= b1 + b2 * np.linalg.norm(v) + 1e-12  # Assumption 1
            assert v @ F >= 0.0
    assert np.array_equal(friction(np.zeros(n)), np.zeros(n))


def test_aligned_friction_has_the_papers_magnitude(rng):
    friction = Friction(coulomb=0.7, viscous=0.4, smoothing=1e-3)
    v = rng.normal(size=3) * 5.0
    F = friction(v)
    assert np.linalg.norm(F) == pytest.approx(0.7 + 0.4 * np.linalg.norm(v), rel=1e-6)
    assert np.allclose(np.cross(F, v), 0.0, atol=1e-12)  # along the motion


def test_invalid_friction_is_refused():
    with pytest.raises(ParameterError, match="coulomb >= 0, viscous >= 0 and smoothing > 0"):
        Friction(coulomb=-1.0)
    with pytest.raises(ParameterError, match="smoothing > 0"):
        Friction(smoothing=0.0)
    assert Friction(kind="per_joint").kind is FrictionKind.PER_JOINT


@pytest.mark.parametrize("t", [0.0, 0.5, np.pi / 3, 2.0, 17.3])
def test_paper_torque_disturbance_is_eq_47(t):
    expected = [4 * np.cos(2 * t), np.sin(t) + np.cos(2 * t), 2 * np.sin(t)]
    assert np.allclose(PAPER_TORQUE_DISTURBANCE(t), expected, rtol=0, atol=1e-14)


def test_disturbance_bound():
    d = PAPER_TORQUE_DISTURBANCE
    assert d.bound() == pytest.approx(np.sqrt(4.0**2 + 2.0**2 + 2.0**2))
    samples = max(np.linalg.norm(d(t)) for t in np.linspace(0.0, 4 * np.pi, 4001))
    assert samples <= d.bound()
    assert samples > 0.8 * d.bound()
    assert d.scaled(0.5).bound() == pytest.approx(0.5 * d.bound())
    assert Disturbance.zero(3).bound() == 0.0 and np.array_equal(Disturbance.zero(3)(1.0), np.zeros(3))
    assert Disturbance(**d.to_dict()) == d


def test_disturbance_shapes_are_checked():
    with pytest.raises(ParameterError, match=r"shape \(n, 2\) for 2 frequencies"):
        Disturbance(frequencies=[1.0, 2.0], sine=[[1.0], [2.0]], cosine=[[1.0], [2.0]])


def test_wrong_state_sizes_are_refused(horizontal):
    plant = RLEDPlant(horizontal, paper_motors())
    with pytest.raises(StateSizeError, match=r"plant state must have shape \(9,\) = \(q, q̇, I\).*\(6,\)"):
        plant.split(np.zeros(6))
    with pytest.raises(StateSizeError, match=r"q must have shape \(3,\)"):
        plant.initial_state(np.zeros(2))
    with pytest.raises(StateSizeError, match=r"v must have shape \(3,\)"):
        plant.initial_state(np.zeros(3), np.zeros(4))
    with pytest.raises(StateSizeError, match=r"current0 must have shape \(3,\)"):
        plant.initial_state(np.zeros(3), None, np.zeros(2))
    q, v, current = plant.split(plant.initial_state([1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]))
    assert q.tolist() == [1, 2, 3] and v.tolist() == [4, 5, 6] and current.tolist() == [7, 8, 9]
    torque_driven = RLEDPlant(horizontal, None)
    with pytest.raises(StateSizeError, match=r"shape \(6,\) = \(q, q̇\)"):
        torque_driven.split(np.zeros(9))
    assert torque_driven.split(np.zeros(6))[2] is None


def test_parts_of_the_wrong_size_are_refused(horizontal):
    with pytest.raises(StateSizeError, match="4 motors but the arm has 3 joints"):
        RLEDPlant(horizontal, MotorParameters.uniform(4, inductance=1, resistance=1, torque_constant=1,
                                                      back_emf_constant=0))
    with pytest.raises(StateSizeError, match="torque_disturbance has 2 rows but the arm has 3 joints"):
        RLEDPlant(horizontal, None, torque_disturbance=Disturbance.zero(2))
