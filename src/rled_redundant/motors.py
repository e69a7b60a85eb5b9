"""A bank of armature-controlled DC motors, one per joint (eqs. 9–10).

    L İ + R I + k_v q̇ + K_d(t) = U        (eq. 9)
    τ = K_m I                              (eq. 10)

with diagonal, positive ``L`` [H], ``R`` [Ω], ``K_m`` [N·m/A] and ``k_v`` [V·s/rad].
Real drives have limits the paper ignores: an optional supply-voltage limit (the
commanded voltage is clipped) and an optional current limit (the drive stops the
current from growing past it). Both are off in the paper scenario; when on, every
sample where one acts is recorded by the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from ._numba import law
from ._validation import vector
from .exceptions import ParameterError, StateSizeError

__all__ = ["MotorParameters", "current_rate", "steady_state_voltage", "apply_voltage_limit", "armature_current_rate",
           "static_voltage"]


@dataclass(frozen=True, kw_only=True, eq=False)
class MotorParameters:
    """Per-joint DC motor constants (the diagonals of eq. 9's matrices).

    Attributes:
        inductance: armature inductance L [H].
        resistance: armature resistance R [Ω].
        torque_constant: K_m of eq. 10 [N·m/A].
        back_emf_constant: k_v of eq. 9 [V·s/rad].
        voltage_limit: supply limit |U| ≤ U_max per motor [V], or ``None`` (no limit).
        current_limit: |I| ≤ I_max per motor [A], or ``None`` (no limit).
    """

    inductance: np.ndarray
    resistance: np.ndarray
    torque_constant: np.ndarray
    back_emf_constant: np.ndarray
    voltage_limit: np.ndarray | None = None
    current_limit: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = np.size(self.inductance) if np.ndim(self.inductance) else None
        if n is None:
            for other in (self.resistance, self.torque_constant, self.back_emf_constant):
                if np.ndim(other):
                    n = np.size(other)
                    break
        if n is None:
            raise ParameterError(
                "MotorParameters: give at least one parameter as a vector (one entry per motor), "
                "or build it with MotorParameters.uniform(n, ...)."
            )
        for label, physical in (
            ("inductance", "inductance L [H]"),
            ("resistance", "resistance R [Ω]"),
            ("torque_constant", "torque constant K_m [N·m/A]"),
        ):
            arr = vector(getattr(self, label), n, f"MotorParameters.{label}", "motor")
            if np.any(~(arr > 0.0)):
                raise ParameterError(
                    f"Every motor {physical} must be positive, got {arr.tolist()}; "
                    f"eq. 9 needs a positive definite diagonal matrix."
                )
            object.__setattr__(self, label, arr)
        kv = vector(self.back_emf_constant, n, "MotorParameters.back_emf_constant", "motor")
        if np.any(kv < 0.0) or not np.all(np.isfinite(kv)):
            raise ParameterError(f"Every back-EMF constant k_v [V·s/rad] must be >= 0, got {kv.tolist()}.")
        object.__setattr__(self, "back_emf_constant", kv)
        for label in ("voltage_limit", "current_limit"):
            value = getattr(self, label)
            if value is not None:
                arr = vector(value, n, f"MotorParameters.{label}", "motor")
                if np.any(~(arr > 0.0)):
                    raise ParameterError(f"MotorParameters.{label} must be positive (or None), got {arr.tolist()}.")
                object.__setattr__(self, label, arr)

    @classmethod
    def uniform(
        cls,
        n: int,
        *,
        inductance: float,
        resistance: float,
        torque_constant: float,
        back_emf_constant: float,
        voltage_limit: float | None = None,
        current_limit: float | None = None,
    ) -> "MotorParameters":
        """``n`` identical motors."""
        full = lambda x: None if x is None else np.full(n, float(x))  # noqa: E731
        return cls(
            inductance=full(inductance), resistance=full(resistance),
            torque_constant=full(torque_constant), back_emf_constant=full(back_emf_constant),
            voltage_limit=full(voltage_limit), current_limit=full(current_limit),
        )

    @classmethod
    def sized_from_limits(
        cls,
        effort_limits: Sequence[float],
        velocity_limits: Sequence[float],
        *,
        supply_voltage: float = 48.0,
        electrical_time_constant: float = 0.002,
        peak_current: float = 10.0,
    ) -> "MotorParameters":
        """Motors sized so that each joint reaches its URDF effort and velocity limits.

        With a supply ``U_s`` and a peak current ``I_p``: ``K_m = τ_max / I_p``,
        ``k_v = K_m`` (SI motor: back-EMF constant equals torque constant) reduced if
        needed so that ``k_v q̇_max ≤ U_s / 2``, ``R = (U_s − k_v q̇_max) / I_p`` so the peak
        current is reachable at full speed, ``L = R · T_e``.
        """
        tau = np.asarray(effort_limits, dtype=float)
        vel = np.asarray(velocity_limits, dtype=float)
        if np.any(~(tau > 0)) or np.any(~(vel > 0)):
            raise ParameterError(
                "Cannot size motors from the URDF: every joint needs positive effort and velocity "
                f"limits (got effort {tau.tolist()}, velocity {vel.tolist()}); give MotorParameters explicitly."
            )
        km = tau / peak_current
        kv = np.minimum(km, 0.5 * supply_voltage / vel)
        resistance = (supply_voltage - kv * vel) / peak_current
        return cls(
            inductance=resistance * electrical_time_constant, resistance=resistance,
            torque_constant=km, back_emf_constant=kv,
        )

    @property
    def n(self) -> int:
        return int(self.inductance.size)

    def with_limits(self, *, voltage_limit=None, current_limit=None) -> "MotorParameters":
        return replace(self, voltage_limit=voltage_limit, current_limit=current_limit)

    def scaled(self, **factors: float) -> "MotorParameters":
        """A copy with some parameters multiplied by factors, e.g. ``scaled(resistance=1.1)``."""
        return replace(self, **{k: getattr(self, k) * f for k, f in factors.items()})

    def check_size(self, n: int) -> None:
        if self.n != n:
            raise StateSizeError(f"The motor bank has {self.n} motors but the arm has {n} joints; give one per joint.")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MotorParameters):
            return NotImplemented
        def same(a, b):
            return (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))
        return all(same(getattr(self, k), getattr(other, k)) for k in (
            "inductance", "resistance", "torque_constant", "back_emf_constant", "voltage_limit", "current_limit"))

    def to_dict(self) -> dict:
        return {k: (None if getattr(self, k) is None else getattr(self, k).tolist()) for k in (
            "inductance", "resistance", "torque_constant", "back_emf_constant", "voltage_limit", "current_limit")}


def current_rate(
    p: MotorParameters, current: np.ndarray, joint_velocity: np.ndarray, voltage: np.ndarray,
    voltage_disturbance: np.ndarray | float = 0.0,
) -> np.ndarray:
    """İ from eq. 9: ``L İ = U − R I − k_v q̇ − K_d``."""
    def vector(x):
        return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=float), (p.n,)))

    return armature_current_rate(vector(voltage), vector(current), vector(joint_velocity), vector(voltage_disturbance),
                                 p.inductance, p.resistance, p.back_emf_constant)


@law
def armature_current_rate(voltage: np.ndarray, current: np.ndarray, joint_velocity: np.ndarray,
                          voltage_disturbance: np.ndarray, inductance: np.ndarray, resistance: np.ndarray,
                          back_emf_constant: np.ndarray) -> np.ndarray:
    """Eq. 9 solved for İ: ``İ = (U − R I − k_v q̇ − K_d) / L`` (diagonal L, R, k_v as vectors)."""
    return (voltage - resistance * current - back_emf_constant * joint_velocity - voltage_disturbance) / inductance


def steady_state_voltage(
    p: MotorParameters, current: np.ndarray, joint_velocity: np.ndarray
) -> np.ndarray:
    """The static motor model: the voltage that holds ``current`` at speed ``q̇`` (eq. 9 with İ = 0, K_d = 0)."""
    c = np.ascontiguousarray
    return static_voltage(p.resistance, p.back_emf_constant, c(current, dtype=float), c(joint_velocity, dtype=float))


@law
def static_voltage(resistance: np.ndarray, back_emf_constant: np.ndarray, current: np.ndarray,
                   joint_velocity: np.ndarray) -> np.ndarray:
    """``U = R I + k_v q̇``: eq. 9 in steady state (İ = 0, K_d = 0)."""
    return resistance * current + back_emf_constant * joint_velocity


def apply_voltage_limit(p: MotorParameters, voltage: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Clip the commanded voltage to the supply; return ``(applied, hit)`` with ``hit`` per motor."""
    if p.voltage_limit is None:
        return voltage, np.zeros(voltage.shape, dtype=bool)
    applied = np.clip(voltage, -p.voltage_limit, p.voltage_limit)
    return applied, applied != voltage
