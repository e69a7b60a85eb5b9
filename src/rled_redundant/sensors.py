"""What a digital controller measures: encoders and current sensors (the ``[sensors]`` table).

The paper's controller reads the exact state ``(q, q̇, I)``. A drive reads counts and a noisy
current, and this module models that, as an option that stays off by default:

- **encoders** of ``encoder_counts`` per revolution: q̃ = Δ·round(q/Δ), Δ = 2π/counts; the
  velocity is what the difference of two readings one sample T apart resolves,
  q̇̃ = (Δ/T)·round(q̇T/Δ);
- **current sensors** with an offset and white noise: Ĩ = I + offset + σ n_k, n_k standard
  normal, drawn from a counter-based generator of ``(seed, k, channel)`` with k the sample's
  index (:func:`normal`): the same seed gives the same run on any machine and in any order of
  a sweep's workers, and the interpreted and compiled paths draw the same numbers.

With a sampled controller (``simulation.control_period``) the sensors are read at its samples;
without, at each RK4 stage (the noise then constant over a step: use a sampled controller
for noise that means something).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .exceptions import ParameterError
from .plant import Measurement
from .schema import NONNEGATIVE, POSITIVE, Parameters, param

__all__ = ["SensorSpec", "SensorValues", "exact", "digital", "normal", "uniform", "sensor_values"]

_MASK = 0xFFFFFFFF


def _mix(x: int) -> int:
    """A 32-bit integer hash (xorshift-multiply rounds; every product fits in 63 bits, so
    Python's and numba's integers agree)."""
    x = (x ^ (x >> 16)) & _MASK
    x = (x * 0x45D9F3B) & _MASK
    x = (x ^ (x >> 16)) & _MASK
    x = (x * 0x45D9F3B) & _MASK
    return (x ^ (x >> 16)) & _MASK


def uniform(seed: int, k: int, channel: int) -> float:
    """A uniform number in (0, 1) that depends on ``(seed, k, channel)`` only."""
    h = _mix((seed & _MASK) ^ _mix((k & _MASK) ^ _mix(channel & _MASK)))
    h = _mix(h ^ ((k >> 32) & _MASK))
    return (h + 0.5) / 4294967296.0


def normal(seed: int, k: int, channel: int) -> float:
    """A standard normal number of ``(seed, k, channel)`` (Box–Muller on two of :func:`uniform`)."""
    u1 = uniform(seed, k, 2 * channel)
    u2 = uniform(seed, k, 2 * channel + 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


class SensorValues(NamedTuple):
    resolution: float      # Δ [rad per count], 0: exact positions and velocities
    period: float          # T [s]: the sample period the sensors are read at
    current_noise: float   # σ [A]
    current_offset: np.ndarray  # (n,) [A]
    seed: int


def exact(t: float, y: Measurement, p) -> Measurement:
    """The paper's controller: it reads the exact state."""
    return y


def digital(t: float, y: Measurement, p: SensorValues) -> Measurement:
    """Encoders and current sensors (see the module docstring)."""
    q, v = y.q, y.v
    if p.resolution > 0.0:
        q = p.resolution * np.round(q / p.resolution)
        step = p.resolution / p.period
        v = step * np.round(v / step)
    current = y.I + p.current_offset[:y.I.size]
    if p.current_noise > 0.0:
        k = int(math.floor(t / p.period + 0.5))
        noise = np.empty(y.I.size)
        for i in range(y.I.size):
            noise[i] = normal(p.seed, k, i)
        current = current + p.current_noise * noise
    return Measurement(q=q, v=v, I=current)


@dataclass(frozen=True, kw_only=True)
class SensorSpec(Parameters):
    """The ``[sensors]`` table: what the controller measures (all off: the exact state)."""

    encoder_counts: int | None = param(None, shape=None, optional=True, check=POSITIVE,
                                       doc="encoder counts per revolution (none: exact q and q̇)")
    current_noise: float = param(0.0, unit="A", check=NONNEGATIVE, doc="σ of the current sensors' white noise")
    current_offset: float | tuple = param(0.0, shape=("n",), unit="A", doc="the current sensors' offset")
    seed: int = param(0, shape=None, check=NONNEGATIVE, doc="the noise's seed (the same seed, the same run)")

    def __post_init__(self) -> None:
        super().__post_init__()
        key = self.key()
        for name in ("encoder_counts", "seed"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, (int, np.integer))):
                raise ParameterError(f"{key}.{name} = {value!r}: give a whole number.")

    @property
    def is_exact(self) -> bool:
        return self.encoder_counts is None and self.current_noise == 0.0 and not np.any(self.current_offset)


def sensor_values(spec: SensorSpec, n: int, period: float, key: str = "sensors") -> SensorValues:
    offset = np.broadcast_to(np.asarray(spec.current_offset, dtype=float), (n,)).copy() \
        if np.ndim(spec.current_offset) == 0 else np.asarray(spec.current_offset, dtype=float)
    if offset.shape != (n,):
        raise ParameterError(f"{key}.current_offset has {offset.size} entries; give one per motor ({n}) or one number.")
    resolution = 0.0 if spec.encoder_counts is None else 2.0 * math.pi / spec.encoder_counts
    return SensorValues(resolution=resolution, period=float(period), current_noise=float(spec.current_noise),
                        current_offset=offset, seed=int(spec.seed))
