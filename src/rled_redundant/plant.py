"""The rigid-link electrically driven (RLED) plant: the arm of eq. 6 driven by the motors of eqs. 9–10.

State ``x = (q, q̇, I)``; input the motor voltages ``U``:

    M(q) q̈ + C(q, q̇) q̇ + G(q) + F(q̇) + T_d(t) = τ = K_m I      (eqs. 6, 10)
    L İ = U − R I − k_v q̇ − K_d(t)                                (eq. 9)

Without motors (``motors=None``) the same class is the torque-driven plant the
baseline was designed for: state ``(q, q̇)``, input ``τ``.

Friction (Assumption 1 only bounds it, ``‖F‖ ≤ b1 + b2‖q̇‖``): by default
``F = (b1 + b2‖q̇‖) q̇ / sqrt(‖q̇‖² + v_s²)`` — a force of exactly the paper's scalar
magnitude (for ‖q̇‖ ≫ v_s), opposing the motion, smooth through rest; optionally
per joint, ``F_j = (b1/√n) tanh(q̇_j / v_s) + b2 q̇_j``, the Coulomb level shared out
over the n joints. Either way ``q̇ᵀF ≥ 0`` and ``‖F‖ ≤ b1 + b2‖q̇‖`` with the same b1, b2.

Friction, the disturbances and eq. 9 are compiled laws (:mod:`rled_redundant._numba`);
:meth:`RLEDPlant.derivative` makes one call into compiled code and one to Pinocchio's
articulated-body algorithm.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Sequence

import math

import numpy as np

from ._numba import Pack, law, part
from ._products import dot, mv
from .exceptions import ParameterError, StateSizeError
from .model import RobotModel
from .motors import MotorParameters, armature_current_rate

__all__ = ["FrictionKind", "Friction", "Disturbance", "RLEDPlant", "PAPER_TORQUE_DISTURBANCE"]


class FrictionKind(enum.Enum):
    ALIGNED = "aligned"
    """F = (b1 + b2‖q̇‖) q̇ / sqrt(‖q̇‖² + v_s²): the paper's scalar, along the motion."""
    PER_JOINT = "per_joint"
    """F_j = (b1/√n) tanh(q̇_j / v_s) + b2 q̇_j: Coulomb plus viscous on each joint.

    The 1/√n keeps Assumption 1 with the given b1: with b1 on every joint, ‖F‖ would
    reach √n·b1 when all joints move."""


@dataclass(frozen=True, kw_only=True)
class Friction:
    """Joint friction F(q̇) of eq. 6.

    Attributes:
        coulomb: b1 [N·m].
        viscous: b2 [N·m·s/rad].
        smoothing: v_s, the speed below which Coulomb friction fades to zero [rad/s].
        kind: how the scalar law acts on the joints.
    """

    coulomb: float = 0.0
    viscous: float = 0.0
    smoothing: float = 0.01
    kind: FrictionKind = FrictionKind.ALIGNED

    def __post_init__(self) -> None:
        if self.coulomb < 0 or self.viscous < 0 or self.smoothing <= 0:
            raise ParameterError(
                f"Friction needs coulomb >= 0, viscous >= 0 and smoothing > 0, got {self.coulomb}, "
                f"{self.viscous}, {self.smoothing}."
            )
        object.__setattr__(self, "kind", FrictionKind(self.kind))

    def __call__(self, v: np.ndarray) -> np.ndarray:
        return friction_torque(np.asarray(v, dtype=float), float(self.coulomb), float(self.viscous),
                               float(self.smoothing), self.kind is FrictionKind.ALIGNED)


@law
def friction_torque(v: np.ndarray, coulomb: float, viscous: float, smoothing: float, aligned: bool) -> np.ndarray:
    """F(q̇) of eq. 6 for :class:`Friction` (``aligned``: ALIGNED, else PER_JOINT)."""
    b1, b2, vs = coulomb, viscous, smoothing
    if aligned:
        speed2 = dot(v, v)
        return (b1 + b2 * math.sqrt(speed2)) * v / math.sqrt(speed2 + vs * vs)
    return (b1 / math.sqrt(v.size)) * np.tanh(v / vs) + b2 * v


@dataclass(frozen=True, kw_only=True, eq=False)
class Disturbance:
    """A bounded disturbance ``d(t) = S sin(ω t) + C cos(ω t)`` (one row per joint).

    Attributes:
        frequencies: ω, shape (k,) [rad/s].
        sine: S, shape (n, k), amplitudes in the disturbance's unit (N·m or V).
        cosine: C, shape (n, k).
    """

    frequencies: np.ndarray
    sine: np.ndarray
    cosine: np.ndarray

    def __post_init__(self) -> None:
        w = np.atleast_1d(np.asarray(self.frequencies, dtype=float))
        s = np.atleast_2d(np.asarray(self.sine, dtype=float))
        c = np.atleast_2d(np.asarray(self.cosine, dtype=float))
        if s.shape != c.shape or s.shape[1] != w.size:
            raise ParameterError(
                f"Disturbance needs sine and cosine of shape (n, {w.size}) for {w.size} frequencies, "
                f"got {s.shape} and {c.shape}."
            )
        for name, arr in (("frequencies", w), ("sine", s), ("cosine", c)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def zero(cls, n: int) -> "Disturbance":
        return cls(frequencies=np.zeros(0), sine=np.zeros((n, 0)), cosine=np.zeros((n, 0)))

    @property
    def n(self) -> int:
        return self.sine.shape[0]

    def __call__(self, t: float) -> np.ndarray:
        return sinusoidal_disturbance(float(t), self.frequencies, self.sine, self.cosine)

    def bound(self) -> float:
        """An upper bound of ‖d(t)‖ over all t (b3 of Assumption 2 for T_d)."""
        return float(np.linalg.norm(np.abs(self.sine).sum(axis=1) + np.abs(self.cosine).sum(axis=1)))

    def scaled(self, factor: float) -> "Disturbance":
        return Disturbance(frequencies=self.frequencies, sine=self.sine * factor, cosine=self.cosine * factor)

    def to_dict(self) -> dict:
        return {"frequencies": self.frequencies.tolist(), "sine": self.sine.tolist(), "cosine": self.cosine.tolist()}

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Disturbance):
            return NotImplemented
        return all(np.array_equal(getattr(self, k), getattr(other, k)) for k in ("frequencies", "sine", "cosine"))


@law
def sinusoidal_disturbance(t: float, frequencies: np.ndarray, sine: np.ndarray, cosine: np.ndarray) -> np.ndarray:
    """``d(t) = S sin(ω t) + C cos(ω t)`` of :class:`Disturbance`."""
    if frequencies.size == 0:
        return np.zeros(sine.shape[0])
    waves = np.empty((2, frequencies.size))  # [sin(ω t), cos(ω t)]: one array, not three
    for k in range(frequencies.size):
        wt = frequencies[k] * t
        waves[0, k], waves[1, k] = math.sin(wt), math.cos(wt)
    d = mv(sine, waves[0])
    d += mv(cosine, waves[1])
    return d


#: Eq. 47: T_d = [4 cos 2t, sin t + cos 2t, 2 sin t] [N·m].
PAPER_TORQUE_DISTURBANCE = Disturbance(
    frequencies=np.array([1.0, 2.0]),
    sine=np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]),
    cosine=np.array([[0.0, 4.0], [0.0, 1.0], [0.0, 0.0]]),
)


class RLEDPlant:
    """The true plant: the arm (the true :class:`RobotModel`) and, optionally, its motors.

    Args:
        model: the true robot model.
        motors: the true motor bank, or ``None`` for a torque-driven arm.
        friction: F(q̇) of eq. 6.
        torque_disturbance: T_d(t) of eq. 6 [N·m].
        voltage_disturbance: K_d(t) of eq. 9 [V] (ignored without motors).
    """

    def __init__(
        self,
        model: RobotModel,
        motors: MotorParameters | None = None,
        *,
        friction: Friction = Friction(),
        torque_disturbance: Disturbance | None = None,
        voltage_disturbance: Disturbance | None = None,
    ) -> None:
        n = model.n
        if motors is not None:
            motors.check_size(n)
        self.model = model
        self.motors = motors
        self.friction = friction
        self.torque_disturbance = torque_disturbance if torque_disturbance is not None else Disturbance.zero(n)
        self.voltage_disturbance = voltage_disturbance if voltage_disturbance is not None else Disturbance.zero(n)
        for label, d in (("torque_disturbance", self.torque_disturbance), ("voltage_disturbance", self.voltage_disturbance)):
            if d.n != n:
                raise StateSizeError(f"{label} has {d.n} rows but the arm has {n} joints.")
        self.n = n
        self.nx = 3 * n if motors is not None else 2 * n
        m, none = motors, np.zeros(0)
        td, kd = self.torque_disturbance, self.voltage_disturbance
        self._pack = Pack(
            none if m is None else m.inductance, none if m is None else m.resistance,
            none if m is None else m.torque_constant, none if m is None else m.back_emf_constant,
            none if m is None or m.voltage_limit is None else m.voltage_limit,
            none if m is None or m.current_limit is None else m.current_limit,
            td.frequencies, td.sine, td.cosine, kd.frequencies, kd.sine, kd.cosine,
            (friction.coulomb, friction.viscous, friction.smoothing, float(friction.kind is FrictionKind.ALIGNED)),
        )
        self._values, self._bounds = self._pack.values, self._pack.bounds

    @property
    def electric(self) -> bool:
        return self.motors is not None

    def initial_state(
        self, q0: Sequence[float], v0: Sequence[float] | None = None, current0: Sequence[float] | None = None
    ) -> np.ndarray:
        n = self.n
        q0 = np.asarray(q0, dtype=float)
        v0 = np.zeros(n) if v0 is None else np.asarray(v0, dtype=float)
        self.model.check_state(q0, v0)
        if not self.electric:
            return np.concatenate([q0, v0])
        current0 = np.zeros(n) if current0 is None else np.asarray(current0, dtype=float)
        if current0.shape != (n,):
            raise StateSizeError(f"current0 must have shape ({n},), got {current0.shape}.")
        return np.concatenate([q0, v0, current0])

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """``(q, q̇, I)`` views of a state (``I`` is None without motors)."""
        n = self.n
        if x.shape != (self.nx,):
            raise StateSizeError(
                f"The plant state must have shape ({self.nx},) = (q, q̇{', I' if self.electric else ''}) "
                f"for n = {n}, got {x.shape}."
            )
        return x[:n], x[n:2 * n], (x[2 * n:] if self.electric else None)

    def torque(self, x: np.ndarray) -> np.ndarray:
        """Joint torque τ delivered by the motors, eq. 10 (the input itself without motors: not stored)."""
        _, _, current = self.split(x)
        return self.motors.torque_constant * current

    def applied_voltage(self, u: np.ndarray) -> np.ndarray:
        if self.motors is None or self.motors.voltage_limit is None:
            return u
        return np.clip(u, -self.motors.voltage_limit, self.motors.voltage_limit)

    def derivative(self, t: float, x: np.ndarray, u: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """ẋ for input ``u`` (voltages with motors, torques without), written to ``out`` if given."""
        n = self.n
        if out is None:
            out = np.empty(self.nx)
        plant_rate(float(t), x, u, self._values, self._bounds, out)  # q̇, İ; the net torque in place of q̈
        out[n:2 * n] = self.model.forward_dynamics(x[:n], x[n:2 * n], out[n:2 * n])  # eq. 6
        return out

    @property
    def fused_rate(self):
        """``(constants, forward_dynamics)`` for the simulator's fused stage: ẋ of
        :meth:`derivative` is :func:`plant_rate` ``(t, x, u, *constants, out)`` (which a
        controller's closed-loop law calls) followed by
        ``out[n:2n] = forward_dynamics(q, q̇, out[n:2n])``."""
        return (self._values, self._bounds), self.model.forward_dynamics_function()

    def limits_hit(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per motor: is the voltage limit clipping ``u``; is the current at its limit."""
        n = self.n
        if not self.electric:
            return np.zeros(n, bool), np.zeros(n, bool)
        m = self.motors
        v_hit = np.zeros(n, bool) if m.voltage_limit is None else np.abs(u) > m.voltage_limit
        c_hit = np.zeros(n, bool) if m.current_limit is None else np.abs(x[2 * n:]) >= m.current_limit
        return v_hit, c_hit


# the parts of RLEDPlant's pack, in its order
_L, _R, _KM, _KV, _U_MAX, _I_MAX, _TD_W, _TD_S, _TD_C, _KD_W, _KD_S, _KD_C, _FRICTION = range(13)


@law
def _disturbance_part(t, values, bounds, n, first):
    """The disturbance whose frequencies, sine and cosine are parts ``first`` to ``first + 2``."""
    w = part(values, bounds, first)
    return sinusoidal_disturbance(t, w, part(values, bounds, first + 1).reshape((n, w.size)),
                                  part(values, bounds, first + 2).reshape((n, w.size)))


@law
def plant_rate(t: float, x: np.ndarray, u: np.ndarray, values: np.ndarray, bounds: np.ndarray,
               out: np.ndarray) -> None:
    """Everything of ẋ but the arm's acceleration: writes ``q̇`` and ``İ`` (eq. 9, with the
    drive's voltage and current limits) into ``out``, and in place of ``q̈`` the net joint
    torque ``τ − F(q̇) − T_d(t)`` of eq. 6 that the articulated-body algorithm turns into q̈.
    The parameters are the parts of an :class:`RLEDPlant` pack (no motors: empty motor parts)."""
    n = u.size
    electric = part(values, bounds, _L).size > 0
    friction = part(values, bounds, _FRICTION)
    coulomb, viscous, smoothing, aligned = friction[0], friction[1], friction[2], friction[3] != 0.0
    v = x[n:2 * n]
    out[:n] = v
    td = _disturbance_part(t, values, bounds, n, _TD_W)
    if electric:
        current = x[2 * n:]
        u_max, i_max = part(values, bounds, _U_MAX), part(values, bounds, _I_MAX)
        applied = u.copy()
        for i in range(u_max.size):  # the supply clips the voltage
            if applied[i] < -u_max[i]:
                applied[i] = -u_max[i]
            elif applied[i] > u_max[i]:
                applied[i] = u_max[i]
        kd = _disturbance_part(t, values, bounds, n, _KD_W)
        tau = part(values, bounds, _KM) * current                                      # eq. 10
        di = armature_current_rate(applied, current, v, kd, part(values, bounds, _L), part(values, bounds, _R),
                                   part(values, bounds, _KV))                          # eq. 9
        for i in range(i_max.size):  # the drive stops the current from growing past its limit
            if abs(current[i]) >= i_max[i] and np.sign(di[i]) == np.sign(current[i]):
                di[i] = 0.0
        out[2 * n:] = di
    else:
        tau = u
    out[n:2 * n] = tau - friction_torque(v, coulomb, viscous, smoothing, aligned) - td
