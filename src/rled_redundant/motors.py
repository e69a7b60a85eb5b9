"""A bank of armature-controlled DC motors, one per joint (eqs. 9–10).

    L İ + R I + k_v q̇ + K_d(t) = U        (eq. 9)
    τ = K_m I                              (eq. 10)

with diagonal, positive ``L`` [H], ``R`` [Ω], ``K_m`` [N·m/A] and ``k_v`` [V·s/rad].
Real drives have limits the paper ignores: an optional supply-voltage limit (the commanded
voltage is clipped) and an optional current limit (the drive stops the current from growing
past it). Both are off in the paper scenario. The laws that use them are the plant's
(:func:`rled_redundant.plant.rled_plant`); here are the parameters and the motors' sizing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

from .exceptions import ParameterError
from .schema import NONNEGATIVE, POSITIVE, Parameters, numbers, param, sized

__all__ = ["MotorSpec", "Motors", "motor_values", "known_motor_values", "sized_from_limits", "current_rate",
           "static_voltage", "KNOWN_SCALE_KEYS"]

KNOWN_SCALE_KEYS = ("inductance", "resistance", "torque_constant", "back_emf_constant")


class Motors(NamedTuple):
    """The motor constants as the laws read them, one entry per motor (limits: inf when off)."""

    inductance: np.ndarray         # L [H]
    resistance: np.ndarray         # R [Ω]
    torque_constant: np.ndarray    # K_m [N·m/A]
    back_emf_constant: np.ndarray  # k_v [V·s/rad]
    voltage_limit: np.ndarray      # |U| ≤ U_max [V]
    current_limit: np.ndarray      # |I| ≤ I_max [A]


def current_rate(m: Motors, current: np.ndarray, joint_velocity: np.ndarray, voltage: np.ndarray,
                 voltage_disturbance: np.ndarray) -> np.ndarray:
    """İ from eq. 9: ``L İ = U − R I − k_v q̇ − K_d``."""
    return (voltage - m.resistance * current - m.back_emf_constant * joint_velocity - voltage_disturbance) \
        / m.inductance


def static_voltage(m: Motors, current: np.ndarray, joint_velocity: np.ndarray) -> np.ndarray:
    """``U = R I + k_v q̇``: eq. 9 in steady state (İ = 0, K_d = 0)."""
    return m.resistance * current + m.back_emf_constant * joint_velocity


@dataclass(frozen=True, kw_only=True)
class MotorSpec(Parameters):
    """The true motors, per joint or one value for all, or sized from the URDF's effort and
    velocity limits (``size_from_urdf``, for ``rated_torque`` instead of the effort limits when it is given; then
    the four constants are not used). The
    controller's known motors are the true ones times the ``known_scale`` factors."""

    inductance: float | tuple = param(5.0, shape=("n",), unit="H", doc="L of eq. 9", check=POSITIVE)
    resistance: float | tuple = param(1.0, shape=("n",), unit="Ω", doc="R of eq. 9", check=POSITIVE)
    torque_constant: float | tuple = param(2.0, shape=("n",), unit="N·m/A", doc="K_m of eq. 10", check=POSITIVE)
    back_emf_constant: float | tuple = param(0.2, shape=("n",), unit="V·s/rad", doc="k_v of eq. 9",
                                             check=NONNEGATIVE)
    voltage_limit: float | tuple | None = param(None, shape=("n",), unit="V", optional=True, check=POSITIVE,
                                                doc="the supply: |U| ≤ U_max (none: no limit)")
    current_limit: float | tuple | None = param(None, shape=("n",), unit="A", optional=True, check=POSITIVE,
                                                doc="the drive's current limit (none: no limit)")
    size_from_urdf: bool = param(False, shape=None, doc="size the motors from the URDF's effort and velocity limits")
    rated_torque: float | tuple | None = param(None, shape=("n",), unit="N·m", optional=True, check=POSITIVE,
                                               doc="the torque each motor is sized for with size_from_urdf, "
                                                   "K_m = τ_r / I_p (none: the URDF's effort limits)")
    supply_voltage: float = param(48.0, unit="V", doc="U_s, for sizing", check=POSITIVE)
    peak_current: float = param(10.0, unit="A", doc="I_p, for sizing", check=POSITIVE)
    electrical_time_constant: float = param(0.002, unit="s", doc="T_e = L/R, for sizing", check=POSITIVE)
    known_scale: dict = param({}, shape=None, doc="factors on L, R, K_m, k_v that make the controller's motor model")

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.known_scale, dict):
            raise ParameterError(f"{self.key()}.known_scale must be a table {{parameter = factor}}, "
                                 f"got {self.known_scale!r}.")
        bad = sorted(set(self.known_scale) - set(KNOWN_SCALE_KEYS))
        if bad:
            raise ParameterError(f"{self.key()}.known_scale has unknown keys {bad}; allowed: {list(KNOWN_SCALE_KEYS)}.")
        object.__setattr__(self, "known_scale", {
            k: numbers(v, f"{self.key()}.known_scale.{k}", check=POSITIVE, ndim=1) for k, v in self.known_scale.items()})


def sized_from_limits(effort_limits: Sequence[float], velocity_limits: Sequence[float], *, supply_voltage: float,
                      electrical_time_constant: float, peak_current: float) -> dict[str, np.ndarray]:
    """Motor constants with which each joint reaches its URDF effort and velocity limits.

    With a supply ``U_s`` and a peak current ``I_p``: ``K_m = τ_max / I_p``, ``k_v = K_m``
    (an SI motor: back-EMF constant equals torque constant) reduced if needed so that
    ``k_v q̇_max ≤ U_s / 2``, ``R = (U_s − k_v q̇_max) / I_p`` so that the peak current is
    reachable at full speed, ``L = R · T_e``."""
    tau = np.asarray(effort_limits, dtype=float)
    vel = np.asarray(velocity_limits, dtype=float)
    if np.any(~(tau > 0)) or np.any(~(vel > 0)) or not np.all(np.isfinite(tau * vel)):
        raise ParameterError(
            "Cannot size the motors from the URDF: every joint needs finite, positive effort and velocity limits "
            f"(got effort {tau.tolist()}, velocity {vel.tolist()}); give motors.inductance, resistance, "
            "torque_constant and back_emf_constant instead of motors.size_from_urdf.")
    km = tau / peak_current
    kv = np.minimum(km, 0.5 * supply_voltage / vel)
    resistance = (supply_voltage - kv * vel) / peak_current
    return {"inductance": resistance * electrical_time_constant, "resistance": resistance,
            "torque_constant": km, "back_emf_constant": kv}


def _constants(spec: MotorSpec, model, key: str) -> dict[str, np.ndarray]:
    if spec.size_from_urdf:
        rated = model.effort_limits if spec.rated_torque is None else sized(spec.rated_torque, ("n",), {"n": model.n},
                                                                            f"{key}.rated_torque")
        return sized_from_limits(rated, model.velocity_limits, supply_voltage=spec.supply_voltage,
                                 electrical_time_constant=spec.electrical_time_constant,
                                 peak_current=spec.peak_current)
    dims = {"n": model.n}
    return {k: sized(getattr(spec, k), ("n",), dims, f"{key}.{k}") for k in KNOWN_SCALE_KEYS}


def motor_values(spec: MotorSpec, model, key: str = "motors") -> Motors:
    """The true motors of ``model``'s joints, with their limits."""
    dims = {"n": model.n}

    def limit(name: str) -> np.ndarray:
        value = getattr(spec, name)
        return np.full(model.n, math.inf) if value is None else sized(value, ("n",), dims, f"{key}.{name}")
    return Motors(**_constants(spec, model, key), voltage_limit=limit("voltage_limit"),
                  current_limit=limit("current_limit"))


def known_motor_values(spec: MotorSpec, model, key: str = "motors") -> Motors:
    """The controller's motor model: the true constants times ``known_scale`` (no limits)."""
    true = _constants(spec, model, key)
    dims = {"n": model.n}
    scaled = {k: true[k] * sized(spec.known_scale.get(k, 1.0), ("n",), dims, f"{key}.known_scale.{k}")
              for k in KNOWN_SCALE_KEYS}
    return Motors(**scaled, voltage_limit=np.full(model.n, math.inf), current_limit=np.full(model.n, math.inf))
